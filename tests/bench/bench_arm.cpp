// One frame of the hybrid arm alone at paper scale (5 joints, 176-node cylinder): assembly of
// A_q/b_q (eq. 7), CHOLMOD factorization, free-motion solve and actuator Schur complement.
#include <benchmark/benchmark.h>

#include <filesystem>

#include "hyplan/model/arm_step.hpp"

using namespace hyplan;

namespace {
HybridArmParams params() {
  HybridArmParams p;
  const auto urdf = std::filesystem::path(__FILE__).parent_path() / "../../data/robots/arm5.urdf";
  p.chain = kinematics::load_serial_chain(urdf.string(), "base_link", "tool0");
  p.q0 = (VecX(5) << 0.1, -0.3, 0.5, -0.2, 0.1).finished();
  p.fem.damping = {0.1, 0.01};
  return p;
}

void BM_ArmAssembleFactor(benchmark::State& st) {
  const HybridArm arm(params());
  ArmState s = arm.initial_state();
  ArmWorkspace ws = arm.make_workspace();
  for (auto _ : st) benchmark::DoNotOptimize(arm.assemble(s, 0.01, ws));
  st.SetLabel("443 dofs");
}
BENCHMARK(BM_ArmAssembleFactor)->Unit(benchmark::kMicrosecond);

void BM_ArmFrameJointsHeld(benchmark::State& st) {
  const HybridArm arm(params());
  ArmState s = arm.initial_state();
  ArmWorkspace ws = arm.make_workspace();
  ArmStepWorkspace sws;
  const VecX hold = s.q_r;
  for (auto _ : st) benchmark::DoNotOptimize(step_arm(arm, s, 0.01, &hold, ws, sws));
  st.SetLabel("assemble + factor + free motion + 5 actuator rows + correction");
}
BENCHMARK(BM_ArmFrameJointsHeld)->Unit(benchmark::kMicrosecond);
}  // namespace
