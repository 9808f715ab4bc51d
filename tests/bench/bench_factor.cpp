// Numeric factorization and compliance solves of the default scene's two systems (after the
// insertion): A_q (hybrid arm) and A_p (tissue grid with the embedded organs).
//   HYPLAN_BENCH_SET="soft_part.cylinder.layers=88;patient.grid_nodes=[14,14,8]" bench_factor
// runs them on the scene with those `--set` overrides (';'-separated), e.g. the ×8 model of
// docs/performance.md's scaling study.
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <sstream>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;

namespace {
struct Fixture {
  std::unique_ptr<PlanModel> m;
  CoupledState s;
  FrameWorkspace ws;
  static Fixture& get() {
    static Fixture f = [] {
      Fixture x;
      const auto path =
          std::filesystem::path(__FILE__).parent_path() / "../../data/scenes/prostate_biopsy.yaml";
      std::vector<std::string> overrides;
      if (const char* env = std::getenv("HYPLAN_BENCH_SET")) {
        std::istringstream is(env);
        for (std::string o; std::getline(is, o, ';');)
          if (!o.empty()) overrides.push_back(o);
      }
      const scene::SceneSpec sc = scene::load_scene(path.string(), overrides);
      const scene::SceneAssets assets = scene::load_scene_assets(sc);
      x.m = scene::build_plan_model(sc, assets, 0.0);
      const PlanSettings ps = scene::plan_settings(sc);
      x.s = initial_coupled_state(x.m->sys);
      x.ws = make_frame_workspace(x.m->sys);
      run_insertion(*x.m, ps, x.s, x.ws, {}, false);
      return x;
    }();
    return f;
  }
};

void BM_ArmAssemble(benchmark::State& st) {
  Fixture& f = Fixture::get();
  for (auto _ : st) f.m->arm->assemble(f.s.arm, 0.01, f.ws.arm);
  st.counters["factor_ms"] = f.ws.arm.t_factor_ms;
  st.counters["nnz_A"] = static_cast<double>(f.ws.arm.A.nonZeros());
  st.counters["nnz_L"] = static_cast<double>(f.ws.arm.chol.factor_nonzeros());
}
// The whole assembly of a contact frame: forgetting the last state and the factor makes every
// call rotate, assemble and factorize as when the tissue has moved (otherwise assemble() would
// see the same state and return at once).
void BM_TissueAssemble(benchmark::State& st) {
  Fixture& f = Fixture::get();
  for (auto _ : st) {
    f.ws.tissue.assembled_for = 0;
    f.ws.tissue.factored_for = 0;
    f.m->tissue->assemble(f.s.tissue, 0.01, f.ws.tissue);
  }
  st.counters["factor_ms"] = f.ws.tissue.t_factor_ms;
  st.counters["nnz_A"] = static_cast<double>(f.ws.tissue.A.nonZeros());
  st.counters["nnz_L"] = static_cast<double>(f.ws.tissue.chol.factor_nonzeros());
}
void BM_TissueFactorize(benchmark::State& st) {
  Fixture& f = Fixture::get();
  f.m->tissue->assemble(f.s.tissue, 0.01, f.ws.tissue);
  for (auto _ : st) f.ws.tissue.chol.factorize(f.ws.tissue.A);
}
// As in a frame: the arm's assembly and factorization (untimed) before each tissue
// factorization. Warm in the loop above, the tissue factorization runs ~15–20 % slower after other
// code than after itself (docs/performance.md): this is the figure the frames see.
void BM_TissueFactorizeAfterArm(benchmark::State& st) {
  Fixture& f = Fixture::get();
  f.m->tissue->assemble(f.s.tissue, 0.01, f.ws.tissue);
  for (auto _ : st) {
    st.PauseTiming();
    f.m->arm->assemble(f.s.arm, 0.01, f.ws.arm);
    st.ResumeTiming();
    f.ws.tissue.chol.factorize(f.ws.tissue.A);
  }
}
void BM_ArmFactorize(benchmark::State& st) {
  Fixture& f = Fixture::get();
  f.m->arm->assemble(f.s.arm, 0.01, f.ws.arm);
  for (auto _ : st) f.ws.arm.chol.factorize(f.ws.arm.A);
}
BENCHMARK(BM_ArmAssemble)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_ArmFactorize)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TissueAssemble)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TissueFactorize)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TissueFactorizeAfterArm)->Unit(benchmark::kMillisecond);
}  // namespace

namespace {
// The compliance solves of one alignment frame's rows: tissue side W_p = H_p A_p⁻¹ H_pᵀ by one
// triangular solve (inverse_gram) against two full solves of all rows (the previous method).
struct FrameRows {
  MatX Hp;
  static FrameRows& get() {
    static FrameRows r = [] {
      Fixture& f = Fixture::get();
      CoupledState s = f.s;
      FrameSettings fs;
      fs.inverse = true;
      fs.quasi_static = true;
      EffectorTask task;
      task.kind = EffectorTask::Kind::needle_line;
      task.target = &f.m->targets[0].map;
      step_frame(f.m->sys, s, fs, task, f.ws);
      FrameRows x;
      x.Hp = f.ws.rows_p.dense(f.m->tissue->num_dofs());
      f.m->tissue->assemble(f.s.tissue, 0.01, f.ws.tissue);
      return x;
    }();
    return r;
  }
};
void BM_TissueComplianceGram(benchmark::State& st) {
  Fixture& f = Fixture::get();
  const MatX Ht = FrameRows::get().Hp.transpose();
  MatX G(Ht.cols(), Ht.cols());
  for (auto _ : st) f.ws.tissue.chol.inverse_gram(Ht, G);
  st.counters["rows"] = static_cast<double>(Ht.cols());
}
void BM_TissueComplianceFullSolves(benchmark::State& st) {
  Fixture& f = Fixture::get();
  const MatX Ht = FrameRows::get().Hp.transpose();
  MatX X(Ht.rows(), Ht.cols()), G(Ht.cols(), Ht.cols());
  for (auto _ : st) {
    f.ws.tissue.chol.solve_multi(Ht, X);
    G.noalias() = Ht.transpose() * X;
  }
}
BENCHMARK(BM_TissueComplianceGram)->Unit(benchmark::kMillisecond);
BENCHMARK(BM_TissueComplianceFullSolves)->Unit(benchmark::kMillisecond);
}  // namespace

namespace {
// One right-hand side through each system's factor: the back substitution x = P⁻ᵀ L⁻ᵀ z of the
// corrective motion, and the forward one z = L⁻¹ P b (in a frame, fused into the factorization).
// Both read all of L once.
void one_rhs_bench(benchmark::State& st, CholmodSolver& chol, bool upper) {
  const VecX b = VecX::LinSpaced(chol.rows(), -1.0, 1.0);
  VecX x(chol.rows());
  for (auto _ : st) {
    if (upper)
      chol.upper_solve(b, x);
    else
      chol.lower_solve(b, x);
    benchmark::DoNotOptimize(x.data());
  }
  st.counters["nnz_L"] = static_cast<double>(chol.factor_nonzeros());
}
// each factor, each half of the solve: BM_OneRhs/arm_upper, …/tissue_lower
void BM_OneRhs(benchmark::State& st, bool arm, bool upper) {
  Fixture& f = Fixture::get();
  if (arm)
    f.m->arm->assemble(f.s.arm, 0.01, f.ws.arm);
  else
    f.m->tissue->assemble(f.s.tissue, 0.01, f.ws.tissue);
  one_rhs_bench(st, arm ? f.ws.arm.chol : f.ws.tissue.chol, upper);
}
BENCHMARK_CAPTURE(BM_OneRhs, arm_upper, true, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_OneRhs, tissue_upper, false, true)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_OneRhs, arm_lower, true, false)->Unit(benchmark::kMicrosecond);
BENCHMARK_CAPTURE(BM_OneRhs, tissue_lower, false, false)->Unit(benchmark::kMicrosecond);
}  // namespace
