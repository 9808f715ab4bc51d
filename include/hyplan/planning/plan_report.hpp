#pragma once
/// @file plan_report.hpp
/// What a biopsy plan reports (docs/report-format.md, report format 2): the status words of each
/// step and target, the numbers behind them, and the report's JSON text. Every status word and
/// its exit code are listed in one table there; the words here are its source.

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/planning/frame.hpp"

namespace hyplan {

/// How a step (insertion or alignment) ended.
enum class StepStatus {
  converged,    ///< within tolerance and at rest (joints, probe tip and target still)
  stalled,      ///< at rest, or no better step exists, but out of tolerance
  cycle,        ///< the frames stopped making progress without coming to rest
  frame_cap,    ///< the frame cap was reached while still moving
  withdrawn,    ///< alignment: the probe tip withdrew more than planning.max_withdrawal
  infeasible,   ///< no frame can hold the force cap (even with the full joint step)
  failed,       ///< numerical failure (cause says which)
  interrupted,  ///< stopped by a signal
  not_run,      ///< not attempted (an earlier step stopped the plan)
};
const char* to_string(StepStatus s);

/// What became of a target.
enum class TargetStatus {
  reached,            ///< the alignment converged at rest within tolerance and the needle hits
  hit_not_converged,  ///< the needle hits, but the alignment did not converge (see its status)
  missed,             ///< the alignment ended (at rest or not) and the needle misses the lesion
  withdrawn,          ///< the probe withdrew from the rectum while aligning
  unreachable,        ///< infeasible at this bed height (the force cap cannot be held); after the
                      ///< bed search: no bed height in the range reaches it
  insertion_failed,   ///< the insertion did not converge (a plan-level outcome every target shows)
  failed,             ///< numerical failure
  interrupted,        ///< the plan was interrupted before or while planning this target
};
const char* to_string(TargetStatus s);

/// The exit code of `hyplan plan` for a target status (docs/report-format.md): 0 reached;
/// 1 a plan outcome short of reached; 3 numerical failure; 130 interrupted.
int exit_code(TargetStatus s);
/// The one of two exit codes that wins when both apply: 130 (interrupted), then 3 (numerical
/// failure), then 2 (bad input), then 1 (not reached), then 0.
int worse_exit_code(int a, int b);

/// Statistics of one step.
struct StepReport {
  StepStatus status = StepStatus::not_run;
  std::string cause;             ///< for every status but converged
  int frames = 0;                ///< accepted frames
  int rejected_frames = 0;       ///< frames tried and discarded by the step control (alignment)
  /// frames the force cap forced: tried again with the full joint step after an infeasible
  /// one, or accepted with a worse merit because holding still would have exceeded the cap
  int restoration_frames = 0;
  double final_error = 0;        ///< insertion: tip position error [m]; alignment: ‖δ_e‖ [m]
  double final_angle_error = 0;  ///< insertion: tip axis error [rad]
  double final_contact_force = 0;  ///< Σλ_c of the last accepted frame [N]
  double max_contact_force_sum = 0;  ///< [N]
  int max_contacts = 0;
  double mean_constraints = 0;
  /// alignment: the largest withdrawal of the probe tip along the last insertion waypoint's axis,
  /// measured from that waypoint [m] (negative: deeper than the waypoint).
  double max_withdrawal = 0;
  int qp_iterations = 0, pivots = 0;
  int tissue_factorizations = 0;  ///< frames that factorized the tissue (the others kept its factor)
  std::map<std::string, int> solver_statuses;  ///< QPCC stop reasons counted over the frames
  /// Frames whose contacts could only be held, not separated (FrameReport::penetration_relaxed),
  /// and the deepest penetration of the wall into the probe after any accepted frame [m].
  int relaxed_frames = 0;
  double max_penetration = 0;
  /// Accepted frames after which the wall was deeper than planning.max_penetration in the probe
  /// (before the last waypoint of the insertion, or at the step control's smallest step bound).
  int deep_frames = 0;
  /// At the end, the largest per-frame motion over the last rest window: joint step [rad], probe
  /// tip and target displacement [m] (what "at rest" is judged on).
  double rest_joint_step = 0, rest_tip_step = 0, rest_target_step = 0;
  std::vector<VecX> joints;      ///< joint angles after each accepted frame (the planned trajectory)
  std::vector<double> frame_ms;  ///< wall time per frame tried (timing only)
};

struct NeedleReport {
  bool hit = false;
  double miss_distance = 0;      ///< segment-to-centre distance [m]
  double depth = 0;              ///< along d to the closest approach [m]
  std::optional<Vec3> entry_P;   ///< first crossing of the prostate surface, patient frame [m]
  Vec3 origin_W = Vec3::Zero(), direction_W = Vec3::UnitZ();
};

/// One bed height tried by the bed-height search.
struct BedEvaluation {
  double bed_height = 0;         ///< offset from nominal [m]
  double objective = 0;          ///< the shortfall φ ≥ 0 (0: reached with the required margins)
  TargetStatus status = TargetStatus::failed;
  double alignment_error = 0, miss_distance = 0;
  double force_margin = 0, lesion_margin = 0;
  std::string cause;             ///< the plan's cause at this height (empty when reached)
};

/// One perturbed case of the robustness certificate (docs/report-format.md).
struct RobustnessCase {
  std::string name;              ///< e.g. "tissue E x0.5", "registration +x 2 mm"
  std::string kind;              ///< "mechanics" (replayed) or "registration" (geometry of the shot)
  bool ok = false;               ///< the replay ran (no numerical failure)
  /// came to rest at the final joints within planning.robustness.settle_frame_cap (if not, the
  /// shot is taken where the settling stopped and `cause` says how far it was from rest)
  bool settled = false;
  std::string cause;
  bool hit = false;
  double miss_distance = 0, lesion_margin = 0, depth = 0;  ///< [m]
  double contact_force = 0;      ///< Σλ_c after settling [N]
  double max_contact_force = 0;  ///< over the replay [N]
};

struct RobustnessReport {
  bool run = false;
  std::string cause;  ///< why it did not run, or an error that stopped it
  std::vector<RobustnessCase> cases;
  int hits = 0;
  int failed = 0;  ///< cases whose replay did not run to the end (numerical trouble, an error
                   ///< building the perturbed model, an interruption; each case says why)
  /// over the cases that ran: the largest miss distance, the smallest lesion margin [m], the
  /// largest contact force of any replay frame [N]
  double worst_miss = 0, min_lesion_margin = 0, max_contact_force = 0;
};

struct TargetReport {
  std::string name;
  TargetStatus status = TargetStatus::interrupted;
  std::string cause;
  Vec3 center_P = Vec3::Zero();
  Vec3 center_image = Vec3::Zero();  ///< PlanTarget::center_image
  std::string image_frame;           ///< PlanTarget::image_frame
  double radius = 0;
  double bed_height = 0;       ///< offset from nominal [m]
  double alignment_error = 0;  ///< ‖δ_e‖ at the end of step 2 [m]
  VecX joint_angles;
  double max_contact_force_sum = 0;  ///< over the insertion and alignment used [N]
  double force_margin = 0;     ///< F_max − Σλ_c at the end of the alignment [N]
  double lesion_margin = 0;    ///< radius − miss distance [m] (negative: a miss)
  StepReport insertion, alignment;
  NeedleReport needle;
  std::vector<BedEvaluation> bed_search;
  RobustnessReport robustness;
  /// The state at the end of step 2 (not in the JSON; for pictures and the certificate), at bed
  /// height nominal + bed_height.
  std::optional<CoupledState> final_state;
};

struct PlanReport {
  bool complete = true;  ///< false when interrupted: the targets not planned are listed as such
  /// "planned"; "insertion_failed" (the nominal insertion did not converge: every target says
  /// so); "interrupted"
  std::string status = "planned";
  std::string cause;
  double force_limit = 0;
  double nominal_bed_height = 0;
  StepReport insertion;  ///< at the nominal bed height
  std::vector<TargetReport> targets;
  std::map<std::string, int> counts;  ///< targets per status word
  int exit_code = 0;      ///< the worst exit code of the targets (docs/report-format.md)
  double wall_seconds = 0;  ///< timing only
};

/// Fills counts and exit_code from the targets and the plan status.
void summarize(PlanReport& r);

/// The report as JSON text (format 2, docs/report-format.md; docs/report.schema.json). `timing`
/// is its own section, so the rest is reproducible bit for bit; with_timing false leaves it out.
std::string report_to_json(const PlanReport& r, const std::string& scene_path, bool with_timing = true);

}  // namespace hyplan
