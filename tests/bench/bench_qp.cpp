// Benchmarks of the active-set QP on the Maros-Meszaros copies in tests/data/reference/qp, and of
// the QPCC (and the Gauss-Seidel contact guess) at the paper's scale: 5 actuators, 3 effector
// rows, ~60 contacts, random SPD compliance W. Run with --benchmark_repetitions to get medians
// (each benchmark below already asks for 5 repetitions and reports mean/median/stddev).
#include <benchmark/benchmark.h>

#include <Eigen/Dense>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <regex>
#include <string>

#include "hyplan/constraint/gauss_seidel.hpp"
#include "hyplan/qp/active_set_qp.hpp"
#include "hyplan/qp/qp_problem_io.hpp"
#include "hyplan/qp/qpcc.hpp"

using namespace hyplan;

namespace {

std::filesystem::path qp_dir() {
  if (const char* d = std::getenv("HYPLAN_TEST_DATA_DIR"))
    return std::filesystem::path(d) / "reference" / "qp";
  return std::filesystem::path(__FILE__).parent_path().parent_path() / "data" / "reference" / "qp";
}

void bm_maros_meszaros(benchmark::State& state, std::string path) {
  const qp::QpCase c = qp::read_qp_case(path);
  int iterations = 0;
  bool ok = true;
  for (auto _ : state) {
    const qp::QpResult r = qp::solve_qp(c.problem);
    benchmark::DoNotOptimize(r.x.data());
    iterations = r.iterations;
    ok = ok && r.status == qp::QpStatus::optimal;
  }
  state.counters["qp_iterations"] = iterations;
  state.counters["optimal"] = ok ? 1 : 0;
}

// paper-scale inverse problem: W = H A⁻¹ Hᵀ, rows ordered contacts, actuators, effectors
qp::QpccProblem paper_scale_qpcc(unsigned seed, int k = 5, int c = 60, int e = 3) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> N(0.0, 1.0);
  std::uniform_real_distribution<double> U(0.0, 1.0);
  const int rows = c + k + e, dofs = 3 * rows;
  MatX H = MatX::Zero(rows, dofs);
  for (int i = 0; i < rows; ++i)
    for (int t = 0; t < 6; ++t) H(i, static_cast<int>(U(gen) * dofs) % dofs) += N(gen);
  MatX B = MatX::Zero(dofs, dofs);
  for (int i = 0; i < dofs; ++i) {
    B(i, i) = 1.0 + U(gen);
    if (i + 1 < dofs) B(i + 1, i) = 0.5 * N(gen);
  }
  const MatX A = B * B.transpose();
  const MatX W = 1e-3 * H * A.llt().solve(H.transpose());  // m/N-like scale
  auto cols = [&](int r0, int nr) {
    MatX out(nr, k + c);
    out.leftCols(k) = W.block(r0, c, nr, k);
    out.rightCols(c) = W.block(r0, 0, nr, c);
    return out;
  };
  qp::QpccProblem p;
  p.W_c = cols(0, c);
  p.W_a = cols(c, k);
  p.W_e = cols(c + k, e);
  p.delta0_c = VecX::NullaryExpr(c, [&] { return 1e-3 * (-0.3 + U(gen)); });
  p.delta0_a = VecX::Zero(k);
  p.delta0_e = VecX::NullaryExpr(e, [&] { return 2e-3 * N(gen); });
  p.delta_a_lo = VecX::Constant(k, -0.01);
  p.delta_a_hi = VecX::Constant(k, 0.01);
  p.F_max = 5.0;
  p.epsilon = 1e-3;
  return p;
}

VecX contact_guess(const qp::QpccProblem& p) {
  const int c = p.c();
  const std::vector<constraint::RowType> types(c, constraint::RowType::signorini);
  constraint::GsSettings st;
  st.max_iterations = 2000;
  const MatX Wcc = p.W_c.rightCols(c);
  return constraint::solve_gauss_seidel(Wcc, p.delta0_c, types, st).lambda;
}

void bm_qpcc_paper_scale(benchmark::State& state) {
  const qp::QpccProblem p = paper_scale_qpcc(static_cast<unsigned>(state.range(0)));
  const VecX guess = contact_guess(p);
  qp::QpccResult r;
  for (auto _ : state) {
    r = qp::solve_qpcc(p, guess);
    benchmark::DoNotOptimize(r.lambda.data());
  }
  state.counters["pivots"] = r.pivots;
  state.counters["branch_qps"] = r.branches_solved;
  state.counters["qp_iterations"] = r.qp_iterations;
  state.counters["qp_outer"] = r.qp_outer_iterations;
  state.counters["feasible"] = r.feasible ? 1 : 0;
  state.counters["converged"] = r.stop == qp::QpccStop::converged ? 1 : 0;
}

void bm_gauss_seidel_contact_guess(benchmark::State& state) {
  const qp::QpccProblem p = paper_scale_qpcc(static_cast<unsigned>(state.range(0)));
  for (auto _ : state) {
    const VecX g = contact_guess(p);
    benchmark::DoNotOptimize(g.data());
  }
}

const bool registered = [] {
  const std::filesystem::path dir = qp_dir();
  std::ifstream in(dir / "index.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // names in index order ("name": "HS21", ...)
  const std::regex re("\"name\": \"([A-Z0-9_]+)\"");
  for (auto it = std::sregex_iterator(text.begin(), text.end(), re); it != std::sregex_iterator();
       ++it) {
    const std::string name = (*it)[1];
    benchmark::RegisterBenchmark(("qp/" + name).c_str(), bm_maros_meszaros,
                                 (dir / (name + ".json")).string())
        ->Unit(benchmark::kMicrosecond)
        ->Repetitions(5)
        ->ReportAggregatesOnly(true);
  }
  benchmark::RegisterBenchmark("qpcc/paper_scale_k5_e3_c60", bm_qpcc_paper_scale)
      ->DenseRange(1, 5)
      ->Unit(benchmark::kMicrosecond)
      ->Repetitions(5)
      ->ReportAggregatesOnly(true);
  benchmark::RegisterBenchmark("gauss_seidel/contact_guess_c60", bm_gauss_seidel_contact_guess)
      ->DenseRange(1, 5)
      ->Unit(benchmark::kMicrosecond)
      ->Repetitions(5)
      ->ReportAggregatesOnly(true);
  return true;
}();

}  // namespace
