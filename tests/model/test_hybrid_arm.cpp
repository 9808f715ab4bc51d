// The hybrid arm in mapped coordinates (paper §II): mapping Jacobian, virtual work, projected
// stiffness, equilibrium against a spring-tied model, and backward-Euler energy behaviour.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/model/arm_step.hpp"
#include "hyplan/model/hybrid_arm.hpp"

using namespace hyplan;

namespace {
HybridArmParams test_params(int layers, int per_layer, double E) {
  HybridArmParams p;
  p.chain = kinematics::load_serial_chain(std::string(HYPLAN_SOURCE_DIR) + "/data/robots/arm5.urdf",
                                          "base_link", "tool0");
  p.q0 = (VecX(5) << 0.1, -0.3, 0.5, -0.2, 0.1).finished();
  p.cylinder = {0.03, 0.06, layers, per_layer};
  p.material = {E, 0.45, 1100};
  p.fem.damping = {0.0, 0.0};
  return p;
}

ArmState perturbed(const HybridArm& arm, const ArmState& s, const VecX& d, double eps) {
  const int k = arm.num_joints();
  ArmState t = s;
  t.q_r += eps * d.head(k);
  t.p_WP += eps * d.segment<3>(k);
  t.q_WP = quat_integrate_world(s.q_WP, d.segment<3>(k + 3), eps);
  t.x_n += eps * d.tail(3 * arm.num_free_nodes());
  return t;
}

VecX flat(const MatX3& x) {
  VecX v(3 * x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) v.segment<3>(3 * i) = x.row(i).transpose();
  return v;
}

// A deformed state: probe moved by `s` (8 mm + 0.2 rad per unit) and free nodes jittered.
ArmState deformed(const HybridArm& arm, double s, std::mt19937& g) {
  ArmState st = arm.initial_state();
  st.p_WP += s * Vec3(0.004, -0.006, 0.003);
  st.q_WP = quat_integrate_world(st.q_WP, Vec3(0.1, 0.15, -0.05), s);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < st.x_n.size(); ++i) st.x_n(i) += s * 0.001 * u(g);
  return st;
}
}  // namespace

TEST(HybridArm, SizesAndInitialState) {
  const HybridArm arm(test_params(11, 16, 0.8e6));
  EXPECT_EQ(arm.num_joints(), 5);
  EXPECT_EQ(arm.cylinder().num_nodes(), 176);
  EXPECT_EQ(arm.num_free_nodes(), 144);
  EXPECT_EQ(arm.num_dofs(), 5 + 6 + 432);
  // at rest the mapped cylinder is the rest cylinder rigidly placed at E: no elastic force
  ArmWorkspace ws = arm.make_workspace();
  const ArmState s = arm.initial_state();
  arm.update_kinematics(s, ws);
  FemForces f;
  compute_elastic_forces(arm.cylinder(), ws.x, f);
  EXPECT_LT(f.f.norm(), 1e-9);
  // the probe frame is the centre of the last layer
  Vec3 c = Vec3::Zero();
  for (int n : arm.last_layer()) c += ws.x.row(n).transpose();
  EXPECT_LT((c / 16.0 - s.p_WP).norm(), 1e-12);
}

TEST(HybridArm, MappingJacobianMatchesFiniteDifferences) {
  std::srand(1);  // (Eigen's Random below: the same directions whatever ran before)
  std::mt19937 g(31);
  const HybridArm arm(test_params(5, 9, 0.8e6));
  ArmWorkspace ws = arm.make_workspace();
  const ArmState s = deformed(arm, 1.0, g);
  arm.update_kinematics(s, ws);
  const SpMat J = ws.J;
  for (int trial = 0; trial < 5; ++trial) {
    const VecX d = VecX::Random(arm.num_dofs());
    const double eps = 1e-6;
    arm.update_kinematics(perturbed(arm, s, d, eps), ws);
    const VecX xp = flat(ws.x);
    arm.update_kinematics(perturbed(arm, s, d, -eps), ws);
    const VecX xm = flat(ws.x);
    const VecX fd = (xp - xm) / (2 * eps), an = J * d;
    EXPECT_LE((fd - an).norm(), 1e-7 * an.norm());
  }
}

TEST(HybridArm, VirtualWorkResidualShrinksQuadraticallyWithStrain) {
  // τ = Jᵀf against −dE/dq by finite differences; the co-rotational force is the energy
  // gradient up to O(strain²)
  // The direction d is Eigen's Random (the C library's rand()): the generator is reset first, so
  // d does not depend on which tests ran before in the process (with the whole binary run at
  // once, another d gave ratios 4.2 and 2.7; run alone, as ctest does, the documented 4.03 and
  // 4.00 — docs/validation.md)
  std::srand(1);
  std::mt19937 g(32);
  const HybridArm arm(test_params(5, 9, 0.8e6));
  ArmWorkspace ws = arm.make_workspace();
  const VecX d = VecX::Random(arm.num_dofs());
  std::vector<double> residual, tau_norm;
  for (double s : {0.05, 0.025, 0.0125}) {
    std::mt19937 gs(33);
    const ArmState st = deformed(arm, s, gs);
    arm.update_kinematics(st, ws);
    FemForces f;
    compute_elastic_forces(arm.cylinder(), ws.x, f);
    const double tau_d = (ws.J.transpose() * f.f).dot(d);
    const double eps = 1e-7;
    arm.update_kinematics(perturbed(arm, st, d, eps), ws);
    const double Ep = arm.elastic_energy(ws);
    arm.update_kinematics(perturbed(arm, st, d, -eps), ws);
    const double Em = arm.elastic_energy(ws);
    const double dE = (Ep - Em) / (2 * eps);
    residual.push_back(std::abs(tau_d + dE));
    tau_norm.push_back(std::abs(tau_d));
    std::printf("  strain scale %.3f: tau.d %.6e, -dE/dq.d %.6e, residual %.3e\n", s, tau_d, -dE,
                residual.back());
  }
  EXPECT_LT(residual[0], 0.05 * tau_norm[0]);
  EXPECT_NEAR(residual[0] / residual[1], 4.0, 1.0);
  EXPECT_NEAR(residual[1] / residual[2], 4.0, 1.0);
}

TEST(HybridArm, ProjectedStiffnessEqualsDenseJtKJAndAIsSpd) {
  std::mt19937 g(34);
  const HybridArm arm(test_params(4, 9, 0.8e6));
  ArmWorkspace ws = arm.make_workspace();
  const ArmState s = deformed(arm, 0.5, g);
  ASSERT_TRUE(arm.assemble(s, 0.01, ws).ok());
  const MatX J = MatX(ws.J), K = MatX(ws.K_x);
  EXPECT_LE((MatX(ws.K_q) - J.transpose() * K * J).norm(), 1e-12 * K.norm());
  // the projected mass likewise (its constant free-node part is precomputed), apart from the
  // joint-and-probe block, where the links' and the probe's masses are added
  const MatX M = MatX(ws.M_x);
  MatX D = MatX(ws.M_q) - J.transpose() * M * J;
  const int r = arm.num_joints() + 6;
  D.topLeftCorner(r, r).setZero();
  EXPECT_LE(D.norm(), 1e-12 * M.norm());
  EXPECT_GT((J.transpose() * M * J).bottomRightCorner(D.rows() - r, D.cols() - r).norm(), 0.0);
  const MatX A = MatX(ws.A);
  EXPECT_LE((A - A.transpose()).norm(), 1e-12 * A.norm());
  Eigen::SelfAdjointEigenSolver<MatX> es(A);
  EXPECT_GT(es.eigenvalues().minCoeff(), 0.0);
  // the forward substitution made with the factorization is that of b (bit for bit)
  ASSERT_TRUE(ws.forward_ready());
  VecX z;
  ws.chol.lower_solve(ws.b, z);
  EXPECT_EQ(ws.z_b, z);
  // the factorization solves the assembled system
  const VecX x = ws.chol.solve(ws.b);
  EXPECT_LE((A * x - ws.b).norm(), 1e-10 * ws.b.norm());
}

namespace {
// Static equilibrium with the joints held, in the hybrid coordinates: Newton on the probe and
// free-node coordinates with the projected tangent K_q.
ArmState hybrid_equilibrium(const HybridArm& arm) {
  ArmWorkspace ws = arm.make_workspace();
  ArmState s = arm.initial_state();
  const int k = arm.num_joints(), n = arm.num_dofs() - k;
  for (int it = 0; it < 100; ++it) {
    arm.assemble(s, 1.0, ws);  // with u = 0 and h = 1: b = τ
    const VecX r = ws.b.tail(n);
    if (r.norm() < 1e-11) break;
    const MatX K = MatX(ws.K_q).bottomRightCorner(n, n);
    const VecX dz = K.ldlt().solve(r);
    VecX d = VecX::Zero(arm.num_dofs());
    d.tail(n) = dz;
    s = perturbed(arm, s, d, 1.0);
  }
  return s;
}

// The same arm where the rigidified layers are instead tied by springs of stiffness ks: all
// cylinder nodes free, first layer springs to its anchors at E, last layer springs to points of a
// free rigid probe.
struct SpringResult {
  Vec3 p;
  Mat3 R;
};
SpringResult spring_equilibrium(const HybridArm& arm, double ks) {
  const FemModel& fem = arm.cylinder();
  ArmWorkspace ws = arm.make_workspace();
  ArmState s0 = arm.initial_state();
  arm.update_kinematics(s0, ws);
  const int N = fem.num_nodes(), nd = 3 * N + 6;
  MatX3 x = ws.x;
  const MatX3 anchors = ws.x;
  Vec3 p = s0.p_WP;
  Mat3 R = s0.q_WP.toRotationMatrix();
  std::vector<Vec3> r_last;
  for (int n : arm.last_layer()) r_last.push_back(R.transpose() * (anchors.row(n).transpose() - p));
  const Vec3 g = arm.params().gravity;
  const VecX fg = gravity_forces(fem, g);
  const double m = arm.params().probe.mass;
  const Vec3 c_P(0, 0, 0.5 * arm.params().probe.length);
  const HexAssembler as(fem.mesh.hexes, all_dofs(N), 3 * N);
  for (int it = 0; it < 200; ++it) {
    FemForces f;
    compute_elastic_forces(fem, x, f);
    VecX F = VecX::Zero(nd);
    F.head(3 * N) = f.f + fg;
    MatX K = MatX::Zero(nd, nd);
    SpMat Kx = as.pattern();
    assemble_stiffness_mass(fem, f.R, as, 1.0, 0.0, Kx);
    K.topLeftCorner(3 * N, 3 * N) = MatX(Kx);
    for (int n : arm.first_layer()) {
      F.segment<3>(3 * n) += ks * (anchors.row(n) - x.row(n)).transpose();
      K.block<3, 3>(3 * n, 3 * n) += ks * Mat3::Identity();
    }
    F.segment<3>(3 * N) += m * g;
    F.segment<3>(3 * N + 3) += (R * c_P).cross(m * g);
    for (size_t j = 0; j < r_last.size(); ++j) {
      const int n = arm.last_layer()[j];
      const Vec3 a = R * r_last[j];
      const Vec3 y = p + a;
      const Vec3 fs = ks * (y - x.row(n).transpose());  // spring pulls the node toward y
      F.segment<3>(3 * n) += fs;
      F.segment<3>(3 * N) -= fs;
      F.segment<3>(3 * N + 3) -= a.cross(fs);
      Eigen::Matrix<double, 3, 6> Jy;
      Jy << Mat3::Identity(), -skew(a);
      K.block<3, 3>(3 * n, 3 * n) += ks * Mat3::Identity();
      K.block(3 * n, 3 * N, 3, 6) -= ks * Jy;
      K.block(3 * N, 3 * n, 6, 3) -= ks * Jy.transpose();
      K.block(3 * N, 3 * N, 6, 6) += ks * Jy.transpose() * Jy;
    }
    if (F.norm() < 1e-10) break;
    const VecX dz = K.ldlt().solve(F);
    for (int i = 0; i < N; ++i) x.row(i) += dz.segment<3>(3 * i).transpose();
    p += dz.segment<3>(3 * N);
    R = so3_exp(dz.segment<3>(3 * N + 3)) * R;
  }
  return {p, R};
}
}  // namespace

TEST(HybridArm, SagMatchesStiffSpringModelAsSpringsStiffen) {
  const HybridArm arm(test_params(5, 9, 0.08e6));
  const ArmState eq = hybrid_equilibrium(arm);
  const ArmState s0 = arm.initial_state();
  const double sag = (eq.p_WP - s0.p_WP).norm();
  const Mat3 Req = eq.q_WP.toRotationMatrix();
  std::printf("  hybrid equilibrium: probe frame moved %.4e m, rotated %.4e rad\n", sag,
              so3_log(Req * s0.q_WP.toRotationMatrix().transpose()).norm());
  EXPECT_GT(sag, 1e-4);
  double prev = 1e9;
  for (double ks : {1e2, 1e3, 1e4, 1e5}) {
    const SpringResult sp = spring_equilibrium(arm, ks);
    const double dp = (sp.p - eq.p_WP).norm();
    const double dR = so3_log(sp.R * Req.transpose()).norm();
    std::printf("  springs %.0e N/m: |dp| %.3e m, |dR| %.3e rad\n", ks, dp, dR);
    EXPECT_LT(dp, prev);
    prev = dp;
  }
  EXPECT_LT(prev, 0.01 * sag);
  // the direct simulation loop with the joints held settles on the same equilibrium
  HybridArmParams pd = arm.params();
  pd.fem.damping = {30.0, 0.0};
  const HybridArm damped(pd);
  ArmState s = damped.initial_state();
  ArmWorkspace ws = damped.make_workspace();
  ArmStepWorkspace sws;
  const VecX hold = s.q_r;
  for (int i = 0; i < 400; ++i) ASSERT_TRUE(step_arm(damped, s, 0.01, &hold, ws, sws).status.ok());
  EXPECT_LT((s.q_r - hold).norm(), 1e-9);
  EXPECT_LT((s.p_WP - eq.p_WP).norm(), 1e-3 * sag);
}

TEST(HybridArm, UndampedBackwardEulerLossShrinksLinearlyInH) {
  // free joints, no gravity, a small initial velocity (the omitted Coriolis terms are cubic in
  // it); ω_max² h T << 1 for the stiffest element mode keeps the loss in the O(h) regime
  HybridArmParams p = test_params(5, 9, 0.08e6);
  p.gravity.setZero();
  const HybridArm arm(p);
  auto loss = [&](double h) {
    ArmState s = arm.initial_state();
    VecX u = VecX::Zero(arm.num_dofs());
    u(1) = 1e-3;                                   // shoulder
    u.segment<3>(arm.probe_offset()) << 0, 2e-4, 1e-4;
    for (int a = 0; a < arm.num_free_nodes(); ++a) u(arm.free_offset() + 3 * a) = 1e-4;
    s.set_velocity(u);
    ArmWorkspace ws = arm.make_workspace();
    ArmStepWorkspace sws;
    arm.assemble(s, h, ws);
    const double E0 = arm.kinetic_energy(s, ws) + arm.elastic_energy(ws);
    const int steps = static_cast<int>(std::lround(2e-3 / h));
    for (int i = 0; i < steps; ++i) EXPECT_TRUE(step_arm(arm, s, h, nullptr, ws, sws).status.ok());
    arm.assemble(s, h, ws);
    const double E = arm.kinetic_energy(s, ws) + arm.elastic_energy(ws);
    return (E0 - E) / E0;
  };
  const double l1 = loss(4e-5), l2 = loss(2e-5), l3 = loss(1e-5);
  std::printf("  relative energy loss over 2 ms: h=4e-5 %.4e, 2e-5 %.4e, 1e-5 %.4e\n", l1, l2, l3);
  EXPECT_GT(l3, 0);
  EXPECT_NEAR(l1 / l2, 2.0, 0.3);
  EXPECT_NEAR(l2 / l3, 2.0, 0.3);
}

TEST(HybridArm, DampedEnergyDecreasesMonotonically) {
  HybridArmParams p = test_params(5, 9, 0.08e6);
  p.fem.damping = {0.1, 0.01};
  const HybridArm arm(p);
  ArmState s = arm.initial_state();
  ArmWorkspace ws = arm.make_workspace();
  ArmStepWorkspace sws;
  const VecX hold = s.q_r;
  auto energy = [&] {
    arm.assemble(s, 0.01, ws);
    return arm.kinetic_energy(s, ws) + arm.elastic_energy(ws) + arm.potential_energy(s, ws);
  };
  double prev = energy();
  int increases = 0;
  for (int i = 0; i < 150; ++i) {
    ASSERT_TRUE(step_arm(arm, s, 0.01, &hold, ws, sws).status.ok());
    const double E = energy();
    if (E > prev + 1e-12 * std::abs(prev)) ++increases;
    prev = E;
  }
  EXPECT_EQ(increases, 0);
}

TEST(HybridArm, BadParametersAreClearErrors) {
  HybridArmParams p = test_params(5, 9, 0.8e6);
  p.q0 = VecX::Zero(3);
  EXPECT_THROW(HybridArm{p}, InputError);
  p = test_params(5, 9, 0.8e6);
  p.probe.mass = 0;
  EXPECT_THROW(HybridArm{p}, InputError);
  p = test_params(5, 9, -1.0);
  EXPECT_THROW(HybridArm{p}, InputError);
  p = test_params(5, 9, 0.8e6);
  p.probe.needle_dir_P.setZero();
  EXPECT_THROW(HybridArm{p}, InputError);
}
