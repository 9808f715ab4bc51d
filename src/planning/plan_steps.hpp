#pragma once
// Pieces of the biopsy plan shared by its source files (biopsy_plan.cpp, bed_search.cpp,
// robustness.cpp); not part of the public API.

#include <chrono>
#include <string>

#include "hyplan/planning/biopsy_plan.hpp"

namespace hyplan::detail {

using Clock = std::chrono::steady_clock;

inline bool interrupted(const PlanOptions& o) { return o.interrupt && o.interrupt->load(); }

inline double elapsed_ms(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

/// A waypoint or target pose given in P, in W at bed height `bed`.
SE3 patient_to_world(double bed, const SE3& X_P);

/// Insertion, alignment and shot of one target on a fresh model at bed height `bed` (nominal +
/// offset); the target's status and figures filled (bed_search and robustness left empty).
TargetReport plan_target_at(const PlanModelFactory& factory, const PlanSettings& s, int target,
                            double bed, const PlanOptions& o);

/// Copies the target's own fields (name, centre, radius, image frame) from the model.
void set_target_identity(const PlanTarget& t, TargetReport& r);

/// The bed-height search for a target not reached at the nominal height (`at_nominal`, its
/// report there): returns the report at the chosen height (or `at_nominal`'s with status
/// unreachable), with every evaluation in bed_search.
TargetReport search_bed_height(const PlanModelFactory& factory, const PlanSettings& s, int target,
                               const TargetReport& at_nominal, const PlanOptions& o);

/// The robustness certificate of every reached target of `rep` (RobustnessSettings).
void certify_plan(const PlanModelFactory& factory, const PlanSettings& s, PlanReport& rep,
                  const PlanOptions& o);

}  // namespace hyplan::detail
