#include "hyplan/mapping/barycentric_mapping.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>

#include "hyplan/core/check.hpp"
#include "mapping/fd_util.hpp"

using namespace hyplan;
using namespace hyplan::mapping;

namespace {

RegularGrid tissue_grid() {
  RegularGrid g;
  g.origin = Vec3(-0.05, -0.06, 0.01);
  g.spacing = Vec3(0.02, 0.025, 0.03);
  g.nx = 7;
  g.ny = 7;
  g.nz = 4;
  return g;
}

MatX3 points_inside(const RegularGrid& grid, std::mt19937& g, int n) {
  std::uniform_real_distribution<double> u(0.0, 1.0);
  const Vec3 ext = grid.spacing.cwiseProduct(Vec3(grid.nx - 1, grid.ny - 1, grid.nz - 1));
  MatX3 P(n, 3);
  for (int i = 0; i < n; ++i)
    P.row(i) = (grid.origin + ext.cwiseProduct(Vec3(u(g), u(g), u(g)))).transpose();
  // corners, faces and nodes exactly
  P.row(0) = grid.origin.transpose();
  P.row(1) = (grid.origin + ext).transpose();
  P.row(2) = grid.node_position(grid.node(3, 2, 1)).transpose();
  P.row(3) = (grid.origin + ext.cwiseProduct(Vec3(1.0, 0.5, 0.0))).transpose();
  return P;
}

std::string input_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(BarycentricMapping, PartitionOfUnityAndAffineReproduction) {
  const RegularGrid grid = tissue_grid();
  std::mt19937 g(1);
  const MatX3 P = points_inside(grid, g, 200);
  const BarycentricMapping m(grid, P);
  ASSERT_EQ(m.jacobian().rows(), 600);
  ASSERT_EQ(m.jacobian().cols(), 3 * 196);
  EXPECT_EQ(m.weights().nonZeros(), 8 * 200);
  const VecX ones = m.weights() * VecX::Ones(196);
  EXPECT_LT((ones - VecX::Ones(200)).cwiseAbs().maxCoeff(), 1e-14);
  for (int k = 0; k < m.weights().outerSize(); ++k)
    for (SpMat::InnerIterator it(m.weights(), k); it; ++it) EXPECT_GE(it.value(), 0.0);
  // an affine field u(x) = A x + c on the nodes is reproduced exactly at the points
  Mat3 A;
  A << 0.3, -1.2, 0.5, 2.0, 0.1, -0.7, 0.4, 0.9, 1.5;
  const Vec3 c(0.01, -0.02, 0.03);
  const MatX3 N = grid.node_positions();
  VecX u(3 * 196);
  for (int n = 0; n < 196; ++n) u.segment<3>(3 * n) = A * N.row(n).transpose() + c;
  const VecX x = m.apply(u);
  double err = 0;
  for (int i = 0; i < 200; ++i)
    err = std::max(err, (x.segment<3>(3 * i) - (A * P.row(i).transpose() + c)).norm());
  EXPECT_LT(err, 1e-15);
  // the identity field gives back the points themselves
  const VecX xid = m.apply(Eigen::Map<const VecX>(N.data(), 3 * 196));
  EXPECT_LT((xid - Eigen::Map<const VecX>(P.data(), 600)).cwiseAbs().maxCoeff(), 1e-15);
}

TEST(BarycentricMapping, JacobianAndTransposeAreConsistent) {
  const RegularGrid grid = tissue_grid();
  std::mt19937 g(2);
  const BarycentricMapping m(grid, points_inside(grid, g, 50));
  const VecX p = test::random_vecx(g, 3 * 196, 0.1);
  const VecX dp = test::random_vecx(g, 3 * 196, 1.0);
  const double h = 1e-3;  // apply is linear: FD is exact up to round-off
  const VecX fd = (m.apply(p + h * dp) - m.apply(p - h * dp)) / (2 * h);
  EXPECT_LT((fd - m.jacobian() * dp).norm() / fd.norm(), 1e-10);
  const VecX f = test::random_vecx(g, 150, 1.0);
  EXPECT_NEAR(f.dot(m.jacobian() * dp), m.apply_jt(f).dot(dp), 1e-12);
}

TEST(BarycentricMapping, PointsOutsideAreNamed) {
  const RegularGrid grid = tissue_grid();
  MatX3 P(3, 3);
  P.row(0) = grid.origin.transpose();
  P.row(1) = (grid.origin + Vec3(0.05, 0.05, -1e-6)).transpose();  // 1 µm below the bottom face
  P.row(2) = grid.origin.transpose();
  const std::string msg = input_error_of([&] { BarycentricMapping(grid, P); });
  EXPECT_NE(msg.find("point 1 at (0, -0.01, 0.009999)"), std::string::npos) << msg;
  EXPECT_NE(msg.find("outside the grid"), std::string::npos) << msg;
  // within the tolerance (1e-9 spacing) it is on the boundary
  P(1, 2) = grid.origin(2) - 1e-12;
  const BarycentricMapping m(grid, P);
  EXPECT_NEAR((m.weights() * VecX::Ones(196)).sum(), 3.0, 1e-14);
  EXPECT_NE(input_error_of([&] {
              MatX3 Q = P;
              Q(2, 0) = std::nan("");
              BarycentricMapping(grid, Q);
            }).find("point 2"),
            std::string::npos);
  RegularGrid bad = grid;
  bad.nz = 1;
  EXPECT_THROW(BarycentricMapping(bad, P), InputError);
  bad = grid;
  bad.spacing(1) = 0.0;
  EXPECT_THROW(BarycentricMapping(bad, P), InputError);
  EXPECT_THROW(m.apply(VecX::Zero(5)), InputError);
}
