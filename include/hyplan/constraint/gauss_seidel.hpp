#pragma once
/// @file gauss_seidel.hpp
/// Projected Gauss-Seidel for the mixed complementarity problem of paper eq. 11 (DESIGN §3 step 6,
/// direct mode): find λ with δ = δ⁰ + W λ and, row by row,
///   equality  row (actuators): δ_i = 0, λ_i free;
///   Signorini row (contacts):  0 ≤ λ_i ⊥ δ_i ≥ 0.
/// A plain LCP (w = M z + q) is the all-Signorini case with W = M, δ⁰ = q.
///
/// Convergence is measured with the reference test of shared/reference/README.md (lcp/): with
/// s = max(1, max|δ⁰|),  residual = max( max(−λ_i,0)/s, max(−δ_i,0)/s  [Signorini rows],
/// |δ_i|/s [equality rows],  max|λ_i δ_i| / (s·max(1, max λ)) ), and `converged` is reported
/// only when residual ≤ tolerance, re-measured on the returned point.

#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::constraint {

enum class RowType : unsigned char { equality, signorini };

enum class GsStatus {
  converged,       ///< residual ≤ tolerance at the returned λ
  max_iterations,  ///< sweep cap reached
  diverged,        ///< λ grew without bound or became non-finite
  infeasible,      ///< a row certifies that no solution exists (see cause)
  zero_diagonal,   ///< some W_ii ≤ 0: Gauss-Seidel cannot update that row (see cause)
};
const char* to_string(GsStatus s);

struct GsSettings {
  double tolerance = 1e-10;        ///< on the scaled residual above
  int max_iterations = 100000;     ///< sweeps
  double divergence_limit = 1e30;  ///< ‖λ‖∞ beyond this (times the data scale) is divergence
};

struct GsResult {
  GsStatus status = GsStatus::max_iterations;
  int iterations = 0;   ///< sweeps done
  VecX lambda;          ///< λ
  VecX delta;           ///< δ = δ⁰ + W λ
  double residual = 0;  ///< scaled residual (see file comment)
  std::string cause;
};

/// Scaled residual of λ (see file comment). Sizes must agree.
double mcp_residual(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types,
                    ConstRef<VecX> lambda);

/// Projected Gauss-Seidel on dense W (#rows × #rows). `lambda0` (empty: zeros) is the warm start.
/// Throws InputError on size mismatch or non-finite data.
GsResult solve_gauss_seidel(ConstRef<MatX> W, ConstRef<VecX> delta0,
                            const std::vector<RowType>& types, const GsSettings& settings = {},
                            const VecX& lambda0 = VecX());
/// The same into `result` (a result reused for one size is overwritten without allocating).
void solve_gauss_seidel(ConstRef<MatX> W, ConstRef<VecX> delta0, const std::vector<RowType>& types,
                        const GsSettings& settings, const VecX& lambda0, GsResult& result);

}  // namespace hyplan::constraint
