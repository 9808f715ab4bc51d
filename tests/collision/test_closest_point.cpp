#include <algorithm>
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <tuple>
#include <Eigen/Eigenvalues>

#include "hyplan/collision/closest_point.hpp"

using namespace hyplan;

namespace {

// Euclidean projection onto the probability simplex {λ ≥ 0, Σλ = 1}
Vec3 project_simplex(const Vec3& u) {
  Vec3 s = u;
  std::sort(s.data(), s.data() + 3, std::greater<double>());
  double cum = 0.0, theta = 0.0;
  for (int j = 0; j < 3; ++j) {
    cum += s[j];
    const double t = (cum - 1.0) / (j + 1);
    if (s[j] - t > 0) theta = t;
  }
  return (u.array() - theta).cwiseMax(0.0);
}

// reference: accelerated projected gradient on min ‖T λ − p‖² over the simplex
Vec3 reference_bary(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  Mat3 T;
  T << a, b, c;
  const Mat3 G = T.transpose() * T;
  const Vec3 g0 = T.transpose() * p;
  const double L = 2.0 * Eigen::SelfAdjointEigenSolver<Mat3>(G).eigenvalues().maxCoeff();
  Vec3 x = Vec3::Constant(1.0 / 3.0), y = x;
  double tk = 1.0;
  for (int it = 0; it < 20000; ++it) {
    const Vec3 xn = project_simplex(y - (2.0 * (G * y - g0)) / L);
    const double tn = 0.5 * (1.0 + std::sqrt(1.0 + 4.0 * tk * tk));
    y = xn + ((tk - 1.0) / tn) * (xn - x);
    x = xn;
    tk = tn;
  }
  return x;
}

void expect_valid(const ClosestPoint& r, const Vec3& p, const Vec3& a, const Vec3& b,
                  const Vec3& c) {
  EXPECT_GE(r.bary.minCoeff(), 0.0);
  EXPECT_NEAR(r.bary.sum(), 1.0, 1e-14);
  EXPECT_LT((r.bary[0] * a + r.bary[1] * b + r.bary[2] * c - r.point).norm(), 1e-14);
  EXPECT_NEAR((p - r.point).squaredNorm(), r.squared_distance, 1e-15);
}

}  // namespace

TEST(ClosestPoint, MatchesProjectedGradientOnRandomTriangles) {
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rv = [&]() { return Vec3(u(rng), u(rng), u(rng)); };
  int regions[7] = {0, 0, 0, 0, 0, 0, 0};
  for (int trial = 0; trial < 400; ++trial) {
    const Vec3 a = rv(), b = rv(),
               c = (trial % 10 == 0) ? Vec3(a + 0.01 * rv() + 0.5 * (b - a)) : rv();
    const Vec3 p = 1.5 * rv();
    const ClosestPoint r = closest_point_on_triangle(p, a, b, c);
    ++regions[int(r.region)];
    expect_valid(r, p, a, b, c);
    const Vec3 lb = reference_bary(p, a, b, c);
    const Vec3 q = lb[0] * a + lb[1] * b + lb[2] * c;
    // the exact answer is never worse than the iterative one, and they agree
    EXPECT_LE(r.squared_distance, (p - q).squaredNorm() + 1e-14) << trial;
    EXPECT_NEAR(std::sqrt(r.squared_distance), (p - q).norm(), 1e-9) << trial;
    EXPECT_LT((r.point - q).norm(), 1e-5) << trial;
  }
  for (int k = 0; k < 7; ++k) EXPECT_GT(regions[k], 0) << "region " << k << " never exercised";
}

TEST(ClosestPoint, NeverWorseThanDenseSampling) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  auto rv = [&]() { return Vec3(u(rng), u(rng), u(rng)); };
  const int n = 150;
  for (int trial = 0; trial < 60; ++trial) {
    const Vec3 a = rv(), b = rv(), c = rv(), p = 1.5 * rv();
    const ClosestPoint r = closest_point_on_triangle(p, a, b, c);
    double best = 1e300;
    for (int i = 0; i <= n; ++i)
      for (int j = 0; i + j <= n; ++j) {
        const Vec3 s = a + (double(i) / n) * (b - a) + (double(j) / n) * (c - a);
        best = std::min(best, (p - s).norm());
      }
    const double d = std::sqrt(r.squared_distance);
    // every sample is ≥ d; the nearest sample is within one lattice cell of the true point
    const double h = std::max({(b - a).norm(), (c - a).norm(), (c - b).norm()}) / n;
    EXPECT_LE(d, best + 1e-15);
    EXPECT_LE(best - d, h);
  }
}

TEST(ClosestPoint, RegionsOnAUnitTriangle) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(0, 1, 0);
  struct Case {
    Vec3 p;
    TriangleRegion region;
    Vec3 bary;
  };
  const Case cases[] = {
      {{0.2, 0.3, 0.7}, TriangleRegion::kFace, {0.5, 0.2, 0.3}},
      {{-1, -1, 0.1}, TriangleRegion::kVertexA, {1, 0, 0}},
      {{2, -0.5, 0}, TriangleRegion::kVertexB, {0, 1, 0}},
      {{-0.5, 3, -1}, TriangleRegion::kVertexC, {0, 0, 1}},
      {{0.25, -1, 0.3}, TriangleRegion::kEdgeAB, {0.75, 0.25, 0}},
      {{-2, 0.4, 0}, TriangleRegion::kEdgeCA, {0.6, 0, 0.4}},
      {{1, 1, -2}, TriangleRegion::kEdgeBC, {0, 0.5, 0.5}},
  };
  for (const Case& k : cases) {
    const ClosestPoint r = closest_point_on_triangle(k.p, a, b, c);
    EXPECT_EQ(r.region, k.region) << k.p.transpose();
    EXPECT_LT((r.bary - k.bary).norm(), 1e-15) << k.p.transpose();
  }
}

TEST(ClosestPoint, DegenerateTrianglesAreSegments) {
  const Vec3 a(0, 0, 0), b(1, 0, 0), c(2, 0, 0);  // collinear
  const Vec3 p(1.5, 1, 0);
  const ClosestPoint r = closest_point_on_triangle(p, a, b, c);
  EXPECT_NEAR(r.squared_distance, 1.0, 1e-15);
  EXPECT_LT((r.point - Vec3(1.5, 0, 0)).norm(), 1e-15);
  expect_valid(r, p, a, b, c);
  const ClosestPoint s = closest_point_on_triangle(p, a, a, a);  // a point
  EXPECT_NEAR(s.squared_distance, p.squaredNorm(), 1e-15);
  EXPECT_NEAR(s.bary.sum(), 1.0, 1e-15);
}

// Triangles with two equal vertices, in every position, are their remaining segment — from any
// side (a collapsed edge made the edge formulas divide 0 by 0: NaN distances, which broke the
// BVH's best-first queue; found by the normal-exclusion test of test_triangle_bvh).
TEST(ClosestPoint, TrianglesWithTwoEqualVerticesAreTheirSegment) {
  std::mt19937 g(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 2000; ++trial) {
    const Vec3 a(u(g), u(g), u(g)), b(u(g), u(g), u(g)), p(2 * u(g), 2 * u(g), 2 * u(g));
    Vec3 q;
    closest_point_on_segment(p, a, b, q);
    const double d2 = (p - q).squaredNorm();
    for (const auto& [x, y, z] : {std::tuple{a, a, b}, std::tuple{a, b, a}, std::tuple{b, a, a},
                                  std::tuple{b, b, a}, std::tuple{b, a, b}, std::tuple{a, b, b}}) {
      const ClosestPoint r = closest_point_on_triangle(p, x, y, z);
      ASSERT_TRUE(std::isfinite(r.squared_distance)) << "trial " << trial;
      EXPECT_NEAR(r.squared_distance, d2, 1e-14) << "trial " << trial;
      EXPECT_LT((r.point - (r.bary(0) * x + r.bary(1) * y + r.bary(2) * z)).norm(), 1e-14);
      EXPECT_NEAR(r.bary.sum(), 1.0, 1e-14);
    }
  }
}
