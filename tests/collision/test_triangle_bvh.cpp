#include <algorithm>
#include <cmath>
#include <random>
#include <vector>

#include <gtest/gtest.h>

#include "collision/mesh_fixtures.hpp"
#include "hyplan/collision/triangle_bvh.hpp"
#include "hyplan/core/check.hpp"

using namespace hyplan;

namespace {

TriangleMesh triangle_soup(int n, std::mt19937& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  TriangleMesh m;
  m.V.resize(3 * n, 3);
  m.F.resize(n, 3);
  for (int t = 0; t < n; ++t) {
    const Vec3 c(u(rng), u(rng), u(rng));
    for (int k = 0; k < 3; ++k)
      m.V.row(3 * t + k) = (c + 0.15 * Vec3(u(rng), u(rng), u(rng))).transpose();
    m.F.row(t) << 3 * t, 3 * t + 1, 3 * t + 2;
  }
  return m;
}

// smooth large deformation plus noise, same topology
MatX3 deform(const MatX3& V, std::mt19937& rng, double amp) {
  std::uniform_real_distribution<double> u(-1, 1);
  MatX3 W = V;
  for (int i = 0; i < V.rows(); ++i) {
    const Vec3 x = V.row(i).transpose();
    W.row(i) += (amp * Vec3(std::sin(3 * x.y()), 0.5 * x.x() * x.z(), std::cos(2 * x.x()) - 1) +
                 0.1 * amp * Vec3(u(rng), u(rng), u(rng)))
                    .transpose();
  }
  return W;
}

void compare_with_brute_force(const TriangleBvh& bvh, const MatX3& V, const MatX3i& F,
                              std::mt19937& rng, double max_distance) {
  std::uniform_real_distribution<double> u(-1.6, 1.6);
  std::vector<TriangleHit> all;
  for (int q = 0; q < 300; ++q) {
    const Vec3 p(u(rng), u(rng), u(rng));
    TriangleHit a, b;
    const bool fa = bvh.closest(p, max_distance, a);
    const bool fb = closest_triangle_brute_force(V, F, p, max_distance, b);
    ASSERT_EQ(fa, fb) << p.transpose();
    if (fa) {
      EXPECT_EQ(a.triangle, b.triangle);
      EXPECT_EQ(a.squared_distance, b.squared_distance);
      EXPECT_EQ(a.point, b.point);
      EXPECT_EQ(a.bary, b.bary);
    }
    // all-within: same set as brute force, sorted
    const double r = std::isfinite(max_distance) ? max_distance : 0.3;
    bvh.within(p, r, all);
    std::vector<int> expect;
    for (int t = 0; t < F.rows(); ++t) {
      const ClosestPoint cp = closest_point_on_triangle(
          p, V.row(F(t, 0)).transpose(), V.row(F(t, 1)).transpose(), V.row(F(t, 2)).transpose());
      if (cp.squared_distance <= r * r) expect.push_back(t);
    }
    std::vector<int> got;
    for (const TriangleHit& h : all) got.push_back(h.triangle);
    EXPECT_TRUE(
        std::is_sorted(all.begin(), all.end(), [](const TriangleHit& x, const TriangleHit& y) {
          return x.squared_distance < y.squared_distance;
        }));
    std::sort(got.begin(), got.end());
    EXPECT_EQ(got, expect);
    if (fa && !all.empty() && r >= max_distance) {
      EXPECT_EQ(all.front().triangle, a.triangle);
    }
  }
}

}  // namespace

TEST(TriangleBvh, EqualsBruteForceBeforeAndAfterRefit) {
  std::mt19937 rng(42);
  std::vector<TriangleMesh> meshes = {test::icosphere(1.0, 3), test::torus(0.9, 0.3, 40, 16),
                                      triangle_soup(500, rng), test::tube(0.5, 2.0, 24, 30)};
  meshes[3].V.col(0).array() -= 1.0;
  for (const TriangleMesh& m : meshes) {
    for (int leaf : {1, 4, 100}) {  // 100: leaves larger than closest()'s 64-place buffer
      TriangleBvh bvh;
      bvh.build(m.V, m.F, leaf);
      for (double dmax : {std::numeric_limits<double>::infinity(), 0.2})
        compare_with_brute_force(bvh, m.V, m.F, rng, dmax);
      const MatX3 W = deform(m.V, rng, 0.3);
      bvh.refit(W);
      for (double dmax : {std::numeric_limits<double>::infinity(), 0.2})
        compare_with_brute_force(bvh, W, m.F, rng, dmax);
    }
  }
}

TEST(TriangleBvh, TiesGoToTheSmallestTriangleIndex) {
  const TriangleMesh s = test::icosphere(1.0, 2);
  TriangleBvh bvh;
  bvh.build(s.V, s.F, 2);
  for (int v = 0; v < s.V.rows(); v += 7) {
    // at a vertex every incident face is at distance 0
    int smallest = -1;
    for (int t = 0; t < s.F.rows() && smallest < 0; ++t)
      if ((s.F.row(t).array() == v).any()) smallest = t;
    TriangleHit h;
    ASSERT_TRUE(bvh.closest(s.V.row(v).transpose(), 0.1, h));
    EXPECT_EQ(h.squared_distance, 0.0);
    EXPECT_EQ(h.triangle, smallest);
  }
}

TEST(TriangleBvh, AlarmDistanceAndInputErrors) {
  const TriangleMesh s = test::icosphere(1.0, 2);
  TriangleBvh bvh;
  bvh.build(s.V, s.F);
  TriangleHit h;
  h.triangle = 77;
  EXPECT_FALSE(bvh.closest(Vec3(0, 0, 0), 0.5, h));  // centre: 0.9+ from every face
  EXPECT_EQ(h.triangle, 77);
  EXPECT_TRUE(bvh.closest(Vec3(0, 0, 0), 1.0, h));
  EXPECT_THROW(bvh.refit(s.V.topRows(5)), InputError);
  MatX3 bad = s.V;
  bad(0, 0) = std::nan("");
  EXPECT_THROW(bvh.refit(bad), InputError);
  MatX3i badF = s.F;
  badF(0, 0) = int(s.V.rows());
  EXPECT_THROW(bvh.build(s.V, badF), InputError);
  EXPECT_THROW(bvh.build(s.V, MatX3i(0, 3)), InputError);
}

// The best-first query yields exactly within()'s sorted hits, one by one, and stops when asked —
// on random soups (ties by index included: duplicated triangles are equally near) and after a
// refit.
TEST(TriangleBvh, NearestFirstYieldsWithinsOrderAndStops) {
  std::mt19937 rng(41);
  TriangleMesh m = triangle_soup(600, rng);
  // 50 exact duplicates of other triangles: equal distances, the smaller index must come first
  const int n0 = static_cast<int>(m.F.rows());
  m.F.conservativeResize(n0 + 50, 3);
  for (int t = 0; t < 50; ++t) m.F.row(n0 + t) = m.F.row(7 * t);
  TriangleBvh bvh;
  bvh.build(m.V, m.F, 3);
  std::uniform_real_distribution<double> u(-1.4, 1.4);
  std::vector<TriangleHit> all;
  TriangleBvh::NearestQueue queue;
  for (int round = 0; round < 2; ++round) {
    for (int q = 0; q < 200; ++q) {
      const Vec3 p(u(rng), u(rng), u(rng));
      const double r = 0.05 + 0.5 * (q % 5);
      bvh.within(p, r, all);
      std::vector<TriangleHit> got;
      bvh.nearest_first(p, r, queue, [&](const TriangleHit& h) {
        got.push_back(h);
        return true;
      });
      ASSERT_EQ(got.size(), all.size()) << "query " << q;
      for (size_t k = 0; k < got.size(); ++k) {
        EXPECT_EQ(got[k].triangle, all[k].triangle) << "query " << q << " hit " << k;
        EXPECT_EQ(got[k].squared_distance, all[k].squared_distance);
        EXPECT_EQ(got[k].point, all[k].point);
      }
      // stopping after k hits gives the first k
      const size_t k = all.size() / 3;
      std::vector<int> first;
      bvh.nearest_first(p, r, queue, [&](const TriangleHit& h) {
        first.push_back(h.triangle);
        return first.size() < k;
      });
      ASSERT_EQ(first.size(), std::max<size_t>(std::min<size_t>(1, all.size()), k));
      for (size_t a = 0; a < first.size(); ++a) EXPECT_EQ(first[a], all[a].triangle);
    }
    bvh.refit(deform(m.V, rng, 0.2));
  }
}

// A rounding-level tie across two leaves (found by review): an edge hit whose computed distance
// is a few ulps below its box's computed distance, and a vertex hit of another leaf in between.
// The traversals order boxes by a rounding-safe bound, so within(), nearest_first() and closest()
// agree with each other and with the brute-force order.
TEST(TriangleBvh, RoundingLevelTiesAcrossLeavesKeepTheExactOrder) {
  std::mt19937 g(1);
  std::uniform_real_distribution<double> u(0, 1);
  int found = 0;
  for (int trial = 0; trial < 200000 && found < 5; ++trial) {
    const double X = 0.05 + 0.2 * u(g), d = 0.003 + 0.01 * u(g), t = u(g);
    const Vec3 a(X, 0, 0), b(X, 1, 0), c(X - 1, 0.5, 0), p(X + d, t, 0);
    const ClosestPoint cp = closest_point_on_triangle(p, a, b, c);
    const double box = (p.x() - X) * (p.x() - X);
    if (!(cp.squared_distance < box)) continue;
    // a vertex of a second triangle at a squared distance strictly between the two
    double s = std::sqrt(0.5 * (cp.squared_distance + box)), s2 = s * s;
    for (int k = 0; k < 200 && !(s2 > cp.squared_distance && s2 < box); ++k) {
      s = std::nextafter(s, s2 <= cp.squared_distance ? 1.0 : 0.0);
      s2 = s * s;
    }
    if (!(s2 > cp.squared_distance && s2 < box)) continue;
    ++found;
    MatX3 V(6, 3);
    V.row(0) = a.transpose();
    V.row(1) = b.transpose();
    V.row(2) = c.transpose();
    const Vec3 a1(p.x(), p.y(), -s);
    V.row(3) = a1.transpose();
    V.row(4) = (a1 + Vec3(1, 0, -1)).transpose();
    V.row(5) = (a1 + Vec3(0, 1, -1)).transpose();
    MatX3i F(2, 3);
    F << 0, 1, 2, 3, 4, 5;
    TriangleBvh bvh;
    bvh.build(V, F, 1);  // one triangle per leaf
    std::vector<TriangleHit> all;
    bvh.within(p, 1.0, all);
    ASSERT_EQ(all.size(), 2u);
    EXPECT_EQ(all[0].triangle, 0);  // the edge hit is the nearer one, as computed
    std::vector<int> got;
    TriangleBvh::NearestQueue q;
    bvh.nearest_first(p, 1.0, q, [&](const TriangleHit& h) {
      got.push_back(h.triangle);
      return true;
    });
    EXPECT_EQ(got, (std::vector<int>{0, 1})) << "trial " << trial;
    TriangleHit h;
    ASSERT_TRUE(bvh.closest(p, 1.0, h));
    EXPECT_EQ(h.triangle, 0) << "trial " << trial;
  }
  EXPECT_GT(found, 0);
}

// The normal exclusion of nearest_first (triangles and whole subtrees facing like a side already
// kept are passed over) leaves a distinct-sides visit — detect_contacts' — exactly as it is: on a
// tube seen from inside (the probe's case) and on a soup with collapsed triangles, for side angles
// below and above 60° and 90°, both normal signs, before and after a refit.
TEST(TriangleBvh, NormalExclusionLeavesTheDistinctSidesVisitUnchanged) {
  std::mt19937 rng(77);
  TriangleMesh tube = test::tube(0.012, 0.14, 32, 56, true, -0.06);
  {  // 60 collapsed triangles (a, a, b) on the wall, among the good ones: zero normals
    const Eigen::Index n0 = tube.F.rows();
    tube.F.conservativeResize(n0 + 60, 3);
    for (int t = 0; t < 60; ++t) {
      const int a = tube.F(29 * t, 0), b = tube.F(29 * t, 1);
      tube.F.row(n0 + t) << a, a, b;
    }
  }
  TriangleMesh soup = triangle_soup(500, rng);
  for (int t = 0; t < 40; ++t) soup.V.row(3 * (11 * t) + 2) = soup.V.row(3 * (11 * t));  // collapsed
  long skipped = 0, queries = 0;
  for (const TriangleMesh* m : std::vector<const TriangleMesh*>{&tube, &soup}) {
    TriangleBvh bvh;
    bvh.build(m->V, m->F, 4);
    const bool is_tube = m == &tube;
    std::uniform_real_distribution<double> u(-1.2, 1.2), ax(-0.05, 0.07), rad(-0.004, 0.004);
    TriangleBvh::NearestQueue plain, pruned;
    for (int round = 0; round < 2; ++round) {
      for (int q = 0; q < 150; ++q) {
        const Vec3 p = is_tube ? Vec3(ax(rng), rad(rng), rad(rng)) : Vec3(u(rng), u(rng), u(rng));
        const double reach = is_tube ? 0.015 : 0.6;
        {  // with collapsed triangles too, the plain traversal is within()'s order
          std::vector<TriangleHit> all;
          bvh.within(p, reach, all);
          std::vector<int> got, expect;
          plain.exclude.clear();
          bvh.nearest_first(p, reach, plain, [&](const TriangleHit& h) {
            got.push_back(h.triangle);
            return true;
          });
          for (const TriangleHit& h : all) expect.push_back(h.triangle);
          ASSERT_EQ(got, expect) << (is_tube ? "tube" : "soup") << " query " << q;
        }
        for (double angle : {0.5, 1.0471975511965976, 1.3, 2.0}) {
          for (double sign : {1.0, -1.0}) {
            const double cs = std::cos(angle);
            auto run = [&](TriangleBvh::NearestQueue& queue, bool exclude) {
              std::vector<int> kept;
              std::vector<Vec3> normals;
              queue.exclude.clear();
              queue.exclude_cos = cs;
              queue.normal_sign = sign;
              bvh.nearest_first(p, reach, queue, [&](const TriangleHit& h) {
                const Vec3 n = sign * bvh.face_normal(h.triangle);
                for (const Vec3& k : normals)
                  if (k.dot(n) >= cs) return true;
                kept.push_back(h.triangle);
                normals.push_back(n);
                if (exclude) queue.exclude.push_back(n);
                return kept.size() < 4;
              });
              return kept;
            };
            const std::vector<int> a = run(plain, false), b = run(pruned, true);
            EXPECT_EQ(a, b) << (is_tube ? "tube" : "soup") << " query " << q << " angle " << angle << " sign " << sign;
            EXPECT_EQ(plain.passed_over, 0);
            skipped += pruned.passed_over;
            ++queries;
          }
        }
      }
      MatX3 V = m->V;
      bvh.refit(deform(V, rng, is_tube ? 0.002 : 0.2));
    }
  }
  // the exclusion did pass over work
  EXPECT_GT(skipped, queries);
  std::printf("  passed over %.1f nodes/triangles per query\n", static_cast<double>(skipped) / queries);
}

// The collision query's leaf kernel computes every triangle's squared distance with the bits of
// closest_point_on_triangle: points in every Voronoi region of random triangles (some thin, some
// with a collapsed edge or no area), at scales from 1e-3 to 1e2, on the AVX2 kernel and the
// portable loop.
TEST(TriangleBvh, LeafDistancesHaveClosestPointsBits) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> u(-1, 1);
  for (double scale : {1e-3, 1.0, 1e2}) {
    TriangleMesh m = triangle_soup(400, rng);
    m.V *= scale;
    for (int t = 0; t < 400; t += 13) m.V.row(3 * t + 2) = m.V.row(3 * t + 1);  // collapsed edge
    for (int t = 5; t < 400; t += 17)  // no area: c on the line through a and b
      m.V.row(3 * t + 2) = (m.V.row(3 * t) + 2.0 * (m.V.row(3 * t + 1) - m.V.row(3 * t))).eval();
    for (int t = 7; t < 400; t += 19)  // a sliver
      m.V.row(3 * t + 2) = (0.5 * (m.V.row(3 * t) + m.V.row(3 * t + 1)) + 1e-9 * scale * m.V.row(3 * t + 2)).eval();
    for (int leaf : {1, 5, 16}) {
      TriangleBvh bvh;
      bvh.build(m.V, m.F, leaf);
      std::vector<double> simd, plain;
      for (int q = 0; q < 200; ++q) {
        // points around the soup, on a vertex, and in a triangle's plane
        Vec3 p = 1.3 * scale * Vec3(u(rng), u(rng), u(rng));
        if (q % 4 == 1) p = m.V.row((7 * q) % m.V.rows()).transpose();
        if (q % 4 == 2) {
          const int t = (11 * q) % 400;
          p = (m.V.row(3 * t) + u(rng) * (m.V.row(3 * t + 1) - m.V.row(3 * t)) +
               u(rng) * (m.V.row(3 * t + 2) - m.V.row(3 * t)))
                  .transpose();
        }
        bvh.use_simd(true);
        bvh.squared_distances(p, simd);
        bvh.use_simd(false);
        bvh.squared_distances(p, plain);
        ASSERT_EQ(simd.size(), size_t(m.F.rows()));
        for (int t = 0; t < m.F.rows(); ++t) {
          const double ref = closest_point_on_triangle(p, m.V.row(m.F(t, 0)).transpose(), m.V.row(m.F(t, 1)).transpose(),
                                                       m.V.row(m.F(t, 2)).transpose())
                                 .squared_distance;
          ASSERT_EQ(simd[size_t(t)], ref) << "scale " << scale << " leaf " << leaf << " query " << q << " triangle " << t;
          ASSERT_EQ(plain[size_t(t)], ref);
        }
      }
    }
  }
}

// nearest_sides gives the sides of the ordered distinct-sides visit (nearest_first's hits in
// within()'s order, each taken when its normal faces side_angle away from all taken): the same
// hits, bit for bit, in the same order — on a tube seen from inside (the probe's case, with
// collapsed triangles) and a soup with duplicated and collapsed triangles, for side angles below
// and above 60° and 90°, both normal signs, 1–6 sides, leaves of 1, 4 and 16, before and after a
// refit, with and without the AVX2 kernels.
TEST(TriangleBvh, NearestSidesEqualsTheOrderedDistinctSidesVisit) {
  std::mt19937 rng(78);
  TriangleMesh tube = test::tube(0.012, 0.14, 32, 56, true, -0.06);
  {
    const Eigen::Index n0 = tube.F.rows();
    tube.F.conservativeResize(n0 + 60, 3);
    for (int t = 0; t < 60; ++t) tube.F.row(n0 + t) << tube.F(29 * t, 0), tube.F(29 * t, 0), tube.F(29 * t, 1);
  }
  TriangleMesh soup = triangle_soup(500, rng);
  for (int t = 0; t < 40; ++t) soup.V.row(3 * (11 * t) + 2) = soup.V.row(3 * (11 * t));
  {
    const Eigen::Index n0 = soup.F.rows();
    soup.F.conservativeResize(n0 + 30, 3);
    for (int t = 0; t < 30; ++t) soup.F.row(n0 + t) = soup.F.row(13 * t);  // exact duplicates: ties
  }
  long sides = 0;
  for (const TriangleMesh* m : std::vector<const TriangleMesh*>{&tube, &soup}) {
    const bool is_tube = m == &tube;
    for (int leaf : {1, 4, 16}) {
      TriangleBvh bvh;
      bvh.build(m->V, m->F, leaf);
      std::uniform_real_distribution<double> u(-1.2, 1.2), ax(-0.05, 0.07), rad(-0.004, 0.004);
      TriangleBvh::NearestQueue queue;
      TriangleBvh::SideScratch scratch;
      std::vector<TriangleHit> got;
      for (int round = 0; round < 2; ++round) {
        for (int q = 0; q < 60; ++q) {
          const Vec3 p = is_tube ? Vec3(ax(rng), rad(rng), rad(rng)) : Vec3(u(rng), u(rng), u(rng));
          const double reach = is_tube ? 0.015 : 0.6;
          for (double angle : {0.5, 1.0471975511965976, 1.3, 2.0})
            for (double sign : {1.0, -1.0})
              for (int max_sides : {1, 2, 4, 6}) {
                const double cs = std::cos(angle);
                std::vector<TriangleHit> expect;
                std::vector<Vec3> normals;
                queue.exclude.clear();
                bvh.nearest_first(p, reach, queue, [&](const TriangleHit& h) {
                  const Vec3 n = sign * bvh.face_normal(h.triangle);
                  for (const Vec3& k : normals)
                    if (k.dot(n) >= cs) return true;
                  expect.push_back(h);
                  normals.push_back(n);
                  return static_cast<int>(expect.size()) < max_sides;
                });
                for (bool simd : {true, false}) {
                  bvh.use_simd(simd);
                  bvh.nearest_sides(p, reach, max_sides, cs, sign, scratch, got);
                  ASSERT_EQ(got.size(), expect.size())
                      << (is_tube ? "tube" : "soup") << " leaf " << leaf << " query " << q << " angle " << angle;
                  for (size_t k = 0; k < got.size(); ++k) {
                    EXPECT_EQ(got[k].triangle, expect[k].triangle) << (is_tube ? "tube" : "soup") << " leaf " << leaf << " round " << round << " query " << q << " side " << k << " angle " << angle << " sign " << sign << " max " << max_sides << " simd " << simd;
                    EXPECT_EQ(got[k].squared_distance, expect[k].squared_distance);
                    EXPECT_EQ(got[k].point, expect[k].point);
                    EXPECT_EQ(got[k].bary, expect[k].bary);
                    EXPECT_EQ(got[k].region, expect[k].region);
                  }
                }
                sides += static_cast<long>(expect.size());
              }
        }
        bvh.refit(deform(m->V, rng, is_tube ? 0.002 : 0.2));
      }
    }
  }
  EXPECT_GT(sides, 10000);  // the visits did take sides
}

// A triangle ~1e-80 m across: its cross product is subnormal and n / |n| is off unit length by
// ~1e-5, which the normal balls' chord test does not allow for. Its leaf's ball is infinite now, so
// the side it makes is found (found by review: the ball passed over a triangle that the exact test
// takes). Both leaf layouts, every scale from where the normal is still unit to where it vanishes.
TEST(TriangleBvh, TinyTrianglesWithOffUnitNormalsAreNotPassedOver) {
  const double th = 0.3;
  int off_unit = 0;
  for (double size : {1e-79, 2e-80, 5e-80, 1e-80, 3e-81, 7e-81, 1e-81}) {
    MatX3 V(6, 3);
    MatX3i F(2, 3);
    V.row(0) << 0, 0, 0;
    V.row(1) << std::cos(th), 0, -std::sin(th);
    V.row(2) << 0, 1, 0;
    V.row(3) << 0, 0, -0.5;
    V.row(4) << size, 0, -0.5;
    V.row(5) << 0, size, -0.5;
    F << 0, 1, 2, 3, 4, 5;
    for (int leaf : {1, 2}) {
      TriangleBvh bvh;
      bvh.build(V, F, leaf);
      const Vec3 n1 = bvh.face_normal(1), m = bvh.face_normal(0);
      if (n1.squaredNorm() == 0.0) continue;
      off_unit += std::abs(n1.squaredNorm() - 1.0) > 1e-14;
      // a side angle whose cosine lies between n1·m and m·z (when they differ): the exact test
      // keeps triangle 1
      const double cs = 0.5 * (n1.dot(m) + m.z());
      if (!(n1.dot(m) < cs)) continue;
      const Vec3 p(0.0, 0.0, 0.2);
      TriangleBvh::SideScratch scratch;
      std::vector<TriangleHit> got;
      bvh.nearest_sides(p, 10.0, 4, cs, 1.0, scratch, got);
      ASSERT_EQ(got.size(), 2u) << "size " << size << " leaf " << leaf;
      EXPECT_EQ(got[0].triangle, 0);
      EXPECT_EQ(got[1].triangle, 1);
    }
  }
  EXPECT_GT(off_unit, 0);  // the case did occur
}
