#include "hyplan/planning/biopsy_plan.hpp"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <sstream>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "plan_steps.hpp"

namespace hyplan {

namespace detail {

SE3 patient_to_world(double bed, const SE3& X_P) {
  SE3 X = X_P;
  X.translation().z() += bed;
  return X;
}

void set_target_identity(const PlanTarget& t, TargetReport& r) {
  r.name = t.name;
  r.center_P = t.center_P;
  r.center_image = t.center_image;
  r.image_frame = t.image_frame;
  r.radius = t.radius;
}

}  // namespace detail

using detail::elapsed_ms;
using detail::interrupted;
using detail::patient_to_world;

namespace {

// The minimal rotation taking unit a onto unit b.
Mat3 min_rotation(const Vec3& a, const Vec3& b) {
  const Vec3 axis = a.cross(b);
  const double s = axis.norm(), c = a.dot(b);
  if (s < 1e-15) {
    if (c > 0) return Mat3::Identity();
    // opposite: any perpendicular axis
    const Vec3 p = std::abs(a.x()) < 0.9 ? a.cross(Vec3::UnitX()).normalized()
                                         : a.cross(Vec3::UnitY()).normalized();
    return so3_exp(M_PI * p);
  }
  return so3_exp(std::atan2(s, c) * axis / s);
}

// Moves the goal point/axis toward the waypoint by at most (step, step_angle); true once there.
bool advance(Vec3& p, Vec3& z, const Vec3& p_target, const Vec3& z_target, double step,
             double step_angle) {
  const Vec3 d = p_target - p;
  const double dn = d.norm();
  p = dn <= step ? p_target : Vec3(p + step * d / dn);
  const double angle = std::atan2(z.cross(z_target).norm(), z.dot(z_target));
  if (angle <= step_angle) {
    z = z_target;
  } else {
    const Vec3 w = so3_log(min_rotation(z, z_target));  // axis · angle, handles opposite axes
    z = so3_exp(step_angle * w / w.norm()) * z;
  }
  z.normalize();
  return dn <= step && angle <= step_angle;
}

// an accepted frame's statistics; `penetration` [m]: how deep the wall is in the probe after it
void record(StepReport& r, const FrameReport& f, const VecX& q, double penetration, const PlanSettings& s) {
  r.frames += 1;
  r.max_penetration = std::max(r.max_penetration, penetration);
  if (penetration > s.max_penetration) ++r.deep_frames;
  r.final_contact_force = f.contact_force_sum;
  r.max_contact_force_sum = std::max(r.max_contact_force_sum, f.contact_force_sum);
  r.max_contacts = std::max(r.max_contacts, f.num_contacts);
  r.mean_constraints += (f.num_actuators + f.num_contacts + f.num_effector_rows - r.mean_constraints) / r.frames;
  r.qp_iterations += f.solver_iterations;
  r.pivots += f.pivots;
  r.tissue_factorizations += f.tissue_factorized ? 1 : 0;
  r.solver_statuses[f.solver_status] += 1;
  r.relaxed_frames += f.penetration_relaxed > 0 ? 1 : 0;
  r.joints.push_back(q);
}

std::string mm(double metres) {
  std::ostringstream o;
  o.precision(3);
  o << metres * 1e3 << " mm";
  return o.str();
}

// What the step's penetration figures say, appended to its cause: an infeasible frame after
// frames that could only hold an existing penetration (the wall presses on the probe harder than
// the cap allows, e.g. a probe placed inside the wall), or frames kept with the wall deeper than
// planning.max_penetration.
void explain_penetration(StepReport& r, const PlanSettings& s) {
  std::ostringstream why;
  if (r.status == StepStatus::infeasible && r.max_penetration > s.max_penetration) {
    why << "; the wall was up to " << mm(r.max_penetration) << " inside the probe (planning.max_penetration "
        << mm(s.max_penetration) << ") and " << r.relaxed_frames << " of " << r.frames
        << " frames could only hold that penetration within the force cap";
  } else if (r.deep_frames > 0) {
    why << (r.cause.empty() ? "" : "; ") << r.deep_frames << " of " << r.frames
        << " frames kept with the wall deeper than planning.max_penetration (" << mm(s.max_penetration)
        << ") in the probe, up to " << mm(r.max_penetration)
        << " (frames at the smallest joint step, and insertion frames before the last waypoint, are kept"
        << " as they come)";
  }
  r.cause += why.str();
}

// "At rest" over a window of accepted frames: the largest joint step, tip and target motion.
class RestWindow {
 public:
  RestWindow(const PlanSettings& s) : s_(s) {}
  /// `bounded`: the step was held by the trust region (StepControl::Frame::bounded)
  void add(double joint_step, double tip_step, double target_step, bool bounded = false) {
    w_.push_back({joint_step, tip_step, target_step, bounded ? 1.0 : 0.0});
    if (static_cast<int>(w_.size()) > s_.rest_frames) w_.pop_front();
  }
  /// Every step of the window below the rest tolerances; `free`: and none of them held by the
  /// trust region (what a converged step needs: a small step that is small by choice, not
  /// because the radius shrank; a stall out of tolerance needs only the small steps).
  bool at_rest(bool free) const {
    if (static_cast<int>(w_.size()) < s_.rest_frames) return false;
    for (const auto& m : w_)
      if (!(m[0] <= s_.rest_velocity_tol * s_.h && m[1] <= s_.rest_tip_step && m[2] <= s_.rest_target_step &&
            (!free || m[3] == 0.0)))
        return false;
    return true;
  }
  void report(StepReport& r) const {
    r.rest_joint_step = r.rest_tip_step = r.rest_target_step = 0;
    for (const auto& m : w_) {
      r.rest_joint_step = std::max(r.rest_joint_step, m[0]);
      r.rest_tip_step = std::max(r.rest_tip_step, m[1]);
      r.rest_target_step = std::max(r.rest_target_step, m[2]);
    }
  }

 private:
  const PlanSettings& s_;
  std::deque<std::array<double, 4>> w_;  // joint step, tip step, target step, bounded (0/1)
};

// The step control of the frames that aim at a standing goal (the alignment; the insertion at
// its last waypoint), docs/design.md "the alignment": a trust region on the joint step. A frame is
// tried from the current state with the joint step bounded by `radius`; it is kept when its merit
// (the QPCC's objective at the state it reached, without the solver's regularization) is no worse
// than that of holding the joints — the QPCC's prediction for the joints held, when holding keeps
// the force cap, else the frame's own prediction: the cap forces the move — and it leaves the wall
// at most max_penetration inside the probe; otherwise the state is restored and the bound halved.
// After a kept frame the bound halves when the step reversed the last one (an overshoot: the
// frames would alternate about the answer) or the prediction was poor, and doubles, up to
// max_joint_step, after a good prediction at the bound. An infeasible frame is tried again with
// the full step (feasibility first); at min_joint_step a frame is kept as it comes.
class StepControl {
 public:
  StepControl(const PlanSettings& s, const EffectorTask& task, double force_weight, double motion_weight,
              VecX q_ref)
      : s_(s), task_(task), wF_(force_weight), wq_(motion_weight), q_ref_(std::move(q_ref)),
        radius_(s.max_joint_step) {}

  double merit(double err, double force, const VecX& q) const {
    return err * err + wF_ * wF_ * force * force + wq_ * wq_ * (q - q_ref_).squaredNorm();
  }
  /// The current merit (call once before the first frame, from the state's own figures).
  void start(double err, double force, const VecX& q) { M_cur_ = merit(err, force, q); }
  double current() const { return M_cur_; }

  enum class Outcome { kept, retry, infeasible, failed };
  struct Frame {
    FrameReport report;
    double err = 0;   ///< ‖δ_e‖ (the task rows) at the state reached
    double step = 0;  ///< the largest joint step [rad]
    double penetration = 0;
    /// the step was held by the trust region (≥ 0.9 of its radius): a small step then says the
    /// radius is small, not that the arm has come to rest, and the rest window does not count it
    bool bounded = false;
  };

  /// One frame from `state` (restored when the frame is not kept). `where` names it in causes.
  Outcome frame(const PlanModel& m, FrameSettings& fs, CoupledState& state, FrameWorkspace& ws, StepReport& r,
                Frame& out, const std::string& where) {
    saved_ = state;
    const double radius = radius_;
    fs.max_joint_step = radius_;
    const auto t0 = detail::Clock::now();
    out.report = step_frame(m.sys, state, fs, task_, ws);
    r.frame_ms.push_back(elapsed_ms(t0));
    const FrameReport& f = out.report;
    if (!f.status.ok()) {
      state = saved_;
      if (f.status.status == NumericStatus::infeasible && radius_ < s_.max_joint_step) {
        radius_ = s_.max_joint_step;  // feasibility first: the full joint step, under the cap
        ++r.restoration_frames;
        return Outcome::retry;
      }
      if (f.status.status == NumericStatus::max_iterations && radius_ > s_.min_joint_step) {
        radius_ = std::max(s_.min_joint_step, 0.5 * radius_);  // a smaller step for the QP
        ++r.rejected_frames;
        return Outcome::retry;
      }
      r.cause = where + ": " + f.status.cause;
      return f.status.status == NumericStatus::infeasible ? Outcome::infeasible : Outcome::failed;
    }
    effector_rows(m.sys, state, task_, de_, Hq_, Hp_);
    const int rows = effector_error_rows(task_);
    out.err = de_.head(rows).norm();
    const double M_new = merit(out.err, f.contact_force_sum, state.arm.q_r);
    out.step = (state.arm.q_r - saved_.arm.q_r).cwiseAbs().maxCoeff();
    out.bounded = out.step >= 0.9 * radius;
    out.penetration = std::max(0.0, -contact_min_gap(m.sys, state, ws));
    const double pred = merit(f.effector_error_predicted, f.contact_force_sum, ws.qpcc_result.delta_a);
    const bool hold_ok = f.hold_predicted && f.contact_force_sum_hold <= s_.force_max;
    const double hold = hold_ok ? merit(f.effector_error_hold, f.contact_force_sum_hold, saved_.arm.q_r) : pred;
    const double ref = std::max(M_cur_, hold);
    const bool worse = M_new > ref * (1 + 1e-12) || out.penetration > s_.max_penetration;
    if (worse && radius_ > s_.min_joint_step) {
      state = saved_;
      radius_ = std::max(s_.min_joint_step, 0.5 * std::min(radius_, out.step));
      ++r.rejected_frames;
      return Outcome::retry;
    }
    const double rho = ref > pred ? (ref - M_new) / (ref - pred) : 1.0;
    const VecX dq = state.arm.q_r - saved_.arm.q_r;
    const bool reversal = last_step_.size() == dq.size() && dq.dot(last_step_) < -0.5 * dq.norm() * last_step_.norm();
    last_step_ = dq;
    if (reversal)
      radius_ = std::max(s_.min_joint_step, 0.5 * out.step);
    else if (rho < 0.25)
      radius_ = std::max(s_.min_joint_step, 0.5 * radius_);
    else if (rho > 0.75 && out.step >= 0.9 * radius_)
      radius_ = std::min(s_.max_joint_step, 2 * radius_);
    // a kept frame that raised the merit: the force cap forced the move, holding still would
    // itself have raised it (the tissue settling), or the frame was at the smallest step bound
    if (M_new > M_cur_ * (1 + 1e-12)) ++r.restoration_frames;
    M_cur_ = M_new;
    return Outcome::kept;
  }
  /// The state before the last frame (its start).
  const CoupledState& before() const { return saved_; }

 private:
  const PlanSettings& s_;
  const EffectorTask& task_;
  double wF_, wq_;
  VecX q_ref_;
  double radius_;
  double M_cur_ = 0;
  VecX last_step_;
  CoupledState saved_;
  VecX de_;
  MatX Hq_, Hp_;
};

}  // namespace

FrameSettings inverse_frame_settings(const PlanModel& m, const PlanSettings& s) {
  FrameSettings f;
  f.h = s.h;
  f.inverse = true;
  f.quasi_static = s.quasi_static;
  f.max_joint_step = s.max_joint_step;
  f.q_lower = m.q_lower;
  f.q_upper = m.q_upper;
  f.force_max = s.force_max;
  f.force_min = s.force_min;
  f.epsilon = s.epsilon;
  f.energy_about_previous = true;
  return f;
}

FrameSettings alignment_frame_settings(const PlanModel& m, const PlanSettings& s, const VecX& q_inserted) {
  // the paper's energy term is left to the insertion: the joint-motion rows regularize the arm
  // here, and a proximal term on top would only slow the frames down
  FrameSettings fs = inverse_frame_settings(m, s);
  fs.epsilon = 0.0;
  fs.joint_reference = q_inserted;
  fs.joint_motion_weight = s.motion_weight;
  fs.force_weight = s.force_weight;
  return fs;
}

EffectorTask alignment_task(const PlanModel& m, const PlanSettings& s, int target) {
  EffectorTask task;
  task.kind = EffectorTask::Kind::needle_line;
  task.target = &m.targets[static_cast<size_t>(target)].map;
  task.depth_min = s.depth_min;
  task.depth_max = s.depth_max;
  return task;
}

StepReport run_insertion(const PlanModel& m, const PlanSettings& s, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe) {
  StepReport r;
  HYPLAN_THROW_UNLESS(!s.waypoints_P.empty(), "planning.insertion_waypoints: expected at least one");
  const HybridArm& arm = *m.arm;
  std::vector<Vec3> wp_p, wp_z;
  for (const SE3& X : s.waypoints_P) {
    const SE3 XW = patient_to_world(m.bed_height, X);
    wp_p.push_back(XW.translation());
    wp_z.push_back(XW.linear().col(2));
  }
  const SE3 X0 = arm.X_W_tip(state.arm);
  Vec3 gp = X0.translation(), gz = X0.linear().col(2);
  size_t wp = 0;
  bool at_last = false;
  // below the tip-pose task, the least joint motion from the start: with a soft cylinder many
  // arm poses hold the probe tip where the task wants it (the cylinder bends the other way), and
  // without a secondary objective the arm would wander among them and never come to rest
  FrameSettings fs = inverse_frame_settings(m, s);
  fs.joint_reference = state.arm.q_r;
  fs.joint_motion_weight = s.motion_weight;
  EffectorTask task;
  task.kind = EffectorTask::Kind::tip_pose;
  task.w_rot = s.w_rot;
  RestWindow rest(s);
  Vec3 tip_prev = X0.translation();
  std::unique_ptr<StepControl> control;
  r.status = StepStatus::frame_cap;
  for (int frame = 0; frame < s.insertion_frame_cap; ++frame) {
    if (interrupted(o)) {
      r.status = StepStatus::interrupted;
      r.cause = "interrupted at insertion frame " + std::to_string(frame);
      break;
    }
    // the goal moves from waypoint to waypoint by at most (step, step angle) per frame; its roll
    // about the probe axis follows the tip's (axisymmetric probe: roll is left free)
    if (advance(gp, gz, wp_p[wp], wp_z[wp], s.waypoint_step, s.waypoint_step_angle)) {
      if (wp + 1 < wp_p.size()) ++wp;
      else at_last = true;
    }
    const SE3 X_tip = arm.X_W_tip(state.arm);
    task.X_W_goal.linear() = min_rotation(X_tip.linear().col(2), gz) * X_tip.linear();
    task.X_W_goal.translation() = gp;
    const VecX q_before = state.arm.q_r;
    FrameReport f;
    double pen = 0;
    bool bounded = false;  // (see StepControl::Frame::bounded)
    if (!at_last) {
      fs.max_joint_step = s.max_joint_step;
      const auto t0 = detail::Clock::now();
      f = step_frame(m.sys, state, fs, task, ws);
      r.frame_ms.push_back(elapsed_ms(t0));
      if (!f.status.ok()) {
        r.status = f.status.status == NumericStatus::infeasible ? StepStatus::infeasible : StepStatus::failed;
        r.cause = "insertion frame " + std::to_string(frame) + ": " + f.status.cause;
        break;
      }
      pen = std::max(0.0, -contact_min_gap(m.sys, state, ws));
    } else {
      // at the last waypoint the goal stands still: the alignment's step control (StepControl),
      // so the arm comes to rest there instead of circling it (slowly, with a soft cylinder)
      if (!control) {
        control = std::make_unique<StepControl>(s, task, 0.0, s.motion_weight, fs.joint_reference);
        VecX de;
        MatX Hq, Hp;
        effector_rows(m.sys, state, task, de, Hq, Hp);
        control->start(de.norm(), 0.0, state.arm.q_r);
      }
      StepControl::Frame fr;
      const auto outcome = control->frame(m, fs, state, ws, r, fr, "insertion frame " + std::to_string(frame));
      if (outcome == StepControl::Outcome::retry) continue;
      if (outcome != StepControl::Outcome::kept) {
        r.status = outcome == StepControl::Outcome::infeasible ? StepStatus::infeasible : StepStatus::failed;
        break;
      }
      f = fr.report;
      pen = fr.penetration;
      bounded = fr.bounded;
    }
    record(r, f, state.arm.q_r, pen, s);
    if (observe && o.observer) o.observer("insertion", frame, m, state, f);
    const SE3 X = arm.X_W_tip(state.arm);
    r.final_error = (X.translation() - wp_p.back()).norm();
    r.final_angle_error = std::atan2(X.linear().col(2).cross(wp_z.back()).norm(),
                                     X.linear().col(2).dot(wp_z.back()));
    rest.add((state.arm.q_r - q_before).cwiseAbs().maxCoeff(), (X.translation() - tip_prev).norm(), 0.0, bounded);
    tip_prev = X.translation();
    if (at_last && r.final_error <= s.insertion_tolerance &&
        r.final_angle_error <= s.insertion_tolerance_angle && rest.at_rest(true)) {
      r.status = StepStatus::converged;
      break;
    }
  }
  rest.report(r);
  if (r.status == StepStatus::frame_cap) {
    std::ostringstream why;
    why << "the insertion did not come to rest at the last waypoint within " << s.insertion_frame_cap
        << " frames: tip " << mm(r.final_error) << " and " << r.final_angle_error
        << " rad from it (tolerance " << mm(s.insertion_tolerance) << ", "
        << s.insertion_tolerance_angle << " rad)";
    r.cause = why.str();
  }
  explain_penetration(r, s);
  return r;
}

StepReport run_alignment(const PlanModel& m, const PlanSettings& s, int target, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe) {
  StepReport r;
  const PlanTarget& tg = m.targets[static_cast<size_t>(target)];
  // the frames: needle-line task, then the force row and the joint-motion rows from the
  // inserted pose (PlanSettings)
  const VecX q_ins = state.arm.q_r;
  FrameSettings fs = alignment_frame_settings(m, s, q_ins);
  const EffectorTask task = alignment_task(m, s, target);
  VecX de;
  MatX Hq, Hp;
  effector_rows(m.sys, state, task, de, Hq, Hp);
  r.final_error = de.head(3).norm();
  r.final_contact_force = state.lambda_c.size() ? state.lambda_c.sum() : 0.0;
  // the probe must stay in the rectum: withdrawal of the tip along the inserted axis
  HYPLAN_THROW_UNLESS(!s.waypoints_P.empty(), "planning.insertion_waypoints: expected at least one");
  const SE3 X_in = patient_to_world(m.bed_height, s.waypoints_P.back());
  auto tip_of = [&](const CoupledState& st) -> Vec3 { return m.arm->X_W_tip(st.arm).translation(); };
  auto withdrawal = [&] { return X_in.linear().col(2).dot(X_in.translation() - tip_of(state)); };
  r.max_withdrawal = withdrawal();
  StepControl control(s, task, s.force_weight, s.motion_weight, q_ins);
  control.start(r.final_error, r.final_contact_force, q_ins);
  double M_best = control.current();
  int since_best = 0;
  RestWindow rest(s);
  StepControl::Frame fr;
  r.status = StepStatus::frame_cap;
  for (int tried = 0; tried < s.alignment_frame_cap; ++tried) {
    if (interrupted(o)) {
      r.status = StepStatus::interrupted;
      r.cause = "interrupted at alignment frame " + std::to_string(r.frames);
      break;
    }
    const auto outcome = control.frame(m, fs, state, ws, r, fr, "alignment frame " + std::to_string(r.frames));
    if (outcome == StepControl::Outcome::retry) continue;
    if (outcome != StepControl::Outcome::kept) {
      r.status = outcome == StepControl::Outcome::infeasible ? StepStatus::infeasible : StepStatus::failed;
      break;
    }
    const FrameReport& f = fr.report;
    const CoupledState& saved = control.before();
    const double err = fr.err, step = fr.step, pen = fr.penetration;
    record(r, f, state.arm.q_r, pen, s);
    r.final_error = err;
    if (observe && o.observer) o.observer(tg.name, r.frames - 1, m, state, f);
    const double back = withdrawal();
    r.max_withdrawal = std::max(r.max_withdrawal, back);
    if (back > s.max_withdrawal) {
      std::ostringstream why;
      why << "alignment frame " << r.frames - 1 << ": the probe tip withdrew " << mm(back)
          << " from the inserted pose (planning.max_withdrawal " << mm(s.max_withdrawal)
          << "): the needle would not start inside the rectum";
      r.status = StepStatus::withdrawn;
      r.cause = why.str();
      break;
    }
    rest.add(step, (tip_of(state) - tip_of(saved)).norm(),
             (tg.map.apply(state.tissue.p) - tg.map.apply(saved.tissue.p)).norm(), fr.bounded);
    const bool within = r.final_error <= s.alignment_tolerance;
    if (within ? rest.at_rest(true) : rest.at_rest(false)) {
      if (within) {
        r.status = StepStatus::converged;
      } else {
        std::ostringstream why;
        why << "at rest " << mm(r.final_error) << " from the needle line (tolerance "
            << mm(s.alignment_tolerance) << "), contact force " << f.contact_force_sum << " N of "
            << s.force_max << " N";
        r.status = StepStatus::stalled;
        r.cause = why.str();
      }
      break;
    }
    if (control.current() < M_best * (1 - 1e-9)) {
      M_best = control.current();
      since_best = 0;
    } else if (++since_best >= s.stall_frames) {
      std::ostringstream why;
      why << "no progress for " << s.stall_frames << " frames without coming to rest: "
          << mm(r.final_error) << " from the needle line, tip moving "
          << mm((tip_of(state) - tip_of(saved)).norm()) << " per frame";
      r.status = StepStatus::cycle;
      r.cause = why.str();
      break;
    }
  }
  rest.report(r);
  if (r.status == StepStatus::frame_cap) {
    std::ostringstream why;
    why << "the alignment did not come to rest within " << s.alignment_frame_cap << " frames ("
        << r.frames << " accepted): " << mm(r.final_error) << " from the needle line";
    r.cause = why.str();
  }
  explain_penetration(r, s);
  return r;
}

NeedleReport shoot_needle(const PlanModel& m, int target, const CoupledState& state,
                          const Vec3& offset_W) {
  NeedleReport n;
  const ProbeParams& pr = m.arm->params().probe;
  const Mat3 R = state.arm.q_WP.toRotationMatrix();
  n.origin_W = state.arm.p_WP + R * pr.needle_origin_P;
  n.direction_W = R * pr.needle_dir_P;
  const Vec3 t = m.targets[static_cast<size_t>(target)].map.apply(state.tissue.p) + offset_W;
  const double D = pr.needle_max_depth;
  const double s = std::clamp(n.direction_W.dot(t - n.origin_W), 0.0, D);
  n.depth = s;
  n.miss_distance = (n.origin_W + s * n.direction_W - t).norm();
  n.hit = n.miss_distance <= m.targets[static_cast<size_t>(target)].radius;
  if (m.prostate_surface >= 0) {
    // first crossing of the (deformed) prostate surface along the segment (Möller-Trumbore)
    const MappedSurface& ps = m.surfaces[static_cast<size_t>(m.prostate_surface)];
    const VecX x = ps.map.apply(state.tissue.p);
    double best = std::numeric_limits<double>::infinity();
    for (Eigen::Index f = 0; f < ps.mesh_P.F.rows(); ++f) {
      const Vec3 a = x.segment<3>(3 * ps.mesh_P.F(f, 0)), b = x.segment<3>(3 * ps.mesh_P.F(f, 1)),
                 c = x.segment<3>(3 * ps.mesh_P.F(f, 2));
      const Vec3 e1 = b - a, e2 = c - a, pv = n.direction_W.cross(e2);
      const double det = e1.dot(pv);
      if (std::abs(det) < 1e-18) continue;
      const Vec3 tv = n.origin_W - a;
      const double u = tv.dot(pv) / det;
      if (u < 0 || u > 1) continue;
      const Vec3 qv = tv.cross(e1);
      const double v = n.direction_W.dot(qv) / det;
      if (v < 0 || u + v > 1) continue;
      const double dist = e2.dot(qv) / det;
      if (dist >= 0 && dist <= D && dist < best) best = dist;
    }
    if (std::isfinite(best)) {
      Vec3 e = n.origin_W + best * n.direction_W;
      e.z() -= m.bed_height;
      n.entry_P = e;
    }
  }
  return n;
}

TargetStatus target_status(const StepReport& ins, const StepReport& al, const NeedleReport& needle) {
  if (ins.status == StepStatus::interrupted || al.status == StepStatus::interrupted)
    return TargetStatus::interrupted;
  if (ins.status == StepStatus::failed || al.status == StepStatus::failed) return TargetStatus::failed;
  if (ins.status != StepStatus::converged) return TargetStatus::insertion_failed;
  if (al.status == StepStatus::infeasible) return TargetStatus::unreachable;
  if (al.status == StepStatus::withdrawn) return TargetStatus::withdrawn;
  if (!needle.hit) return TargetStatus::missed;
  return al.status == StepStatus::converged ? TargetStatus::reached : TargetStatus::hit_not_converged;
}

namespace detail {

namespace {
// The target's figures after its alignment and shot.
void finish_target(const PlanModel& m, const PlanSettings& s, int ti, const CoupledState& st,
                   TargetReport& t) {
  if (t.alignment.status == StepStatus::not_run && t.alignment.cause.empty())
    t.alignment.cause = std::string("not run: the insertion ended ") + to_string(t.insertion.status);
  t.alignment_error = t.alignment.final_error;
  const bool aligned = t.alignment.status != StepStatus::not_run && t.alignment.status != StepStatus::failed &&
                       t.alignment.status != StepStatus::interrupted;
  if (aligned) {
    t.needle = shoot_needle(m, ti, st);
    // a needle from a withdrawn tip does not count, wherever it points
    if (t.alignment.status == StepStatus::withdrawn) t.needle.hit = false;
    t.joint_angles = st.arm.q_r;
    t.final_state = st;
  }
  t.status = target_status(t.insertion, t.alignment, t.needle);
  t.max_contact_force_sum = std::max(t.insertion.max_contact_force_sum, t.alignment.max_contact_force_sum);
  t.force_margin = s.force_max - t.alignment.final_contact_force;
  t.lesion_margin = aligned ? t.radius - t.needle.miss_distance : -t.alignment.final_error;
  // the cause names what stopped it
  const StepReport& why = t.insertion.status != StepStatus::converged ? t.insertion : t.alignment;
  t.cause.clear();
  switch (t.status) {
    case TargetStatus::reached: break;
    case TargetStatus::missed: {
      std::ostringstream o;
      o << "the needle misses the lesion by " << mm(t.needle.miss_distance - t.radius) << " ("
        << mm(t.needle.miss_distance) << " from its centre at depth " << mm(t.needle.depth) << ")";
      if (t.alignment.status != StepStatus::converged) o << "; alignment " << to_string(t.alignment.status) << ": " << t.alignment.cause;
      t.cause = o.str();
      break;
    }
    case TargetStatus::hit_not_converged:
      t.cause = "the needle hits (" + mm(t.needle.miss_distance) + " from the centre) but the alignment " +
                to_string(t.alignment.status) + ": " + t.alignment.cause;
      break;
    default: t.cause = why.cause; break;
  }
}
}  // namespace

TargetReport plan_target_at(const PlanModelFactory& factory, const PlanSettings& s, int target,
                            double bed, const PlanOptions& o) {
  TargetReport t;
  const std::unique_ptr<PlanModel> m = factory(bed, ModelVariant{});
  set_target_identity(m->targets[static_cast<size_t>(target)], t);
  t.bed_height = bed - s.bed_height;
  CoupledState st = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  t.insertion = run_insertion(*m, s, st, ws, o, false);
  if (t.insertion.status == StepStatus::converged) {
    // a fresh workspace for the alignment, as the nominal run gives each target (with a tangent
    // refresh angle the kept tissue factor would otherwise carry over from the insertion)
    FrameWorkspace tws = make_frame_workspace(m->sys, ws);  // (the insertion's analyses copied)
    t.alignment = run_alignment(*m, s, target, st, tws, o, false);
  }
  finish_target(*m, s, target, st, t);
  return t;
}

}  // namespace detail

PlanReport run_biopsy_plan(const PlanModelFactory& factory, const PlanSettings& s,
                           const PlanOptions& o) {
  const auto t_start = detail::Clock::now();
  PlanReport rep;
  rep.force_limit = s.force_max;
  rep.nominal_bed_height = s.bed_height;
  const std::unique_ptr<PlanModel> m = factory(s.bed_height, ModelVariant{});
  CoupledState st0 = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  if (o.progress) o.progress("step 1: insertion");
  // Past this point every error becomes a status with its cause (failed: exit code 3) and the
  // report is still written: an exception here is numerical or internal trouble (the scene was
  // checked when it was read, the model built above).
  try {
    rep.insertion = run_insertion(*m, s, st0, ws, o, true);
  } catch (const std::exception& e) {
    rep.insertion.status = StepStatus::failed;
    rep.insertion.cause = std::string("insertion: ") + e.what();
  }
  // the targets' workspaces copy the insertion's analyses from a slim holder (no numeric scratch
  // of the insertion kept while they run)
  ws = make_frame_workspace(m->sys, ws);
  if (o.progress)
    o.progress("  insertion " + std::string(to_string(rep.insertion.status)) + " after " +
               std::to_string(rep.insertion.frames) + " frames, tip " + mm(rep.insertion.final_error) +
               " from the last waypoint" + (rep.insertion.cause.empty() ? "" : " (" + rep.insertion.cause + ")"));
  if (rep.insertion.status == StepStatus::interrupted) rep.status = "interrupted";
  else if (rep.insertion.status != StepStatus::converged) {
    rep.status = "insertion_failed";
    rep.cause = rep.insertion.cause;
  }
  for (size_t ti = 0; ti < m->targets.size(); ++ti) {
    TargetReport t;
    detail::set_target_identity(m->targets[ti], t);
    t.insertion = rep.insertion;
    if (interrupted(o) || rep.status == "interrupted") {
      t.status = TargetStatus::interrupted;
      t.cause = "not planned: the plan was interrupted";
      t.alignment.cause = "not run: the plan was interrupted";
      rep.targets.push_back(t);
      continue;
    }
    if (o.progress) o.progress("step 2-3: target " + t.name);
    try {
      CoupledState st = st0;
      if (rep.insertion.status == StepStatus::converged || rep.insertion.status == StepStatus::frame_cap) {
        // (after an insertion that stopped at its frame cap the alignment still runs, so the
        // report says where the needle would go; the target's status says insertion_failed)
        FrameWorkspace tws = make_frame_workspace(m->sys, ws);  // (the insertion's analyses copied)
        t.alignment = run_alignment(*m, s, static_cast<int>(ti), st, tws, o, true);
      }
      detail::finish_target(*m, s, static_cast<int>(ti), st, t);
      // the bed-height search for a target not reached at the nominal height
      const bool searchable = t.status != TargetStatus::reached && t.status != TargetStatus::failed &&
                              t.status != TargetStatus::interrupted;
      if (searchable && s.bed_search && s.bed_height_max > s.bed_height_min && !interrupted(o)) {
        if (o.progress)
          o.progress("  " + t.name + " " + to_string(t.status) + " at the nominal height (" + t.cause +
                     "): searching the bed height");
        t = detail::search_bed_height(factory, s, static_cast<int>(ti), t, o);
      }
    } catch (const std::exception& e) {
      t.status = TargetStatus::failed;
      t.cause = t.name + ": " + e.what();
    }
    if (t.status == TargetStatus::interrupted || interrupted(o)) rep.status = "interrupted";
    if (o.progress)
      o.progress("  " + t.name + ": " + to_string(t.status) + ", alignment error " + mm(t.alignment_error) +
                 ", bed " + mm(t.bed_height) + ", contact force " + std::to_string(t.alignment.final_contact_force) +
                 " N" + (t.cause.empty() ? std::string() : " (" + t.cause + ")"));
    rep.targets.push_back(t);
  }
  if (s.robustness.enabled && rep.status != "interrupted") {
    if (o.progress) o.progress("robustness certificate");
    try {
      detail::certify_plan(factory, s, rep, o);
    } catch (const std::exception& e) {  // the plan stands; its certificate says why it is missing
      for (TargetReport& t : rep.targets)
        if (t.status == TargetStatus::reached) {
          t.robustness = RobustnessReport{};
          t.robustness.cause = std::string("the certificate stopped: ") + e.what();
        }
      if (o.progress) o.progress(std::string("robustness certificate stopped: ") + e.what());
    }
    if (interrupted(o)) rep.status = "interrupted";
  }
  for (TargetReport& t : rep.targets)
    if (!t.robustness.run && t.robustness.cause.empty())
      t.robustness.cause = !s.robustness.enabled ? "not run: planning.robustness.enabled is false"
                           : t.status != TargetStatus::reached ? "not run: only reached targets are certified"
                                                               : "not run: the plan was interrupted";
  rep.complete = rep.status != "interrupted";
  summarize(rep);
  rep.wall_seconds = std::chrono::duration<double>(detail::Clock::now() - t_start).count();
  return rep;
}

}  // namespace hyplan
