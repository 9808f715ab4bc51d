// Heap allocations per plan frame (issue "Performance": zero once the contact set is stable).
// This executable replaces malloc/calloc/realloc/free/aligned allocation for the whole process
// (glibc's __libc_* entry points underneath), so every allocation of hyplan, Eigen, CHOLMOD and
// the C++ runtime is counted. It is built only without sanitizers (they own malloc).
//
// HYPLAN_ALLOC_TRACE=1 prints a backtrace of each allocation inside the measured frames (to find
// them; symbolize with addr2line or run under gdb).
#include <execinfo.h>
#include <gtest/gtest.h>
#include <malloc.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <cstring>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

extern "C" {
void* __libc_malloc(size_t);
void* __libc_calloc(size_t, size_t);
void* __libc_realloc(void*, size_t);
void __libc_free(void*);
void* __libc_memalign(size_t, size_t);
}

namespace {
std::atomic<long> g_allocs{0};
std::atomic<bool> g_counting{false};
thread_local bool t_in_trace = false;

void note_alloc() {
  if (!g_counting.load(std::memory_order_relaxed)) return;
  g_allocs.fetch_add(1, std::memory_order_relaxed);
  static const bool trace = std::getenv("HYPLAN_ALLOC_TRACE") != nullptr;
  if (trace && !t_in_trace) {
    t_in_trace = true;
    void* bt[24];
    const int n = backtrace(bt, 24);
    std::fprintf(stderr, "ALLOC");
    for (int i = 1; i < n; ++i) std::fprintf(stderr, " %p", bt[i]);
    std::fprintf(stderr, "\n");
    backtrace_symbols_fd(bt + 1, n - 1, 2);
    t_in_trace = false;
  }
}
}  // namespace

extern "C" {
void* malloc(size_t n) {
  note_alloc();
  return __libc_malloc(n);
}
void* calloc(size_t a, size_t b) {
  note_alloc();
  return __libc_calloc(a, b);
}
void* realloc(void* p, size_t n) {
  note_alloc();
  return __libc_realloc(p, n);
}
void free(void* p) { __libc_free(p); }
void* memalign(size_t al, size_t n) {
  note_alloc();
  return __libc_memalign(al, n);
}
void* aligned_alloc(size_t al, size_t n) {
  note_alloc();
  return __libc_memalign(al, n);
}
int posix_memalign(void** out, size_t al, size_t n) {
  note_alloc();
  *out = __libc_memalign(al, n);
  return *out ? 0 : ENOMEM;
}
}

using namespace hyplan;

// After the scene's insertion, the alignment frames on every target: count the allocations of
// every frame whose contact set has the same size as the previous frame's. Run on the default scene
// and on a refined one (other node counts, so other sizes everywhere).
class FrameAllocations : public ::testing::TestWithParam<std::vector<std::string>> {};

TEST_P(FrameAllocations, StableContactFramesAllocateNothing) {
  const std::string path = std::string(HYPLAN_SOURCE_DIR) + "/data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc = scene::load_scene(path, GetParam());
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  const PlanSettings s = scene::plan_settings(sc);
  const std::unique_ptr<PlanModel> m = scene::build_plan_model(sc, assets, 0.0);
  CoupledState st = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  const StepReport ins = run_insertion(*m, s, st, ws, {}, false);
  ASSERT_EQ(ins.status, StepStatus::converged) << ins.cause;

  // the alignment's frames, each followed by the plan's penetration check
  const FrameSettings fs = alignment_frame_settings(*m, s, st.arm.q_r);
  // every target's alignment from the post-insertion state, 30 frames each: a frame counts as
  // stable when its contact count equals the previous frame's (the buffers then have their sizes)
  const CoupledState after_insertion = st;
  int stable = 0;
  long worst = 0, total = 0;
  ASSERT_FALSE(m->targets.empty());
  for (size_t t = 0; t < m->targets.size(); ++t) {
    st = after_insertion;
    const EffectorTask task = alignment_task(*m, s, static_cast<int>(t));
    int prev_contacts = -1;
    for (int frame = 0; frame < 30; ++frame) {
      const long before = g_allocs.load();
      g_counting = true;
      const FrameReport f = step_frame(m->sys, st, fs, task, ws);
      contact_min_gap(m->sys, st, ws);
      g_counting = false;
      const long n = g_allocs.load() - before;
      ASSERT_TRUE(f.status.ok()) << f.status.cause;
      if (f.num_contacts == prev_contacts) {
        ++stable;
        total += n;
        worst = std::max(worst, n);
      }
      std::printf("  target %zu frame %2d: %2d contacts, %ld allocations\n", t, frame, f.num_contacts, n);
      prev_contacts = f.num_contacts;
    }
  }
  ASSERT_GT(stable, 20);
  std::printf("  stable-contact frames: %d, allocations per frame: mean %.1f, worst %ld\n", stable,
              static_cast<double>(total) / stable, worst);
  RecordProperty("worst_allocations_per_stable_frame", static_cast<int>(worst));

  // the phases on their own, at the state after the last frame (the workspace is warm)
  auto count = [](auto&& f) {
    const long before = g_allocs.load();
    g_counting = true;
    f();
    g_counting = false;
    return g_allocs.load() - before;
  };
  const double h = fs.h;
  const long arm_assembly = count([&] { (void)m->arm->assemble(st.arm, h, ws.arm); });
  const long tissue_assembly = count([&] { (void)m->tissue->assemble(st.tissue, h, ws.tissue); });
  VecX x(ws.arm.b.size());
  const long arm_solve = count([&] { ws.arm.chol.solve(ws.arm.b, x); });
  const long collision = count([&] {
    detect_contacts(ws.bvh, ws.samples_W, m->sys.probe_radius, m->sys.contact, ws.contacts);
  });
  std::printf("  phases: arm assembly+factorization %ld, tissue assembly+factorization %ld, "
              "one CHOLMOD solve %ld, collision %ld\n",
              arm_assembly, tissue_assembly, arm_solve, collision);
  // Issue 8: zero per frame once the contact set is stable. The frame's buffers (CHOLMOD's
  // factor and solve workspaces, the QPCC's and the active-set QP's results and scratch, the
  // frame workspace) are sized by the first frame of a size and reused after that.
  EXPECT_EQ(arm_assembly, 0);
  EXPECT_EQ(tissue_assembly, 0);
  EXPECT_EQ(arm_solve, 0);
  EXPECT_EQ(collision, 0);
  EXPECT_EQ(worst, 0) << "heap allocations in a frame with a stable contact set";
}

INSTANTIATE_TEST_SUITE_P(
    Scenes, FrameAllocations,
    ::testing::Values(std::vector<std::string>{},
                      std::vector<std::string>{"soft_part.cylinder.layers=14",
                                               "soft_part.cylinder.nodes_per_layer=25",
                                               "patient.grid_nodes=[8,7,5]"}),
    [](const ::testing::TestParamInfo<std::vector<std::string>>& info) {
      return info.param.empty() ? std::string("DefaultScene") : std::string("RefinedScene");
    });

// The frame's solver calls — factorization, half solves, inverse_gram_rows and the products with
// its kept forward solve — allocate nothing once warm, with hyplan's kernel and with CHOLMOD's
// (simplicial factor: cholmod_solve2's workspace must keep its label between calls; found by
// review). CHOLMOD's supernodal numeric factorization itself allocates and is not counted here.
TEST(SolverAllocations, HalfSolvesAndKeptForwardSolveAllocateNothing) {
  // a 7-point 6×6×6 grid Laplacian plus the identity: SPD, simplicial under CHOLMOD's rule
  const int g = 6, n = g * g * g;
  std::vector<Triplet> t;
  auto id = [g](int i, int j, int k) { return i + g * (j + g * k); };
  for (int k = 0; k < g; ++k)
    for (int j = 0; j < g; ++j)
      for (int i = 0; i < g; ++i) {
        const int r = id(i, j, k);
        t.emplace_back(r, r, 7.0);
        const int nb[3] = {i + 1 < g ? id(i + 1, j, k) : -1, j + 1 < g ? id(i, j + 1, k) : -1,
                           k + 1 < g ? id(i, j, k + 1) : -1};
        for (int q : nb) {
          if (q < 0) continue;
          t.emplace_back(r, q, -1.0);
          t.emplace_back(q, r, -1.0);
        }
      }
  SpMat A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  for (FactorKernel kernel : {FactorKernel::supernodal, FactorKernel::cholmod}) {
    CholmodSolver s;
    s.set_kernel(kernel);
    ASSERT_TRUE(s.compute(A).ok());
    const bool count_factorization = kernel == FactorKernel::supernodal || !s.supernodal();
    std::vector<int> rows;
    for (int r = n - 1; r >= 0; r -= 13) rows.push_back(r);
    MatX Bs = MatX::Ones(static_cast<Eigen::Index>(rows.size()), 5), G(5, 5);
    VecX b = VecX::Ones(n), z, x(n), out(5), c = VecX::Ones(5);
    auto frame = [&] {
      if (count_factorization) {
        EXPECT_TRUE(s.factorize(A).ok());
      }
      s.lower_solve(b, z);
      s.inverse_gram_rows(rows, Bs, G);
      s.gram_rhs_dot(z, out);
      s.gram_rhs_add(c, 0.5, z);
      s.upper_solve(z, x);
      s.solve(b, x);
    };
    frame();
    frame();
    const long before = g_allocs.load();
    g_counting = true;
    frame();
    g_counting = false;
    EXPECT_EQ(g_allocs.load() - before, 0) << s.kernel_name() << (s.supernodal() ? " supernodal" : " simplicial");
  }
}
