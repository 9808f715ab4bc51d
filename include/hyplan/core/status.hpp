#pragma once
/// @file status.hpp
/// Numerical trouble is a status with its cause, not an exception (MuJoCo's habit).

#include <string>

namespace hyplan {

/// Outcome of a factorization or an iterative solve.
enum class NumericStatus {
  ok,                ///< solved to the requested tolerance
  not_spd,           ///< the matrix is not symmetric positive definite (Cholesky failed)
  not_finite,        ///< a NaN or Inf appeared in the input or the result
  max_iterations,    ///< the iteration cap was reached before convergence
  diverged,          ///< the iterates grew without bound
  invalid_input,     ///< inconsistent sizes or arguments
  infeasible,        ///< the constraints admit no solution (QPCC: force cap, joint steps, contacts)
};

const char* to_string(NumericStatus s);

/// A status together with a human-readable cause ("column 17 of 528 has a non-positive pivot").
struct StatusReport {
  NumericStatus status = NumericStatus::ok;
  std::string cause;
  bool ok() const { return status == NumericStatus::ok; }
};

}  // namespace hyplan
