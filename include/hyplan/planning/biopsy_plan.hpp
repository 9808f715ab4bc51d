#pragma once
/// @file biopsy_plan.hpp
/// The three-step biopsy plan of the paper's §IV-C and V, with the rules of DESIGN.md §4:
///  1. insertion: the probe tip frame (SE(3) effector) follows the waypoints into the rectum;
///  2. alignment, for each target from the post-insertion state: the needle line passes through
///     the target centre (R³ effector, target mapped on the tissue);
///  3. needle shot: arm fixed, straight needle segment; hit / miss, depth, entry point.
/// Targets the needle misses at the scene's bed height are replanned over the allowed bed range
/// with NLopt (GN_DIRECT_L, deterministic, bounded budget). The contact-force cap holds in every
/// frame (it is a constraint of every QPCC).

#include <atomic>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "hyplan/planning/frame.hpp"

namespace hyplan {

/// An organ surface mapped on the tissue grid (for outputs and the needle's entry point).
struct MappedSurface {
  std::string name, role;
  TriangleMesh mesh_P;              ///< rest surface in the patient frame
  mapping::BarycentricMapping map;  ///< vertices on the grid (world frame)
};

struct PlanTarget {
  std::string name;
  Vec3 center_P;
  double radius = 0.005;
  mapping::BarycentricMapping map;  ///< the centre on the grid
  Vec3 center_image = Vec3::Zero();  ///< the centre in the scene's image frame (its units, axes)
  std::string image_frame = "P m";   ///< that frame's name, e.g. "LPS mm"
};

/// Everything one plan at one bed height needs (built by the scene module).
struct PlanModel {
  double bed_height = 0;
  std::unique_ptr<HybridArm> arm;
  std::unique_ptr<Tissue> tissue;
  std::unique_ptr<ContactSurface> wall;
  CoupledSystem sys;
  std::vector<PlanTarget> targets;
  std::vector<MappedSurface> surfaces;
  int prostate_surface = -1;  ///< index in surfaces, or -1
  VecX q_lower, q_upper;      ///< effective joint limits
};

/// Rebuilds the model at another bed height (the bed-height search).
using PlanModelFactory = std::function<std::unique_ptr<PlanModel>(double bed_height)>;

struct PlanSettings {
  double h = 0.01;
  std::vector<SE3> waypoints_P;  ///< probe tip goal poses in P
  double waypoint_step = 0.002, waypoint_step_angle = 0.017453292519943295;
  double insertion_tolerance = 0.001, insertion_tolerance_angle = 0.017453292519943295;
  double alignment_tolerance = 1e-4;
  int insertion_frame_cap = 400, alignment_frame_cap = 400;
  double epsilon = 1e-3, w_rot = 0.05;
  double joint_motion_weight = 0.01;  ///< [m/rad], FrameSettings::joint_motion_weight
  double force_max = 5.0;
  double force_min = 0.0;
  double max_joint_step = 0.01;
  double rest_velocity_tol = 1e-3;
  /// The probe must stay in the rectum while it aligns: the alignment stops ("withdrawn", the
  /// target is then unreachable) when the tip has withdrawn more than this along the last
  /// insertion waypoint's axis, measured from that waypoint [m]. The default leaves the tip at
  /// least 20 mm inside the entry of the default scene (inserted 60 mm).
  double max_withdrawal = 0.04;
  bool quasi_static = true;  ///< quasi-static inverse frames (FrameSettings::quasi_static)
  bool bed_search = true;
  int bed_search_evaluations = 12;
  double bed_height = 0.0, bed_height_min = -0.05, bed_height_max = 0.05;
};

/// Per-frame observer (VTK writers, progress): step name ("insertion" or a target name), frame
/// index, the state after the frame and the frame's report.
using FrameObserver = std::function<void(const std::string& step, int frame, const PlanModel& model,
                                         const CoupledState& state, const FrameReport& report)>;

struct PlanOptions {
  const std::atomic<bool>* interrupt = nullptr;  ///< set (e.g. by SIGINT) to stop early
  FrameObserver observer;                        ///< nominal-height frames only
  std::function<void(const std::string&)> progress;  ///< one line per step/target
};

/// Statistics of one step (insertion or alignment).
struct StepReport {
  /// "converged", "frame_cap", "failed", "interrupted"; alignment also "withdrawn"
  std::string status;
  std::string cause;           ///< for "failed" and "withdrawn"
  int frames = 0;
  double final_error = 0;      ///< insertion: tip position error [m]; alignment: ‖δ_e‖ [m]
  double final_angle_error = 0;  ///< insertion: tip rotation error [rad]
  double max_contact_force_sum = 0;  ///< [N]
  double max_contacts = 0, mean_constraints = 0;
  /// alignment: the largest withdrawal of the probe tip along the last insertion waypoint's axis,
  /// measured from that waypoint [m] (negative: deeper than the waypoint).
  double max_withdrawal = 0;
  int qp_iterations = 0, pivots = 0;
  int tissue_factorizations = 0;  ///< frames that factorized the tissue (the others kept its factor)
  std::map<std::string, int> solver_statuses;  ///< QPCC stop reasons counted over the frames
  std::vector<double> frame_ms;  ///< wall time per frame (timing only)
};

struct NeedleReport {
  bool hit = false;
  double miss_distance = 0;      ///< segment-to-centre distance [m]
  double depth = 0;              ///< along d to the closest approach [m]
  std::optional<Vec3> entry_P;   ///< first crossing of the prostate surface, patient frame [m]
  Vec3 origin_W = Vec3::Zero(), direction_W = Vec3::UnitZ();
};

struct BedEvaluation {
  double bed_height = 0;
  double objective = 0;
  double alignment_error = 0;
  bool hit = false;
};

struct TargetReport {
  std::string name;
  std::string status;  ///< "reached", "unreachable", "failed"
  std::string cause;
  Vec3 center_P = Vec3::Zero();
  Vec3 center_image = Vec3::Zero();  ///< PlanTarget::center_image
  std::string image_frame;           ///< PlanTarget::image_frame
  double radius = 0;
  double bed_height = 0;       ///< offset from nominal [m]
  double alignment_error = 0;  ///< ‖δ_e‖ at the end of step 2 [m]
  VecX joint_angles;
  double max_contact_force_sum = 0;  ///< over the insertion and alignment used [N]
  StepReport insertion, alignment;
  NeedleReport needle;
  std::vector<BedEvaluation> bed_search;
  /// The state at the end of step 2 (not in the JSON; for pictures), at bed height
  /// nominal + bed_height.
  std::optional<CoupledState> final_state;
};

struct PlanReport {
  bool complete = true;  ///< false when interrupted
  double force_limit = 0;
  double nominal_bed_height = 0;
  StepReport insertion;  ///< at the nominal bed height
  std::vector<TargetReport> targets;
  int reached = 0, unreachable = 0, failed = 0;
  double wall_seconds = 0;  ///< timing only
};

/// Runs the whole plan: insertion at the nominal bed height, alignment and shot per target, bed
/// search for the targets not reached. Deterministic for a given model and settings.
PlanReport run_biopsy_plan(const PlanModelFactory& factory, const PlanSettings& settings,
                           const PlanOptions& options = {});

/// The settings of the plan's inverse frames (insertion and alignment).
FrameSettings inverse_frame_settings(const PlanModel& m, const PlanSettings& s);

/// Runs the insertion from the initial state (step 1).
StepReport run_insertion(const PlanModel& m, const PlanSettings& s, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe);
/// Runs the alignment on one target (step 2).
StepReport run_alignment(const PlanModel& m, const PlanSettings& s, int target, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe);
/// The needle shot (step 3) at the state.
NeedleReport shoot_needle(const PlanModel& m, int target, const CoupledState& state);

/// The report as JSON text (DESIGN.md §5, docs/report-format.md), `timing` kept in its own
/// section so the rest is reproducible bit for bit.
std::string report_to_json(const PlanReport& r, const std::string& scene_path, bool with_timing = true);

}  // namespace hyplan
