#include "hyplan/planning/simulate.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hyplan/core/check.hpp"

namespace hyplan {

SimulationReport run_simulation(const PlanModel& m, const std::vector<VecX>& targets, double h,
                                const PlanOptions& o) {
  SimulationReport rep;
  CoupledState s = initial_coupled_state(m.sys);
  FrameWorkspace ws = make_frame_workspace(m.sys);
  FrameSettings fs;
  fs.h = h;
  for (size_t f = 0; f < targets.size(); ++f) {
    if (o.interrupt && o.interrupt->load()) {
      rep.complete = false;
      break;
    }
    fs.q_target = targets[f];
    const FrameReport fr = step_frame(m.sys, s, fs, EffectorTask{}, ws);
    if (!fr.status.ok()) {
      rep.status = fr.status;
      rep.status.cause = "frame " + std::to_string(f) + ": " + fr.status.cause;
      break;
    }
    SimulationFrameReport r;
    r.frame = static_cast<int>(f);
    r.contacts = fr.num_contacts;
    r.contact_force_sum = fr.contact_force_sum;
    r.min_gap = fr.min_gap;
    r.solver_status = fr.solver_status;
    r.solver_residual = fr.gs_residual;
    r.joints = s.arm.q_r;
    rep.frames.push_back(r);
    if (o.observer) o.observer("simulation", static_cast<int>(f), m, s, fr);
  }
  return rep;
}

std::string simulation_to_json(const SimulationReport& r, const std::string& scene_path) {
  nlohmann::json j;
  j["format"] = 1;
  j["scene"] = scene_path;
  j["complete"] = r.complete;
  j["status"] = to_string(r.status.status);
  if (!r.status.ok()) j["cause"] = r.status.cause;
  nlohmann::json frames = nlohmann::json::array();
  double max_force = 0;
  for (const SimulationFrameReport& f : r.frames) {
    nlohmann::json q = nlohmann::json::array();
    for (Eigen::Index i = 0; i < f.joints.size(); ++i) q.push_back(f.joints(i));
    frames.push_back({{"frame", f.frame},
                      {"contacts", f.contacts},
                      {"contact_force_sum_N", f.contact_force_sum},
                      {"min_gap_m", f.min_gap},
                      {"solver_status", f.solver_status},
                      {"solver_residual", f.solver_residual},
                      {"joints_rad", q}});
    max_force = std::max(max_force, f.contact_force_sum);
  }
  j["frames"] = frames;
  j["max_contact_force_sum_N"] = max_force;
  return j.dump(2) + "\n";
}

}  // namespace hyplan
