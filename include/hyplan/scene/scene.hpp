#pragma once
/// @file scene.hpp
/// The scene data model: everything a plan or a simulation needs, read from a YAML scene file
/// (docs/scene-format.md, `format: 1`) by `load_scene` (scene_io.hpp). Plain structs, SI units
/// (m, kg, s, N, Pa, rad); the defaults are those of DESIGN.md §2c and §4. A SceneSpec that came
/// out of `load_scene` is validated: the planner may rely on every constraint documented here.
///
/// Frames (DESIGN.md §2c, Drake monogram notation):
///  - W  world: z up, x the insertion axis (the probe enters moving in +x), y = z × x;
///  - P  patient frame: X_WP = translation (0, 0, bed_height); grid, organs, targets and insertion
///       waypoints are given in P, so they move with the bed;
///  - B  robot base link frame, X_WB fixed in W;
///  - T  the robot tip link frame (tool0 by default);
///  - E  the end-effector / soft cylinder frame: X_TE (default identity), cylinder axis = E's z,
///       first node layer at E's origin, last layer at z = length (model/hybrid_arm.hpp's E);
///  - M  probe frame: at the centre of the cylinder's last layer (X_EM = translation (0,0,length)
///       at rest), z along the probe; the tip and the needle line are given in M.

#include <array>
#include <optional>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/fem/material.hpp"

namespace hyplan::scene {

/// The only scene-file format version this library reads.
inline constexpr int kSceneFormat = 1;

/// Margin around the organs' bounding box of a derived patient grid [m] (PatientSpec::grid_min):
/// 2 cm, about the default scene's clearance around its organs.
inline constexpr double kDefaultGridMargin = 0.02;

/// The rigid arm.
struct RobotSpec {
  std::string urdf;                     ///< absolute path of the URDF file (resolved, exists)
  std::string base_link = "base_link";  ///< chain base B (URDF link name)
  std::string tip_link = "tool0";       ///< chain tip T (URDF link name)
  SE3 X_WB = SE3::Identity();           ///< base pose in the world
  /// Initial joint angles, chain order [rad] (m for prismatic joints); one per moving joint of
  /// the chain base_link → tip_link, inside the (overridden) limits. Empty in the YAML = all zero
  /// (filled with zeros by load_scene, so after loading its size is the joint count).
  VecX initial_joints;
  /// Joint limit overrides, chain order [rad]: either empty (keep the URDF limits) or one entry
  /// per joint; NaN (`.nan` in YAML) keeps that joint's URDF limit. lower < upper where both given.
  VecX joint_lower;
  VecX joint_upper;
  double max_joint_step = 0.01;  ///< per-frame joint step limit |Δq| [rad/frame], > 0
  SE3 X_TE = SE3::Identity();    ///< the soft cylinder's frame E in the tip link frame T
};

/// The soft silicone cylinder between the arm and the probe.
struct SoftPartSpec {
  /// Procedural cylinder (DESIGN.md §2c): r 30 mm, L 60 mm, 11 layers × 16 nodes = 176 nodes.
  /// nodes_per_layer must be a perfect square k² with k ≥ 2 (k×k node grid mapped onto the disc);
  /// layers ≥ 2.
  CylinderSpec cylinder;
  /// Reserved: a hexahedral mesh file replacing the procedural cylinder ("" = procedural). Only
  /// "" is accepted by format 1 for now (a non-empty value is rejected as not yet supported).
  std::string mesh;
  Material material{0.8e6, 0.45, 1100.0};  ///< E [Pa] > 0, ν ∈ (−1, 0.5), ρ [kg/m³] ≥ 0
  RayleighDamping damping{0.1, 0.01};      ///< α [1/s] ≥ 0, β [s] ≥ 0
  RotationMethod rotation = RotationMethod::polar;  ///< element rotation (YAML: polar | large)
};

/// The rigid ultrasound probe with its needle guide, all in the probe frame M.
struct ProbeSpec {
  double mass = 0.15;    ///< [kg] > 0
  double length = 0.2;   ///< [m] > 0, along M's z from the cylinder's last layer
  double radius = 0.01;  ///< [m] > 0 (collision capsule radius; 20 mm diameter)
  /// Optional visual/collision mesh (absolute path, exists), in M; "" = procedural cylinder.
  std::string mesh;
  Vec3 tip{0.0, 0.0, 0.2};               ///< tip point p_M [m]: origin of the step-1 effector
  Vec3 needle_origin{0.0, 0.0, 0.2};     ///< needle line origin o in M [m]
  Vec3 needle_direction{0.0, 0.0, 1.0};  ///< unit direction d in M (normalized on read; ≠ 0)
  double needle_max_depth = 0.08;        ///< needle segment length along d [m] > 0
  int collision_samples = 21;            ///< sample points along the probe axis, ≥ 2
  int contact_sides = 6;                 ///< wall sides per sample (ContactOptions::max_per_sample) ≥ 1
  double contact_side_angle = 0.08726646259971647;  ///< [rad] in (0, π): 5°, below the rectum mesh's 11.25° facets
};

/// How the scene's image data (organ meshes, markups targets) map to the patient frame P
/// (docs/clinical-inputs.md). A point with file coordinates p (numbers as written) goes to
///   p_I = unit_scale · A · p                      (metres, in the image frame I)
///   p_P = X_PI · p_I = R_PI p_I + t_PI           (metres, in P)
/// with unit_scale = 1 (m) or 1e-3 (mm) from the file's units (meshes: `units`; markups: their
/// own coordinateUnits, mm for Slicer) and A = I, or diag(−1, −1, 1) for a markups file whose
/// coordinate system (LPS/RAS) differs from `coordinates`. Defaults (m, P, identity) = the
/// historical metre scene in P.
struct ImageFrameSpec {
  std::string units = "m";        ///< organ mesh units: "m" or "mm"
  std::string coordinates = "P";  ///< axes of I: "LPS", "RAS" or "P" (files already in P's axes)
  SE3 X_PI = SE3::Identity();     ///< image frame I in P; translation in metres
};

/// An organ surface mapped onto the patient grid.
struct OrganSpec {
  std::string name;  ///< unique among organs
  /// "rectum" (the contact surface; exactly one organ has this role), "prostate" (voxelized
  /// volume, default E 1 kPa, ν 0.3), "bone" (voxelized volume, default E 1 GPa, ν 0.3, rigidifies
  /// the grid), "bladder" or "other" (mapped surface only, for display and reports).
  std::string role;
  /// Absolute path of the triangle surface (STL/OBJ/PLY...), in the image frame
  /// (patient.image: units and axes, then X_PI; identity by default, i.e. P [m]); exists.
  std::string mesh;
  /// Volume material for the "prostate" and "bone" roles (defaults above); unset for the others
  /// (giving one for a surface-only role is an error).
  std::optional<Material> material;
};

/// The deformable patient model (paper §III).
struct PatientSpec {
  /// Grid box corner in P [m]. When the scene gives neither grid_min nor grid_max, load_scene
  /// derives both from the organ meshes' bounding box in P grown by grid_margin on every side.
  Vec3 grid_min{-0.08, -0.08, -0.06};
  Vec3 grid_max{0.12, 0.08, 0.12};         ///< opposite corner, > grid_min component-wise
  /// Set iff the grid box was derived (YAML grid_margin [m] ≥ 0, default kDefaultGridMargin when
  /// grid_min and grid_max are omitted; not allowed with them).
  std::optional<double> grid_margin;
  std::array<int, 3> grid_nodes{7, 7, 4};  ///< nodes along x, y, z, each ≥ 2 (196 nodes)
  Material tissue{5e3, 0.0, 1000.0};       ///< grid material (paper: 5 kPa, ν 0)
  RayleighDamping damping{0.1, 0.01};
  /// Grid faces whose nodes are held by springs: a non-empty subset (no repeats) of x_min, x_max,
  /// y_min, y_max, z_min, z_max. Default: the four faces parallel to the insertion axis (paper:
  /// "four of its sides"), leaving the entry face x_min and the cranial face x_max free.
  std::vector<std::string> fixed_sides{"y_min", "y_max", "z_min", "z_max"};
  double spring_stiffness = 1e5;       ///< per held node [N/m] > 0
  std::vector<OrganSpec> organs;       ///< at least the rectum
  double bed_height = 0.0;             ///< z offset of P in W [m]
  double bed_height_min = -0.05;       ///< allowed range for the bed search [m]:
  double bed_height_max = 0.05;        ///<   min ≤ bed_height ≤ max, min < max
  double prostate_voxel_size = 0.004;  ///< edge of the prostate/bone voxel hexahedra [m] > 0
  /// [rad] in [0, π): the tissue factorization is kept while no element has turned by more than
  /// this since it was made (modified Newton, TissueParams::tangent_refresh_angle); 0 = exact.
  double tangent_refresh_angle = 0.0;
  ImageFrameSpec image;                ///< YAML: image_units, image_coordinates, image_to_patient
};

/// A lesion to sample.
struct TargetSpec {
  std::string name;       ///< unique
  Vec3 center_P;          ///< centre in P [m], strictly inside the grid box
  double radius = 0.005;  ///< [m] > 0
};

/// A pose the probe tip frame passes through during insertion (step 1).
struct WaypointSpec {
  /// Goal pose of the probe tip frame in P: position [m] inside the grid box (except the first
  /// waypoint, the approach pose outside the body, which may lie outside), rotation R_PT.
  SE3 X_PG = SE3::Identity();
};

/// The plan parameters (DESIGN.md §4).
/// planning.robustness (PlanSettings::robustness, docs/report-format.md).
struct RobustnessSpec {
  bool enabled = true;
  std::vector<double> tissue_modulus_scales{0.5, 2.0};    ///< each > 0
  std::vector<double> prostate_modulus_scales{0.5, 2.0};  ///< each > 0
  std::vector<double> cylinder_modulus_scales{};          ///< each > 0
  double registration_offset = 0.002;  ///< [m] ≥ 0
  int settle_frame_cap = 100;          ///< ≥ 1
};

struct PlanningSpec {
  std::vector<WaypointSpec> insertion_waypoints;      ///< at least one
  double waypoint_step = 0.002;                       ///< goal advance per frame [m] > 0
  double waypoint_step_angle = 0.017453292519943295;  ///< [rad] > 0 (1°)
  double insertion_tolerance = 0.001;                 ///< last waypoint reached within [m] > 0
  double insertion_tolerance_angle = 0.017453292519943295;  ///< and [rad] > 0 (1°)
  double alignment_tolerance = 1e-4;  ///< ‖δ_e‖ at the end of step 2 [m] > 0
  int insertion_frame_cap = 400;      ///< frames ≥ 1
  int alignment_frame_cap = 400;      ///< frames per target ≥ 1
  double epsilon = 1e-3;              ///< energy weight ε of the QPCC ≥ 0
  double w_rot = 0.05;                ///< rotation-row length scale [m/rad] > 0
  double force_max = 5.0;             ///< Σλ_c ≤ F_max [N] > 0
  std::optional<double> force_min;    ///< Σλ_c ≥ F_min [N], 0 ≤ F_min < F_max
  bool bed_search = true;             ///< search the bed height for unreached targets
  int bed_search_evaluations = 16;    ///< plans per target in the bed search ≥ 1
  double rest_velocity_tol = 1e-3;    ///< "at rest": max |q̇_r| below this [rad/s] > 0
  double rest_tip_step = 1e-5;        ///< and the probe tip moving at most this per frame [m] > 0
  double rest_target_step = 1e-5;     ///< and the target moving at most this per frame [m] > 0
  int rest_frames = 10;               ///< over this many frames in a row ≥ 1
  int stall_frames = 60;              ///< PlanSettings::stall_frames ≥ 1
  double force_weight = 1e-4;         ///< PlanSettings::force_weight [m/N] ≥ 0
  double motion_weight = 1e-3;        ///< PlanSettings::motion_weight [m/rad] ≥ 0
  /// [min, max] target depth along the needle [m], 0 ≤ min < max ≤ probe.needle_max_depth;
  /// default [0.01, needle_max_depth − 0.005]
  std::optional<std::array<double, 2>> depth_range;
  double max_penetration = 1e-4;      ///< PlanSettings::max_penetration [m] > 0
  double max_withdrawal = 0.04;       ///< PlanSettings::max_withdrawal [m] >= 0
  double bed_step = 0.01;             ///< PlanSettings::bed_step [m] > 0
  double bed_tolerance = 0.001;       ///< PlanSettings::bed_tolerance [m] > 0
  double min_force_margin = 0.25;     ///< PlanSettings::min_force_margin [N] ≥ 0
  double min_lesion_margin = 0.002;   ///< PlanSettings::min_lesion_margin [m] ≥ 0
  RobustnessSpec robustness;
};

/// A whole scene.
struct SceneSpec {
  int format = kSceneFormat;      ///< must be 1
  std::string source_path;        ///< the scene file as given ("" when parsed from text)
  std::string base_dir;           ///< absolute directory relative paths were resolved against
  double time_step = 0.01;        ///< h [s] > 0
  Vec3 gravity{0.0, 0.0, -9.81};  ///< [m/s²] in W (acts on arm, cylinder, probe; not tissue)
  RobotSpec robot;
  SoftPartSpec soft_part;
  ProbeSpec probe;
  PatientSpec patient;
  std::vector<TargetSpec> targets;  ///< at least one, names unique
  PlanningSpec planning;
};

/// X_WP for a bed height h: translation (0, 0, h).
SE3 patient_pose(double bed_height);

/// The effective joint limits: `lower`/`upper` come in as the chain's URDF limits (n each) and
/// leave with the scene's overrides applied (NaN entries of joint_lower/joint_upper keep the
/// URDF value; an empty override vector keeps them all). The sizes must agree (load_scene checks
/// them against the URDF).
void apply_joint_limit_overrides(const RobotSpec& robot, VecX& lower, VecX& upper);

/// Index of the organ with role "rectum" (load_scene guarantees exactly one).
int rectum_index(const PatientSpec& patient);

}  // namespace hyplan::scene
