// `hyplan bench SCENE.yaml [--frames N]`: times the plan's inverse frames (insertion, then the
// alignment on each target from the post-insertion state) and prints JSON on stdout.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <fstream>
#include <string>
#include <vector>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/core/cpu.hpp"
#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

namespace hyplan::cli {

namespace {
struct Series {
  std::vector<double> v;
  void add(double x) { v.push_back(x); }
  double quantile(double q) const {
    if (v.empty()) return 0;
    std::vector<double> s = v;
    std::sort(s.begin(), s.end());
    return s[std::min(s.size() - 1, static_cast<size_t>(q * static_cast<double>(s.size())))];
  }
  nlohmann::json summary() const {
    double sum = 0;
    for (double x : v) sum += x;
    return {{"median", quantile(0.5)}, {"p90", quantile(0.9)},
            {"mean", v.empty() ? 0.0 : sum / static_cast<double>(v.size())}};
  }
};

// peak resident set size of this process [MiB] (Linux /proc)
double peak_rss_mib() {
  std::ifstream f("/proc/self/status");
  std::string key;
  while (f >> key) {
    if (key == "VmHWM:") {
      double kb = 0;
      f >> kb;
      return kb / 1024.0;
    }
    f.ignore(1 << 20, '\n');
  }
  return 0;
}
}  // namespace

void add_bench(CLI::App& app) {
  struct Args {
    std::string scene;
    std::vector<std::string> set;
    int frames = 0;
    std::string kernel = "supernodal";
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "bench",
      "Time the plan's inverse frames on a scene: the insertion, then the alignment on each "
      "target from the post-insertion state (no bed search, no output files). Prints JSON: frame "
      "time median/p90/mean, the per-phase split, constraint counts, QP iterations, how many "
      "frames factorized the tissue, the factor kernels and the processor features they chose "
      "from.");
  c->add_option("SCENE", a->scene, "scene file (YAML, docs/scene-format.md)")->required();
  c->add_option("--set", a->set, "override a scene field: path=value (repeatable)");
  c->add_option("--frames", a->frames, "stop after N frames (0: all the plan's frames)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  c->add_option("--factor-kernel", a->kernel,
                "numeric factorization: hyplan's supernodal kernel or CHOLMOD's own (for comparison)")
      ->check(CLI::IsMember({"supernodal", "cholmod"}))
      ->capture_default_str();
  c->callback([a] {
    using Clock = std::chrono::steady_clock;
    const scene::SceneSpec sc = scene::load_scene(a->scene, a->set);
    const scene::SceneAssets assets = scene::load_scene_assets(sc);
    const auto t_build = Clock::now();
    const auto m = scene::build_plan_model(sc, assets, 0.0);
    const double build_ms =
        std::chrono::duration<double, std::milli>(Clock::now() - t_build).count();
    const PlanSettings ps = scene::plan_settings(sc);
    std::atomic<bool> stop{false};
    Series frame, assembly, factor, factor_arm, factor_tissue, free_motion, collision, w, qp, correction, rows, contacts, iters;
    int n = 0;
    PlanOptions opt;
    opt.interrupt = &stop;
    opt.observer = [&](const std::string&, int, const PlanModel&, const CoupledState&,
                       const FrameReport& f) {
      assembly.add(f.t_assembly_ms - f.t_factor_ms);
      factor.add(f.t_factor_ms);
      factor_arm.add(f.t_factor_arm_ms);
      factor_tissue.add(f.t_factor_tissue_ms);
      free_motion.add(f.t_free_ms);
      collision.add(f.t_collision_ms);
      w.add(f.t_w_ms);
      qp.add(f.t_solve_ms);
      correction.add(f.t_correction_ms);
      frame.add(f.t_assembly_ms + f.t_free_ms + f.t_collision_ms + f.t_w_ms + f.t_solve_ms +
                f.t_correction_ms);
      rows.add(f.num_actuators + f.num_contacts + f.num_effector_rows);
      contacts.add(f.num_contacts);
      iters.add(f.solver_iterations);
      if (a->frames > 0 && ++n >= a->frames) stop.store(true);
    };
    const auto t0 = Clock::now();
    CoupledState s0 = initial_coupled_state(m->sys);
    const FactorKernel kernel = a->kernel == "cholmod" ? FactorKernel::cholmod : FactorKernel::supernodal;
    auto workspace = [&] {
      FrameWorkspace w = make_frame_workspace(m->sys);
      w.arm.chol.set_kernel(kernel);
      w.tissue.chol.set_kernel(kernel);
      return w;
    };
    // as the plan does it: a fresh workspace for each target's alignment (no factor carried over;
    // the analyses are copied from the insertion's)
    FrameWorkspace ws = workspace();
    run_insertion(*m, ps, s0, ws, opt, true);
    long tissue_factorizations = ws.tissue.factorizations, tissue_skipped = ws.tissue.assemblies_skipped;
    if (!stop.load()) ws = make_frame_workspace(m->sys, ws);  // as the plan: only the analyses kept
    FrameWorkspace aligned;  // the last target's (its factors are reported; the insertion's if none ran)
    const FrameWorkspace* last = &ws;
    for (int t = 0; t < static_cast<int>(m->targets.size()) && !stop.load(); ++t) {
      CoupledState s = s0;
      aligned = make_frame_workspace(m->sys, ws);  // the insertion's analyses copied, as the plan does
      last = &aligned;
      run_alignment(*m, ps, t, s, aligned, opt, true);
      tissue_factorizations += aligned.tissue.factorizations;
      tissue_skipped += aligned.tissue.assemblies_skipped;
    }
    const double wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
    nlohmann::json j;
    j["scene"] = a->scene;
    j["frames"] = static_cast<int>(frame.v.size());  // the frames the plan kept (timed)
    // every frame tried, the step control's rejected ones too (each assembles the tissue once)
    j["frames_tried"] = tissue_factorizations + tissue_skipped;
    j["arm_dofs"] = m->arm->num_dofs();
    j["cylinder_nodes"] = m->arm->cylinder().num_nodes();
    j["grid_nodes"] = m->tissue->num_nodes();
    j["median_frame_ms"] = frame.quantile(0.5);
    j["p90_frame_ms"] = frame.quantile(0.9);
    j["mean_frame_ms"] = frame.summary()["mean"];
    // how many frames factorized the tissue (it keeps its factor while its tangent is unchanged,
    // or turned less than patient.tangent_refresh_angle)
    j["tissue_factorizations"] = tissue_factorizations;
    j["tissue_assemblies_skipped"] = tissue_skipped;  // unchanged state: nothing to do
    j["tangent_refresh_angle"] = m->tissue->params().tangent_refresh_angle;
    j["split_median_ms"] = {{"assembly", assembly.quantile(0.5)},
                            {"factorization", factor.quantile(0.5)},
                            {"factorization_arm", factor_arm.quantile(0.5)},
                            {"factorization_tissue", factor_tissue.quantile(0.5)},
                            {"free_motion", free_motion.quantile(0.5)},
                            {"collision", collision.quantile(0.5)},
                            {"rows_and_W", w.quantile(0.5)},
                            {"qp_gs", qp.quantile(0.5)},
                            {"correction", correction.quantile(0.5)}};
    // the factors: kernel, size, layout, and whether the constraint coordinates were ordered last
    auto factor_json = [](const CholmodSolver& c) {
      return nlohmann::json{{"kernel", c.kernel_name()},
                            {"rows", c.rows()},
                            {"nnz_L", c.factor_nonzeros()},
                            {"supernodal", c.supernodal()},
                            {"ordering", c.ordering()},
                            {"constraint_rows_last", c.eliminates_last()}};
    };
    j["factors"] = {{"arm", factor_json(last->arm.chol)}, {"tissue", factor_json(last->tissue.chol)}};
    j["blas"] = CholmodSolver::blas();
    // what the kernels chose from: AVX2 + FMA kernels where the processor has them, the AVX-512
    // ones (factor tiles, rotated stiffness blocks) where its 512-bit FMAs run at full width
    j["cpu"] = {{"avx2_fma", cpu_has_avx2_fma()},
                {"avx512f", cpu_has_avx512f()},
                {"wide_fma_pays", cpu_wide_fma_pays()}};
    j["constraints"] = rows.summary();
    j["contacts"] = contacts.summary();
    j["qp_iterations"] = iters.summary();
    j["frames_wall_s"] = wall_s;
    j["model_build_ms"] = build_ms;
    j["peak_rss_mib"] = peak_rss_mib();
    print_json(j);
    exit_code = kExitOk;
  });
}

}  // namespace hyplan::cli
