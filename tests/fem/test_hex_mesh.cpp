#include <gtest/gtest.h>

#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/corotational_hex.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/hex_mesh.hpp"

using namespace hyplan;

TEST(HexMesh, BoxMatchesCalculixNumbering) {
  const HexMesh m = make_box_mesh(Vec3(0, 0, 0), Vec3(0.1, 0.01, 0.01), 20, 2, 2);
  EXPECT_EQ(m.num_nodes(), 21 * 3 * 3);
  EXPECT_EQ(m.num_hexes(), 80);
  // element e = ei + nx(ej + ny ek), nodes n(i,j,k), n(i+1,j,k), n(i+1,j+1,k), n(i,j+1,k), ...
  EXPECT_EQ(m.hexes(1, 0), 1);
  EXPECT_EQ(m.hexes(1, 2), 23);
  EXPECT_EQ(m.hexes(1, 4), 64);
  EXPECT_EQ(m.node_set("x_min").size(), 9u);
  EXPECT_NO_THROW(validate_hex_mesh(m));
}

TEST(HexMesh, PaperCylinderDefaults) {
  const HexMesh m = make_cylinder_mesh();
  EXPECT_EQ(m.num_nodes(), 176);
  EXPECT_EQ(m.num_hexes(), 90);
  EXPECT_EQ(m.node_set("first_layer").size(), 16u);
  EXPECT_EQ(m.node_set("last_layer").size(), 16u);
  for (int n : m.node_set("first_layer")) EXPECT_EQ(m.nodes(n, 2), 0.0);
  for (int n : m.node_set("last_layer")) EXPECT_NEAR(m.nodes(n, 2), 0.06, 1e-15);
  double rmax = 0;
  for (int i = 0; i < m.num_nodes(); ++i)
    rmax = std::max(rmax, std::hypot(m.nodes(i, 0), m.nodes(i, 1)));
  EXPECT_NEAR(rmax, 0.03, 1e-15);  // grid corners on the circle
  EXPECT_NO_THROW(validate_hex_mesh(m));
  // the volume approaches the cylinder's as the layer grid is refined (polygonal cross-section)
  double prev_err = 1;
  for (int k : {4, 6, 10}) {
    const FemModel fm = build_fem_model(make_cylinder_mesh({0.03, 0.06, 3, k * k}), Material{});
    double V = 0;
    for (int e = 0; e < fm.mesh.num_hexes(); ++e) V += fm.element_rest(e).volume;
    const double err = std::abs(V - M_PI * 0.03 * 0.03 * 0.06) / (M_PI * 0.03 * 0.03 * 0.06);
    EXPECT_LT(err, prev_err);
    prev_err = err;
  }
  EXPECT_LT(prev_err, 0.03);
}

TEST(HexMesh, IdenticalElementsShareRestData) {
  const FemModel fm = build_fem_model(make_cylinder_mesh(), Material{});
  // 9 elements per layer, all layers translates of each other; the 4-fold symmetry of the
  // grid is not exploited (rotated copies are different in the rest frame)
  EXPECT_LE(fm.rest.size(), 9u);
  const FemModel box = build_fem_model(make_box_mesh(Vec3(0, 0, 0), Vec3(1, 1, 1), 4, 4, 4), Material{});
  EXPECT_EQ(box.rest.size(), 1u);
}

TEST(HexMesh, BadInputIsAClearError) {
  EXPECT_THROW(make_box_mesh(Vec3(0, 0, 0), Vec3(1, 1, 1), 0, 1, 1), InputError);
  EXPECT_THROW(make_box_mesh(Vec3(0, 0, 0), Vec3(1, -1, 1), 1, 1, 1), InputError);
  EXPECT_THROW(make_cylinder_mesh({0.03, 0.06, 11, 15}), InputError);
  EXPECT_THROW(make_cylinder_mesh({-0.03, 0.06, 11, 16}), InputError);
  HexMesh empty;
  EXPECT_THROW(validate_hex_mesh(empty), InputError);
  HexMesh m = make_box_mesh(Vec3(0, 0, 0), Vec3(1, 1, 1), 1, 1, 1);
  m.nodes(3, 1) = std::nan("");
  try {
    validate_hex_mesh(m, "soft_part");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("soft_part: node 3"), std::string::npos) << e.what();
  }
  HexMesh m2 = make_box_mesh(Vec3(0, 0, 0), Vec3(1, 1, 1), 1, 1, 1);
  m2.hexes(0, 1) = m2.hexes(0, 0);
  EXPECT_THROW(validate_hex_mesh(m2), InputError);
  EXPECT_THROW(m2.node_set("nope"), InputError);
  EXPECT_THROW(validate_material(Material{0.0, 0.3, 1.0}), InputError);
  EXPECT_THROW(validate_material(Material{1.0, 0.5, 1.0}), InputError);
  EXPECT_THROW(validate_material(Material{1.0, 0.3, -1.0}), InputError);
  EXPECT_THROW(validate_material(Material{std::nan(""), 0.3, 1.0}), InputError);
}
