#pragma once
/// @file biopsy_plan.hpp
/// The three-step biopsy plan of the paper's §IV-C and V:
///  1. insertion: the probe tip frame (SE(3) effector) follows the waypoints into the rectum;
///  2. alignment, for each target from the post-insertion state: the needle line passes through
///     the target centre (R³ effector, target mapped on the tissue), with the least contact force
///     and the least joint motion below that task, under a trust region on the joint step, until
///     the arm, the probe and the target are at rest (docs/design.md, "the alignment");
///  3. needle shot: arm fixed, straight needle segment; hit / miss, depth, entry point.
/// Targets not reached at the scene's bed height are replanned at the smallest bed move that
/// reaches them with margin (outward scan, then NLopt COBYLA on the boundary); every reached
/// target gets a robustness certificate (its trajectory replayed on perturbed models). The
/// contact-force cap holds in every frame (it is a constraint of every QPCC).

#include <atomic>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "hyplan/planning/frame.hpp"
#include "hyplan/planning/plan_report.hpp"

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

/// A perturbed patient or soft part (the robustness certificate's mechanical cases): each factor
/// scales a Young's modulus of the scene.
struct ModelVariant {
  double tissue_modulus_scale = 1.0;    ///< the grid's tissue
  double prostate_modulus_scale = 1.0;  ///< the embedded prostate volume
  double cylinder_modulus_scale = 1.0;  ///< the soft cylinder
  bool nominal() const {
    return tissue_modulus_scale == 1.0 && prostate_modulus_scale == 1.0 && cylinder_modulus_scale == 1.0;
  }
};

/// Builds the model at a bed height (the bed-height search), optionally perturbed (the
/// certificate).
using PlanModelFactory =
    std::function<std::unique_ptr<PlanModel>(double bed_height, const ModelVariant& variant)>;

/// The robustness certificate (docs/report-format.md): every reached target's planned joint
/// trajectory (insertion, then its alignment) is replayed in the direct problem (eq. 11,
/// Gauss-Seidel contact, the planner's quasi-static frames) on perturbed models, held at the
/// final joints until at rest, and the needle shot; registration errors displace the target for
/// the shot only.
struct RobustnessSettings {
  bool enabled = true;
  std::vector<double> tissue_modulus_scales{0.5, 2.0};
  std::vector<double> prostate_modulus_scales{0.5, 2.0};
  std::vector<double> cylinder_modulus_scales{};  ///< (silicone batch spread; none by default)
  double registration_offset = 0.002;  ///< [m] along ±x, ±y, ±z of P; 0: none
  int settle_frame_cap = 100;          ///< frames at the final joints to come to rest
  int threads = 0;                     ///< cases replayed in parallel; 0: the hardware's threads
};

struct PlanSettings {
  double h = 0.01;
  std::vector<SE3> waypoints_P;  ///< probe tip goal poses in P
  double waypoint_step = 0.002, waypoint_step_angle = 0.017453292519943295;
  double insertion_tolerance = 0.001, insertion_tolerance_angle = 0.017453292519943295;
  double alignment_tolerance = 1e-4;
  int insertion_frame_cap = 400, alignment_frame_cap = 400;
  double epsilon = 1e-3, w_rot = 0.05;  ///< the insertion's QPCC energy weight; rotation rows
  double force_max = 5.0;
  double force_min = 0.0;
  double max_joint_step = 0.01;
  /// "At rest" over rest_frames accepted frames in a row: joint speeds below rest_velocity_tol
  /// [rad/s] (a joint step ≤ rest_velocity_tol·h), the probe tip and the target each moving at
  /// most rest_tip_step and rest_target_step per frame [m].
  double rest_velocity_tol = 1e-3;
  double rest_tip_step = 1e-5, rest_target_step = 1e-5;
  int rest_frames = 10;
  /// The alignment's objective below the needle-line task (docs/design.md, "the alignment"): an
  /// objective row force_weight·Σλ_c [m/N] (the least total contact force that keeps the needle
  /// on the target) and joint-motion rows motion_weight·(q − q_inserted) [m/rad] (the least
  /// motion from the inserted pose, which makes the answer unique where the force leaves the arm
  /// free). The target's depth along the needle is kept in [depth_min, depth_max] [m].
  double force_weight = 1e-4;
  double motion_weight = 1e-3;
  double depth_min = 0.01, depth_max = 0.075;
  /// The alignment's step control: the joint step bound (trust region) halves when a frame is
  /// rejected (a worse merit than holding still, or a penetration deeper than max_penetration
  /// [m]) and doubles after a good prediction, up to max_joint_step; at min_joint_step a frame is
  /// taken as it comes. No new best merit for stall_frames accepted frames without coming to
  /// rest: a cycle.
  double min_joint_step = 1e-6;
  double max_penetration = 1e-4;
  int stall_frames = 60;
  /// The probe must stay in the rectum while it aligns: the alignment stops ("withdrawn") when the
  /// tip has withdrawn more than this along the last insertion waypoint's axis, measured from that
  /// waypoint [m]. The default leaves the tip at least 20 mm inside the entry of the default
  /// scene (inserted 60 mm).
  double max_withdrawal = 0.04;
  bool quasi_static = true;  ///< quasi-static inverse frames (FrameSettings::quasi_static)
  /// Bed-height search for targets not reached at the scene's height: the smallest move (to
  /// bed_tolerance [m]) at which the target is reached with the force headroom F_max − Σλ_c ≥
  /// min_force_margin [N] and the lesion margin radius − miss ≥ min_lesion_margin [m]; at most
  /// bed_search_evaluations plans per target.
  bool bed_search = true;
  int bed_search_evaluations = 16;
  double bed_height = 0.0, bed_height_min = -0.05, bed_height_max = 0.05;
  double bed_step = 0.01;        ///< [m] spacing of the outward scan that brackets the move
  double bed_tolerance = 0.001;  ///< [m]
  double min_force_margin = 0.25, min_lesion_margin = 0.002;
  RobustnessSettings robustness;
};

/// Per-frame observer (VTK writers, progress): step name ("insertion" or a target name), frame
/// index, the state after the frame and the frame's report (accepted frames only).
using FrameObserver = std::function<void(const std::string& step, int frame, const PlanModel& model,
                                         const CoupledState& state, const FrameReport& report)>;

struct PlanOptions {
  const std::atomic<bool>* interrupt = nullptr;  ///< set (e.g. by SIGINT) to stop early
  FrameObserver observer;                        ///< nominal-height frames only
  std::function<void(const std::string&)> progress;  ///< one line per step/target
};

/// Runs the whole plan: insertion at the nominal bed height, alignment and shot per target, bed
/// search for the targets not reached, the robustness certificate of the reached ones.
/// Deterministic for a given model and settings. Numerical trouble is a status with its cause;
/// an exception escapes only from the factory (bad input) or for a programming error.
PlanReport run_biopsy_plan(const PlanModelFactory& factory, const PlanSettings& settings,
                           const PlanOptions& options = {});

/// The settings of the plan's inverse frames (insertion and alignment).
FrameSettings inverse_frame_settings(const PlanModel& m, const PlanSettings& s);

/// The alignment's frames from the inserted joint angles: the needle-line task of `target` with
/// its depth range, the force row, the joint-motion rows from `q_inserted` (PlanSettings).
FrameSettings alignment_frame_settings(const PlanModel& m, const PlanSettings& s, const VecX& q_inserted);
EffectorTask alignment_task(const PlanModel& m, const PlanSettings& s, int target);

/// Runs the insertion from the initial state (step 1).
StepReport run_insertion(const PlanModel& m, const PlanSettings& s, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe);
/// Runs the alignment on one target (step 2) from the post-insertion state.
StepReport run_alignment(const PlanModel& m, const PlanSettings& s, int target, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe);
/// The needle shot (step 3) at the state; `offset_W` displaces the target for the shot [m].
NeedleReport shoot_needle(const PlanModel& m, int target, const CoupledState& state,
                          const Vec3& offset_W = Vec3::Zero());

/// A target's status from its steps and its shot (docs/report-format.md).
TargetStatus target_status(const StepReport& insertion, const StepReport& alignment,
                           const NeedleReport& needle);

}  // namespace hyplan
