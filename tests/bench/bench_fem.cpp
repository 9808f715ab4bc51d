// Force + stiffness assembly of the paper's 176-node cylinder (90 hexahedra), and the CHOLMOD
// refactorization + solve of the backward-Euler matrix, at a bent state.
#include <benchmark/benchmark.h>

#include "hyplan/core/se3.hpp"
#include "hyplan/fem/assembler.hpp"
#include "hyplan/fem/dynamics.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"

using namespace hyplan;

namespace {
struct Fixture {
  FemModel m;
  MatX3 x;
  HexAssembler as;
  Fixture(RotationMethod rot) {
    FemOptions o;
    o.rotation = rot;
    m = build_fem_model(make_cylinder_mesh(), Material{0.8e6, 0.45, 1100}, o);
    x = m.mesh.nodes;
    for (int i = 0; i < x.rows(); ++i) {  // bend about y, proportional to height
      const double z = x(i, 2);
      x.row(i) = (so3_exp(Vec3(0, 3.0 * z, 0)) * x.row(i).transpose()).transpose();
    }
    as = HexAssembler(m.mesh.hexes, all_dofs(m.num_nodes()), m.num_dofs());
  }
};

void BM_CylinderForceAndStiffness(benchmark::State& st) {
  Fixture f(st.range(0) == 0 ? RotationMethod::polar : RotationMethod::large);
  FemForces forces;
  SpMat K = f.as.pattern();
  for (auto _ : st) {
    compute_elastic_forces(f.m, f.x, forces);
    HexAssembler::set_zero(K);
    assemble_stiffness_mass(f.m, forces.R, f.as, 1.0, 0.0, K);
    benchmark::DoNotOptimize(K.valuePtr());
  }
  st.SetLabel(st.range(0) == 0 ? "polar, 176 nodes" : "large, 176 nodes");
}
BENCHMARK(BM_CylinderForceAndStiffness)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond);

void BM_CylinderFactorSolve(benchmark::State& st) {
  Fixture f(RotationMethod::polar);
  FemForces forces;
  compute_elastic_forces(f.m, f.x, forces);
  SpMat A = mass_matrix(f.m, f.as);
  assemble_stiffness_mass(f.m, forces.R, f.as, 1e-4, 0.0, A);
  CholmodSolver chol;
  chol.analyze(A);
  VecX b = VecX::Ones(A.rows()), x(A.rows());
  for (auto _ : st) {
    benchmark::DoNotOptimize(chol.factorize(A));
    chol.solve(b, x);
    benchmark::DoNotOptimize(x.data());
  }
  st.SetLabel("528x528, CHOLMOD refactor + solve");
}
BENCHMARK(BM_CylinderFactorSolve)->Unit(benchmark::kMicrosecond);

void BM_CylinderBackwardEulerStep(benchmark::State& st) {
  const FemModel m = build_fem_model(make_cylinder_mesh(), Material{0.8e6, 0.45, 1100});
  FemStepper stepper(m, m.mesh.node_set("first_layer"));
  FemState s = rest_state(m);
  const VecX g = gravity_forces(m, Vec3(0, 0, -9.81));
  for (auto _ : st) benchmark::DoNotOptimize(stepper.step(s, 0.01, g));
  st.SetLabel("160 free nodes");
}
BENCHMARK(BM_CylinderBackwardEulerStep)->Unit(benchmark::kMicrosecond);
}  // namespace
