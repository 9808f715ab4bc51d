#include "hyplan/core/status.hpp"

namespace hyplan {

const char* to_string(NumericStatus s) {
  switch (s) {
    case NumericStatus::ok: return "ok";
    case NumericStatus::not_spd: return "not_spd";
    case NumericStatus::not_finite: return "not_finite";
    case NumericStatus::max_iterations: return "max_iterations";
    case NumericStatus::diverged: return "diverged";
    case NumericStatus::invalid_input: return "invalid_input";
    case NumericStatus::infeasible: return "infeasible";
  }
  return "unknown";
}

}  // namespace hyplan
