#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>
#include <unistd.h>

#include "hyplan/core/check.hpp"
#include "hyplan/io/vtk.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace hyplan;

using namespace hyplan::test;

namespace {



// the numbers inside <DataArray ... Name="name" ...> ... </DataArray>
std::vector<double> data_array(const std::string& xml, const std::string& name) {
  const size_t at = xml.find("Name=\"" + name + "\"");
  if (at == std::string::npos) return {};
  const size_t begin = xml.find('>', at) + 1;
  const size_t end = xml.find("</DataArray>", begin);
  std::istringstream is(xml.substr(begin, end - begin));
  std::vector<double> v;
  std::string tok;
  while (is >> tok) v.push_back(std::strtod(tok.c_str(), nullptr));
  return v;
}

size_t count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

// a 2×1×1 block of hexahedra: 12 nodes
void two_hexes(MatX3& P, MatX8i& H) {
  P.resize(12, 3);
  for (int k = 0; k < 2; ++k)
    for (int j = 0; j < 2; ++j)
      for (int i = 0; i < 3; ++i) P.row(k * 6 + j * 3 + i) << 0.1 * i, 0.1 * j, 0.1 * k;
  auto id = [](int i, int j, int k) { return k * 6 + j * 3 + i; };
  H.resize(2, 8);
  for (int e = 0; e < 2; ++e)
    H.row(e) << id(e, 0, 0), id(e + 1, 0, 0), id(e + 1, 1, 0), id(e, 1, 0), id(e, 0, 1),
        id(e + 1, 0, 1), id(e + 1, 1, 1), id(e, 1, 1);
}

bool no_temp_files(const fs::path& d) {
  for (const auto& e : fs::directory_iterator(d))
    if (e.path().filename().string().find(".tmp.") != std::string::npos) return false;
  return true;
}

}  // namespace

TEST(Vtk, VtuHexahedraWithFieldsReadsBackExactly) {
  MatX3 P;
  MatX8i H;
  two_hexes(P, H);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> u(-1, 1);
  P += MatX3::NullaryExpr(P.rows(), 3, [&]() { return 1e-3 * u(rng); });
  MatX disp = MatX::NullaryExpr(12, 3, [&]() { return u(rng) / 3.0; });
  MatX temp = MatX::NullaryExpr(12, 1, [&]() { return u(rng) * 1e-300; });
  MatX stress = MatX::Constant(2, 1, 1.0 / 7.0);
  const fs::path p = scratch_dir("io") / "grid.vtu";
  write_vtu(p, P, H, {{"displacement", disp}, {"temperature", temp}}, {{"von_mises", stress}});
  const std::string xml = slurp(p);

  EXPECT_NE(xml.find("type=\"UnstructuredGrid\""), std::string::npos);
  EXPECT_NE(xml.find("NumberOfPoints=\"12\" NumberOfCells=\"2\""), std::string::npos);
  EXPECT_NE(xml.find("Scalars=\"temperature\" Vectors=\"displacement\""), std::string::npos);
  const std::vector<double> pts = data_array(xml, "Points");
  ASSERT_EQ(pts.size(), 36u);
  for (int i = 0; i < 12; ++i)
    for (int c = 0; c < 3; ++c) EXPECT_EQ(pts[size_t(3 * i + c)], P(i, c));  // bit-exact
  const std::vector<double> d = data_array(xml, "displacement");
  ASSERT_EQ(d.size(), 36u);
  EXPECT_EQ(d[7], disp(2, 1));
  EXPECT_EQ(data_array(xml, "temperature")[11], temp(11, 0));
  EXPECT_EQ(data_array(xml, "von_mises"), std::vector<double>({1.0 / 7.0, 1.0 / 7.0}));
  const std::vector<double> conn = data_array(xml, "connectivity");
  ASSERT_EQ(conn.size(), 16u);
  EXPECT_EQ(conn[9], H(1, 1));
  EXPECT_EQ(data_array(xml, "offsets"), std::vector<double>({8, 16}));
  EXPECT_EQ(data_array(xml, "types"), std::vector<double>({12, 12}));
  EXPECT_EQ(count(xml, "<DataArray"), count(xml, "</DataArray>"));
  EXPECT_TRUE(no_temp_files(p.parent_path()));
}

TEST(Vtk, VtpPointsLinesTriangles) {
  VtpGeometry g;
  g.points.resize(5, 3);
  g.points << 0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0, 0.5, 0.5, 1;
  g.verts = {4};
  g.lines = {{0, 1, 2}, {3, 4}};
  g.triangles.resize(2, 3);
  g.triangles << 0, 1, 2, 0, 2, 3;
  MatX s = MatX::Constant(5, 1, 2.5);
  MatX c(5, 1);
  c << 1, 2, 3, 4, 5;  // 1 vert + 2 lines + 2 triangles
  const fs::path p = scratch_dir("io") / "poly.vtp";
  write_vtp(p, g, {{"pressure", s}}, {{"id", c}});
  const std::string xml = slurp(p);
  EXPECT_NE(xml.find("NumberOfPoints=\"5\" NumberOfVerts=\"1\" NumberOfLines=\"2\" "
                     "NumberOfStrips=\"0\" NumberOfPolys=\"2\""),
            std::string::npos);
  EXPECT_EQ(count(xml, "Name=\"connectivity\""), 3u);
  EXPECT_EQ(data_array(xml, "Points").size(), 15u);
  EXPECT_EQ(data_array(xml, "pressure").size(), 5u);
  // first connectivity/offsets are the verts
  EXPECT_EQ(data_array(xml, "connectivity"), std::vector<double>({4}));
  const size_t lines = xml.find("<Lines>");
  ASSERT_NE(lines, std::string::npos);
  EXPECT_EQ(data_array(xml.substr(lines), "offsets"), std::vector<double>({3, 5}));
  const size_t polys = xml.find("<Polys>");
  ASSERT_NE(polys, std::string::npos);
  EXPECT_EQ(data_array(xml.substr(polys), "connectivity"), std::vector<double>({0, 1, 2, 0, 2, 3}));

  // a triangle mesh convenience overload
  TriangleMesh m{g.points, g.triangles};
  write_vtp(p, m);
  const std::string xm = slurp(p);
  EXPECT_NE(xm.find("NumberOfVerts=\"0\" NumberOfLines=\"0\""), std::string::npos);
  EXPECT_EQ(xm.find("<Lines>"), std::string::npos);
}

TEST(Vtk, PvdCollection) {
  const fs::path p = scratch_dir("io") / "series.pvd";
  write_pvd(p, {{0.0, "frame_0000.vtu", 0}, {0.01, "frame_0001.vtu", 0}, {0.02, "a&b.vtp", 1}});
  const std::string xml = slurp(p);
  EXPECT_EQ(count(xml, "<DataSet "), 3u);
  EXPECT_NE(xml.find("timestep=\"0.01\" group=\"\" part=\"0\" file=\"frame_0001.vtu\""),
            std::string::npos);
  EXPECT_NE(xml.find("file=\"a&amp;b.vtp\""), std::string::npos);
  EXPECT_NE(xml.find("type=\"Collection\""), std::string::npos);
}

TEST(Vtk, RefusesNanAndBadInputWithoutWriting) {
  const fs::path d = scratch_dir("io") / "refuse";
  fs::create_directories(d);
  MatX3 P;
  MatX8i H;
  two_hexes(P, H);
  MatX bad = MatX::Zero(12, 3);
  bad(4, 1) = std::numeric_limits<double>::quiet_NaN();
  try {
    write_vtu(d / "nan.vtu", P, H, {{"velocity", bad}});
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("velocity"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("nan.vtu"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(d / "nan.vtu"));

  MatX3 Pi = P;
  Pi(0, 0) = std::numeric_limits<double>::infinity();
  try {
    write_vtu(d / "inf.vtu", Pi, H);
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("Points"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(d / "inf.vtu"));

  MatX8i Hb = H;
  Hb(1, 3) = 12;
  EXPECT_THROW(write_vtu(d / "idx.vtu", P, Hb), InputError);
  EXPECT_THROW(write_vtu(d / "rows.vtu", P, H, {{"u", MatX::Zero(11, 3)}}), InputError);
  EXPECT_THROW(write_vtu(d / "dup.vtu", P, H, {{"u", MatX::Zero(12, 3)}, {"u", MatX::Zero(12, 1)}}),
               InputError);
  VtpGeometry g;
  g.points = P;
  g.lines = {{1}};
  EXPECT_THROW(write_vtp(d / "line.vtp", g), InputError);
  EXPECT_THROW(write_pvd(d / "t.pvd", {{std::nan(""), "x.vtu", 0}}), InputError);
  EXPECT_TRUE(fs::is_empty(d));

  // an existing file is replaced only by a complete one
  write_vtu(d / "ok.vtu", P, H);
  const std::string before = slurp(d / "ok.vtu");
  EXPECT_THROW(write_vtu(d / "ok.vtu", P, H, {{"velocity", bad}}), InputError);
  EXPECT_EQ(slurp(d / "ok.vtu"), before);
  EXPECT_TRUE(no_temp_files(d));
  EXPECT_THROW(write_vtu(d / "no_such_dir" / "x.vtu", P, H), InputError);
}
