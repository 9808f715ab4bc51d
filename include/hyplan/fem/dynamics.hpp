#pragma once
/// @file dynamics.hpp
/// Backward Euler with one linearization per step for a pure FEM body (paper eq. 7–9):
///   A Δv = b,  A = M − hD − h²K = (1 + hα) M + (hβ + h²) K⁺,
///   b = h (f(x) + f_ext − α M v − β K⁺ v) − h² K⁺ v,
///   v ← v + Δv,  x ← x + h v,
/// on the free dofs; fixed nodes keep their positions and zero velocity.

#include <vector>

#include "hyplan/core/status.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"

namespace hyplan {

struct FemState {
  MatX3 x;  ///< #N×3 positions [m]
  MatX3 v;  ///< #N×3 velocities [m/s]
};

/// Rest state (x = rest positions, v = 0).
FemState rest_state(const FemModel& m);

/// Preallocated buffers and the symbolic factorization for the step (pattern fixed).
class FemStepper {
 public:
  /// @param fixed_nodes nodes held at their current position (Dirichlet)
  FemStepper(const FemModel& m, const std::vector<int>& fixed_nodes);
  /// One step of size h [s] with external nodal forces f_ext (3N) [N].
  StatusReport step(FemState& s, double h, const VecX& f_ext);
  const std::vector<int>& dof_map() const { return assembler_.dof_map(); }

 private:
  const FemModel& m_;
  HexAssembler assembler_;
  SpMat A_, K_, M_;
  CholmodSolver chol_;
  FemForces forces_;
  VecX b_, dv_, vf_, tmp_;
};

}  // namespace hyplan
