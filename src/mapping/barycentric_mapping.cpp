#include "hyplan/mapping/barycentric_mapping.hpp"

#include <algorithm>
#include <cmath>
#include <sstream>
#include <string>

#include "hyplan/core/check.hpp"

namespace hyplan::mapping {

namespace {
std::string triple(const Vec3& v) {
  std::ostringstream os;
  os.precision(10);
  os << "(" << v(0) << ", " << v(1) << ", " << v(2) << ")";
  return os.str();
}
}  // namespace

Vec3 RegularGrid::node_position(int g) const {
  const int i = g % nx, j = (g / nx) % ny, k = g / (nx * ny);
  return origin + spacing.cwiseProduct(Vec3(i, j, k));
}

MatX3 RegularGrid::node_positions() const {
  MatX3 P(num_nodes(), 3);
  for (int g = 0; g < num_nodes(); ++g) P.row(g) = node_position(g).transpose();
  return P;
}

void RegularGrid::validate() const {
  HYPLAN_THROW_UNLESS(origin.allFinite(),
                      "grid origin: expected finite, got " << origin.transpose());
  HYPLAN_THROW_UNLESS(spacing.allFinite() && spacing.minCoeff() > 0.0,
                      "grid spacing: expected > 0 on every axis, got " << spacing.transpose());
  HYPLAN_THROW_UNLESS(
      nx >= 2 && ny >= 2 && nz >= 2,
      "grid node counts: expected >= 2 per axis, got " << nx << " x " << ny << " x " << nz);
}

BarycentricMapping::BarycentricMapping(const RegularGrid& grid, ConstRef<MatX3> p_W, double tol)
    : grid_(grid) {
  grid_.validate();
  const int P = static_cast<int>(p_W.rows());
  const int n[3] = {grid_.nx, grid_.ny, grid_.nz};
  std::vector<Triplet> w, b;
  w.reserve(8 * P);
  b.reserve(24 * P);
  for (int p = 0; p < P; ++p) {
    const Vec3 x = p_W.row(p).transpose();
    int cell[3];
    double u[3];
    for (int a = 0; a < 3; ++a) {
      const double s = (x(a) - grid_.origin(a)) / grid_.spacing(a);
      HYPLAN_THROW_UNLESS(std::isfinite(s) && s >= -tol && s <= (n[a] - 1) + tol,
                          "barycentric mapping: point "
                              << p << " at " << triple(x) << " lies outside the grid "
                              << triple(grid_.origin) << " .. "
                              << triple(grid_.origin + grid_.spacing.cwiseProduct(
                                                           Vec3(n[0] - 1, n[1] - 1, n[2] - 1)))
                              << " (axis "
                              << "xyz"[a] << ")");
      cell[a] = std::clamp(static_cast<int>(std::floor(s)), 0, n[a] - 2);
      u[a] = std::clamp(s - cell[a], 0.0, 1.0);
    }
    for (int c = 0; c < 8; ++c) {
      const int di = c & 1, dj = (c >> 1) & 1, dk = (c >> 2) & 1;
      const double weight =
          (di ? u[0] : 1 - u[0]) * (dj ? u[1] : 1 - u[1]) * (dk ? u[2] : 1 - u[2]);
      const int g = grid_.node(cell[0] + di, cell[1] + dj, cell[2] + dk);
      // zero weights stay in the pattern: 8 nodes per point whatever the position
      w.emplace_back(p, g, weight);
      for (int d = 0; d < 3; ++d) b.emplace_back(3 * p + d, 3 * g + d, weight);
    }
  }
  W_.resize(P, grid_.num_nodes());
  W_.setFromTriplets(w.begin(), w.end());
  B_.resize(3 * P, 3 * grid_.num_nodes());
  B_.setFromTriplets(b.begin(), b.end());
}

VecX BarycentricMapping::apply(ConstRef<VecX> p) const {
  HYPLAN_THROW_UNLESS(p.size() == B_.cols(), "barycentric mapping apply: expected "
                                                 << B_.cols() << " grid values, got " << p.size());
  return B_ * p;
}

VecX BarycentricMapping::apply_jt(ConstRef<VecX> f) const {
  HYPLAN_THROW_UNLESS(f.size() == B_.rows(), "barycentric mapping apply_jt: expected "
                                                 << B_.rows() << " point values, got " << f.size());
  return B_.transpose() * f;
}

}  // namespace hyplan::mapping
