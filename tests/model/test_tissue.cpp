// The patient grid with embedded organ volumes (paper §III-A).
#include <gtest/gtest.h>

#include <Eigen/Dense>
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
}
