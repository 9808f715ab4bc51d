// Mesh-level checks: the patch test on a distorted mesh, stiffness assembly against finite
// differences of the assembled force, and the backward-Euler stepper against physical laws.
#include <gtest/gtest.h>

#include <random>

#include "hyplan/core/se3.hpp"
#include "hyplan/fem/dynamics.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/static_solve.hpp"

using namespace hyplan;

namespace {
HexMesh distorted_box(std::mt19937& g, int n) {
  HexMesh m = make_box_mesh(Vec3(0, 0, 0), Vec3(0.03, 0.02, 0.02), n, n, n);
  std::uniform_real_distribution<double> u(-0.2, 0.2);
  const double hx = 0.03 / n, hy = 0.02 / n, hz = 0.02 / n;
  for (int i = 0; i < m.num_nodes(); ++i) {
    const Vec3 X = m.nodes.row(i);
    const bool boundary = X.x() < 1e-12 || X.y() < 1e-12 || X.z() < 1e-12 ||
                          X.x() > 0.03 - 1e-12 || X.y() > 0.02 - 1e-12 || X.z() > 0.02 - 1e-12;
    if (!boundary) m.nodes.row(i) += Vec3(u(g) * hx, u(g) * hy, u(g) * hz).transpose();
  }
  return m;
}

VecX flat(const MatX3& x) {
  VecX v(3 * x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) v.segment<3>(3 * i) = x.row(i).transpose();
  return v;
}
}  // namespace

TEST(PatchTest, LinearFieldReproducedExactlyOnDistortedMesh) {
  std::mt19937 g(21);
  StaticProblem p;
  p.mesh = distorted_box(g, 4);
  p.material = Material{5e3, 0.3, 0};
  Mat3 G;
  G << 2e-2, -1e-2, 3e-3, 4e-3, -1e-2, 2e-3, -5e-3, 1e-2, 8e-3;
  const Vec3 c(1e-3, -2e-3, 5e-4);
  auto field = [&](int i) { return Vec3(G * p.mesh.nodes.row(i).transpose() + c); };
  for (const char* face : {"x_min", "x_max", "y_min", "y_max", "z_min", "z_max"})
    for (int n : p.mesh.node_set(face))
      for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, field(n)(d)});
  const StaticResult r = solve_linear_static(p);
  ASSERT_TRUE(r.status.ok());
  double err = 0;
  for (int i = 0; i < p.mesh.num_nodes(); ++i)
    err = std::max(err, (r.displacements.row(i).transpose() - field(i)).norm());
  EXPECT_LE(err, 1e-12 * G.norm() * 0.03);
  // and the co-rotational solve reproduces it too (small strain, no rotation: same answer to
  // the order of the strain squared)
  p.nlgeom = true;
  const StaticResult rc = solve_corotational_static(p);
  ASSERT_TRUE(rc.status.ok()) << rc.status.cause;
  EXPECT_LE((rc.displacements - r.displacements).cwiseAbs().maxCoeff(), 1e-3 * r.displacements.cwiseAbs().maxCoeff());
}

TEST(Assembly, AssembledTangentMatchesFdOfAssembledForceAtRotatedStates) {
  // at a rigidly rotated + slightly strained state the assembled R K Rᵀ is the tangent up to
  // the dropped ∂R term, which is first order in the strain
  std::mt19937 g(22);
  const FemModel m = build_fem_model(make_cylinder_mesh({0.03, 0.06, 4, 9}), Material{0.8e6, 0.45, 1100});
  const HexAssembler as(m.mesh.hexes, all_dofs(m.num_nodes()), m.num_dofs());
  std::uniform_real_distribution<double> u(-1, 1);
  const Mat3 R = so3_exp(Vec3(0.7, -1.2, 0.4));
  for (double strain : {1e-4, 1e-3}) {
    MatX3 x = m.mesh.nodes;
    for (int i = 0; i < x.rows(); ++i)
      x.row(i) = (R * (m.mesh.nodes.row(i).transpose() + strain * 0.03 * Vec3(u(g), u(g), u(g)))).transpose();
    FemForces f0;
    compute_elastic_forces(m, x, f0);
    SpMat K = as.pattern();
    assemble_stiffness_mass(m, f0.R, as, 1.0, 0.0, K);
    const VecX dir = VecX::Random(m.num_dofs());
    const double h = 1e-8;
    MatX3 xp = x, xm = x;
    for (int i = 0; i < x.rows(); ++i) {
      xp.row(i) += h * dir.segment<3>(3 * i).transpose();
      xm.row(i) -= h * dir.segment<3>(3 * i).transpose();
    }
    FemForces fp, fm;
    compute_elastic_forces(m, xp, fp);
    compute_elastic_forces(m, xm, fm);
    const VecX fd = -(fp.f - fm.f) / (2 * h);
    const double rel = (K * dir - fd).norm() / fd.norm();
    EXPECT_LE(rel, 50 * strain) << "strain " << strain;
    // symmetric, as CHOLMOD needs
    EXPECT_LE((SpMat(K.transpose()) - K).norm(), 1e-12 * K.norm());
  }
}

TEST(Dynamics, DampedCantileverSettlesOnTheStaticSolution) {
  // physical law: the damped motion under gravity comes to rest at static equilibrium
  StaticProblem p;
  p.mesh = make_cylinder_mesh();
  for (int i = 0; i < p.mesh.num_nodes(); ++i) {  // horizontal axis along x
    const Vec3 X = p.mesh.nodes.row(i);
    p.mesh.nodes.row(i) = Vec3(X.z(), X.y(), -X.x());
  }
  p.material = Material{0.08e6, 0.45, 1100};
  p.nlgeom = true;
  p.gravity = Vec3(0, 0, -9.81);
  const auto& fixed = p.mesh.node_set("first_layer");
  for (int n : fixed)
    for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, 0.0});
  const StaticResult st = solve_corotational_static(p);
  ASSERT_TRUE(st.status.ok()) << st.status.cause;
  FemOptions opt;
  opt.damping = {20.0, 0.0};
  const FemModel m = build_fem_model(p.mesh, p.material, opt);
  FemStepper stepper(m, fixed);
  FemState s = rest_state(m);
  const VecX fg = gravity_forces(m, p.gravity);
  for (int k = 0; k < 600; ++k) ASSERT_TRUE(stepper.step(s, 0.01, fg).ok());
  const MatX3 u = s.x - m.mesh.nodes;
  const double err = (u - st.displacements).cwiseAbs().maxCoeff();
  std::printf("  settled sag %.4e m vs static %.4e m (diff %.2e)\n",
              u.col(2).minCoeff(), st.displacements.col(2).minCoeff(), err);
  EXPECT_LE(err, 1e-4 * st.displacements.cwiseAbs().maxCoeff());
  EXPECT_LE(s.v.cwiseAbs().maxCoeff(), 1e-6);
}

TEST(Dynamics, UndampedBackwardEulerDissipatesLinearlyInH) {
  // backward Euler loses energy at O(h): halving h halves the loss over a fixed time T
  const HexMesh mesh = make_cylinder_mesh({0.03, 0.06, 5, 9});
  const FemModel m = build_fem_model(mesh, Material{0.8e6, 0.45, 1100});
  const auto& fixed = mesh.node_set("first_layer");
  StaticProblem p;
  p.mesh = mesh;
  p.material = m.material;
  for (int n : fixed)
    for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, 0.0});
  for (int n : mesh.node_set("last_layer")) p.loads.push_back({n, 0, 0.05});
  const StaticResult released = solve_linear_static(p);
  auto loss = [&](double h) {
    FemStepper st(m, fixed);
    FemState s = rest_state(m);
    // released from the static deflection under a side load: a smooth, low-frequency shape
    s.x = m.mesh.nodes + released.displacements;
    const VecX zero = VecX::Zero(m.num_dofs());
    const double E0 = kinetic_energy(m, flat(s.v)) + elastic_energy(m, s.x);
    double prev = E0;
    bool monotone = true;
    const int steps = static_cast<int>(std::lround(5e-4 / h));
    for (int k = 0; k < steps; ++k) {
      EXPECT_TRUE(st.step(s, h, zero).ok());
      const double E = kinetic_energy(m, flat(s.v)) + elastic_energy(m, s.x);
      monotone = monotone && E <= prev * (1 + 1e-9);
      prev = E;
    }
    EXPECT_TRUE(monotone) << "energy increased for h = " << h;
    return (E0 - prev) / E0;
  };
    // asymptotic regime needs ω_max² h T << 1 for the stiffest element mode (ω_max ~ 3.5e3 rad/s)
  const double l1 = loss(1e-5), l2 = loss(5e-6), l3 = loss(2.5e-6);
  std::printf("  relative energy loss over 0.5 ms: h=1e-5 %.4e, 5e-6 %.4e, 2.5e-6 %.4e\n", l1, l2, l3);
  EXPECT_GT(l1, 0);
  EXPECT_NEAR(l1 / l2, 2.0, 0.3);
  EXPECT_NEAR(l2 / l3, 2.0, 0.3);
}

TEST(Dynamics, RayleighDampedEnergyDecreasesMonotonically) {
  const HexMesh mesh = make_cylinder_mesh({0.03, 0.06, 5, 9});
  FemOptions opt;
  opt.damping = {0.1, 0.01};
  opt.lumped_mass = true;
  const FemModel m = build_fem_model(mesh, Material{0.8e6, 0.45, 1100}, opt);
  FemStepper st(m, mesh.node_set("first_layer"));
  FemState s = rest_state(m);
  for (int i = 0; i < m.num_nodes(); ++i) s.v(i, 1) = 0.1 * mesh.nodes(i, 2) / 0.06;
  for (int n : mesh.node_set("first_layer")) s.v.row(n).setZero();
  double prev = kinetic_energy(m, flat(s.v)) + elastic_energy(m, s.x);
  const double E_start = prev;
  const VecX zero = VecX::Zero(m.num_dofs());
  for (int k = 0; k < 200; ++k) {
    ASSERT_TRUE(st.step(s, 0.01, zero).ok());
    const double E = kinetic_energy(m, flat(s.v)) + elastic_energy(m, s.x);
    // monotone down to the round-off floor: node positions carry ~1e-18 m of rounding, i.e.
    // strains ~1e-16 and energies ~1e-31 J against E_start ~2e-4 J (reached after ~40 steps)
    EXPECT_LE(E, prev * (1 + 1e-9) + 1e-20 * E_start) << "step " << k;
    prev = E;
  }
  EXPECT_LT(prev, 1e-12 * E_start);  // and it does decay
}
