#pragma once
// Procedural triangle meshes for the io and collision tests and the collision benchmark.

#include <array>
#include <cmath>
#include <map>
#include <utility>
#include <vector>

#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan::test {

/// Icosphere of radius r, `levels` subdivisions, outward orientation (20·4^levels faces).
inline TriangleMesh icosphere(double r, int levels) {
  const double t = (1.0 + std::sqrt(5.0)) / 2.0;
  std::vector<Vec3> v = {{-1, t, 0},  {1, t, 0},  {-1, -t, 0}, {1, -t, 0}, {0, -1, t},  {0, 1, t},
                         {0, -1, -t}, {0, 1, -t}, {t, 0, -1},  {t, 0, 1},  {-t, 0, -1}, {-t, 0, 1}};
  std::vector<std::array<int, 3>> f = {{0, 11, 5}, {0, 5, 1},  {0, 1, 7},   {0, 7, 10}, {0, 10, 11},
                                       {1, 5, 9},  {5, 11, 4}, {11, 10, 2}, {10, 7, 6}, {7, 1, 8},
                                       {3, 9, 4},  {3, 4, 2},  {3, 2, 6},   {3, 6, 8},  {3, 8, 9},
                                       {4, 9, 5},  {2, 4, 11}, {6, 2, 10},  {8, 6, 7},  {9, 8, 1}};
  for (auto& p : v) p.normalize();
  for (int l = 0; l < levels; ++l) {
    std::map<std::pair<int, int>, int> mid;
    auto midpoint = [&](int a, int b) {
      const auto key = std::minmax(a, b);
      auto it = mid.find(key);
      if (it != mid.end()) return it->second;
      v.push_back((v[size_t(a)] + v[size_t(b)]).normalized());
      return mid[key] = int(v.size()) - 1;
    };
    std::vector<std::array<int, 3>> g;
    for (const auto& [a, b, c] : f) {
      const int ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      g.push_back({a, ab, ca});
      g.push_back({b, bc, ab});
      g.push_back({c, ca, bc});
      g.push_back({ab, bc, ca});
    }
    f = std::move(g);
  }
  TriangleMesh m;
  m.V.resize(Eigen::Index(v.size()), 3);
  for (size_t i = 0; i < v.size(); ++i) m.V.row(Eigen::Index(i)) = r * v[i].transpose();
  m.F.resize(Eigen::Index(f.size()), 3);
  for (size_t i = 0; i < f.size(); ++i) m.F.row(Eigen::Index(i)) << f[i][0], f[i][1], f[i][2];
  return m;
}

/// Torus about z, major radius R, minor radius r, n×m quads split in two; outward orientation.
inline TriangleMesh torus(double R, double r, int n, int m) {
  TriangleMesh t;
  t.V.resize(n * m, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      const double u = 2 * M_PI * i / n, w = 2 * M_PI * j / m;
      t.V.row(i * m + j) << (R + r * std::cos(w)) * std::cos(u),
          (R + r * std::cos(w)) * std::sin(u), r * std::sin(w);
    }
  t.F.resize(2 * n * m, 3);
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < m; ++j) {
      const int a = i * m + j, b = ((i + 1) % n) * m + j, c = ((i + 1) % n) * m + (j + 1) % m,
                d = i * m + (j + 1) % m;
      t.F.row(2 * (i * m + j)) << a, b, c;
      t.F.row(2 * (i * m + j) + 1) << a, c, d;
    }
  return t;
}

/// Open tube (cylinder without caps) of radius R along +x from x0 to x0 + L, `na` vertices around,
/// `nl` segments along; vertices on the circle. `inward`: face normals point to the axis (into the
/// lumen), the convention of the contact code. 2·na·nl faces.
inline TriangleMesh tube(double R, double L, int na, int nl, bool inward = true, double x0 = 0.0) {
  TriangleMesh t;
  t.V.resize((nl + 1) * na, 3);
  for (int i = 0; i <= nl; ++i)
    for (int j = 0; j < na; ++j) {
      const double th = 2 * M_PI * j / na;
      t.V.row(i * na + j) << x0 + L * i / nl, R * std::cos(th), R * std::sin(th);
    }
  t.F.resize(2 * na * nl, 3);
  for (int i = 0; i < nl; ++i)
    for (int j = 0; j < na; ++j) {
      const int a = i * na + j, b = i * na + (j + 1) % na, c = (i + 1) * na + j,
                d = (i + 1) * na + (j + 1) % na;
      // (b − a) × (c − a) points outward
      if (inward) {
        t.F.row(2 * (i * na + j)) << a, c, b;
        t.F.row(2 * (i * na + j) + 1) << b, c, d;
      } else {
        t.F.row(2 * (i * na + j)) << a, b, c;
        t.F.row(2 * (i * na + j) + 1) << b, d, c;
      }
    }
  return t;
}

}  // namespace hyplan::test
