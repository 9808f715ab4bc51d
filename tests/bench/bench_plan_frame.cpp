// One inverse (QPCC) frame of the default scene at paper scale, after the insertion: 5 joints,
// 176-node cylinder, 196-node grid with the voxelized prostate and bone, ~45 contact rows.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"

using namespace hyplan;

namespace {
void BM_AlignmentFrame(benchmark::State& st) {
  const auto path = std::filesystem::path(__FILE__).parent_path() / "../../data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc = scene::load_scene(path.string());
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  const auto m = scene::build_plan_model(sc, assets, 0.0);
  const PlanSettings ps = scene::plan_settings(sc);
  CoupledState s0 = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  run_insertion(*m, ps, s0, ws, {}, false);
  FrameSettings fs;
  fs.inverse = true;
  fs.quasi_static = true;
  fs.force_max = ps.force_max;
  fs.epsilon = ps.epsilon;
  EffectorTask task;
  task.kind = EffectorTask::Kind::needle_line;
  task.target = &m->targets[0].map;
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
  st.counters["qpcc_ms"] = f.t_solve_ms;
}
BENCHMARK(BM_AlignmentFrame)->Unit(benchmark::kMillisecond);

// The direct-mode contact frame (issue 5): after the insertion the joints are held and pushed by
// 2 mrad on the shoulder; projected Gauss-Seidel on the actuator + contact MCP.
void BM_DirectContactFrame(benchmark::State& st) {
  const auto path = std::filesystem::path(__FILE__).parent_path() / "../../data/scenes/prostate_biopsy.yaml";
  const scene::SceneSpec sc = scene::load_scene(path.string());
  const scene::SceneAssets assets = scene::load_scene_assets(sc);
  const auto m = scene::build_plan_model(sc, assets, 0.0);
  const PlanSettings ps = scene::plan_settings(sc);
  CoupledState s0 = initial_coupled_state(m->sys);
  FrameWorkspace ws = make_frame_workspace(m->sys);
  run_insertion(*m, ps, s0, ws, {}, false);
  FrameSettings fs;
  fs.q_target = s0.arm.q_r;
  fs.q_target(1) += 0.002;
  FrameReport f;
  for (auto _ : st) {
    st.PauseTiming();
    CoupledState s = s0;
    st.ResumeTiming();
    f = step_frame(m->sys, s, fs, EffectorTask{}, ws);
  }
  st.counters["rows"] = f.num_actuators + f.num_contacts;
  st.counters["contacts"] = f.num_contacts;
  st.counters["collision_ms"] = f.t_collision_ms;
  st.counters["W_ms"] = f.t_w_ms;
  st.counters["gs_ms"] = f.t_solve_ms;
  st.counters["gs_sweeps"] = f.solver_iterations;
}
BENCHMARK(BM_DirectContactFrame)->Unit(benchmark::kMillisecond);
}  // namespace
