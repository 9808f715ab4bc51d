// The patient grid with embedded organ volumes (paper §III-A).
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <optional>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/model/tissue.hpp"

using namespace hyplan;

namespace {
// The default 7×7×4 grid over a pelvis-sized box (P frame), and a box "prostate" not aligned with
// the grid cells, at 1 kPa.
TissueParams params(double prostate_E, bool with_prostate = true) {
  TissueParams p;
  p.grid.origin = Vec3(-0.08, -0.08, -0.06);
  p.grid.nx = 7, p.grid.ny = 7, p.grid.nz = 4;
  p.grid.spacing = Vec3(0.2 / 6, 0.16 / 6, 0.18 / 3);
  p.fem.damping = {0.1, 0.01};
  if (with_prostate) {
    EmbeddedVolume v;
    v.name = "prostate";
    v.mesh = make_box_mesh(Vec3(0.012, -0.022, 0.02), Vec3(0.05, 0.021, 0.052), 5, 5, 4);
    v.material = Material{prostate_E, 0.3, 1000.0};
    p.volumes.push_back(v);
  }
  return p;
}
}  // namespace

TEST(Tissue, BuildsTheDefaultGridWithHeldSides) {
  const Tissue t(params(1e3));
  EXPECT_EQ(t.num_nodes(), 196);
  // four side faces held: y_min, y_max, z_min, z_max of a 7×7×4 grid
  int expected = 0;
  for (int k = 0; k < 4; ++k)
    for (int j = 0; j < 7; ++j)
      for (int i = 0; i < 7; ++i) expected += (j == 0 || j == 6 || k == 0 || k == 3);
  EXPECT_EQ(static_cast<int>(t.held_nodes().size()), expected);
  TissueState s = t.rest_state();
  TissueWorkspace ws = t.make_workspace();
  ASSERT_TRUE(t.assemble(s, 0.01, ws).ok());
  EXPECT_LT(ws.f.norm(), 1e-12);  // rest shape in equilibrium (no gravity on the tissue)
  const MatX A = MatX(ws.A);
  EXPECT_LE((A - A.transpose()).norm(), 1e-12 * A.norm());
  EXPECT_GT(Eigen::SelfAdjointEigenSolver<MatX>(A).eigenvalues().minCoeff(), 0.0);
}

TEST(Tissue, MappedVolumeEnergyEqualsProjectedQuadraticForm) {
  // E_vol(B p) = ½ (p − p0)ᵀ Bᵀ K B (p − p0) in the linear regime
  const Tissue with(params(1e3)), without(params(1e3, false));
  TissueState s = with.rest_state();
  TissueWorkspace ws_w = with.make_workspace(), ws_o = without.make_workspace();
  with.compute_forces_stiffness(s, ws_w);
  without.compute_forces_stiffness(s, ws_o);
  const MatX Kvol = MatX(ws_w.K_p) - MatX(ws_o.K_p);
  std::mt19937 g(41);
  std::uniform_real_distribution<double> u(-1, 1);
  VecX d(with.num_dofs());
  for (int i = 0; i < d.size(); ++i) d(i) = u(g);
  std::vector<double> rel;
  for (double a : {1e-3, 1e-4, 1e-5}) {
    TissueState t = s;
    t.p += a * d;
    const double E = with.elastic_energy(t) - without.elastic_energy(t);
    const double Q = 0.5 * a * a * d.dot(Kvol * d);
    rel.push_back(std::abs(E - Q) / Q);
    std::printf("  amplitude %.0e m: mapped energy %.6e J, quadratic form %.6e J, rel %.2e\n", a, E, Q,
                rel.back());
  }
  EXPECT_LT(rel[2], 1e-4);
  EXPECT_LT(rel[2], rel[0]);
}

TEST(Tissue, PushingTheRectumWallMovesTargetsLessAsTheProstateStiffens) {
  // a patch of the rectum's anterior wall (just below the prostate) pushed up by 0.5 N in total
  MatX3 wall(9, 3);
  for (int i = 0; i < 9; ++i) wall.row(i) = Vec3(0.02 + 0.005 * (i % 3), -0.005 + 0.005 * (i / 3), 0.012);
  MatX3 target(1, 3);
  target.row(0) = Vec3(0.03, 0.0, 0.032);
  double prev = 1e9;
  for (double E : {1e3, 1e4, 1e5}) {
    const Tissue t(params(E));
    const mapping::BarycentricMapping Bw = t.embed(wall, "wall"), Bt = t.embed(target, "target");
    VecX fw = VecX::Zero(27);
    for (int i = 0; i < 9; ++i) fw(3 * i + 2) = 0.5 / 9;
    TissueState s = t.rest_state();
    TissueWorkspace ws = t.make_workspace();
    ASSERT_TRUE(t.solve_static(s, Bw.apply_jt(fw), ws).ok());
    const Vec3 dt = Bt.apply(s.p - t.rest_state().p);
    double held_max = 0;
    for (int n : t.held_nodes())
      held_max = std::max(held_max, (s.p - t.rest_state().p).segment<3>(3 * n).norm());
    std::printf("  prostate E %.0e Pa: target moved (%.3e, %.3e, %.3e) m, held nodes <= %.2e m\n", E,
                dt.x(), dt.y(), dt.z(), held_max);
    EXPECT_GT(dt.z(), 0.0);  // toward the bladder (anterior)
    EXPECT_LT(dt.norm(), prev);
    EXPECT_LT(held_max, 0.05 * dt.norm());  // the springs keep the box in place
    prev = dt.norm();
  }
}

TEST(Tissue, BedHeightShiftsEverything) {
  TissueParams p = params(1e3);
  p.bed_height = 0.03;
  const Tissue t(p), t0(params(1e3));
  const VecX d = t.rest_state().p - t0.rest_state().p;
  for (int n = 0; n < t.num_nodes(); ++n) {
    EXPECT_NEAR(d(3 * n), 0.0, 1e-15);
    EXPECT_NEAR(d(3 * n + 1), 0.0, 1e-15);
    EXPECT_NEAR(d(3 * n + 2), 0.03, 1e-15);
  }
  MatX3 q(1, 3);
  q.row(0) = Vec3(0.03, 0, 0.03);
  EXPECT_NEAR(t.to_world(q)(0, 2), 0.06, 1e-15);
  MatX3 out(1, 3);
  out.row(0) = Vec3(0.5, 0, 0);
  EXPECT_THROW(t.embed(out, "targets[2]"), InputError);
}

TEST(Tissue, BadParametersAreClearErrors) {
  TissueParams p = params(1e3);
  p.fixed_faces = {"left"};
  EXPECT_THROW(Tissue{p}, InputError);
  p = params(1e3);
  p.volumes[0].mesh.nodes.row(0) << 1.0, 0, 0;  // outside the grid
  EXPECT_THROW(Tissue{p}, InputError);
  p = params(-1.0);
  EXPECT_THROW(Tissue{p}, InputError);
  p = params(1e3);
  p.spring_stiffness = 0;
  EXPECT_THROW(Tissue{p}, InputError);
  for (double angle : {-1e-3, M_PI, std::nan("")}) {
    p = params(1e3);
    p.tangent_refresh_angle = angle;
    try {
      Tissue{p};
      ADD_FAILURE() << "accepted tangent_refresh_angle " << angle;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("patient.tangent_refresh_angle: expected a number in [0, pi) rad"),
                std::string::npos) << e.what();
    }
  }
}

// ------------------------------------------------------------------------------------------
// keeping the factor of A_p across frames (Tissue::assemble)

namespace {
// a state displaced from rest by `amplitude` times a fixed random field (seeded)
TissueState displaced_state(const Tissue& t, double amplitude, unsigned seed) {
  TissueState s = t.rest_state();
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int i = 0; i < s.p.size(); ++i) s.p(i) += amplitude * u(g);
  for (int i = 0; i < s.v.size(); ++i) s.v(i) = 0.1 * amplitude * u(g);
  return s;
}
// x = A⁻¹ b with the workspace's factor
VecX factor_solve(TissueWorkspace& ws) {
  VecX x(ws.b.size());
  ws.chol.solve(ws.b, x);
  return x;
}
// The forward substitution assemble() keeps with its factor (z_b = L⁻¹ P b, CholmodSolver's
// compute(A, b, z)): whenever the workspace calls it ready, it is the one of its b and factor,
// bit for bit; returns forward_ready()
bool forward_consistent(TissueWorkspace& ws) {
  if (!ws.forward_ready()) return false;
  VecX z;
  ws.chol.lower_solve(ws.b, z);
  EXPECT_EQ(ws.z_b, z);
  return true;
}
// ws, after assemble(st, h), holds bit for bit what a fresh workspace's assemble(st, h) makes
void expect_like_fresh(const Tissue& t, const TissueState& st, double h, TissueWorkspace& ws) {
  TissueWorkspace fresh = t.make_workspace();
  ASSERT_TRUE(t.assemble(st, h, fresh).ok());
  EXPECT_EQ(MatX(ws.A), MatX(fresh.A));
  EXPECT_EQ(MatX(ws.K_p), MatX(fresh.K_p));
  EXPECT_EQ(ws.b, fresh.b);
  EXPECT_EQ(ws.f, fresh.f);
  EXPECT_EQ(factor_solve(ws), factor_solve(fresh));
}
}  // namespace

TEST(TissueFactor, KeptExactlyWhileTheTangentIsUnchanged) {
  const Tissue t(params(1e3));
  TissueWorkspace ws = t.make_workspace();
  const double h = 0.01;
  TissueState s = t.rest_state();
  ASSERT_TRUE(t.assemble(s, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 1);
  EXPECT_TRUE(forward_consistent(ws));  // made with the factor
  ASSERT_TRUE(t.assemble(s, h, ws).ok());  // the same state again: nothing to do
  EXPECT_EQ(ws.factorizations, 1);
  EXPECT_EQ(ws.assemblies_skipped, 1);
  EXPECT_EQ(ws.t_factor_ms, 0.0);
  EXPECT_EQ(ws.turn, 0.0);
  EXPECT_TRUE(forward_consistent(ws));  // the same b and factor: still valid
  TissueState moving = s;  // at rest but moving: assembled again (b changes), A_p is the same
  moving.v.setConstant(1e-3);
  ASSERT_TRUE(t.assemble(moving, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 1);
  EXPECT_EQ(ws.assemblies_skipped, 1);
  EXPECT_GT(ws.b.norm(), 0.0);
  EXPECT_FALSE(forward_consistent(ws));  // a new b with the kept factor: the frame solves again

  // a deformed state: every element rotation changes, A_p is factorized again; the same state
  // once more keeps it, and its solves equal a fresh workspace's bit for bit
  const TissueState d = displaced_state(t, 2e-3, 5);
  ASSERT_TRUE(t.assemble(d, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 2);
  EXPECT_GT(ws.turn, 0.0);
  // d again after another force evaluation on the workspace: assembled (not skipped), the
  // factor kept (the rotations are d's), everything as a fresh workspace has it
  t.compute_forces_stiffness(t.rest_state(), ws);
  ASSERT_TRUE(t.assemble(d, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 2);
  EXPECT_EQ(ws.assemblies_skipped, 1);
  expect_like_fresh(t, d, h, ws);
  ASSERT_TRUE(t.assemble(d, h, ws).ok());  // and once more: skipped, the same
  EXPECT_EQ(ws.assemblies_skipped, 2);
  expect_like_fresh(t, d, h, ws);

  // another h, or another factorization in the same solver (solve_static factorizes K_p), or
  // another tissue's workspace: factorized again
  ASSERT_TRUE(t.assemble(d, 2 * h, ws).ok());
  EXPECT_EQ(ws.factorizations, 3);
  ASSERT_TRUE(t.assemble(d, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 4);
  TissueState st = t.rest_state();
  const long before = ws.chol.factor_id();
  t.solve_static(st, 1e-3 * VecX::Ones(t.num_dofs()), ws, 1);  // one Newton step: factorizes K_p
  ASSERT_NE(ws.chol.factor_id(), before);
  EXPECT_FALSE(ws.forward_ready());  // another factor in the solver
  ASSERT_TRUE(t.assemble(d, h, ws).ok());
  EXPECT_TRUE(forward_consistent(ws));
  EXPECT_EQ(ws.factorizations, 5);
  expect_like_fresh(t, d, h, ws);
  const Tissue t2(params(2e3));
  ASSERT_TRUE(t2.assemble(d, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 6);
}

// A workspace outliving its Tissue, used with another one built in the same place (same grid,
// same rest rotations, other material): nothing of the first is kept; a copy is the same model.
TEST(TissueFactor, AnotherTissueInTheSamePlaceGetsItsOwnFactor) {
  std::optional<Tissue> t;
  t.emplace(params(1e3));
  TissueWorkspace ws = t->make_workspace();
  const TissueState s = t->rest_state();
  const TissueState d = displaced_state(*t, 1e-3, 21);
  ASSERT_TRUE(t->assemble(d, 0.01, ws).ok());
  const std::uint64_t first = t->id();
  t.emplace(params(1e6));  // the same address
  EXPECT_NE(t->id(), first);
  for (const TissueState& st : {d, s}) {
    ASSERT_TRUE(t->assemble(st, 0.01, ws).ok());
    expect_like_fresh(*t, st, 0.01, ws);
  }
  EXPECT_EQ(ws.factorizations, 3);
  EXPECT_EQ(ws.assemblies_skipped, 0);
  const Tissue copy = *t;  // the same model: its workspace state carries over
  EXPECT_EQ(copy.id(), t->id());
  ASSERT_TRUE(copy.assemble(s, 0.01, ws).ok());
  EXPECT_EQ(ws.assemblies_skipped, 1);
}

TEST(TissueFactor, RefreshAngleKeepsTheLastFactoredTangent) {
  TissueParams p = params(1e3);
  p.tangent_refresh_angle = 0.05;
  const Tissue t(p);
  TissueWorkspace ws = t.make_workspace();
  const double h = 0.01;
  const TissueState s0 = displaced_state(t, 1e-3, 11);
  ASSERT_TRUE(t.assemble(s0, h, ws).ok());
  ASSERT_EQ(ws.factorizations, 1);
  const MatX A0 = MatX(ws.A);
  // a little further: rotations change by less than 0.05 rad, the factor (and ws.A) stay those of
  // s0, while b is the current one; the step solves A(s0) x = b(s1)
  TissueState s1 = s0;
  s1.p += displaced_state(t, 2e-4, 12).p - t.rest_state().p;
  ASSERT_TRUE(t.assemble(s1, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 1);
  EXPECT_GT(ws.turn, 0.0);
  EXPECT_LT(ws.turn, 0.05);
  EXPECT_EQ(MatX(ws.A), A0);
  EXPECT_FALSE(forward_consistent(ws));  // b(s1) with the factor of s0: not the kept z_b
  TissueWorkspace fresh = t.make_workspace();
  ASSERT_TRUE(t.assemble(s1, h, fresh).ok());
  EXPECT_EQ(ws.b, fresh.b);
  EXPECT_EQ(ws.f, fresh.f);
  EXPECT_GT((MatX(fresh.A) - A0).norm(), 0.0);  // the current tangent differs
  const VecX x = factor_solve(ws);
  EXPECT_LE((A0 * x - ws.b).norm(), 1e-10 * ws.b.norm());
  // the criterion is the largest element turn: its value equals a direct evaluation
  std::vector<Mat3> R0 = fresh.R_factored;  // fresh factored at s1
  TissueWorkspace w0 = t.make_workspace();
  ASSERT_TRUE(t.assemble(s0, h, w0).ok());
  double turn = 0;
  for (size_t e = 0; e < R0.size(); ++e)
    turn = std::max(turn, Eigen::AngleAxisd(w0.R_factored[e].transpose() * R0[e]).angle());
  EXPECT_NEAR(ws.turn, turn, 1e-7);
  // far enough that some element turns by more than 0.05 rad: factorized again
  TissueState s2 = s0;
  s2.p += displaced_state(t, 8e-3, 13).p - t.rest_state().p;
  ASSERT_TRUE(t.assemble(s2, h, ws).ok());
  EXPECT_EQ(ws.factorizations, 2);
  EXPECT_GT(ws.turn, 0.05);
  expect_like_fresh(t, s2, h, ws);
}

TEST(TissueFactor, StepsWithAKeptTangentComeToTheStaticEquilibrium) {
  // A physical law: rest under a load is where the forces balance, whatever tangent the steps
  // towards it used. Backward Euler steps under 3 N on the rectum wall patch come to rest at
  // solve_static's equilibrium with the exact tangent and with a kept one (fewer factorizations).
  MatX3 wall(9, 3);
  for (int i = 0; i < 9; ++i) wall.row(i) = Vec3(0.02 + 0.005 * (i % 3), -0.005 + 0.005 * (i / 3), 0.012);
  VecX fw = VecX::Zero(27);
  for (int i = 0; i < 9; ++i) fw(3 * i + 2) = 3.0 / 9;
  TissueState eq;
  {
    const Tissue t(params(1e3));
    eq = t.rest_state();
    TissueWorkspace ws = t.make_workspace();
    const StatusReport st = t.solve_static(eq, t.embed(wall, "wall").apply_jt(fw), ws, 100, 1e-10);
    ASSERT_TRUE(st.ok()) << st.cause;
  }
  const double h = 0.05;
  long exact_factorizations = 0;
  for (double angle : {0.0, 0.1}) {
    SCOPED_TRACE(angle);
    TissueParams p = params(1e3);
    p.tangent_refresh_angle = angle;
    const Tissue t(p);
    const VecX f_ext = t.embed(wall, "wall").apply_jt(fw);
    TissueState s = t.rest_state();
    TissueWorkspace ws = t.make_workspace();
    int steps = 0;
    double max_turn = 0;
    for (; steps < 3000; ++steps) {
      ASSERT_TRUE(t.assemble(s, h, ws).ok());
      max_turn = std::max(max_turn, ws.turn);
      const VecX r = ws.f + f_ext;
      if (r.norm() <= 1e-10 * f_ext.norm() && s.v.norm() <= 1e-10) break;
      VecX dv(t.num_dofs());
      ws.chol.solve(ws.b + h * f_ext, dv);
      s.v += dv;
      s.p += h * s.v;
    }
    const double moved = (eq.p - t.rest_state().p).norm();
    std::printf("  refresh angle %.2f: %d steps, %ld factorizations, largest turn found %.3f rad, "
                "|p - p_static| / |p_static - p_rest| = %.1e\n",
                angle, steps, ws.factorizations, max_turn, (s.p - eq.p).norm() / moved);
    ASSERT_LT(steps, 3000);
    EXPECT_LE((s.p - eq.p).norm(), 1e-8 * moved);
    if (angle == 0.0) {
      exact_factorizations = ws.factorizations;
    } else {
      EXPECT_LT(ws.factorizations, exact_factorizations / 2);
      EXPECT_GT(max_turn, 0.0);
    }
  }
}
