// FK + tip Jacobian of the default arm and the chain+rigid mapping of a 16-node layer.
#include <benchmark/benchmark.h>

#include <string>

#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/mapping/rigid_mapping.hpp"

using namespace hyplan;

namespace {

// tests/bench/CMakeLists.txt passes no source-dir definition: find data/ from this file's path.
std::string source_dir() {
  const std::string here = __FILE__;
  return here.substr(0, here.rfind("tests/bench/"));
}
const std::string kArm5 = source_dir() + "data/robots/arm5.urdf";

void BM_Arm5ForwardKinematicsAndJacobian(benchmark::State& state) {
  const auto chain = kinematics::load_serial_chain(kArm5, "base_link", "tool0");
  kinematics::ChainData data(chain);
  MatX J(6, 5);
  VecX q(5);
  q << 0.1, 0.2, -0.3, 0.1, -0.1;
  for (auto _ : state) {
    q(0) += 1e-9;
    kinematics::forward_kinematics(chain, q, data);
    kinematics::tip_jacobian(chain, data, J);
    benchmark::DoNotOptimize(J.data());
  }
}
BENCHMARK(BM_Arm5ForwardKinematicsAndJacobian);

void BM_Arm5ChainRigidLayer(benchmark::State& state) {
  auto chain = kinematics::load_serial_chain(kArm5, "base_link", "tool0");
  MatX3 r(16, 3);
  for (int i = 0; i < 16; ++i) r.row(i) << 0.01 * (i % 4) - 0.015, 0.01 * (i / 4) - 0.015, 0.0;
  const mapping::ChainRigidMapping m(mapping::ChainMapping(std::move(chain)),
                                     mapping::RigidMapping(r));
  auto data = m.chain_mapping().make_data();
  VecX q(5);
  q << 0.1, 0.2, -0.3, 0.1, -0.1;
  const VecX f = VecX::Ones(48);
  for (auto _ : state) {
    const VecX x = m.apply(q, data);
    const SpMat J = m.jacobian(data);
    const VecX tau = m.apply_jt(data, f);
    benchmark::DoNotOptimize(x.data());
    benchmark::DoNotOptimize(tau.data());
    benchmark::DoNotOptimize(J.valuePtr());
  }
}
BENCHMARK(BM_Arm5ChainRigidLayer);

}  // namespace
