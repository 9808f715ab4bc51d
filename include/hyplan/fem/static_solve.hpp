#pragma once
/// @file static_solve.hpp
/// Static equilibrium of one FEM body with Dirichlet conditions and nodal loads: the linear
/// small-displacement solve, and Newton on the co-rotational forces (CHOLMOD on K⁺_ff).

#include <vector>

#include "hyplan/core/status.hpp"
#include "hyplan/core/types.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/fem/material.hpp"

namespace hyplan {

/// One prescribed component: node index, dof (0/1/2 = x/y/z), value (displacement [m] or
/// force [N]).
struct DofValue {
  int node = 0;
  int dof = 0;
  double value = 0.0;
};

struct StaticProblem {
  HexMesh mesh;
  Material material;
  bool nlgeom = false;              ///< geometrically nonlinear (co-rotational) with dead loads
  std::vector<DofValue> dirichlet;  ///< prescribed displacements
  std::vector<DofValue> loads;      ///< nodal forces (summed if repeated)
  Vec3 gravity = Vec3::Zero();      ///< body acceleration [m/s²] (uses material.density)
};

/// Throws InputError for out-of-range nodes/dofs, non-finite values, a component prescribed
/// twice with different values, or no Dirichlet condition at all (singular).
void validate_static_problem(const StaticProblem& p, const std::string& what = "problem");

struct StaticOptions {
  RotationMethod rotation = RotationMethod::polar;
  int load_steps = 20;        ///< equal load/displacement increments (co-rotational)
  int max_iterations = 200;   ///< per increment
  double tolerance = 1e-10;   ///< on ‖r_free‖ relative to the load scale
};

struct StaticResult {
  StatusReport status;
  MatX3 displacements;  ///< #N×3 [m]
  VecX reactions;       ///< 3N: forces at the Dirichlet dofs (zero elsewhere) [N]
  int iterations = 0;   ///< total linear solves
  double residual = 0;  ///< final ‖r_free‖ [N]
};

/// Linear small-displacement solve K u = f (rest stiffness).
StaticResult solve_linear_static(const StaticProblem& p);
/// Co-rotational static solve: incremental loading, Newton iterations with the symmetric tangent.
StaticResult solve_corotational_static(const StaticProblem& p, const StaticOptions& o = {});
/// Linear or co-rotational by p.nlgeom.
StaticResult solve_static(const StaticProblem& p, const StaticOptions& o = {});

}  // namespace hyplan
