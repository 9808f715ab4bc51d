#pragma once
/// @file simulate.hpp
/// The direct simulation (paper §III-B): the joints follow a prescribed trajectory, one row per
/// frame, with frictionless contact between the probe and the rectum (projected Gauss-Seidel on
/// the MCP of eq. 11), full backward-Euler dynamics (not quasi-static).

#include <string>
#include <vector>

#include "hyplan/planning/biopsy_plan.hpp"

namespace hyplan {

struct SimulationFrameReport {
  int frame = 0;
  int contacts = 0;
  double contact_force_sum = 0;  ///< [N]
  double min_gap = 0;            ///< [m]
  std::string solver_status;
  double solver_residual = 0;
  VecX joints;                   ///< joint coordinates after the frame
};

struct SimulationReport {
  bool complete = true;
  StatusReport status;
  std::vector<SimulationFrameReport> frames;
};

/// Runs one frame per row of `joint_targets` (each of the chain's size) [rad, m]. Stops at the
/// first numerical failure (status says why) or when interrupted.
SimulationReport run_simulation(const PlanModel& m, const std::vector<VecX>& joint_targets, double h,
                                const PlanOptions& options = {});

/// Reads a joint trajectory: CSV (one row per frame, k numbers; a first line with non-numeric
/// cells is a header; an optional first column named t/time is ignored) or JSON
/// ({"joints": [[...], ...]} or a bare list of rows). InputError names the file, line and column.
std::vector<VecX> read_joint_trajectory(const std::string& path, int num_joints);

std::string simulation_to_json(const SimulationReport& r, const std::string& scene_path);

}  // namespace hyplan
