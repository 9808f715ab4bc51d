// Scene files: the broken-scene corpus (messages and CLI exit codes), the good fixtures, defaults,
// --set overrides, path resolution, the writer's round trip and the shipped default scene.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/scene/scene_io.hpp"

namespace fs = std::filesystem;
using namespace hyplan;
using namespace hyplan::scene;

namespace {

const fs::path kScenes = fs::path(HYPLAN_TEST_DATA_DIR) / "scenes";

std::string first_line(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

std::vector<fs::path> bad_scenes() {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(kScenes / "bad"))
    if (e.path().extension() == ".yaml") out.push_back(e.path());
  std::sort(out.begin(), out.end());
  return out;
}

/// The InputError message of loading `path` with `overrides`, or "" if it loads.
std::string load_error(const std::string& path, const std::vector<std::string>& overrides = {}) {
  try {
    load_scene(path, overrides);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

int cli_exit_code(const std::string& args) {
  const std::string cmd = std::string("\"") + HYPLAN_CLI + "\" " + args + " >/dev/null 2>&1";
  const int status = std::system(cmd.c_str());
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string full_path() {
  return (kScenes / "full.yaml").string();
}
std::string minimal_path() {
  return (kScenes / "minimal.yaml").string();
}

void expect_same_pose(const SE3& a, const SE3& b) {
  EXPECT_EQ(a.matrix(), b.matrix());
}

/// Field-by-field exact equality of two scenes (the round-trip property).
void expect_same(const SceneSpec& a, const SceneSpec& b) {
  EXPECT_EQ(a.format, b.format);
  EXPECT_EQ(a.base_dir.empty(), false);
  EXPECT_EQ(a.time_step, b.time_step);
  EXPECT_EQ(a.gravity, b.gravity);
  EXPECT_EQ(a.robot.urdf, b.robot.urdf);
  EXPECT_EQ(a.robot.base_link, b.robot.base_link);
  EXPECT_EQ(a.robot.tip_link, b.robot.tip_link);
  expect_same_pose(a.robot.X_WB, b.robot.X_WB);
  EXPECT_EQ(a.robot.initial_joints, b.robot.initial_joints);
  ASSERT_EQ(a.robot.joint_lower.size(), b.robot.joint_lower.size());
  for (Eigen::Index i = 0; i < a.robot.joint_lower.size(); ++i) {
    EXPECT_TRUE(a.robot.joint_lower(i) == b.robot.joint_lower(i) ||
                (std::isnan(a.robot.joint_lower(i)) && std::isnan(b.robot.joint_lower(i))));
    EXPECT_TRUE(a.robot.joint_upper(i) == b.robot.joint_upper(i) ||
                (std::isnan(a.robot.joint_upper(i)) && std::isnan(b.robot.joint_upper(i))));
  }
  EXPECT_EQ(a.robot.max_joint_step, b.robot.max_joint_step);
  expect_same_pose(a.robot.X_TE, b.robot.X_TE);
  const SoftPartSpec &sa = a.soft_part, &sb = b.soft_part;
  EXPECT_EQ(sa.cylinder.radius, sb.cylinder.radius);
  EXPECT_EQ(sa.cylinder.length, sb.cylinder.length);
  EXPECT_EQ(sa.cylinder.layers, sb.cylinder.layers);
  EXPECT_EQ(sa.cylinder.nodes_per_layer, sb.cylinder.nodes_per_layer);
  EXPECT_EQ(sa.mesh, sb.mesh);
  EXPECT_EQ(sa.material.young_modulus, sb.material.young_modulus);
  EXPECT_EQ(sa.material.poisson_ratio, sb.material.poisson_ratio);
  EXPECT_EQ(sa.material.density, sb.material.density);
  EXPECT_EQ(sa.damping.mass, sb.damping.mass);
  EXPECT_EQ(sa.damping.stiffness, sb.damping.stiffness);
  EXPECT_EQ(sa.rotation, sb.rotation);
  const ProbeSpec &pa = a.probe, &pb = b.probe;
  EXPECT_EQ(pa.mass, pb.mass);
  EXPECT_EQ(pa.length, pb.length);
  EXPECT_EQ(pa.radius, pb.radius);
  EXPECT_EQ(pa.mesh, pb.mesh);
  EXPECT_EQ(pa.tip, pb.tip);
  EXPECT_EQ(pa.needle_origin, pb.needle_origin);
  EXPECT_EQ(pa.needle_direction, pb.needle_direction);
  EXPECT_EQ(pa.needle_max_depth, pb.needle_max_depth);
  EXPECT_EQ(pa.collision_samples, pb.collision_samples);
  const PatientSpec &ta = a.patient, &tb = b.patient;
  EXPECT_EQ(ta.grid_min, tb.grid_min);
  EXPECT_EQ(ta.grid_max, tb.grid_max);
  EXPECT_EQ(ta.grid_margin, tb.grid_margin);
  EXPECT_EQ(ta.image.units, tb.image.units);
  EXPECT_EQ(ta.image.coordinates, tb.image.coordinates);
  expect_same_pose(ta.image.X_PI, tb.image.X_PI);
  EXPECT_EQ(ta.grid_nodes, tb.grid_nodes);
  EXPECT_EQ(ta.tissue.young_modulus, tb.tissue.young_modulus);
  EXPECT_EQ(ta.tissue.poisson_ratio, tb.tissue.poisson_ratio);
  EXPECT_EQ(ta.tissue.density, tb.tissue.density);
  EXPECT_EQ(ta.damping.mass, tb.damping.mass);
  EXPECT_EQ(ta.damping.stiffness, tb.damping.stiffness);
  EXPECT_EQ(ta.fixed_sides, tb.fixed_sides);
  EXPECT_EQ(ta.spring_stiffness, tb.spring_stiffness);
  EXPECT_EQ(ta.bed_height, tb.bed_height);
  EXPECT_EQ(ta.bed_height_min, tb.bed_height_min);
  EXPECT_EQ(ta.bed_height_max, tb.bed_height_max);
  EXPECT_EQ(ta.prostate_voxel_size, tb.prostate_voxel_size);
  EXPECT_EQ(ta.tangent_refresh_angle, tb.tangent_refresh_angle);
  ASSERT_EQ(ta.organs.size(), tb.organs.size());
  for (std::size_t i = 0; i < ta.organs.size(); ++i) {
    EXPECT_EQ(ta.organs[i].name, tb.organs[i].name);
    EXPECT_EQ(ta.organs[i].role, tb.organs[i].role);
    EXPECT_EQ(ta.organs[i].mesh, tb.organs[i].mesh);
    ASSERT_EQ(ta.organs[i].material.has_value(), tb.organs[i].material.has_value());
    if (ta.organs[i].material) {
      EXPECT_EQ(ta.organs[i].material->young_modulus, tb.organs[i].material->young_modulus);
      EXPECT_EQ(ta.organs[i].material->poisson_ratio, tb.organs[i].material->poisson_ratio);
      EXPECT_EQ(ta.organs[i].material->density, tb.organs[i].material->density);
    }
  }
  ASSERT_EQ(a.targets.size(), b.targets.size());
  for (std::size_t i = 0; i < a.targets.size(); ++i) {
    EXPECT_EQ(a.targets[i].name, b.targets[i].name);
    EXPECT_EQ(a.targets[i].center_P, b.targets[i].center_P);
    EXPECT_EQ(a.targets[i].radius, b.targets[i].radius);
  }
  const PlanningSpec &la = a.planning, &lb = b.planning;
  ASSERT_EQ(la.insertion_waypoints.size(), lb.insertion_waypoints.size());
  for (std::size_t i = 0; i < la.insertion_waypoints.size(); ++i)
    expect_same_pose(la.insertion_waypoints[i].X_PG, lb.insertion_waypoints[i].X_PG);
  EXPECT_EQ(la.waypoint_step, lb.waypoint_step);
  EXPECT_EQ(la.waypoint_step_angle, lb.waypoint_step_angle);
  EXPECT_EQ(la.insertion_tolerance, lb.insertion_tolerance);
  EXPECT_EQ(la.insertion_tolerance_angle, lb.insertion_tolerance_angle);
  EXPECT_EQ(la.alignment_tolerance, lb.alignment_tolerance);
  EXPECT_EQ(la.insertion_frame_cap, lb.insertion_frame_cap);
  EXPECT_EQ(la.alignment_frame_cap, lb.alignment_frame_cap);
  EXPECT_EQ(la.epsilon, lb.epsilon);
  EXPECT_EQ(la.w_rot, lb.w_rot);
  EXPECT_EQ(la.force_max, lb.force_max);
  EXPECT_EQ(la.force_min, lb.force_min);
  EXPECT_EQ(la.bed_search, lb.bed_search);
  EXPECT_EQ(la.bed_search_evaluations, lb.bed_search_evaluations);
  EXPECT_EQ(la.rest_velocity_tol, lb.rest_velocity_tol);
  EXPECT_EQ(la.rest_tip_step, lb.rest_tip_step);
  EXPECT_EQ(la.rest_target_step, lb.rest_target_step);
  EXPECT_EQ(la.rest_frames, lb.rest_frames);
  EXPECT_EQ(la.stall_frames, lb.stall_frames);
  EXPECT_EQ(la.force_weight, lb.force_weight);
  EXPECT_EQ(la.motion_weight, lb.motion_weight);
  EXPECT_EQ(la.depth_range, lb.depth_range);
  EXPECT_EQ(la.max_penetration, lb.max_penetration);
  EXPECT_EQ(la.max_withdrawal, lb.max_withdrawal);
  EXPECT_EQ(la.bed_step, lb.bed_step);
  EXPECT_EQ(la.bed_tolerance, lb.bed_tolerance);
  EXPECT_EQ(la.min_force_margin, lb.min_force_margin);
  EXPECT_EQ(la.min_lesion_margin, lb.min_lesion_margin);
  EXPECT_EQ(la.robustness.enabled, lb.robustness.enabled);
  EXPECT_EQ(la.robustness.tissue_modulus_scales, lb.robustness.tissue_modulus_scales);
  EXPECT_EQ(la.robustness.prostate_modulus_scales, lb.robustness.prostate_modulus_scales);
  EXPECT_EQ(la.robustness.cylinder_modulus_scales, lb.robustness.cylinder_modulus_scales);
  EXPECT_EQ(la.robustness.registration_offset, lb.robustness.registration_offset);
  EXPECT_EQ(la.robustness.settle_frame_cap, lb.robustness.settle_frame_cap);
  EXPECT_EQ(a.probe.contact_sides, b.probe.contact_sides);
  EXPECT_EQ(a.probe.contact_side_angle, b.probe.contact_side_angle);
}

/// A scratch directory laid out like the repository (robots/, scenes/, meshes/) with the test
/// fixtures standing in for the phantom's meshes and targets.
fs::path make_default_layout(const std::string& name) {
  const fs::path root =
      fs::temp_directory_path() / ("hyplan_scene_" + name + "_" + std::to_string(::getpid()));
  fs::remove_all(root);
  fs::create_directories(root / "robots");
  fs::create_directories(root / "scenes");
  fs::create_directories(root / "meshes");
  fs::copy_file(fs::path(HYPLAN_SOURCE_DIR) / "data/robots/arm5.urdf", root / "robots/arm5.urdf");
  fs::copy_file(fs::path(HYPLAN_SOURCE_DIR) / "data/scenes/prostate_biopsy.yaml",
                root / "scenes/prostate_biopsy.yaml");
  for (const char* f :
       {"rectum.stl", "prostate.stl", "bladder.stl", "pubic_bone.stl", "targets.json"})
    fs::copy_file(kScenes / "meshes" / f, root / "meshes" / f);
  // the default scene's contact surface is the rectum's inner wall (placeholder: the same box)
  fs::copy_file(kScenes / "meshes" / "rectum.stl", root / "meshes" / "rectum_wall.stl");
  return root;
}

}  // namespace

// ------------------------------------------------------------------------------------------
// the broken-scene corpus

TEST(SceneBadCorpus, HasAtLeastThirtyFilesEachWithAnExpectation) {
  const auto files = bad_scenes();
  EXPECT_GE(files.size(), 30u);
  for (const fs::path& f : files)
    EXPECT_EQ(first_line(f).rfind("# expect: ", 0), 0u) << f << " lacks '# expect: ...'";
}

TEST(SceneBadCorpus, EachFileGivesItsMessageWithFileLineAndField) {
  for (const fs::path& f : bad_scenes()) {
    SCOPED_TRACE(f.filename().string());
    const std::string expect = first_line(f).substr(std::string("# expect: ").size());
    const std::string msg = load_error(f.string());
    ASSERT_FALSE(msg.empty()) << "loaded without error";
    EXPECT_NE(msg.find(expect), std::string::npos)
        << "message: " << msg << "\nexpected: " << expect;
    const std::string name = f.filename().string();
    EXPECT_TRUE(std::regex_search(
        msg, std::regex(std::regex_replace(name, std::regex(R"([.])"), R"(\.)") + ":[0-9]+")))
        << "no file:line in: " << msg;
  }
}

TEST(SceneBadCorpus, CliCheckExitsWithTwoOnEachFile) {
  for (const fs::path& f : bad_scenes()) EXPECT_EQ(cli_exit_code("check \"" + f.string() + "\""), 2) << f;
}

// ------------------------------------------------------------------------------------------
// good scenes

TEST(SceneLoad, FullSceneReadsEveryField) {
  const SceneSpec s = load_scene(full_path());
  EXPECT_EQ(s.format, 1);
  EXPECT_EQ(s.source_path, full_path());
  EXPECT_EQ(s.base_dir, kScenes.lexically_normal().string());
  EXPECT_EQ(s.time_step, 0.005);
  EXPECT_EQ(s.gravity, Vec3(0, 0, -9.8));
  // robot
  EXPECT_EQ(s.robot.urdf,
            (fs::path(HYPLAN_SOURCE_DIR) / "data/robots/arm5.urdf").lexically_normal().string());
  EXPECT_TRUE(fs::path(s.robot.urdf).is_absolute());
  EXPECT_EQ(s.robot.initial_joints.size(), 5);
  EXPECT_EQ(s.robot.initial_joints(2), 0.3);
  EXPECT_TRUE(s.robot.X_WB.translation().isApprox(Vec3(-0.9492, 0.01, -0.514159), 0));
  EXPECT_NEAR(s.robot.X_WB.linear()(1, 0), std::sin(0.1), 1e-15);  // yaw 0.1
  ASSERT_EQ(s.robot.joint_lower.size(), 5);
  EXPECT_TRUE(std::isnan(s.robot.joint_lower(0)));
  EXPECT_EQ(s.robot.joint_lower(1), -2.0);
  EXPECT_EQ(s.robot.joint_upper(4), 1.0);
  EXPECT_EQ(s.robot.max_joint_step, 0.02);
  EXPECT_EQ(s.robot.X_TE.translation(), Vec3(0, 0, 0.01));
  EXPECT_TRUE(s.robot.X_TE.linear().isIdentity(0));
  // soft part
  EXPECT_EQ(s.soft_part.cylinder.radius, 0.025);
  EXPECT_EQ(s.soft_part.cylinder.layers, 6);
  EXPECT_EQ(s.soft_part.cylinder.nodes_per_layer, 9);
  EXPECT_EQ(s.soft_part.material.young_modulus, 18e6);
  EXPECT_EQ(s.soft_part.material.poisson_ratio, 0.4);
  EXPECT_EQ(s.soft_part.damping.stiffness, 0.02);
  EXPECT_EQ(s.soft_part.rotation, RotationMethod::large);
  // probe: the direction [0, 0, 2] is normalized
  EXPECT_EQ(s.probe.needle_direction, Vec3(0, 0, 1));
  EXPECT_EQ(s.probe.needle_origin, Vec3(0.01, 0, 0.17));
  EXPECT_EQ(s.probe.collision_samples, 11);
  EXPECT_EQ(s.probe.mesh, (kScenes / "meshes/prostate.stl").lexically_normal().string());
  // patient
  EXPECT_EQ(s.patient.grid_nodes, (std::array<int, 3>{5, 6, 3}));
  EXPECT_EQ(s.patient.fixed_sides, (std::vector<std::string>{"x_max", "y_min", "y_max"}));
  EXPECT_EQ(s.patient.spring_stiffness, 2e5);
  EXPECT_EQ(s.patient.tangent_refresh_angle, 0.02);
  EXPECT_EQ(s.patient.bed_height, 0.01);
  ASSERT_EQ(s.patient.organs.size(), 4u);
  EXPECT_EQ(rectum_index(s.patient), 0);
  ASSERT_TRUE(s.patient.organs[1].material.has_value());
  EXPECT_EQ(s.patient.organs[1].material->young_modulus, 2e3);
  EXPECT_EQ(s.patient.organs[1].material->poisson_ratio, 0.3);  // role default for the rest
  EXPECT_FALSE(s.patient.organs[2].material.has_value());       // bladder: surface only
  ASSERT_TRUE(s.patient.organs[3].material.has_value());
  EXPECT_EQ(s.patient.organs[3].material->young_modulus, 1e9);  // bone default
  // targets
  ASSERT_EQ(s.targets.size(), 2u);
  EXPECT_EQ(s.targets[0].radius, 0.004);
  EXPECT_EQ(s.targets[1].radius, 0.005);
  // planning
  ASSERT_EQ(s.planning.insertion_waypoints.size(), 3u);
  const Mat3 R0 = s.planning.insertion_waypoints[0].X_PG.linear();
  EXPECT_EQ(Vec3(R0.col(2)), Vec3(1, 0, 0));  // default: probe axis +x, exactly
  EXPECT_EQ(Vec3(R0.col(1)), Vec3(0, 1, 0));
  const Mat3 R1 = s.planning.insertion_waypoints[1].X_PG.linear();
  EXPECT_TRUE(Vec3(R1.col(2)).isApprox(Vec3(1, 0, 0), 1e-15));  // roll keeps the axis
  EXPECT_NEAR(R1.col(1).dot(Vec3(0, 1, 0)), std::cos(0.1), 1e-15);
  const Mat3 R2 = s.planning.insertion_waypoints[2].X_PG.linear();
  EXPECT_TRUE(R2.isApprox(R0, 1e-15));  // pitch +90°: the same pose as axis +x
  EXPECT_EQ(s.planning.insertion_waypoints[2].X_PG.translation(), Vec3(0, 0, 0.005));
  EXPECT_EQ(s.planning.insertion_frame_cap, 300);
  EXPECT_EQ(s.planning.alignment_tolerance, 2e-4);
  ASSERT_TRUE(s.planning.force_min.has_value());
  EXPECT_EQ(*s.planning.force_min, 0.5);
  EXPECT_FALSE(s.planning.bed_search);
  EXPECT_EQ(s.planning.bed_search_evaluations, 8);
}

TEST(SceneLoad, MinimalSceneTakesTheDesignDefaults) {
  const SceneSpec s = load_scene(minimal_path());
  EXPECT_EQ(s.time_step, 0.01);
  EXPECT_EQ(s.gravity, Vec3(0, 0, -9.81));
  EXPECT_EQ(s.robot.base_link, "base_link");
  EXPECT_EQ(s.robot.tip_link, "tool0");
  EXPECT_EQ(s.robot.initial_joints, VecX::Zero(5));
  EXPECT_EQ(s.robot.joint_lower.size(), 0);
  EXPECT_EQ(s.robot.max_joint_step, 0.01);
  EXPECT_EQ(s.soft_part.cylinder.layers * s.soft_part.cylinder.nodes_per_layer, 176);
  EXPECT_EQ(s.soft_part.cylinder.radius, 0.03);
  EXPECT_EQ(s.soft_part.cylinder.length, 0.06);
  EXPECT_EQ(s.soft_part.material.young_modulus, 0.8e6);
  EXPECT_EQ(s.soft_part.material.poisson_ratio, 0.45);
  EXPECT_EQ(s.soft_part.material.density, 1100.0);
  EXPECT_EQ(s.soft_part.damping.mass, 0.1);
  EXPECT_EQ(s.soft_part.damping.stiffness, 0.01);
  EXPECT_EQ(s.soft_part.rotation, RotationMethod::polar);
  EXPECT_EQ(s.probe.mass, 0.15);
  EXPECT_EQ(s.probe.length, 0.2);
  EXPECT_EQ(s.probe.radius, 0.01);
  EXPECT_EQ(s.probe.tip, Vec3(0, 0, 0.2));
  EXPECT_EQ(s.probe.needle_origin, Vec3(0, 0, 0.2));
  EXPECT_EQ(s.probe.needle_direction, Vec3(0, 0, 1));
  EXPECT_EQ(s.probe.needle_max_depth, 0.08);
  const auto& g = s.patient.grid_nodes;
  EXPECT_EQ(g[0] * g[1] * g[2], 196);
  EXPECT_EQ(s.patient.tissue.young_modulus, 5e3);
  EXPECT_EQ(s.patient.tissue.poisson_ratio, 0.0);
  EXPECT_EQ(s.patient.tissue.density, 1000.0);
  EXPECT_EQ(s.patient.spring_stiffness, 1e5);
  EXPECT_EQ(s.patient.tangent_refresh_angle, 0.0);  // exact: the tangent of every frame
  EXPECT_EQ(s.patient.fixed_sides.size(), 4u);
  EXPECT_EQ(s.patient.bed_height_min, -0.05);
  EXPECT_EQ(s.patient.bed_height_max, 0.05);
  ASSERT_EQ(s.targets.size(), 4u);  // from meshes/targets.json
  EXPECT_EQ(s.targets[3].name, "anterior");
  EXPECT_EQ(s.targets[2].radius, 0.004);
  EXPECT_EQ(s.planning.waypoint_step, 0.002);
  EXPECT_NEAR(s.planning.waypoint_step_angle, M_PI / 180, 1e-18);
  EXPECT_EQ(s.planning.insertion_tolerance, 0.001);
  EXPECT_EQ(s.planning.alignment_tolerance, 1e-4);
  EXPECT_EQ(s.planning.insertion_frame_cap, 400);
  EXPECT_EQ(s.planning.alignment_frame_cap, 400);
  EXPECT_EQ(s.planning.epsilon, 1e-3);
  EXPECT_EQ(s.planning.w_rot, 0.05);
  EXPECT_EQ(s.planning.force_max, 5.0);
  EXPECT_FALSE(s.planning.force_min.has_value());
  EXPECT_TRUE(s.planning.bed_search);
  EXPECT_EQ(s.planning.bed_search_evaluations, 16);
  // the alignment's secondary objective, rest rules and certificate (docs/scene-format.md)
  EXPECT_EQ(s.planning.force_weight, 1e-4);
  EXPECT_EQ(s.planning.motion_weight, 1e-3);
  EXPECT_FALSE(s.planning.depth_range.has_value());
  EXPECT_EQ(s.planning.rest_tip_step, 1e-5);
  EXPECT_EQ(s.planning.rest_frames, 10);
  EXPECT_EQ(s.planning.max_penetration, 1e-4);
  EXPECT_TRUE(s.planning.robustness.enabled);
  EXPECT_EQ(s.planning.robustness.tissue_modulus_scales, (std::vector<double>{0.5, 2.0}));
  EXPECT_EQ(s.planning.robustness.registration_offset, 0.002);
  EXPECT_EQ(s.probe.contact_sides, 6);
}

TEST(SceneLoad, ParseFromTextResolvesAgainstTheGivenPath) {
  std::ifstream in(minimal_path());
  std::stringstream text;
  text << in.rdbuf();
  const SceneSpec s = parse_scene(text.str(), minimal_path());
  EXPECT_EQ(s.patient.organs[0].mesh, (kScenes / "meshes/rectum.stl").lexically_normal().string());
  // from "<string>" the paths are relative to the current directory, so they do not exist there
  if (!fs::exists("meshes/rectum.stl")) {
    try {
      parse_scene(text.str(), "");
      FAIL() << "expected an error";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("<string>:"), std::string::npos) << e.what();
    }
  }
}

TEST(SceneLoad, MissingSceneFileIsBadInput) {
  const std::string msg = load_error((kScenes / "no_such_scene.yaml").string());
  EXPECT_NE(msg.find("no_such_scene.yaml"), std::string::npos);
}

// ------------------------------------------------------------------------------------------
// --set overrides

TEST(SceneOverrides, ReplaceCreateAndIndex) {
  const SceneSpec s =
      load_scene(full_path(), {"soft_part.material.young_modulus=0.08e6", "targets.1.radius=0.003",
                               "planning.force_max=3", "patient.grid_nodes=[4, 4, 3]",
                               "robot.joint_upper.1=.nan"});
  EXPECT_EQ(s.soft_part.material.young_modulus, 0.08e6);
  EXPECT_EQ(s.targets[1].radius, 0.003);
  EXPECT_EQ(s.planning.force_max, 3.0);
  EXPECT_EQ(s.patient.grid_nodes, (std::array<int, 3>{4, 4, 3}));
  EXPECT_TRUE(std::isnan(s.robot.joint_upper(1)));
  // a field absent from the file is created; later overrides win
  const SceneSpec m = load_scene(minimal_path(), {"probe.needle_max_depth=0.05",
                                                  "planning.force_min=1", "planning.force_min=2"});
  EXPECT_EQ(m.probe.needle_max_depth, 0.05);
  EXPECT_EQ(m.planning.force_min, 2.0);
}

TEST(SceneOverrides, ErrorsNameTheOverride) {
  struct Case {
    std::string set, expect;
  };
  const std::vector<Case> cases = {
      {"soft_part.material.young_modulus=-5",
       "--set soft_part.material.young_modulus=-5: soft_part.material.young_modulus: expected a "
       "number > 0 Pa, got -5"},
      {"soft_part.materail.young_modulus=5",
       "--set soft_part.materail.young_modulus=5: soft_part.materail: unknown field 'materail'"},
      {"planning.forse_max=3", "--set planning.forse_max=3: planning.forse_max: unknown field"},
      {"targets.7.radius=0.1", "--set targets.7.radius=0.1: targets: expected an index in [0, 2)"},
      {"time_step.x=1", "--set time_step.x=1: time_step is a value (0.005), it has no field 'x'"},
      {"time_step", "--set time_step: expected path=value"},
      {"time_step=", "--set time_step=: expected path=value"},
      {"a..b=1", "expected a dotted path without empty parts"},
      {"time_step=[1, 2", "expected a YAML value, got a syntax error"},
      {"patient.bed_height=0.2", "--set patient.bed_height=0.2: patient.bed_height: expected"},
      {"patient.tangent_refresh_angle=-0.1",
       "--set patient.tangent_refresh_angle=-0.1: patient.tangent_refresh_angle: expected a number "
       "in [0, pi) rad, got -0.1"},
  };
  EXPECT_NE(load_error(minimal_path(), {"targets.0.radius=0.004"})
                .find("--set targets.0.radius=0.004: targets: expected inline targets to override"),
            std::string::npos);
  for (const Case& c : cases) {
    SCOPED_TRACE(c.set);
    const std::string msg = load_error(full_path(), {c.set});
    EXPECT_NE(msg.find(c.expect), std::string::npos) << msg;
    EXPECT_NE(msg.find("full.yaml"), std::string::npos) << msg;
  }
}

TEST(SceneOverrides, CliAppliesThemAndRejectsBadOnes) {
  EXPECT_EQ(
      cli_exit_code("check \"" + full_path() + "\" --set planning.force_max=4 --set time_step=0.02"), 0);
  EXPECT_EQ(cli_exit_code("check \"" + full_path() + "\" --set planning.force_mx=4"), 2);
  EXPECT_EQ(cli_exit_code("check \"" + full_path() + "\" --set soft_part.material.poisson_ratio=0.5"), 2);
}

// ------------------------------------------------------------------------------------------
// writer

TEST(SceneWriter, RoundTripIsExact) {
  // the minimal scene derives its grid box; the mm/LPS one has an image frame and markups targets
  const std::string mm = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy_mm_lps.yaml";
  for (const std::string& p : {full_path(), minimal_path(), mm}) {
    SCOPED_TRACE(p);
    const SceneSpec s = load_scene(p);
    const std::string y = scene_to_yaml(s);
    const SceneSpec s2 = parse_scene(y, (fs::temp_directory_path() / "echo.yaml").string());
    expect_same(s, s2);
    EXPECT_EQ(scene_to_yaml(s2), y);
  }
}

TEST(SceneWriter, RoundTripOfHandTypedRotationsAndOverrides) {
  const SceneSpec s =
      load_scene(full_path(),
                 {"robot.base_pose={position: [-0.9, 0, -0.5], quaternion: [0.9, 0.1, 0.2, 0.3]}",
                  "planning.insertion_waypoints.1={position: [-0.06, 0, 0], axis: [1, 0.1, 0.05]}",
                  "robot.cylinder_pose={rotation: [[0, -1, 0], [1, 0, 0], [0, 0, 1]]}"});
  EXPECT_TRUE(is_rotation(s.robot.X_WB.linear()));
  EXPECT_EQ(Vec3(s.robot.X_TE.linear().col(0)), Vec3(0, 1, 0));
  // the same field twice in one pose is an error, not a silent pick
  EXPECT_NE(
      load_error(full_path(), {"robot.cylinder_pose.rotation=[[0, -1, 0], [1, 0, 0], [0, 0, 1]]"})
          .find("got both 'quaternion' and 'rotation'"),
      std::string::npos);
  const SceneSpec s2 =
      parse_scene(scene_to_yaml(s), (fs::temp_directory_path() / "echo.yaml").string());
  expect_same(s, s2);
  const Vec3 axis = s.planning.insertion_waypoints[1].X_PG.linear().col(2);
  EXPECT_TRUE(axis.isApprox(Vec3(1, 0.1, 0.05).normalized(), 1e-15));
}

// ------------------------------------------------------------------------------------------
// the shipped default scene

TEST(DefaultScene, PaperSettingAndRobotPlacement) {
  const fs::path root = make_default_layout("default");
  const SceneSpec s = load_scene((root / "scenes/prostate_biopsy.yaml").string());
  EXPECT_EQ(s.robot.initial_joints.size(), 5);
  EXPECT_EQ(s.soft_part.cylinder.layers * s.soft_part.cylinder.nodes_per_layer, 176);
  const auto& g = s.patient.grid_nodes;
  EXPECT_EQ(g[0] * g[1] * g[2], 196);
  EXPECT_EQ(s.soft_part.material.young_modulus, 0.8e6);
  EXPECT_EQ(s.planning.force_max, 5.0);
  EXPECT_EQ(s.targets.size(), 4u);
  EXPECT_EQ(s.patient.organs.size(), 4u);
  EXPECT_EQ(s.patient.organs[rectum_index(s.patient)].name, "rectum");
  ASSERT_EQ(s.planning.insertion_waypoints.size(), 3u);

  // at the initial joints the (undeformed) probe points along +x, its tip outside the patient
  // 2 cm before the first waypoint (the geometry documented in the scene file)
  const auto chain =
      kinematics::load_serial_chain(s.robot.urdf, s.robot.base_link, s.robot.tip_link);
  kinematics::ChainData data(chain);
  kinematics::forward_kinematics(chain, s.robot.initial_joints, data);
  SE3 X_CM = SE3::Identity();
  X_CM.translation() = Vec3(0, 0, s.soft_part.cylinder.length);
  const SE3 X_WM = s.robot.X_WB * data.X_BT * s.robot.X_TE * X_CM;
  const Vec3 p_W_tip = X_WM * s.probe.tip;
  const SE3 X_WP = patient_pose(s.patient.bed_height);
  const Vec3 p_W_first = X_WP * s.planning.insertion_waypoints[0].X_PG.translation();
  EXPECT_NEAR((p_W_tip - Vec3(-0.12, 0, 0)).norm(), 0.0, 1e-9) << p_W_tip.transpose();
  EXPECT_LT(p_W_tip.x(), p_W_first.x());
  EXPECT_LT(p_W_tip.x(), s.patient.grid_min.x());
  EXPECT_TRUE(Vec3(X_WM.linear().col(2)).isApprox(Vec3::UnitX(), 1e-12));
  // the waypoint orientation is the initial probe orientation: no roll to undo
  EXPECT_TRUE(X_WM.linear().isApprox(s.planning.insertion_waypoints[0].X_PG.linear(), 1e-12));
  fs::remove_all(root);
}

TEST(DefaultScene, ShippedFileWithThePhantomOutputs) {
  const fs::path scene = fs::path(HYPLAN_SOURCE_DIR) / "data/scenes/prostate_biopsy.yaml";
  if (!fs::exists(fs::path(HYPLAN_SOURCE_DIR) / "data/meshes/targets.json"))
    GTEST_SKIP() << "data/meshes not generated yet (hyplan phantom)";
  const SceneSpec s = load_scene(scene.string());
  EXPECT_EQ(s.targets.size(), 4u);
  EXPECT_EQ(cli_exit_code("check \"" + scene.string() + "\""), 0);
}

// ------------------------------------------------------------------------------------------
// robustness: mangled text gives InputError (with the file name) or a valid scene, nothing else

#ifndef HYPLAN_SCENE_FUZZ_TRIALS
#define HYPLAN_SCENE_FUZZ_TRIALS 400
#endif
TEST(SceneFuzz, MangledTextOnlyEverThrowsInputError) {
  const int kFuzzTrials = HYPLAN_SCENE_FUZZ_TRIALS;
  std::ifstream in(full_path());
  std::stringstream buf;
  buf << in.rdbuf();
  const std::string text = buf.str();
  const std::string alphabet = "{}[]:,-#&*!|>'\"%@` \n\t.0123456789eanfx";
  std::uint64_t state = 0x9e3779b97f4a7c15ULL;
  auto next = [&state] {  // splitmix64: deterministic across platforms
    std::uint64_t z = (state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    return z ^ (z >> 31);
  };
  int errors = 0, loaded = 0;
  for (int trial = 0; trial < kFuzzTrials; ++trial) {
    std::string t = text;
    const int edits = 1 + static_cast<int>(next() % 4);
    for (int e = 0; e < edits; ++e) {
      const std::size_t pos = next() % t.size();
      switch (next() % 3) {
        case 0:
          t.erase(pos, 1 + next() % 8);
          break;
        case 1:
          t.insert(pos, 1, alphabet[next() % alphabet.size()]);
          break;
        default:
          t[pos] = alphabet[next() % alphabet.size()];
          break;
      }
    }
    try {
      parse_scene(t, full_path());
      ++loaded;
    } catch (const InputError& e) {
      ++errors;
      EXPECT_NE(std::string(e.what()).find("full.yaml"), std::string::npos) << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "trial " << trial << ": not an InputError: " << e.what() << "\n" << t;
    }
  }
  EXPECT_GT(errors, 100);
  EXPECT_GT(loaded, 0);
}
