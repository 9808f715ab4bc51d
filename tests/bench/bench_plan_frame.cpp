// Frames of the default scene at paper scale, after the insertion: 5 joints, 176-node cylinder,
// 196-node grid with the voxelized prostate and bone, ~45 contact rows.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;

namespace {
// The default scene's model and its state at the end of the insertion (step 1).
struct AfterInsertion {
  scene::SceneSpec sc;
  scene::SceneAssets assets;
  std::unique_ptr<PlanModel> m;
  PlanSettings ps;
  CoupledState s0;
  FrameWorkspace ws;
  AfterInsertion() {
    const auto path =
        std::filesystem::path(__FILE__).parent_path() / "../../data/scenes/prostate_biopsy.yaml";
    sc = scene::load_scene(path.string());
    assets = scene::load_scene_assets(sc);
    m = scene::build_plan_model(sc, assets, 0.0);
    ps = scene::plan_settings(sc);
    s0 = initial_coupled_state(m->sys);
    ws = make_frame_workspace(m->sys);
    run_insertion(*m, ps, s0, ws, {}, false);
  }
  // Times one frame from the post-insertion state (the state copy is not timed).
  FrameReport time_frame(benchmark::State& st, const FrameSettings& fs, const EffectorTask& task) {
    FrameReport f;
    for (auto _ : st) {
      st.PauseTiming();
      CoupledState s = s0;
      st.ResumeTiming();
      f = step_frame(m->sys, s, fs, task, ws);
    }
    st.counters["rows"] = f.num_actuators + f.num_contacts + f.num_effector_rows;
    st.counters["contacts"] = f.num_contacts;
    st.counters["assembly_ms"] = f.t_assembly_ms;
    st.counters["collision_ms"] = f.t_collision_ms;
    st.counters["W_ms"] = f.t_w_ms;
    st.counters["solve_ms"] = f.t_solve_ms;
    st.counters["solver_iterations"] = f.solver_iterations;
    return f;
  }
};

// One inverse (QPCC) alignment frame on the first target.
void BM_AlignmentFrame(benchmark::State& st) {
  AfterInsertion a;
  FrameSettings fs;
  fs.inverse = true;
  fs.quasi_static = true;
  fs.force_max = a.ps.force_max;
  fs.epsilon = a.ps.epsilon;
  EffectorTask task;
  task.kind = EffectorTask::Kind::needle_line;
  task.target = &a.m->targets[0].map;
  a.time_frame(st, fs, task);
}
BENCHMARK(BM_AlignmentFrame)->Unit(benchmark::kMillisecond);

// The direct-mode contact frame (issue 5): the joints are held and pushed by 2 mrad on the
// shoulder; projected Gauss-Seidel on the actuator + contact MCP.
void BM_DirectContactFrame(benchmark::State& st) {
  AfterInsertion a;
  FrameSettings fs;
  fs.q_target = a.s0.arm.q_r;
  fs.q_target(1) += 0.002;
  a.time_frame(st, fs, EffectorTask{});
}
BENCHMARK(BM_DirectContactFrame)->Unit(benchmark::kMillisecond);
}  // namespace
