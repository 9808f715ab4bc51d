#include "hyplan/planning/plan_report.hpp"

#include <algorithm>
#include <nlohmann/json.hpp>

#include "hyplan/version.hpp"

namespace hyplan {

const char* to_string(StepStatus s) {
  switch (s) {
    case StepStatus::converged: return "converged";
    case StepStatus::stalled: return "stalled";
    case StepStatus::cycle: return "cycle";
    case StepStatus::frame_cap: return "frame_cap";
    case StepStatus::withdrawn: return "withdrawn";
    case StepStatus::infeasible: return "infeasible";
    case StepStatus::failed: return "failed";
    case StepStatus::interrupted: return "interrupted";
    case StepStatus::not_run: return "not_run";
  }
  return "unknown";
}

const char* to_string(TargetStatus s) {
  switch (s) {
    case TargetStatus::reached: return "reached";
    case TargetStatus::hit_not_converged: return "hit_not_converged";
    case TargetStatus::missed: return "missed";
    case TargetStatus::withdrawn: return "withdrawn";
    case TargetStatus::unreachable: return "unreachable";
    case TargetStatus::insertion_failed: return "insertion_failed";
    case TargetStatus::failed: return "failed";
    case TargetStatus::interrupted: return "interrupted";
  }
  return "unknown";
}

int exit_code(TargetStatus s) {
  switch (s) {
    case TargetStatus::reached: return 0;
    case TargetStatus::failed: return 3;
    case TargetStatus::interrupted: return 130;
    default: return 1;  // a plan outcome short of reached
  }
}

int worse_exit_code(int a, int b) {
  auto rank = [](int c) { return c == 130 ? 4 : c == 3 ? 3 : c == 2 ? 2 : c == 1 ? 1 : 0; };
  return rank(b) > rank(a) ? b : a;
}

void summarize(PlanReport& r) {
  r.counts.clear();
  for (const TargetStatus s :
       {TargetStatus::reached, TargetStatus::hit_not_converged, TargetStatus::missed, TargetStatus::withdrawn,
        TargetStatus::unreachable, TargetStatus::insertion_failed, TargetStatus::failed, TargetStatus::interrupted})
    r.counts[to_string(s)] = 0;
  int code = r.status == "interrupted" ? 130 : 0;
  for (const TargetReport& t : r.targets) {
    r.counts[to_string(t.status)] += 1;
    code = worse_exit_code(code, exit_code(t.status));
  }
  r.exit_code = code;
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
  j["status"] = to_string(s.status);
  if (!s.cause.empty()) j["cause"] = s.cause;
  j["frames"] = s.frames;
  j["rejected_frames"] = s.rejected_frames;
  j["restoration_frames"] = s.restoration_frames;
  j["final_error_m"] = s.final_error;
  j["final_angle_error_rad"] = s.final_angle_error;
  j["final_contact_force_N"] = s.final_contact_force;
  j["max_contact_force_sum_N"] = s.max_contact_force_sum;
  j["max_contacts"] = s.max_contacts;
  j["mean_constraints"] = s.mean_constraints;
  j["max_withdrawal_m"] = s.max_withdrawal;
  j["qp_iterations"] = s.qp_iterations;
  j["pivots"] = s.pivots;
  j["tissue_factorizations"] = s.tissue_factorizations;
  j["solver_statuses"] = s.solver_statuses;
  j["relaxed_frames"] = s.relaxed_frames;
  j["max_penetration_m"] = s.max_penetration;
  j["deep_frames"] = s.deep_frames;
  j["rest"] = {{"joint_step_rad", s.rest_joint_step},
               {"tip_step_m", s.rest_tip_step},
               {"target_step_m", s.rest_target_step}};
  return j;
}

json needle_json(const NeedleReport& n) {
  return {{"hit", n.hit},
          {"miss_distance_m", n.miss_distance},
          {"depth_m", n.depth},
          {"origin_W_m", vec3(n.origin_W)},
          {"direction_W", vec3(n.direction_W)},
          {"entry_point_P_m", n.entry_P ? vec3(*n.entry_P) : json(nullptr)}};
}

json robustness_json(const RobustnessReport& r) {
  json j;
  j["run"] = r.run;
  if (!r.cause.empty()) j["cause"] = r.cause;
  json cs = json::array();
  for (const RobustnessCase& c : r.cases) {
    json o{{"name", c.name},
           {"kind", c.kind},
           {"ok", c.ok},
           {"settled", c.settled},
           {"hit", c.hit},
           {"miss_distance_m", c.miss_distance},
           {"lesion_margin_m", c.lesion_margin},
           {"depth_m", c.depth},
           {"contact_force_N", c.contact_force},
           {"max_contact_force_N", c.max_contact_force}};
    if (!c.cause.empty()) o["cause"] = c.cause;
    cs.push_back(o);
  }
  j["cases"] = cs;
  j["tried"] = r.cases.size();
  j["hits"] = r.hits;
  j["failed"] = r.failed;
  j["worst_miss_m"] = r.worst_miss;
  j["min_lesion_margin_m"] = r.min_lesion_margin;
  j["max_contact_force_N"] = r.max_contact_force;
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
  j["format"] = 2;
  j["hyplan_version"] = kVersion;
  j["scene"] = scene_path;
  j["complete"] = r.complete;
  j["status"] = r.status;
  if (!r.cause.empty()) j["cause"] = r.cause;
  j["exit_code"] = r.exit_code;
  j["force_limit_N"] = r.force_limit;
  j["nominal_bed_height_m"] = r.nominal_bed_height;
  j["insertion"] = step_json(r.insertion);
  json targets = json::array();
  double mean_constraints = r.insertion.mean_constraints * r.insertion.frames;
  int total_frames = r.insertion.frames;
  for (const TargetReport& t : r.targets) {
    json o;
    o["name"] = t.name;
    o["status"] = to_string(t.status);
    if (!t.cause.empty()) o["cause"] = t.cause;
    o["center_P_m"] = vec3(t.center_P);
    o["center_image"] = vec3(t.center_image);
    o["image_frame"] = t.image_frame;
    o["radius_m"] = t.radius;
    o["bed_height_m"] = t.bed_height;
    o["alignment_error_m"] = t.alignment_error;
    o["joint_angles_rad"] = vec(t.joint_angles);
    o["needle"] = needle_json(t.needle);
    o["contact_force_N"] = t.alignment.final_contact_force;
    o["max_contact_force_sum_N"] = t.max_contact_force_sum;
    o["margins"] = {{"force_N", t.force_margin}, {"lesion_m", t.lesion_margin}};
    o["steps"] = {{"insertion", step_json(t.insertion)}, {"alignment", step_json(t.alignment)}};
    json bs = json::array();
    for (const BedEvaluation& e : t.bed_search) {
      json ej{{"bed_height_m", e.bed_height},
              {"objective", e.objective},
              {"status", to_string(e.status)},
              {"alignment_error_m", e.alignment_error},
              {"miss_distance_m", e.miss_distance},
              {"force_margin_N", e.force_margin},
              {"lesion_margin_m", e.lesion_margin}};
      if (!e.cause.empty()) ej["cause"] = e.cause;
      bs.push_back(ej);
    }
    o["bed_search"] = bs;
    o["robustness"] = robustness_json(t.robustness);
    targets.push_back(o);
    total_frames += t.alignment.frames;
    mean_constraints += t.alignment.mean_constraints * t.alignment.frames;
  }
  j["targets"] = targets;
  j["totals"] = {{"targets", r.targets.size()},
                 {"by_status", r.counts},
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
