#include "hyplan/fem/dynamics.hpp"

#include <algorithm>

#include "hyplan/core/check.hpp"

namespace hyplan {

FemState rest_state(const FemModel& m) {
  FemState s;
  s.x = m.mesh.nodes;
  s.v = MatX3::Zero(m.num_nodes(), 3);
  return s;
}

namespace {
std::vector<int> fixed_dofs(const FemModel& m, const std::vector<int>& nodes) {
  std::vector<int> d;
  for (int n : nodes) {
    HYPLAN_THROW_UNLESS(n >= 0 && n < m.num_nodes(), "fixed node " << n << ": expected an index in [0, "
                                                                   << m.num_nodes() << ")");
    for (int c = 0; c < 3; ++c) d.push_back(3 * n + c);
  }
  std::sort(d.begin(), d.end());
  d.erase(std::unique(d.begin(), d.end()), d.end());
  return d;
}
}  // namespace

FemStepper::FemStepper(const FemModel& m, const std::vector<int>& fixed_nodes) : m_(m) {
  int nfree = 0;
  const auto map = dof_map_excluding(m.num_nodes(), fixed_dofs(m, fixed_nodes), &nfree);
  assembler_ = HexAssembler(m.mesh.hexes, map, nfree);
  M_ = mass_matrix(m, assembler_);
  K_ = assembler_.pattern();
  A_ = assembler_.pattern();
  if (nfree > 0) chol_.analyze(A_);
  b_.resize(nfree);
  dv_.resize(nfree);
  vf_.resize(nfree);
  tmp_.resize(nfree);
}

StatusReport FemStepper::step(FemState& s, double h, const VecX& f_ext) {
  HYPLAN_THROW_UNLESS(h > 0 && std::isfinite(h), "time step: expected a finite h > 0 s, got " << h);
  HYPLAN_THROW_UNLESS(f_ext.size() == m_.num_dofs(), "external forces: expected "
                                                         << m_.num_dofs() << " entries, got "
                                                         << f_ext.size());
  const auto& map = assembler_.dof_map();
  const int n3 = m_.num_dofs();
  if (assembler_.num_rows() == 0) return {};
  const double alpha = m_.options.damping.mass, beta = m_.options.damping.stiffness;
  // linearization at the current state
  compute_elastic_forces(m_, s.x, forces_);
  HexAssembler::set_zero(K_);
  assemble_stiffness_mass(m_, forces_.R, assembler_, 1.0, 0.0, K_);
  const int nnz = static_cast<int>(A_.nonZeros());
  for (int k = 0; k < nnz; ++k)
    A_.valuePtr()[k] = (1 + h * alpha) * M_.valuePtr()[k] + (h * beta + h * h) * K_.valuePtr()[k];
  // right-hand side b = h (f + f_ext − α M v − β K v) − h² K v
  for (int g = 0; g < n3; ++g)
    if (map[g] >= 0) {
      vf_(map[g]) = s.v(g / 3, g % 3);
      b_(map[g]) = h * (forces_.f(g) + f_ext(g));
    }
  tmp_.noalias() = M_ * vf_;
  b_ -= h * alpha * tmp_;
  tmp_.noalias() = K_ * vf_;
  b_ -= (h * beta + h * h) * tmp_;
  StatusReport st = chol_.factorize(A_);
  if (!st.ok()) {
    st.cause = "backward Euler matrix: " + st.cause;
    return st;
  }
  chol_.solve(b_, dv_);
  if (!dv_.allFinite()) return {NumericStatus::not_finite, "velocity update is not finite"};
  for (int g = 0; g < n3; ++g) {
    const int r = map[g];
    if (r < 0) {
      s.v(g / 3, g % 3) = 0.0;
      continue;
    }
    s.v(g / 3, g % 3) += dv_(r);
    s.x(g / 3, g % 3) += h * s.v(g / 3, g % 3);
  }
  return {};
}

}  // namespace hyplan
