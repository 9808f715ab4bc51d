// Refit + contact query for a rectum-like tube against a 40-sample capsule (DESIGN.md §3 step 3).
// Mesh sizes: 2k, 20k, 200k triangles (Arg = number of faces, approximately).

#include <cmath>
#include <vector>

#include <benchmark/benchmark.h>

#include "../collision/mesh_fixtures.hpp"
#include "hyplan/collision/probe_contact.hpp"

using namespace hyplan;

namespace {

constexpr double kTubeRadius = 0.015;  // [m]
constexpr double kTubeLength = 0.15;
constexpr double kProbeRadius = 0.01;  // 20 mm probe

// na × nl quads → 2 na nl faces; keep the quads roughly square
TriangleMesh rectum(int faces) {
  const int na = int(std::lround(std::sqrt(faces / 2.0 * 2 * M_PI * kTubeRadius / kTubeLength)));
  const int nl = int(std::lround(faces / 2.0 / na));
  return test::tube(kTubeRadius, kTubeLength, na, nl);
}

// two wall shapes to alternate: a moving radial bulge (the probe pushing the wall)
std::vector<MatX3> wall_frames(const MatX3& V) {
  std::vector<MatX3> frames;
  for (double phase : {0.0, 1.0}) {
    MatX3 W = V;
    for (int i = 0; i < V.rows(); ++i) {
      const double s = 1.0 + 0.1 * std::sin(40.0 * V(i, 0) + phase) * (V(i, 2) > 0 ? 1.0 : 0.3);
      W(i, 1) *= s;
      W(i, 2) *= s;
    }
    frames.push_back(W);
  }
  return frames;
}

const MatX3& capsule() {
  static const MatX3 S = capsule_samples(Vec3(0.02, 0.0, 0.002), Vec3(0.13, 0.0, 0.0045), 40);
  return S;
}

void set_counters(benchmark::State& state, const TriangleMesh& m, size_t contacts) {
  state.counters["faces"] = double(m.F.rows());
  state.counters["contacts"] = double(contacts);
}

void BM_Build(benchmark::State& state) {
  const TriangleMesh m = rectum(int(state.range(0)));
  for (auto _ : state) {
    TriangleBvh bvh;
    bvh.build(m.V, m.F);
    benchmark::DoNotOptimize(bvh.num_nodes());
  }
  set_counters(state, m, 0);
}

void BM_Refit(benchmark::State& state) {
  const TriangleMesh m = rectum(int(state.range(0)));
  const std::vector<MatX3> frames = wall_frames(m.V);
  TriangleBvh bvh;
  bvh.build(m.V, m.F);
  size_t k = 0;
  for (auto _ : state) {
    bvh.refit(frames[k++ & 1]);
    benchmark::ClobberMemory();
  }
  set_counters(state, m, 0);
}

void BM_Query(benchmark::State& state) {
  const TriangleMesh m = rectum(int(state.range(0)));
  TriangleBvh bvh;
  bvh.build(m.V, m.F);
  bvh.refit(wall_frames(m.V)[0]);
  ContactOptions opts;
  std::vector<Contact> contacts;
  contacts.reserve(64);
  for (auto _ : state) {
    detect_contacts(bvh, capsule(), kProbeRadius, opts, contacts);
    benchmark::DoNotOptimize(contacts.data());
  }
  set_counters(state, m, contacts.size());
}

void BM_RefitAndQuery(benchmark::State& state) {
  const TriangleMesh m = rectum(int(state.range(0)));
  const std::vector<MatX3> frames = wall_frames(m.V);
  TriangleBvh bvh;
  bvh.build(m.V, m.F);
  ContactOptions opts;
  std::vector<Contact> contacts;
  contacts.reserve(64);
  size_t k = 0;
  for (auto _ : state) {
    bvh.refit(frames[k++ & 1]);
    detect_contacts(bvh, capsule(), kProbeRadius, opts, contacts);
    benchmark::DoNotOptimize(contacts.data());
  }
  set_counters(state, m, contacts.size());
}

// reference: the same 40 closest-point queries by brute force, no hierarchy
void BM_BruteForceQuery(benchmark::State& state) {
  const TriangleMesh m = rectum(int(state.range(0)));
  const MatX3 W = wall_frames(m.V)[0];
  const double reach = ContactOptions{}.alarm_distance + kProbeRadius;
  int found = 0;
  for (auto _ : state) {
    found = 0;
    for (int i = 0; i < capsule().rows(); ++i) {
      TriangleHit h;
      found += closest_triangle_brute_force(W, m.F, capsule().row(i).transpose(), reach, h);
    }
    benchmark::DoNotOptimize(found);
  }
  set_counters(state, m, size_t(found));
}

}  // namespace

BENCHMARK(BM_Build)->Arg(2000)->Arg(20000)->Arg(200000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Refit)->Arg(2000)->Arg(20000)->Arg(200000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Query)->Arg(2000)->Arg(20000)->Arg(200000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_RefitAndQuery)->Arg(2000)->Arg(20000)->Arg(200000)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_BruteForceQuery)->Arg(2000)->Arg(20000)->Unit(benchmark::kMicrosecond);
