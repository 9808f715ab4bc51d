#pragma once
// Helpers shared by the mapping tests.

#include <random>

#include "hyplan/core/se3.hpp"
#include "hyplan/core/types.hpp"

namespace hyplan::test {

inline Vec3 random_vec3(std::mt19937& g, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return scale * Vec3(u(g), u(g), u(g));
}

inline VecX random_vecx(std::mt19937& g, int n, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  VecX v(n);
  for (int i = 0; i < n; ++i) v(i) = scale * u(g);
  return v;
}

inline SE3 random_pose(std::mt19937& g) {
  SE3 X = SE3::Identity();
  X.linear() = so3_exp(random_vec3(g, 2.5));
  X.translation() = random_vec3(g, 0.5);
  return X;
}

/// ‖A − B‖ / max(1e-300, ‖A‖) (Frobenius).
template <typename A, typename B>
double rel_err(const A& a, const B& b) {
  return (MatX(a) - MatX(b)).norm() / std::max(1e-300, MatX(a).norm());
}

}  // namespace hyplan::test
