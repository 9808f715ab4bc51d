#pragma once
/// @file qp_problem_io.hpp
/// Reader of the Maros-Meszaros JSON cases of shared/reference/qp (format in its README):
/// minimize ½xᵀPx + qᵀx + r s.t. l ≤ Ax ≤ u, sparse triplets, null = infinite.

#include <optional>
#include <string>

#include "hyplan/core/types.hpp"
#include "hyplan/qp/active_set_qp.hpp"

namespace hyplan::qp {

struct QpCase {
  std::string name;
  /// The problem in solver form: rows of A with exactly one nonzero (the identity block and any
  /// other single-variable row) become variable bounds lb ≤ x ≤ ub (unless a variable's bounds
  /// cross: its rows then stay general rows, and the solver reports `infeasible`); empty rows are
  /// dropped when 0 lies within their bounds (kept, and so reported infeasible, otherwise).
  QpProblem problem;
  double r = 0;  ///< constant term of the objective
  /// The original constraint data, to measure violations exactly as the file states them.
  SpMat A_file;
  VecX l_file, u_file;
  std::optional<double> f_opt;           ///< reference optimum (includes r)
  std::optional<bool> positive_definite; ///< "P_positive_definite"
  std::optional<VecX> x_ref;             ///< "cvxopt.x"
};

/// Reads NAME.json. Throws InputError naming the file and the field on any problem.
QpCase read_qp_case(const std::string& path);

/// max over rows of max(l − Ax, Ax − u, 0), optionally divided by max(1, |bound|).
double constraint_violation(const QpCase& c, ConstRef<VecX> x, bool scaled);

}  // namespace hyplan::qp
