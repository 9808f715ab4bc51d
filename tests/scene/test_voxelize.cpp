// Voxelizer: convergence to the ellipsoid volume, inside cells, exact cubes, errors.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <array>
#include <set>

#include "hyplan/collision/signed_distance.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/scene/phantom.hpp"
#include "hyplan/scene/voxelize.hpp"

namespace hyplan {
namespace {

// Axis-aligned box [lo, hi] as 12 outward triangles.
TriangleMesh box_surface(const Vec3& lo, const Vec3& hi) {
  TriangleMesh m;
  m.V.resize(8, 3);
  for (int i = 0; i < 8; ++i)
    m.V.row(i) = Vec3(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(), i & 4 ? hi.z() : lo.z());
  m.F.resize(12, 3);
  m.F << 0, 2, 1, 1, 2, 3, 4, 5, 6, 5, 7, 6, 0, 1, 4, 1, 5, 4, 2, 6, 3, 3, 6, 7, 0, 4, 2, 2, 4, 6,
      1, 3, 5, 3, 7, 5;
  return m;
}

double hex_volume_sum(const HexMesh& h, double voxel) {
  return h.num_hexes() * voxel * voxel * voxel;
}

OvoidSpec prostate_like_ellipsoid() {
  OvoidSpec s;
  s.centre = Vec3(0.03, 0.001, 0.0355);
  s.semi_axes = Vec3(0.018, 0.022, 0.015);
  s.n_around = 96;
  s.n_rings = 71;
  return s;
}

TEST(Voxelize, BoxSurfaceIsClosedOutward) {
  const MeshCheckReport r = mesh_check(box_surface(Vec3::Zero(), Vec3::Ones()));
  EXPECT_TRUE(r.closed_manifold()) << r.summary();
  EXPECT_NEAR(r.signed_volume, 1.0, 1e-15);
}

TEST(Voxelize, AlignedCubeIsExact) {
  const Vec3 lo(0.1, -0.2, 0.3), hi = lo + Vec3(0.01, 0.006, 0.004);
  const double h = 0.002;
  const HexMesh m = voxelize_closed_surface(box_surface(lo, hi), h, "box");
  EXPECT_EQ(m.num_hexes(), 5 * 3 * 2);
  EXPECT_EQ(m.num_nodes(), 6 * 4 * 3);
  EXPECT_NEAR(hex_volume_sum(m, h), 0.01 * 0.006 * 0.004, 1e-18);
  // the cells tile the box exactly
  EXPECT_LT((m.nodes.colwise().minCoeff().transpose() - lo).norm(), 1e-15);
  EXPECT_LT((m.nodes.colwise().maxCoeff().transpose() - hi).norm(), 1e-15);
}

TEST(Voxelize, VtkOrderSharedNodes) {
  const double h = 0.0025;
  const HexMesh m = voxelize_closed_surface(box_surface(Vec3::Zero(), Vec3::Constant(0.01)), h);
  ASSERT_EQ(m.num_hexes(), 64);
  ASSERT_EQ(m.num_nodes(), 125);
  for (int e = 0; e < m.num_hexes(); ++e) {
    const auto X = m.element_nodes(e);
    for (int a = 0; a < 8; ++a) {
      const Vec3 expect = X.row(0).transpose() +
                          h * Vec3((kHexNatural[a][0] + 1) / 2, (kHexNatural[a][1] + 1) / 2,
                                   (kHexNatural[a][2] + 1) / 2);
      EXPECT_LT((X.row(a).transpose() - expect).norm(), 1e-15) << "element " << e << " node " << a;
    }
  }
  // every node used, no duplicate positions
  std::set<int> used(m.hexes.data(), m.hexes.data() + m.hexes.size());
  EXPECT_EQ(static_cast<int>(used.size()), m.num_nodes());
  std::set<std::array<long, 3>> pos;
  for (int i = 0; i < m.num_nodes(); ++i)
    pos.insert({std::lround(m.nodes(i, 0) / h), std::lround(m.nodes(i, 1) / h),
                std::lround(m.nodes(i, 2) / h)});
  EXPECT_EQ(static_cast<int>(pos.size()), m.num_nodes());
  EXPECT_EQ(static_cast<int>(m.node_set("all").size()), m.num_nodes());
}

TEST(Voxelize, EllipsoidVolumeConverges) {
  const OvoidSpec s = prostate_like_ellipsoid();
  const TriangleMesh surf = make_ovoid_surface(s);
  const double v_surface = mesh_check(surf).signed_volume;  // the enclosed (polyhedral) volume
  const double v_exact = ovoid_volume(s);
  ASSERT_NEAR(v_surface / v_exact, 1.0, 2e-3);  // tessellation error of the reference surface
  double previous = 1e9;
  for (double h : {0.004, 0.002, 0.001, 0.0005}) {
    const HexMesh m = voxelize_closed_surface(surf, h, "ellipsoid");
    const double err = std::abs(hex_volume_sum(m, h) - v_surface) / v_surface;
    std::cout << "voxel " << h * 1e3 << " mm: " << m.num_hexes() << " hexes, " << m.num_nodes()
              << " nodes, relative volume error " << err << "\n";
    EXPECT_LT(err, previous) << "voxel " << h;
    if (h <= 0.002) {
      EXPECT_LT(err, 0.10) << "voxel " << h;
    }
    previous = err;
  }
}

TEST(Voxelize, EveryCellCentreInside) {
  const Phantom ph = make_pelvic_phantom();
  const HexMesh m = voxelize_closed_surface(ph.prostate, 0.002, "prostate");
  ASSERT_GT(m.num_hexes(), 100);
  for (int e = 0; e < m.num_hexes(); ++e) {
    const Vec3 c = m.element_nodes(e).colwise().mean().transpose();
    EXPECT_GT(winding_number(ph.prostate.V, ph.prostate.F, c), 0.5) << "cell " << e;
  }
  // and no cell left out: count the inside centres of the documented grid independently
  const Vec3 lo = ph.prostate.V.colwise().minCoeff().transpose();
  const Vec3 hi = ph.prostate.V.colwise().maxCoeff().transpose();
  const double h = 0.002;
  Eigen::Vector3i n;
  for (int d = 0; d < 3; ++d) n(d) = static_cast<int>(std::ceil((hi(d) - lo(d)) / h));
  const Vec3 origin = 0.5 * (lo + hi) - 0.5 * h * n.cast<double>();
  int inside = 0;
  for (int k = 0; k < n(2); ++k)
    for (int j = 0; j < n(1); ++j)
      for (int i = 0; i < n(0); ++i)
        inside += winding_number(ph.prostate.V, ph.prostate.F,
                                 origin + h * Vec3(i + 0.5, j + 0.5, k + 0.5)) > 0.5;
  EXPECT_EQ(inside, m.num_hexes());
}

TEST(Voxelize, Errors) {
  const Phantom ph = make_pelvic_phantom();
  try {
    voxelize_closed_surface(ph.rectum_wall, 0.002, "rectum_wall.stl");
    FAIL() << "open surface accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rectum_wall.stl"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("closed manifold"), std::string::npos) << e.what();
  }
  try {
    // one 0.2 m cell centred on the bbox: its centre is in the lumen, outside the wall tissue
    voxelize_closed_surface(ph.rectum, 0.2, "rectum.stl");
    FAIL() << "a voxelization without cells accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("0.2"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("bbox"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("rectum.stl"), std::string::npos) << e.what();
  }
  EXPECT_THROW(voxelize_closed_surface(ph.prostate, 0.0), InputError);
  EXPECT_THROW(voxelize_closed_surface(ph.prostate, -1e-3), InputError);
  EXPECT_THROW(voxelize_closed_surface(ph.prostate, std::nan("")), InputError);
  EXPECT_THROW(voxelize_closed_surface(ph.prostate, 1e-6), InputError);  // too many cells
}

}  // namespace
}  // namespace hyplan
