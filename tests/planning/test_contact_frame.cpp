// Contact in direct kinematics (paper §III-B): the probe pushed into a soft wall by prescribed
// joint motion; frictionless Signorini contact through projected Gauss-Seidel.
#include <gtest/gtest.h>

#include <Eigen/Dense>

#include "hyplan/planning/frame.hpp"

using namespace hyplan;

namespace {
struct Setup {
  std::unique_ptr<HybridArm> arm;
  std::unique_ptr<Tissue> tissue;
  std::unique_ptr<ContactSurface> wall;
  CoupledSystem sys;
};

// arm5 at zero joints holds the probe horizontally along +x; its base is placed so that the probe
// spans x ∈ [-0.1, 0.1] at z = 0. A tissue block below, with a flat wall mesh 2 mm under the
// probe's surface (normals up, toward the probe).
std::unique_ptr<Setup> make_setup(int layers = 11, int per_layer = 16, double shoulder = 0.0) {
  auto st = std::make_unique<Setup>();
  HybridArmParams ap;
  ap.chain = kinematics::load_serial_chain(std::string(HYPLAN_SOURCE_DIR) + "/data/robots/arm5.urdf",
                                           "base_link", "tool0");
  ap.X_WB = SE3(Eigen::Translation3d(-0.5692 - 0.06 - 0.1, 0, -0.514159));
  ap.q0 = VecX::Zero(5);
  ap.q0(1) = shoulder;  // < 0 raises the probe
  ap.cylinder = {0.03, 0.06, layers, per_layer};
  ap.fem.damping = {0.1, 0.01};
  st->arm = std::make_unique<HybridArm>(ap);
  TissueParams tp;
  tp.grid.origin = Vec3(-0.15, -0.08, -0.09);
  tp.grid.nx = 7, tp.grid.ny = 5, tp.grid.nz = 4;
  tp.grid.spacing = Vec3(0.05, 0.04, 0.027);
  tp.fixed_faces = {"z_min", "x_min", "x_max", "y_min", "y_max"};
  tp.fem.damping = {0.1, 0.01};
  st->tissue = std::make_unique<Tissue>(tp);
  // wall: a 13×5 vertex plate at z = -0.012, triangles oriented with +z normals
  TriangleMesh wall;
  const int nx = 13, ny = 5;
  wall.V.resize(nx * ny, 3);
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) wall.V.row(i + nx * j) = Vec3(-0.12 + 0.02 * i, -0.04 + 0.02 * j, -0.012);
  wall.F.resize(2 * (nx - 1) * (ny - 1), 3);
  int f = 0;
  for (int j = 0; j + 1 < ny; ++j)
    for (int i = 0; i + 1 < nx; ++i) {
      const int a = i + nx * j, b = a + 1, c = a + nx + 1, d = a + nx;
      wall.F.row(f++) << a, b, c;
      wall.F.row(f++) << a, c, d;
    }
  st->wall = std::make_unique<ContactSurface>(make_contact_surface(*st->tissue, wall, "wall"));
  st->sys.arm = st->arm.get();
  st->sys.tissue = st->tissue.get();
  st->sys.wall = st->wall.get();
  st->sys.probe_samples_P = capsule_samples(Vec3(0, 0, 0.02), Vec3(0, 0, 0.2), 19);
  st->sys.probe_radius = 0.01;
  st->sys.contact.alarm_distance = 0.004;
  return st;
}

// Two runs' frames agree bit for bit: the contact count, the arm's joints and free nodes, the
// tissue's positions and velocities, the contact forces (fatal on the first difference)
void expect_same_frame(const FrameReport& ra, const FrameReport& rb, const CoupledState& a, const CoupledState& b,
                       int frame) {
  ASSERT_TRUE(ra.status.ok() && rb.status.ok()) << "frame " << frame;
  ASSERT_EQ(ra.num_contacts, rb.num_contacts) << "frame " << frame;
  ASSERT_EQ(a.arm.q_r, b.arm.q_r) << "frame " << frame;
  ASSERT_EQ(a.arm.x_n, b.arm.x_n) << "frame " << frame;
  ASSERT_EQ(a.tissue.p, b.tissue.p) << "frame " << frame;
  ASSERT_EQ(a.tissue.v, b.tissue.v) << "frame " << frame;
  ASSERT_EQ(a.lambda_c, b.lambda_c) << "frame " << frame;
}
}  // namespace

TEST(ContactFrame, ComplianceEqualsDenseSchurComplement) {
  auto st = make_setup(4, 9);
  CoupledState s = initial_coupled_state(st->sys);
  // bring the probe into the alarm zone: lower it by 2.5 mm
  s.arm.p_WP.z() -= 0.0025;
  FrameWorkspace ws = make_frame_workspace(st->sys);
  FrameSettings set;
  set.q_target = s.arm.q_r;
  EffectorTask tip;
  tip.kind = EffectorTask::Kind::tip_pose;
  tip.X_W_goal = st->arm->X_W_tip(s.arm) * SE3(Eigen::Translation3d(0.01, 0, 0));
  const FrameReport r = step_frame(st->sys, s, set, tip, ws);
  ASSERT_TRUE(r.status.ok()) << r.status.cause;
  ASSERT_GT(r.num_contacts, 0);
  const MatX Aq = MatX(ws.arm.A), Ap = MatX(ws.tissue.A);
  const MatX Hq = ws.rows_q.dense(st->arm->num_dofs()), Hp = ws.rows_p.dense(st->tissue->num_dofs());
  const MatX Wd = set.h * set.h * (Hq * Aq.inverse() * Hq.transpose() + Hp * Ap.inverse() * Hp.transpose());
  EXPECT_LE((ws.W - Wd).norm(), 1e-10 * Wd.norm());
  std::printf("  %d rows (%d actuators, %d contacts, %d effector): |W - dense| / |W| = %.2e\n",
              static_cast<int>(ws.W.rows()), r.num_actuators, r.num_contacts, r.num_effector_rows,
              (ws.W - Wd).norm() / Wd.norm());
}

// The frame's free-motion violations δ⁰ and its velocity changes Δu, Δv — computed from half solves
// and the compliance's kept forward solve (CholmodSolver::lower_solve, gram_rhs_*, upper_solve) —
// against dense solves of the same A, b, H and λ: δ⁰ = δ_begin + h H (u + A⁻¹b), Δu = A⁻¹(b + h Hᵀλ).
// Both factor kernels; with and without effector rows (the arm side then takes the columns path,
// the tissue side the rows path).
TEST(ContactFrame, FreeAndCorrectiveMotionEqualDenseSolvesOnBothKernels) {
  for (FactorKernel kernel : {FactorKernel::supernodal, FactorKernel::cholmod}) {
    for (bool with_task : {false, true}) {
      auto st = make_setup(4, 9);
      CoupledState s = initial_coupled_state(st->sys);
      s.arm.p_WP.z() -= 0.0025;  // in the alarm zone
      FrameWorkspace ws = make_frame_workspace(st->sys);
      ws.arm.chol.set_kernel(kernel);
      ws.tissue.chol.set_kernel(kernel);
      FrameSettings set;
      set.q_target = s.arm.q_r;
      EffectorTask task;
      if (with_task) {
        task.kind = EffectorTask::Kind::tip_pose;
        task.X_W_goal = st->arm->X_W_tip(s.arm) * SE3(Eigen::Translation3d(0.01, 0, 0));
      }
      const CoupledState s0 = s;
      VecX u0(st->arm->num_dofs());
      s0.arm.velocity(u0);
      const FrameReport r = step_frame(st->sys, s, set, task, ws);
      ASSERT_TRUE(r.status.ok()) << r.status.cause;
      ASSERT_GT(r.num_contacts, 0);
      const int nq = st->arm->num_dofs(), np = st->tissue->num_dofs();
      const Eigen::LLT<MatX> Aq{MatX(ws.arm.A)}, Ap{MatX(ws.tissue.A)};
      const MatX Hq = ws.rows_q.dense(nq), Hp = ws.rows_p.dense(np);
      const double h = set.h;
      const VecX d0 = ws.delta_begin + h * (Hq * (u0 + Aq.solve(ws.arm.b)) + Hp * (s0.tissue.v + Ap.solve(ws.tissue.b)));
      const int nl = r.num_actuators + r.num_contacts;
      VecX lambda(nl);
      lambda << s.lambda_a, s.lambda_c;
      const VecX du = Aq.solve(ws.arm.b + h * Hq.topRows(nl).transpose() * lambda);
      const VecX dv = Ap.solve(ws.tissue.b + h * Hp.topRows(nl).transpose() * lambda);
      EXPECT_LT((ws.delta0 - d0).norm(), 1e-11 * d0.norm()) << ws.arm.chol.kernel_name() << " task " << with_task;
      EXPECT_LT((ws.du - du).norm(), 1e-11 * du.norm()) << ws.arm.chol.kernel_name() << " task " << with_task;
      EXPECT_LT((ws.dv - dv).norm(), 1e-11 * dv.norm()) << ws.arm.chol.kernel_name() << " task " << with_task;
      EXPECT_NE(ws.cq.path, FrameWorkspace::Compliance::none);
      EXPECT_NE(ws.cp.path, FrameWorkspace::Compliance::none);
    }
  }
}

TEST(ContactFrame, ProbePushedIntoTheWallRespectsSignoriniAndMatchesAStaticSolve) {
  auto st = make_setup();
  CoupledState s = initial_coupled_state(st->sys);
  FrameWorkspace ws = make_frame_workspace(st->sys);
  FrameSettings set;
  VecX q = s.arm.q_r;
  FrameReport r;
  int max_contacts = 0;
  for (int frame = 0; frame < 160; ++frame) {
    if (frame < 60) q(1) += 0.01 / 60;  // shoulder pitch: the probe goes down about 8 mm
    set.q_target = q;
    r = step_frame(st->sys, s, set, EffectorTask{}, ws);
    ASSERT_TRUE(r.status.ok()) << "frame " << frame << ": " << r.status.cause;
    EXPECT_EQ(r.solver_status, "converged") << "frame " << frame << " residual " << r.gs_residual << " contacts " << r.num_contacts << " sweeps " << r.solver_iterations;
    max_contacts = std::max(max_contacts, r.num_contacts);
    // no penetration beyond the linearization error, forces push, complementarity
    for (int j = 0; j < r.num_contacts; ++j) {
      const double lam = s.lambda_c(j);
      EXPECT_GE(lam, 0.0);
    }
    if (r.num_contacts) {
      EXPECT_GT(r.min_gap, -5e-4) << "frame " << frame;
    }
  }
  ASSERT_GT(max_contacts, 0);
  // settled: gaps of the loaded contacts ~0, the others open
  double lam_sum = 0;
  const int nl = r.num_actuators + r.num_contacts;
  VecX lambda(nl);
  lambda << s.lambda_a, s.lambda_c;
  const VecX delta = ws.delta0.head(nl) + ws.W.topLeftCorner(nl, nl) * lambda;
  for (int j = 0; j < r.num_contacts; ++j) {
    const double lam = s.lambda_c(j);
    lam_sum += lam;
    // complementarity of the last frame: a loaded contact closes its (predicted) gap
    if (lam > 1e-6) {
      EXPECT_LT(std::abs(delta(r.num_actuators + j)), 1e-8);
    }
  }
  std::printf("  settled: %d contacts, total force %.4f N, min gap %.3e m\n", r.num_contacts, lam_sum,
              r.min_gap);
  EXPECT_GT(lam_sum, 0.05);
  // the tissue's settled shape is the static FEM solution under the same contact forces: prescribe
  // the settled wall displacement at the contact points and compare the reaction with Σλ
  const Tissue& tissue = *st->tissue;
  TissueState ts = tissue.rest_state();
  TissueWorkspace tws = tissue.make_workspace();
  const int c = r.num_contacts;
  MatX G(c, tissue.num_dofs());
  VecX g_target(c);
  {
    // contact rows' tissue side, −nᵀ ∂x_wall/∂p, evaluated like the frame does (rows k..k+c of Hp)
    CoupledState probe = s;
    FrameWorkspace w2 = make_frame_workspace(st->sys);
    FrameSettings s2 = set;
    step_frame(st->sys, probe, s2, EffectorTask{}, w2);  // only to get rows at the settled state
    G = w2.rows_p.dense(tissue.num_dofs()).middleRows(r.num_actuators, w2.contacts.size());
    ASSERT_EQ(static_cast<int>(w2.contacts.size()), c);
    g_target = G * s.tissue.p;
  }
  VecX mu = VecX::Zero(c);
  for (int it = 0; it < 30; ++it) {
    tissue.compute_forces_stiffness(ts, tws);
    const MatX K = MatX(tws.K_p);
    MatX KKT = MatX::Zero(tissue.num_dofs() + c, tissue.num_dofs() + c);
    KKT.topLeftCorner(tissue.num_dofs(), tissue.num_dofs()) = K;
    KKT.topRightCorner(tissue.num_dofs(), c) = -G.transpose();
    KKT.bottomLeftCorner(c, tissue.num_dofs()) = -G;
    VecX rhs(tissue.num_dofs() + c);
    rhs << tws.f + G.transpose() * mu, -(g_target - G * ts.p);
    const VecX sol = KKT.fullPivLu().solve(rhs);
    ts.p += sol.head(tissue.num_dofs());
    mu += sol.tail(c);
    if (sol.norm() < 1e-13) break;
  }
  std::printf("  static solve with the same wall displacement: reaction sum %.4f N (dynamic %.4f N)\n",
              mu.sum(), lam_sum);
  EXPECT_NEAR(mu.sum(), lam_sum, 0.02 * lam_sum);
}

// The tissue keeps its factor across frames while its tangent is unchanged (Tissue::assemble,
// exact by construction): the probe starting raised (shoulder −0.008 rad), lowered onto the wall
// over 60 frames and held, 150 frames (the first 15 without contact force: the tissue at rest,
// its assemble returns at once; every frame after moves it and factorizes — the kept factor with
// a recomputed state is TissueFactor.KeptExactlyWhileTheTangentIsUnchanged's case),
// against the same frames with the kept factor and state forgotten before every frame — the
// states are the same bit for bit, and the kept run factorized the tissue fewer times (the frames
// before the contact).
TEST(ContactFrame, KeptTissueFactorGivesTheSameFramesBitForBit) {
  auto st = make_setup(4, 9, -0.008);
  CoupledState a = initial_coupled_state(st->sys), b = a;
  FrameWorkspace wa = make_frame_workspace(st->sys), wb = make_frame_workspace(st->sys);
  FrameSettings set;
  VecX q = a.arm.q_r;
  int contact_frames = 0;
  for (int frame = 0; frame < 150; ++frame) {
    if (frame < 60) q(1) += 0.02 / 60;
    set.q_target = q;
    wb.tissue.factored_for = 0;  // as if every frame were the first
    wb.tissue.assembled_for = 0;
    const FrameReport ra = step_frame(st->sys, a, set, EffectorTask{}, wa);
    const FrameReport rb = step_frame(st->sys, b, set, EffectorTask{}, wb);
    expect_same_frame(ra, rb, a, b, frame);
    if (::testing::Test::HasFatalFailure()) return;
    contact_frames += a.lambda_c.size() > 0 && a.lambda_c.sum() > 0;
  }
  std::printf("  %d frames with contact force; tissue factorizations %ld kept vs %ld forgotten, %ld "
              "assemblies skipped\n",
              contact_frames, wa.tissue.factorizations, wb.tissue.factorizations, wa.tissue.assemblies_skipped);
  EXPECT_GT(contact_frames, 30);
  EXPECT_EQ(wb.tissue.factorizations, 150);
  EXPECT_GE(wa.tissue.assemblies_skipped, 10);
  EXPECT_EQ(wa.tissue.factorizations + wa.tissue.assemblies_skipped, 150);
  EXPECT_EQ(wb.tissue.assemblies_skipped, 0);
}

// A workspace made like another (make_frame_workspace(sys, like): the solvers copy the other's
// analyses instead of analyzing) runs the same frames, bit for bit, as a fresh one; the copy is
// taken only between solvers set alike.
TEST(ContactFrame, WorkspaceWithCopiedAnalysesGivesTheSameFrames) {
  auto st = make_setup(4, 9, -0.008);
  CoupledState warm = initial_coupled_state(st->sys);
  FrameWorkspace first = make_frame_workspace(st->sys);
  FrameSettings set;
  VecX q = warm.arm.q_r;
  for (int frame = 0; frame < 30; ++frame) {  // the first workspace analyzes and is used
    q(1) += 0.02 / 60;
    set.q_target = q;
    ASSERT_TRUE(step_frame(st->sys, warm, set, EffectorTask{}, first).status.ok());
  }
  CoupledState a = warm, b = warm;
  FrameWorkspace wa = make_frame_workspace(st->sys), wb = make_frame_workspace(st->sys, first);
  ASSERT_TRUE(wb.arm.chol.analyzed() && wb.tissue.chol.analyzed());  // copied, not yet factorized
  ASSERT_FALSE(wb.arm.chol.factorized() || wb.tissue.chol.factorized());
  ASSERT_FALSE(wa.arm.chol.analyzed() || wa.tissue.chol.analyzed());
  int contact_frames = 0;
  for (int frame = 0; frame < 60; ++frame) {
    if (frame < 30) q(1) += 0.02 / 60;
    set.q_target = q;
    const FrameReport ra = step_frame(st->sys, a, set, EffectorTask{}, wa);
    const FrameReport rb = step_frame(st->sys, b, set, EffectorTask{}, wb);
    expect_same_frame(ra, rb, a, b, frame);
    if (::testing::Test::HasFatalFailure()) return;
    contact_frames += a.lambda_c.size() > 0 && a.lambda_c.sum() > 0;
  }
  EXPECT_GT(contact_frames, 10);
  EXPECT_EQ(wa.tissue.factorizations, wb.tissue.factorizations);
  EXPECT_EQ(wb.tissue.chol.eliminates_last(), wa.tissue.chol.eliminates_last());
  EXPECT_EQ(wb.tissue.chol.factor_nonzeros(), wa.tissue.chol.factor_nonzeros());
}
