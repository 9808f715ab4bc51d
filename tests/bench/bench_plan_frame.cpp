// Frames of the default scene at paper scale, after the insertion: 5 joints, 176-node cylinder,
// 196-node grid with the voxelized prostate and bone, ~45 contact rows.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "hyplan/collision/probe_contact.hpp"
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
  a.time_frame(st, alignment_frame_settings(*a.m, a.ps, a.s0.arm.q_r), alignment_task(*a.m, a.ps, 0));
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
// The frame's collision query alone (step 3 of the frame), on the lumen wall and probe samples of
// the post-insertion state: the multi-side query (max_per_sample 4) of every frame.
void BM_ContactQueryAfterInsertion(benchmark::State& st) {
  AfterInsertion a;
  std::vector<Contact> contacts;
  contacts.reserve(256);
  for (auto _ : st) {
    detect_contacts(a.ws.bvh, a.ws.samples_W, a.m->sys.probe_radius, a.m->sys.contact, contacts);
    benchmark::DoNotOptimize(contacts.data());
  }
  st.counters["samples"] = double(a.ws.samples_W.rows());
  st.counters["contacts"] = double(contacts.size());
  st.counters["faces"] = double(a.ws.bvh.num_faces());
}
BENCHMARK(BM_ContactQueryAfterInsertion)->Unit(benchmark::kMicrosecond);
}  // namespace
namespace {
// The same query on 64 sample sets, each the post-insertion samples moved by up to ±1 mm (fixed
// pseudo-random offsets): a loop over one query lets the branch predictor learn its every branch,
// which a frame's query, on new positions after other work, does not get.
void BM_ContactQueryVaried(benchmark::State& st) {
  AfterInsertion a;
  std::vector<MatX3> sets;
  unsigned seed = 12345;
  auto uniform = [&seed] {
    seed = seed * 1664525u + 1013904223u;
    return double(seed >> 8) / double(1u << 24) * 2.0 - 1.0;
  };
  for (int k = 0; k < 64; ++k) {
    MatX3 S = a.ws.samples_W;
    for (Eigen::Index i = 0; i < S.size(); ++i) S.data()[i] += 1e-3 * uniform();
    sets.push_back(S);
  }
  std::vector<Contact> contacts;
  contacts.reserve(256);
  size_t k = 0, found = 0;
  for (auto _ : st) {
    detect_contacts(a.ws.bvh, sets[k++ & 63], a.m->sys.probe_radius, a.m->sys.contact, contacts);
    found += contacts.size();
    benchmark::DoNotOptimize(contacts.data());
  }
  st.counters["contacts"] = double(found) / double(k);
}
BENCHMARK(BM_ContactQueryVaried)->Unit(benchmark::kMicrosecond);
}  // namespace
