#include "hyplan/scene/scene_build.hpp"

#include <algorithm>

#include "hyplan/core/check.hpp"
#include "hyplan/scene/image_frame.hpp"
#include "hyplan/scene/voxelize.hpp"

namespace hyplan::scene {

SceneAssets load_scene_assets(const SceneSpec& sc) {
  SceneAssets a;
  a.chain = kinematics::load_serial_chain(sc.robot.urdf, sc.robot.base_link, sc.robot.tip_link);
  for (const OrganSpec& o : sc.patient.organs) {
    a.organ_meshes.push_back(read_mesh_in_patient_frame(o.mesh, sc.patient.image));
    if (o.role == "prostate" || o.role == "bone")
      a.organ_volumes.push_back(voxelize_closed_surface(a.organ_meshes.back(),
                                                        sc.patient.prostate_voxel_size,
                                                        "patient.organs." + o.name));
    else
      a.organ_volumes.emplace_back();
  }
  return a;
}

std::unique_ptr<PlanModel> build_plan_model(const SceneSpec& sc, const SceneAssets& a,
                                            double bed_height, const ModelVariant& variant) {
  auto m = std::make_unique<PlanModel>();
  m->bed_height = bed_height;
  // the hybrid arm (DESIGN.md §2c)
  HybridArmParams ap;
  ap.chain = a.chain;
  ap.X_WB = sc.robot.X_WB;
  ap.X_TE = sc.robot.X_TE;
  ap.q0 = sc.robot.initial_joints;
  ap.cylinder = sc.soft_part.cylinder;
  ap.material = sc.soft_part.material;
  ap.material.young_modulus *= variant.cylinder_modulus_scale;
  ap.fem.rotation = sc.soft_part.rotation;
  ap.fem.damping = sc.soft_part.damping;
  ap.probe.mass = sc.probe.mass;
  ap.probe.length = sc.probe.length;
  ap.probe.radius = sc.probe.radius;
  ap.probe.X_PT = SE3(Eigen::Translation3d(sc.probe.tip));
  ap.probe.needle_origin_P = sc.probe.needle_origin;
  ap.probe.needle_dir_P = sc.probe.needle_direction;
  ap.probe.needle_max_depth = sc.probe.needle_max_depth;
  ap.gravity = sc.gravity;
  m->arm = std::make_unique<HybridArm>(ap);
  m->q_lower = a.chain.lower_limits();
  m->q_upper = a.chain.upper_limits();
  apply_joint_limit_overrides(sc.robot, m->q_lower, m->q_upper);
  // the patient (paper §III-A)
  TissueParams tp;
  const PatientSpec& pa = sc.patient;
  tp.grid.origin = pa.grid_min;
  tp.grid.nx = pa.grid_nodes[0];
  tp.grid.ny = pa.grid_nodes[1];
  tp.grid.nz = pa.grid_nodes[2];
  tp.grid.spacing = (pa.grid_max - pa.grid_min).cwiseQuotient(
      Vec3(pa.grid_nodes[0] - 1, pa.grid_nodes[1] - 1, pa.grid_nodes[2] - 1));
  tp.material = pa.tissue;
  tp.material.young_modulus *= variant.tissue_modulus_scale;
  tp.fem.damping = pa.damping;
  tp.fixed_faces = pa.fixed_sides;
  tp.spring_stiffness = pa.spring_stiffness;
  tp.tangent_refresh_angle = pa.tangent_refresh_angle;
  tp.bed_height = bed_height;
  for (size_t i = 0; i < pa.organs.size(); ++i) {
    const OrganSpec& o = pa.organs[i];
    if (o.role != "prostate" && o.role != "bone") continue;
    EmbeddedVolume v;
    v.name = o.name;
    v.mesh = a.organ_volumes[i];
    v.material = o.material ? *o.material
                            : (o.role == "prostate" ? Material{1e3, 0.3, 1000} : Material{1e9, 0.3, 1900});
    if (o.role == "prostate") v.material.young_modulus *= variant.prostate_modulus_scale;
    tp.volumes.push_back(std::move(v));
  }
  m->tissue = std::make_unique<Tissue>(tp);
  // organ surfaces and the contact wall (the rectum)
  for (size_t i = 0; i < pa.organs.size(); ++i) {
    const OrganSpec& o = pa.organs[i];
    m->surfaces.push_back({o.name, o.role, a.organ_meshes[i],
                           m->tissue->embed(a.organ_meshes[i].V, "patient.organs." + o.name)});
    if (o.role == "prostate") m->prostate_surface = static_cast<int>(i);
    if (o.role == "rectum")
      m->wall = std::make_unique<ContactSurface>(
          make_contact_surface(*m->tissue, a.organ_meshes[i], "patient.organs." + o.name));
  }
  for (const TargetSpec& t : sc.targets) {
    MatX3 c(1, 3);
    c.row(0) = t.center_P.transpose();
    m->targets.push_back({t.name, t.center_P, t.radius, m->tissue->embed(c, "targets." + t.name),
                          patient_to_image(pa.image, t.center_P), image_frame_label(pa.image)});
  }
  m->sys.arm = m->arm.get();
  m->sys.tissue = m->tissue.get();
  m->sys.wall = m->wall.get();
  if (sc.probe.mesh.empty()) {
    // procedural probe: a capsule, sampled along its axis, with the probe's radius
    m->sys.probe_samples_P =
        capsule_samples(Vec3::Zero(), Vec3(0, 0, sc.probe.length), sc.probe.collision_samples);
    m->sys.probe_radius = sc.probe.radius;
  } else {
    // a probe mesh (in the probe frame, through assimp): its vertices are the contact points
    m->sys.probe_samples_P = read_triangle_mesh(sc.probe.mesh).V;
    m->sys.probe_radius = 0.0;
  }
  // alarm distance: at least the farthest a probe point can travel in one frame (per-frame joint
  // step × Σ distance of the joint axes to the tip), so no contact is missed between two frames
  {
    kinematics::ChainData data(a.chain);
    kinematics::forward_kinematics(a.chain, sc.robot.initial_joints, data);
    const Vec3 tip = m->arm->X_W_tip(m->arm->initial_state()).translation();
    const SE3 X_WB = sc.robot.X_WB;
    double lever = 0;
    for (int j = 0; j < a.chain.num_joints(); ++j)
      lever += (tip - X_WB * Vec3(data.p_BJ.row(j).transpose())).norm();
    m->sys.contact.alarm_distance = std::clamp(sc.robot.max_joint_step * lever, 0.005, 0.05);
    // the lumen holds the probe on every side: per sample, the nearest wall point of each of the
    // contact_sides nearest sides (triangles facing at least contact_side_angle apart), with the
    // distance and its gradient at edges and vertices (ContactOptions::edge_normals)
    m->sys.contact.max_per_sample = sc.probe.contact_sides;
    m->sys.contact.side_angle = sc.probe.contact_side_angle;
    m->sys.contact.edge_normals = true;
  }
  return m;
}

PlanModelFactory plan_model_factory(const SceneSpec& sc, const SceneAssets& assets) {
  return [&sc, &assets](double bed, const ModelVariant& v) { return build_plan_model(sc, assets, bed, v); };
}

PlanSettings plan_settings(const SceneSpec& sc) {
  PlanSettings s;
  const PlanningSpec& p = sc.planning;
  s.h = sc.time_step;
  for (const WaypointSpec& w : p.insertion_waypoints) s.waypoints_P.push_back(w.X_PG);
  s.waypoint_step = p.waypoint_step;
  s.waypoint_step_angle = p.waypoint_step_angle;
  s.insertion_tolerance = p.insertion_tolerance;
  s.insertion_tolerance_angle = p.insertion_tolerance_angle;
  s.alignment_tolerance = p.alignment_tolerance;
  s.insertion_frame_cap = p.insertion_frame_cap;
  s.alignment_frame_cap = p.alignment_frame_cap;
  s.epsilon = p.epsilon;
  s.w_rot = p.w_rot;
  s.force_max = p.force_max;
  s.force_min = p.force_min.value_or(0.0);
  s.max_joint_step = sc.robot.max_joint_step;
  s.rest_velocity_tol = p.rest_velocity_tol;
  s.rest_tip_step = p.rest_tip_step;
  s.rest_target_step = p.rest_target_step;
  s.rest_frames = p.rest_frames;
  s.stall_frames = p.stall_frames;
  s.force_weight = p.force_weight;
  s.motion_weight = p.motion_weight;
  s.depth_min = p.depth_range ? (*p.depth_range)[0] : 0.01;
  s.depth_max = p.depth_range ? (*p.depth_range)[1] : std::max(s.depth_min, sc.probe.needle_max_depth - 0.005);
  s.max_penetration = p.max_penetration;
  s.max_withdrawal = p.max_withdrawal;
  s.bed_step = p.bed_step;
  s.bed_tolerance = p.bed_tolerance;
  s.min_force_margin = p.min_force_margin;
  s.min_lesion_margin = p.min_lesion_margin;
  const RobustnessSpec& r = p.robustness;
  s.robustness.enabled = r.enabled;
  s.robustness.tissue_modulus_scales = r.tissue_modulus_scales;
  s.robustness.prostate_modulus_scales = r.prostate_modulus_scales;
  s.robustness.cylinder_modulus_scales = r.cylinder_modulus_scales;
  s.robustness.registration_offset = r.registration_offset;
  s.robustness.settle_frame_cap = r.settle_frame_cap;
  s.bed_search = p.bed_search;
  s.bed_search_evaluations = p.bed_search_evaluations;
  s.bed_height = sc.patient.bed_height;
  s.bed_height_min = sc.patient.bed_height_min;
  s.bed_height_max = sc.patient.bed_height_max;
  return s;
}

}  // namespace hyplan::scene
