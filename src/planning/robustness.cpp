// The robustness certificate (docs/report-format.md, "robustness"): every reached target's
// planned joint trajectory — the insertion, then its alignment — is replayed in the direct
// problem (eq. 11: joints prescribed, Gauss-Seidel contact, the planner's quasi-static frames) on
// models whose tissue, prostate or cylinder modulus is scaled, held at the final joints until the
// probe and the target are at rest, and the needle is shot. A registration error (the target
// displaced along ±x, ±y, ±z of P) changes only the geometry of the shot: it is shot at the
// state of the nominal replay. The nominal replay itself is the first case: the plan checked
// by the direct problem.

#include <atomic>
#include <cmath>
#include <exception>
#include <mutex>
#include <thread>
#include <limits>
#include <map>
#include <sstream>

#include "plan_steps.hpp"

namespace hyplan::detail {

namespace {

struct MechanicalCase {
  std::string name;
  ModelVariant variant;
};

std::string scale_name(const char* what, double f) {
  std::ostringstream o;
  o << what << " E x" << f;
  return o.str();
}

// Replays `joints` frame by frame (direct, quasi-static); false (with cause) on a failure.
bool replay(const PlanModel& m, const PlanSettings& s, const std::vector<VecX>& joints, CoupledState& st,
            FrameWorkspace& ws, RobustnessCase& out, const PlanOptions& o) {
  FrameSettings fs;
  fs.h = s.h;
  fs.quasi_static = s.quasi_static;
  // Gauss-Seidel stalls on the rigid probe's redundant contacts (a rank-deficient reduced W): past
  // 200 sweeps the frame's exact QP finish is cheaper than more sweeps (on the default plan it
  // leaves every certificate figure within 1e-9 of 2000 sweeps, at three quarters of the CPU time)
  fs.gs.max_iterations = 200;
  for (size_t i = 0; i < joints.size(); ++i) {
    if (interrupted(o)) {
      out.cause = "interrupted";
      return false;
    }
    fs.q_target = joints[i];
    const FrameReport f = step_frame(m.sys, st, fs, EffectorTask{}, ws);
    if (!f.status.ok()) {
      out.cause = "replay frame " + std::to_string(i) + ": " + f.status.cause;
      return false;
    }
    out.max_contact_force = std::max(out.max_contact_force, f.contact_force_sum);
    out.contact_force = f.contact_force_sum;
  }
  return true;
}

// Holds the final joints until the tip and the target are at rest (or the settle cap: then the
// case says it did not settle, and how far from rest it was).
bool settle(const PlanModel& m, const PlanSettings& s, int target, const VecX& q, CoupledState& st,
            FrameWorkspace& ws, RobustnessCase& out, const PlanOptions& o) {
  int still = 0;
  double dtip = 0, dt = 0;
  for (int i = 0; i < s.robustness.settle_frame_cap && still < s.rest_frames; ++i) {
    const Vec3 tip0 = m.arm->X_W_tip(st.arm).translation();
    const Vec3 t0 = m.targets[static_cast<size_t>(target)].map.apply(st.tissue.p);
    if (!replay(m, s, {q}, st, ws, out, o)) return false;
    dtip = (m.arm->X_W_tip(st.arm).translation() - tip0).norm();
    dt = (m.targets[static_cast<size_t>(target)].map.apply(st.tissue.p) - t0).norm();
    still = dtip <= s.rest_tip_step && dt <= s.rest_target_step ? still + 1 : 0;
  }
  out.settled = still >= s.rest_frames;
  if (!out.settled) {
    std::ostringstream why;
    why << "did not come to rest within planning.robustness.settle_frame_cap (" << s.robustness.settle_frame_cap
        << " frames): the tip still moving " << dtip * 1e3 << " mm and the target " << dt * 1e3
        << " mm per frame; shot from there";
    out.cause = why.str();
  }
  return true;
}

void shot(const PlanModel& m, int target, const CoupledState& st, const Vec3& offset, RobustnessCase& c) {
  const NeedleReport n = shoot_needle(m, target, st, offset);
  c.hit = n.hit;
  c.miss_distance = n.miss_distance;
  c.depth = n.depth;
  c.lesion_margin = m.targets[static_cast<size_t>(target)].radius - n.miss_distance;
}

}  // namespace

void certify_plan(const PlanModelFactory& factory, const PlanSettings& s, PlanReport& rep,
                  const PlanOptions& o) {
  const RobustnessSettings& rs = s.robustness;
  std::vector<MechanicalCase> cases{{"nominal", {}}};
  for (double f : rs.tissue_modulus_scales) cases.push_back({scale_name("tissue", f), {f, 1.0, 1.0}});
  for (double f : rs.prostate_modulus_scales) cases.push_back({scale_name("prostate", f), {1.0, f, 1.0}});
  for (double f : rs.cylinder_modulus_scales) cases.push_back({scale_name("cylinder", f), {1.0, 1.0, f}});
  std::vector<std::pair<std::string, Vec3>> offsets;
  if (rs.registration_offset > 0) {
    const double d = rs.registration_offset;
    const char* axes[3] = {"x", "y", "z"};
    for (int a = 0; a < 3; ++a)
      for (double sg : {1.0, -1.0}) {
        std::ostringstream o;
        o << "registration " << (sg > 0 ? "+" : "-") << axes[a] << " " << d * 1e3 << " mm";
        offsets.push_back({o.str(), sg * d * Vec3::Unit(a)});
      }
  }
  // the reached targets by bed height: one insertion replay per height and case; the cases run
  // in parallel threads (each on a model of its own), their results kept in case order, so the
  // certificate does not depend on the thread count
  std::map<double, std::vector<size_t>> by_bed;
  for (size_t i = 0; i < rep.targets.size(); ++i)
    if (rep.targets[i].status == TargetStatus::reached) by_bed[rep.targets[i].bed_height].push_back(i);
  for (const auto& [offset, members] : by_bed) {
    const double bed = s.bed_height + offset;
    // results[case][member]: the mechanical case, then (nominal only) its registration shots
    std::vector<std::vector<std::vector<RobustnessCase>>> results(cases.size());
    auto run_case = [&](size_t ci) {
      const MechanicalCase& mc = cases[ci];
      std::vector<std::vector<RobustnessCase>>& out = results[ci];
      out.assign(members.size(), {});
      const std::unique_ptr<PlanModel> m = factory(bed, mc.variant);
      CoupledState st0 = initial_coupled_state(m->sys);
      FrameWorkspace ws = make_frame_workspace(m->sys);
      RobustnessCase ins;
      const bool ins_ok = replay(*m, s, rep.targets[members.front()].insertion.joints, st0, ws, ins, o);
      for (size_t mi = 0; mi < members.size(); ++mi) {
        const size_t ti = members[mi];
        const TargetReport& t = rep.targets[ti];
        RobustnessCase c;
        c.name = mc.name;
        c.kind = "mechanics";
        c.max_contact_force = ins.max_contact_force;
        c.ok = ins_ok;
        c.cause = ins.cause;
        CoupledState st = st0;
        if (c.ok) {
          FrameWorkspace tws = make_frame_workspace(m->sys, ws);
          const int target = static_cast<int>(ti);
          const VecX q_end = t.alignment.joints.empty() ? st.arm.q_r : t.alignment.joints.back();
          c.ok = replay(*m, s, t.alignment.joints, st, tws, c, o) && settle(*m, s, target, q_end, st, tws, c, o);
          if (c.ok) shot(*m, target, st, Vec3::Zero(), c);
        }
        out[mi].push_back(c);
        if (c.ok && mc.variant.nominal())
          for (const auto& [name, d] : offsets) {
            RobustnessCase g = c;
            g.name = name;
            g.kind = "registration";
            shot(*m, static_cast<int>(ti), st, d, g);
            out[mi].push_back(g);
          }
      }
    };
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    const size_t threads = std::min<size_t>(cases.size(), rs.threads > 0 ? static_cast<size_t>(rs.threads) : hw);
    std::atomic<size_t> next{0};
    std::vector<std::thread> pool;
    std::exception_ptr error;
    std::mutex error_mutex;
    auto worker = [&] {
      for (size_t ci = next++; ci < cases.size(); ci = next++) {
        try {
          run_case(ci);
        } catch (const std::exception& e) {  // (e.g. a perturbed model that cannot be built)
          results[ci].assign(members.size(), {});
          for (std::vector<RobustnessCase>& out : results[ci]) {
            RobustnessCase c;
            c.name = cases[ci].name;
            c.kind = "mechanics";
            c.cause = e.what();
            out = {c};
          }
        } catch (...) {  // (not a std::exception: rethrown below, not lost)
          std::lock_guard<std::mutex> lock(error_mutex);
          if (!error) error = std::current_exception();
        }
      }
    };
    for (size_t i = 1; i < threads; ++i) pool.emplace_back(worker);
    worker();
    for (std::thread& t : pool) t.join();
    if (error) std::rethrow_exception(error);
    for (size_t ci = 0; ci < cases.size(); ++ci)
      for (size_t mi = 0; mi < members.size(); ++mi) {
        std::vector<RobustnessCase>& dst = rep.targets[members[mi]].robustness.cases;
        dst.insert(dst.end(), results[ci][mi].begin(), results[ci][mi].end());
      }
  }
  for (TargetReport& t : rep.targets) {
    RobustnessReport& r = t.robustness;
    if (r.cases.empty()) continue;
    r.run = true;
    r.hits = 0;
    r.worst_miss = 0;
    r.failed = 0;
    r.min_lesion_margin = std::numeric_limits<double>::infinity();
    r.max_contact_force = 0;
    for (const RobustnessCase& c : r.cases) {
      if (!c.ok) {
        ++r.failed;
        continue;
      }
      r.hits += c.hit ? 1 : 0;
      r.worst_miss = std::max(r.worst_miss, c.miss_distance);
      r.min_lesion_margin = std::min(r.min_lesion_margin, c.lesion_margin);
      r.max_contact_force = std::max(r.max_contact_force, c.max_contact_force);
    }
    if (!std::isfinite(r.min_lesion_margin)) r.min_lesion_margin = 0;  // (every case failed)
  }
}

}  // namespace hyplan::detail
