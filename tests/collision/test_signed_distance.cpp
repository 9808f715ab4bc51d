#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "collision/mesh_fixtures.hpp"
#include "hyplan/collision/signed_distance.hpp"
#include "hyplan/core/check.hpp"

using namespace hyplan;

namespace {

// sign agrees with the winding number, magnitude with the unsigned distance
void check_against_winding(const MeshSignedDistance& sdf, const MatX3& V, const MatX3i& F,
                           std::mt19937& rng, double box, int& regions_hit) {
  std::uniform_real_distribution<double> u(-box, box);
  std::uniform_int_distribution<int> pick(0, int(V.rows()) - 1);
  std::normal_distribution<double> g(0.0, 1.0);
  unsigned seen = 0;
  for (int q = 0; q < 600; ++q) {
    // half uniform, half close to a vertex (vertex and edge regions, concave parts)
    Vec3 p(u(rng), u(rng), u(rng));
    if (q % 2) p = V.row(pick(rng)).transpose() + 0.02 * box * Vec3(g(rng), g(rng), g(rng));
    const double w = winding_number(V, F, p);
    if (std::abs(w - std::round(w)) > 1e-6) continue;  // on the surface
    TriangleHit h;
    double sd = 0.0;
    ASSERT_TRUE(sdf.signed_distance(p, 1e9, sd, &h));
    seen |= 1u << int(h.region);
    if (std::abs(sd) < 1e-12) continue;
    EXPECT_EQ(sd < 0.0, std::lround(w) != 0) << p.transpose() << " w=" << w << " sd=" << sd;
    EXPECT_EQ(sd, std::copysign(std::sqrt(h.squared_distance), sd));
    EXPECT_EQ(sdf.inside(p), sd < 0.0);
  }
  regions_hit = __builtin_popcount(seen);
}

}  // namespace

TEST(SignedDistance, SignMatchesWindingNumberOnSphereAndTorus) {
  std::mt19937 rng(9);
  int regions = 0;
  const TriangleMesh s = test::icosphere(0.03, 2);
  MeshSignedDistance sdf;
  sdf.build(s.V, s.F, "sphere");
  check_against_winding(sdf, s.V, s.F, rng, 0.045, regions);
  EXPECT_GE(regions, 5);
  EXPECT_LT(sdf.signed_distance(Vec3::Zero()), -0.029);
  EXPECT_NEAR(sdf.signed_distance(Vec3(0.05, 0, 0)), 0.02, 1e-3);

  // a torus has saddle (non-convex) vertices; deform it for good measure
  TriangleMesh t = test::torus(0.05, 0.02, 30, 14);
  MeshSignedDistance tor;
  tor.build(t.V, t.F, "torus");
  check_against_winding(tor, t.V, t.F, rng, 0.075, regions);
  EXPECT_GE(regions, 5);  // vertex and edge regions exercised, not only faces
  MatX3 W = t.V;
  for (int i = 0; i < W.rows(); ++i) W(i, 2) += 0.01 * std::sin(60.0 * W(i, 0));
  tor.refit(W);
  check_against_winding(tor, W, t.F, rng, 0.075, regions);
  EXPECT_TRUE(tor.inside(Vec3(0.05, 0, 0.01 * std::sin(3.0))));
  EXPECT_FALSE(tor.inside(Vec3::Zero()));  // the hole
}

TEST(SignedDistance, InwardOrientedMeshStillNegativeInside) {
  TriangleMesh s = test::icosphere(1.0, 1);
  s.F.col(1).swap(s.F.col(2));
  MeshSignedDistance sdf;
  sdf.build(s.V, s.F);
  EXPECT_TRUE(sdf.inside(Vec3(0.1, 0.2, -0.3)));
  EXPECT_FALSE(sdf.inside(Vec3(1.1, 0.2, -0.3)));
}

TEST(SignedDistance, RejectsOpenMeshesByName) {
  const TriangleMesh t = test::tube(0.02, 0.1, 8, 2);
  MeshSignedDistance sdf;
  try {
    sdf.build(t.V, t.F, "prostate.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("prostate.stl"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("boundary edges"), std::string::npos) << e.what();
  }
}
