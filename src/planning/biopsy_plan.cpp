#include "hyplan/planning/biopsy_plan.hpp"

#include <nlopt.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <cmath>
#include <nlohmann/json.hpp>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/version.hpp"

namespace hyplan {

namespace {
using Clock = std::chrono::steady_clock;

bool interrupted(const PlanOptions& o) { return o.interrupt && o.interrupt->load(); }

SE3 patient_to_world(double bed, const SE3& X_P) {
  SE3 X = X_P;
  X.translation().z() += bed;
  return X;
}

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


void record(StepReport& r, const FrameReport& f, double ms) {
  r.frames += 1;
  r.max_contact_force_sum = std::max(r.max_contact_force_sum, f.contact_force_sum);
  r.max_contacts = std::max<double>(r.max_contacts, f.num_contacts);
  r.mean_constraints += (f.num_actuators + f.num_contacts + f.num_effector_rows - r.mean_constraints) / r.frames;
  r.qp_iterations += f.solver_iterations;
  r.pivots += f.pivots;
  r.tissue_factorizations += f.tissue_factorized ? 1 : 0;
  r.solver_statuses[f.solver_status] += 1;
  r.frame_ms.push_back(ms);
}

double max_joint_speed(const CoupledState& s) {
  return s.arm.qd_r.size() ? s.arm.qd_r.cwiseAbs().maxCoeff() : 0.0;
}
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
  f.joint_motion_weight = s.joint_motion_weight;
  return f;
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
  const FrameSettings fs = inverse_frame_settings(m, s);
  EffectorTask task;
  task.kind = EffectorTask::Kind::tip_pose;
  task.w_rot = s.w_rot;
  r.status = "frame_cap";
  for (int frame = 0; frame < s.insertion_frame_cap; ++frame) {
    if (interrupted(o)) {
      r.status = "interrupted";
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
    const auto t0 = Clock::now();
    const FrameReport f = step_frame(m.sys, state, fs, task, ws);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!f.status.ok()) {
      r.status = "failed";
      r.cause = "insertion frame " + std::to_string(frame) + ": " + f.status.cause;
      break;
    }
    record(r, f, ms);
    if (observe && o.observer) o.observer("insertion", frame, m, state, f);
    const SE3 X = arm.X_W_tip(state.arm);
    r.final_error = (X.translation() - wp_p.back()).norm();
    r.final_angle_error = std::atan2(X.linear().col(2).cross(wp_z.back()).norm(),
                                     X.linear().col(2).dot(wp_z.back()));
    if (at_last && r.final_error <= s.insertion_tolerance &&
        r.final_angle_error <= s.insertion_tolerance_angle &&
        max_joint_speed(state) <= s.rest_velocity_tol) {
      r.status = "converged";
      break;
    }
  }
  return r;
}

StepReport run_alignment(const PlanModel& m, const PlanSettings& s, int target, CoupledState& state,
                         FrameWorkspace& ws, const PlanOptions& o, bool observe) {
  StepReport r;
  const FrameSettings fs = inverse_frame_settings(m, s);
  EffectorTask task;
  task.kind = EffectorTask::Kind::needle_line;
  task.target = &m.targets[target].map;
  task.preferred_depth = 0.5 * m.arm->params().probe.needle_max_depth;
  r.status = "frame_cap";
  VecX de;
  MatX Hq, Hp;
  effector_rows(m.sys, state, task, de, Hq, Hp);
  r.final_error = de.head(3).norm();
  // the probe must stay in the rectum: withdrawal of the tip along the inserted axis
  HYPLAN_THROW_UNLESS(!s.waypoints_P.empty(), "planning.insertion_waypoints: expected at least one");
  const SE3 X_in = patient_to_world(m.bed_height, s.waypoints_P.back());
  auto withdrawal = [&] {
    return X_in.linear().col(2).dot(X_in.translation() - m.arm->X_W_tip(state.arm).translation());
  };
  r.max_withdrawal = withdrawal();
  int held = 0;
  for (int frame = 0; frame < s.alignment_frame_cap; ++frame) {
    if (interrupted(o)) {
      r.status = "interrupted";
      break;
    }
    const auto t0 = Clock::now();
    const FrameReport f = step_frame(m.sys, state, fs, task, ws);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!f.status.ok()) {
      r.status = "failed";
      r.cause = "alignment frame " + std::to_string(frame) + ": " + f.status.cause;
      break;
    }
    record(r, f, ms);
    if (observe && o.observer) o.observer(m.targets[target].name, frame, m, state, f);
    effector_rows(m.sys, state, task, de, Hq, Hp);
    r.final_error = de.head(3).norm();
    const double back = withdrawal();
    r.max_withdrawal = std::max(r.max_withdrawal, back);
    if (back > s.max_withdrawal) {
      std::ostringstream why;
      why << "alignment frame " << frame << ": the probe tip withdrew " << back * 1e3
          << " mm from the inserted pose (planning.max_withdrawal " << s.max_withdrawal * 1e3
          << " mm): the needle would not start inside the rectum";
      r.status = "withdrawn";
      r.cause = why.str();
      break;
    }
    // converged: within tolerance and at rest, or within tolerance for 10 frames in a row (the
    // arm can keep moving in the null space of the rank-2 needle task: depth and roll are free)
    held = r.final_error <= s.alignment_tolerance ? held + 1 : 0;
    if (r.final_error <= s.alignment_tolerance &&
        (max_joint_speed(state) <= s.rest_velocity_tol || held >= 10)) {
      r.status = "converged";
      break;
    }
  }
  return r;
}

NeedleReport shoot_needle(const PlanModel& m, int target, const CoupledState& state) {
  NeedleReport n;
  const ProbeParams& pr = m.arm->params().probe;
  const Mat3 R = state.arm.q_WP.toRotationMatrix();
  n.origin_W = state.arm.p_WP + R * pr.needle_origin_P;
  n.direction_W = R * pr.needle_dir_P;
  const Vec3 t = m.targets[target].map.apply(state.tissue.p);
  const double D = pr.needle_max_depth;
  const double s = std::clamp(n.direction_W.dot(t - n.origin_W), 0.0, D);
  n.depth = s;
  n.miss_distance = (n.origin_W + s * n.direction_W - t).norm();
  n.hit = n.miss_distance <= m.targets[target].radius;
  if (m.prostate_surface >= 0) {
    // first crossing of the (deformed) prostate surface along the segment (Möller-Trumbore)
    const MappedSurface& ps = m.surfaces[m.prostate_surface];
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

namespace {
// An insertion that ended at its frame cap did not settle at the last waypoint within the
// tolerances. The alignment still runs (a soft cylinder may end 1.2° off the axis and reach every
// target); an insertion that stopped short is caught by the withdrawal rule at the alignment's
// first frame, and the target's cause then names the insertion too.
std::string insertion_shortfall(const StepReport& ins) {
  if (ins.status == "converged") return {};
  std::ostringstream o;
  o << "the insertion did not reach the last waypoint (" << ins.status << " after " << ins.frames
    << " frames, tip " << ins.final_error * 1e3 << " mm and " << ins.final_angle_error
    << " rad from it)";
  return o.str();
}

// After the shot: reached when the needle hits, unreachable otherwise; a probe withdrawn from
// the rectum while aligning is unreachable whatever the needle does (it would start outside).
void set_needle_status(TargetReport& t) {
  const std::string ins = insertion_shortfall(t.insertion);
  if (t.alignment.status == "withdrawn") {
    t.needle.hit = false;  // a needle from a withdrawn tip does not count, wherever it points
    t.status = "unreachable";
    t.cause = ins.empty() ? t.alignment.cause : ins + "; then " + t.alignment.cause;
    return;
  }
  t.status = t.needle.hit ? "reached" : "unreachable";
  if (!t.needle.hit && !ins.empty()) t.cause = ins;
}

// Insertion + alignment + shot of one target at one bed height (fresh model, deterministic).
TargetReport plan_target_at(const PlanModelFactory& factory, const PlanSettings& s, int target,
                            double bed, const PlanOptions& o) {
  TargetReport t;
  const std::unique_ptr<PlanModel> m = factory(bed);
  CoupledState st = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  t.insertion = run_insertion(*m, s, st, ws, o, false);
  if (t.insertion.status == "failed" || t.insertion.status == "interrupted") {
    t.status = t.insertion.status == "failed" ? "failed" : "interrupted";
    t.cause = t.insertion.cause;
    return t;
  }
  // a fresh workspace for the alignment, as the nominal run gives each target (with a tangent
  // refresh angle the kept tissue factor would otherwise carry over from the insertion)
  FrameWorkspace tws = make_frame_workspace(m->sys, ws);  // (the insertion's analyses copied)
  t.alignment = run_alignment(*m, s, target, st, tws, o, false);
  t.alignment_error = t.alignment.final_error;
  if (t.alignment.status == "failed" || t.alignment.status == "interrupted") {
    t.status = t.alignment.status == "failed" ? "failed" : "interrupted";
    t.cause = t.alignment.cause;
    return t;
  }
  t.needle = shoot_needle(*m, target, st);
  t.joint_angles = st.arm.q_r;
  set_needle_status(t);
  t.final_state = st;
  return t;
}
}  // namespace

PlanReport run_biopsy_plan(const PlanModelFactory& factory, const PlanSettings& s,
                           const PlanOptions& o) {
  const auto t_start = Clock::now();
  PlanReport rep;
  rep.force_limit = s.force_max;
  rep.nominal_bed_height = s.bed_height;
  const std::unique_ptr<PlanModel> m = factory(s.bed_height);
  CoupledState st0 = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  if (o.progress) o.progress("step 1: insertion");
  rep.insertion = run_insertion(*m, s, st0, ws, o, true);
  // the targets' workspaces copy the insertion's analyses from a slim holder (no numeric scratch
  // of the insertion kept while they run)
  ws = make_frame_workspace(m->sys, ws);
  if (o.progress)
    o.progress("  insertion " + rep.insertion.status + " after " + std::to_string(rep.insertion.frames) +
               " frames, tip error " + std::to_string(rep.insertion.final_error * 1e3) + " mm");
  const bool insertion_ok = rep.insertion.status != "failed" && rep.insertion.status != "interrupted";
  for (size_t ti = 0; ti < m->targets.size(); ++ti) {
    TargetReport t;
    t.name = m->targets[ti].name;
    t.center_P = m->targets[ti].center_P;
    t.center_image = m->targets[ti].center_image;
    t.image_frame = m->targets[ti].image_frame;
    t.radius = m->targets[ti].radius;
    t.insertion = rep.insertion;
    if (interrupted(o) || rep.insertion.status == "interrupted") {
      rep.complete = false;
      break;
    }
    if (!insertion_ok) {
      t.status = "failed";
      t.cause = rep.insertion.cause;
      rep.targets.push_back(t);
      continue;
    }
    if (o.progress) o.progress("step 2-3: target " + t.name);
    {
      CoupledState st = st0;
      FrameWorkspace tws = make_frame_workspace(m->sys, ws);  // (the insertion's analyses copied)
      t.alignment = run_alignment(*m, s, static_cast<int>(ti), st, tws, o, true);
      t.alignment_error = t.alignment.final_error;
      if (t.alignment.status == "interrupted") {
        rep.complete = false;
        break;
      }
      if (t.alignment.status == "failed") {
        t.status = "failed";
        t.cause = t.alignment.cause;
      } else {
        t.needle = shoot_needle(*m, static_cast<int>(ti), st);
        t.joint_angles = st.arm.q_r;
        set_needle_status(t);
        t.final_state = st;
      }
    }
    // bed-height search for a target missed at the nominal height (GN_DIRECT_L: deterministic)
    if (t.status == "unreachable" && s.bed_search && s.bed_height_max > s.bed_height_min) {
      if (o.progress)
        o.progress("  " + t.name + " unreachable at the nominal height (" +
                   (t.cause.empty() ? "needle miss " + std::to_string(t.needle.miss_distance * 1e3) + " mm"
                                    : t.cause) +
                   "): searching the bed height");
      std::map<double, TargetReport> cache;
      cache[s.bed_height] = t;
      std::optional<double> best_hit;
      nlopt::opt opt(nlopt::GN_DIRECT_L, 1);
      opt.set_lower_bounds(std::vector<double>{s.bed_height_min});
      opt.set_upper_bounds(std::vector<double>{s.bed_height_max});
      opt.set_maxeval(s.bed_search_evaluations);
      struct Ctx {
        const PlanModelFactory* factory;
        const PlanSettings* s;
        int target;
        const PlanOptions* o;
        std::map<double, TargetReport>* cache;
        std::optional<double>* best_hit;
        nlopt::opt* opt;
        std::vector<BedEvaluation>* evals;
      };
      std::vector<BedEvaluation> evals;
      Ctx ctx{&factory, &s, static_cast<int>(ti), &o, &cache, &best_hit, &opt, &evals};
      auto objective = [](unsigned, const double* x, double*, void* data) -> double {
        Ctx& c = *static_cast<Ctx*>(data);
        const double bed = x[0];
        auto it = c.cache->find(bed);
        if (it == c.cache->end())
          it = c.cache->emplace(bed, plan_target_at(*c.factory, *c.s, c.target, bed, *c.o)).first;
        const TargetReport& r = it->second;
        const double val = (r.status == "failed" || r.status == "interrupted" ||
                            r.alignment.status == "withdrawn")
                               ? 1.0
                               : r.alignment_error + r.needle.miss_distance * (r.needle.hit ? 0.0 : 1.0) +
                                     1e-3 * std::abs(bed - c.s->bed_height);
        c.evals->push_back({bed - c.s->bed_height, val, r.alignment_error, r.needle.hit});
        if (r.status == "reached" && (!*c.best_hit || std::abs(bed - c.s->bed_height) < std::abs(**c.best_hit - c.s->bed_height)))
          *c.best_hit = bed;
        if (r.status == "reached" || (c.o->interrupt && c.o->interrupt->load())) c.opt->force_stop();
        return val;
      };
      opt.set_min_objective(objective, &ctx);
      std::vector<double> x{s.bed_height};
      double fval = 0;
      try {
        opt.optimize(x, fval);
      } catch (const nlopt::forced_stop&) {
      } catch (const std::exception&) {
      }
      const std::vector<BedEvaluation> search = evals;
      if (best_hit) {
        t = cache[*best_hit];
        t.name = m->targets[ti].name;
        t.center_P = m->targets[ti].center_P;
        t.center_image = m->targets[ti].center_image;
        t.image_frame = m->targets[ti].image_frame;
        t.radius = m->targets[ti].radius;
      }
      t.bed_search = search;
      t.bed_height = (best_hit ? *best_hit : s.bed_height) - s.bed_height;
      if (interrupted(o)) {
        rep.complete = false;
        rep.targets.push_back(t);
        break;
      }
    }
    t.max_contact_force_sum = std::max(t.insertion.max_contact_force_sum, t.alignment.max_contact_force_sum);
    if (o.progress)
      o.progress("  " + t.name + ": " + t.status + ", alignment error " +
                 std::to_string(t.alignment_error * 1e3) + " mm, bed " + std::to_string(t.bed_height * 1e3) + " mm" +
                 (t.cause.empty() ? std::string() : " (" + t.cause + ")"));
    rep.targets.push_back(t);
  }
  if (rep.targets.size() < m->targets.size()) rep.complete = false;
  for (const TargetReport& t : rep.targets) {
    rep.reached += t.status == "reached";
    rep.unreachable += t.status == "unreachable";
    rep.failed += t.status == "failed";
  }
  rep.wall_seconds = std::chrono::duration<double>(Clock::now() - t_start).count();
  return rep;
}

namespace {
using nlohmann::json;

json vec(const VecX& v) {
  json a = json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) a.push_back(v(i));
  return a;
}
json vec3(const Vec3& v) { return json::array({v.x(), v.y(), v.z()}); }

json step_json(const StepReport& s) {
  json j;
  j["status"] = s.status;
  if (!s.cause.empty()) j["cause"] = s.cause;
  j["frames"] = s.frames;
  j["final_error_m"] = s.final_error;
  j["final_angle_error_rad"] = s.final_angle_error;
  j["max_contact_force_sum_N"] = s.max_contact_force_sum;
  j["max_contacts"] = s.max_contacts;
  j["max_withdrawal_m"] = s.max_withdrawal;
  j["mean_constraints"] = s.mean_constraints;
  j["qp_iterations"] = s.qp_iterations;
  j["pivots"] = s.pivots;
  j["tissue_factorizations"] = s.tissue_factorizations;
  j["solver_statuses"] = s.solver_statuses;
  return j;
}

void stats(const std::vector<double>& v, json& out) {
  if (v.empty()) return;
  std::vector<double> s = v;
  std::sort(s.begin(), s.end());
  double sum = 0;
  for (double x : s) sum += x;
  out["frames"] = s.size();
  out["median_frame_ms"] = s[s.size() / 2];
  out["p90_frame_ms"] = s[std::min(s.size() - 1, static_cast<size_t>(0.9 * s.size()))];
  out["mean_frame_ms"] = sum / s.size();
  out["max_frame_ms"] = s.back();
}
}  // namespace

std::string report_to_json(const PlanReport& r, const std::string& scene_path, bool with_timing) {
  json j;
  j["format"] = 1;
  j["hyplan_version"] = kVersion;
  j["scene"] = scene_path;
  j["complete"] = r.complete;
  j["force_limit_N"] = r.force_limit;
  j["nominal_bed_height_m"] = r.nominal_bed_height;
  j["insertion"] = step_json(r.insertion);
  json targets = json::array();
  double mean_constraints = 0;
  int total_frames = r.insertion.frames;
  mean_constraints += r.insertion.mean_constraints * r.insertion.frames;
  for (const TargetReport& t : r.targets) {
    json o;
    o["name"] = t.name;
    o["status"] = t.status;
    if (!t.cause.empty()) o["cause"] = t.cause;
    o["center_P_m"] = vec3(t.center_P);
    o["center_image"] = vec3(t.center_image);
    o["image_frame"] = t.image_frame;
    o["radius_m"] = t.radius;
    o["alignment_error_m"] = t.alignment_error;
    o["needle_hit"] = t.needle.hit;
    o["miss_distance_m"] = t.needle.miss_distance;
    o["depth_m"] = t.needle.depth;
    o["entry_point_m"] = t.needle.entry_P ? vec3(*t.needle.entry_P) : json(nullptr);
    o["bed_height_m"] = t.bed_height;
    o["joint_angles_rad"] = vec(t.joint_angles);
    o["max_contact_force_sum_N"] = t.max_contact_force_sum;
    o["force_limit_N"] = r.force_limit;
    json steps;
    steps["insertion"] = step_json(t.insertion);
    steps["alignment"] = step_json(t.alignment);
    steps["needle"] = {{"hit", t.needle.hit},
                       {"miss_distance_m", t.needle.miss_distance},
                       {"depth_m", t.needle.depth},
                       {"origin_W_m", vec3(t.needle.origin_W)},
                       {"direction_W", vec3(t.needle.direction_W)},
                       {"entry_point_m", t.needle.entry_P ? vec3(*t.needle.entry_P) : json(nullptr)}};
    o["steps"] = steps;
    json bs = json::array();
    for (const BedEvaluation& e : t.bed_search)
      bs.push_back({{"bed_height_m", e.bed_height},
                    {"objective", e.objective},
                    {"alignment_error_m", e.alignment_error},
                    {"needle_hit", e.hit}});
    o["bed_search"] = bs;
    targets.push_back(o);
    total_frames += t.alignment.frames;
    mean_constraints += t.alignment.mean_constraints * t.alignment.frames;
  }
  j["targets"] = targets;
  j["totals"] = {{"targets", r.targets.size()},
                 {"reached", r.reached},
                 {"unreachable", r.unreachable},
                 {"failed", r.failed},
                 {"frames", total_frames},
                 {"mean_constraints", total_frames ? mean_constraints / total_frames : 0.0}};
  if (with_timing) {
    json timing;
    std::vector<double> all = r.insertion.frame_ms;
    for (const TargetReport& t : r.targets)
      all.insert(all.end(), t.alignment.frame_ms.begin(), t.alignment.frame_ms.end());
    stats(all, timing);
    timing["wall_s"] = r.wall_seconds;
    j["timing"] = timing;
  }
  return j.dump(2) + "\n";
}

}  // namespace hyplan
