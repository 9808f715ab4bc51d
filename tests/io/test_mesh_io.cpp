#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "collision/mesh_fixtures.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/io/triangle_mesh.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;
using namespace hyplan;

using namespace hyplan::test;

namespace {

// a few float32 ulps at coordinates ≤ 0.15 m (2^-23 · 0.15 ≈ 1.8e-8 m)
constexpr double kFloatTol = 1e-7;


// the float32 image of the mesh: what any assimp round trip can give back at best
TriangleMesh as_float(TriangleMesh m) {
  m.V = m.V.cast<float>().cast<double>();
  return m;
}

std::string error_of(const fs::path& p, const MeshReadOptions& o = {}) {
  try {
    read_triangle_mesh(p, o);
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

void write_text(const fs::path& p, const std::string& s) {
  std::ofstream(p) << s;
}

}  // namespace

TEST(MeshFixtures, ClosedMeshesAreManifoldWithPositiveVolume) {
  const TriangleMesh s = test::icosphere(0.05, 3);
  const MeshCheckReport rs = mesh_check(s);
  EXPECT_TRUE(rs.closed_manifold()) << rs.summary();
  // inscribed polyhedron: a little under the sphere's volume
  const double vs = 4.0 / 3.0 * M_PI * std::pow(0.05, 3);
  EXPECT_LT(rs.signed_volume, vs);
  EXPECT_GT(rs.signed_volume, 0.97 * vs);

  const TriangleMesh t = test::torus(0.1, 0.03, 48, 24);
  const MeshCheckReport rt = mesh_check(t);
  EXPECT_TRUE(rt.closed_manifold()) << rt.summary();
  EXPECT_NEAR(rt.signed_volume, 2 * M_PI * M_PI * 0.1 * 0.03 * 0.03, 0.02 * rt.signed_volume);
}

TEST(MeshCheck, OpenTubeHasTwoBoundaryLoops) {
  const int na = 16, nl = 5;
  const TriangleMesh t = test::tube(0.02, 0.1, na, nl);
  const MeshCheckReport r = mesh_check(t);
  EXPECT_EQ(r.boundary_edges, 2 * na);
  EXPECT_EQ(r.nonmanifold_edges, 0);
  EXPECT_TRUE(r.orientation_consistent);
  EXPECT_FALSE(r.closed_manifold());
  try {
    require_closed_manifold(t, "rectum.stl");
    FAIL() << "expected InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("rectum.stl"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("32 boundary edges"), std::string::npos) << e.what();
  }
}

TEST(MeshCheck, FlippedFaceAndNonManifoldEdge) {
  TriangleMesh s = test::icosphere(1.0, 1);
  // flipping one face makes its three edges inconsistent
  TriangleMesh flipped = s;
  std::swap(flipped.F(7, 1), flipped.F(7, 2));
  const MeshCheckReport rf = mesh_check(flipped);
  EXPECT_EQ(rf.inconsistent_edges, 3);
  EXPECT_FALSE(rf.orientation_consistent);
  EXPECT_EQ(rf.boundary_edges, 0);
  EXPECT_FALSE(rf.closed_manifold());

  // a fin on an existing edge: that edge is used three times, the fin's other two edges once
  TriangleMesh fin = s;
  fin.V.conservativeResize(s.V.rows() + 1, 3);
  fin.V.row(s.V.rows()) << 3, 3, 3;
  fin.F.conservativeResize(s.F.rows() + 1, 3);
  fin.F.row(s.F.rows()) << s.F(0, 0), s.F(0, 1), int(s.V.rows());
  const MeshCheckReport rn = mesh_check(fin);
  EXPECT_EQ(rn.nonmanifold_edges, 1);
  EXPECT_EQ(rn.boundary_edges, 2);
  EXPECT_FALSE(rn.closed_manifold());

  // inward orientation: consistent but negative volume
  TriangleMesh inv = s;
  inv.F.col(1).swap(inv.F.col(2));
  const MeshCheckReport ri = mesh_check(inv);
  EXPECT_TRUE(ri.closed_manifold());
  EXPECT_LT(ri.signed_volume, 0);
}

TEST(MeshIo, RoundTripsStlObjPly) {
  const fs::path d = scratch_dir("io");
  for (const TriangleMesh& m : {test::icosphere(0.04, 2), test::torus(0.1, 0.02, 20, 10)}) {
    const TriangleMesh ref = as_float(m);
    for (const char* ext : {".stl", ".obj", ".ply", ".glb", ".gltf"}) {
      const fs::path p = d / (std::string("rt") + ext);
      write_triangle_mesh(p, m);
      const TriangleMesh back = read_triangle_mesh(p);
      EXPECT_EQ(back.V.rows(), m.V.rows()) << ext;
      EXPECT_EQ(back.F.rows(), m.F.rows()) << ext;
      EXPECT_TRUE(same_mesh_up_to_order(back, ref, kFloatTol)) << ext;
      EXPECT_TRUE(mesh_check(back).closed_manifold()) << ext;
    }
    const fs::path pa = d / "rt_ascii.stl";
    write_triangle_mesh_ascii_stl(pa, m);
    EXPECT_TRUE(same_mesh_up_to_order(read_triangle_mesh(pa), ref, kFloatTol));
    // one flipped face or one moved vertex is a different mesh
    TriangleMesh flipped = ref;
    std::swap(flipped.F(3, 1), flipped.F(3, 2));
    EXPECT_FALSE(same_mesh_up_to_order(read_triangle_mesh(pa), flipped, kFloatTol));
    TriangleMesh moved = ref;
    moved.V(5, 2) += 1e-6;
    EXPECT_FALSE(same_mesh_up_to_order(read_triangle_mesh(pa), moved, kFloatTol));
  }
}

TEST(MeshIo, StlAndObjLoadsAreIdenticalAfterWelding) {
  const fs::path d = scratch_dir("io");
  const TriangleMesh m = test::tube(0.02, 0.15, 24, 12);
  write_triangle_mesh(d / "tube.stl", m);
  write_triangle_mesh_ascii_stl(d / "tube_ascii.stl", m);
  write_triangle_mesh(d / "tube.obj", m);
  const TriangleMesh a = read_triangle_mesh(d / "tube.stl");
  const TriangleMesh b = read_triangle_mesh(d / "tube.obj");
  const TriangleMesh c = read_triangle_mesh(d / "tube_ascii.stl");
  EXPECT_EQ(a.V.rows(), m.V.rows());  // STL stores 3 vertices per face: welding must undo that
  // binary STL is exact float32; assimp's text parser may be one float ulp off
  EXPECT_TRUE(same_mesh_up_to_order(a, b, kFloatTol));
  EXPECT_TRUE(same_mesh_up_to_order(a, c, kFloatTol));
  EXPECT_TRUE(same_mesh_up_to_order(a, as_float(m), 0.0));
  // exact canonical forms agree for bit-identical data
  const TriangleMesh ca = canonical_order(a), cr = canonical_order(as_float(m));
  EXPECT_EQ(ca.F, cr.F);
  EXPECT_EQ(ca.V, cr.V);
}

TEST(MeshIo, HandWrittenAsciiStlWithTwoFacets) {
  const fs::path p = scratch_dir("io") / "quad.stl";
  write_text(p,
             "solid quad\n"
             "facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 0 0\n vertex 1 1 0\n"
             " endloop\nendfacet\n"
             "facet normal 0 0 1\n outer loop\n vertex 0 0 0\n vertex 1 1 0\n vertex 0 1 0\n"
             " endloop\nendfacet\nendsolid quad\n");
  const TriangleMesh m = read_triangle_mesh(p);
  EXPECT_EQ(m.V.rows(), 4);
  EXPECT_EQ(m.F.rows(), 2);
  EXPECT_EQ(mesh_check(m).boundary_edges, 4);
  MeshReadOptions mm;
  mm.scale = 1e-3;
  EXPECT_DOUBLE_EQ(read_triangle_mesh(p, mm).V.cwiseAbs().maxCoeff(), 1e-3);
}

TEST(MeshIo, ObjQuadsAreTriangulated) {
  const fs::path p = scratch_dir("io") / "quad.obj";
  write_text(p, "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n");
  const TriangleMesh m = read_triangle_mesh(p);
  EXPECT_EQ(m.F.rows(), 2);
  EXPECT_NEAR(face_areas(m).sum(), 1.0, 1e-12);
}

TEST(MeshIo, ErrorsNameTheFile) {
  const fs::path d = scratch_dir("io");
  std::string e = error_of(d / "does_not_exist.stl");
  EXPECT_NE(e.find("does_not_exist.stl"), std::string::npos) << e;
  EXPECT_NE(e.find("not found"), std::string::npos) << e;

  write_text(d / "garbage.xyz123", "this is not a mesh\n");
  e = error_of(d / "garbage.xyz123");
  EXPECT_NE(e.find("garbage.xyz123"), std::string::npos) << e;
  EXPECT_NE(e.find("cannot read"), std::string::npos) << e;

  write_text(d / "points.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\n");
  e = error_of(d / "points.obj");
  EXPECT_NE(e.find("points.obj"), std::string::npos) << e;

  write_text(d / "nan.obj", "v 0 0 0\nv nan 0 0\nv 1 1 0\nf 1 2 3\n");
  e = error_of(d / "nan.obj");
  EXPECT_NE(e.find("nan.obj"), std::string::npos) << e;

  // one good face, two degenerate ones (repeated vertex, collinear)
  write_text(d / "degen.obj", "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 2 0 0\nf 1 2 3\nf 1 2 2\nf 1 2 4\n");
  e = error_of(d / "degen.obj");
  EXPECT_NE(e.find("degen.obj"), std::string::npos) << e;
  EXPECT_NE(e.find("got 2 of 3 faces"), std::string::npos) << e;
  MeshReadOptions drop;
  drop.drop_degenerate_faces = true;
  const TriangleMesh m = read_triangle_mesh(d / "degen.obj", drop);
  EXPECT_EQ(m.F.rows(), 1);
  EXPECT_EQ(m.V.rows(), 3);

  TriangleMesh bad = test::icosphere(1, 0);
  bad.V(3, 1) = std::nan("");
  EXPECT_THROW(write_triangle_mesh(d / "bad.stl", bad), InputError);
  EXPECT_THROW(write_triangle_mesh(d / "bad.vrml", test::icosphere(1, 0)), InputError);
}

TEST(MeshIo, ReadsBinaryPly) {
  // little-endian binary PLY, float vertices, uchar/int face lists (a tetrahedron)
  const fs::path p = scratch_dir("io") / "tet.ply";
  const float v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const int f[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  {
    std::ofstream os(p, std::ios::binary);
    os << "ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty float x\n"
          "property float y\nproperty float z\nelement face 4\n"
          "property list uchar int vertex_indices\nend_header\n";
    os.write(reinterpret_cast<const char*>(v), sizeof v);
    for (const auto& t : f) {
      const unsigned char n = 3;
      os.write(reinterpret_cast<const char*>(&n), 1);
      os.write(reinterpret_cast<const char*>(t), sizeof t);
    }
  }
  const TriangleMesh m = read_triangle_mesh(p);
  EXPECT_EQ(m.V.rows(), 4);
  EXPECT_EQ(m.F.rows(), 4);
  const MeshCheckReport r = mesh_check(m);
  EXPECT_TRUE(r.closed_manifold()) << r.summary();
  EXPECT_NEAR(r.signed_volume, 1.0 / 6.0, 1e-15);
}

// The PLY body is walked as the header declares it before assimp sees the file (assimp 5.2 loops
// for ever at end of file on a short body — a fuzz finding): a complete binary file in either byte
// order reads, the same file one byte short, an ASCII body with a missing face or a list length
// that is not a whole number are InputErrors that say where the body ends.
TEST(MeshIo, PlyBodiesAreCheckedAgainstTheirHeader) {
  const float v[4][3] = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  const int f[4][3] = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  auto binary = [&](bool big, std::size_t drop) {
    std::string body;
    auto put = [&](const void* p, std::size_t n) {
      std::string b(static_cast<const char*>(p), n);
      if (big) std::reverse(b.begin(), b.end());  // the host is little-endian (x86-64)
      body += b;
    };
    for (const auto& xyz : v)
      for (float c : xyz) put(&c, 4);
    for (const auto& t : f) {
      const unsigned char n = 3;
      put(&n, 1);
      for (int i : t) put(&i, 4);
    }
    body.erase(body.end() - static_cast<std::ptrdiff_t>(drop), body.end());  // (resize: a false gcc 12 -Wstringop-overflow)
    const fs::path p = scratch_dir("io") / (std::string(big ? "big" : "little") + std::to_string(drop) + ".ply");
    std::ofstream os(p, std::ios::binary);
    os << "ply\nformat " << (big ? "binary_big_endian" : "binary_little_endian")
       << " 1.0\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
          "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
       << body;
    return p;
  };
  const TriangleMesh little = read_triangle_mesh(binary(false, 0));
  const TriangleMesh big = read_triangle_mesh(binary(true, 0));
  EXPECT_EQ(little.F.rows(), 4);
  EXPECT_EQ(big.V, little.V);
  EXPECT_EQ(big.F, little.F);
  for (bool be : {false, true}) {
    try {
      read_triangle_mesh(binary(be, 1));
      ADD_FAILURE() << "a body one byte short was accepted";
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("element 'face' entry 3 of 4"), std::string::npos) << e.what();
    }
  }
  const std::string head =
      "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
      "property float z\nelement face 2\nproperty list uchar int vertex_indices\nend_header\n"
      "0 0 0\n1 0 0\n0 1 0\n";
  auto ascii = [&](const std::string& name, const std::string& faces) {
    const fs::path p = scratch_dir("io") / name;
    std::ofstream(p, std::ios::binary) << head << faces;
    return p;
  };
  EXPECT_EQ(read_triangle_mesh(ascii("two.ply", "3 0 1 2\n3 0 2 1\n")).F.rows(), 2);
  const std::pair<const char*, const char*> bad[] = {
      {"3 0 1 2\n", "element 'face' entry 1 of 2"},       // a face missing
      {"3 0 1 2\n3 0 2\n", "fewer values"},                // a list item missing
      {"3 0 1 2 3 0 2 1\n", "element 'face' entry 1 of 2"}, // both faces on one line
      {"3 0 1 2\n2.5 0 2\n", "list length"},               // not a whole number
      {"3 0 1 2\nx 0 1 2\n", "expected a number"},
  };
  for (const auto& [faces, what] : bad) {
    try {
      read_triangle_mesh(ascii("bad.ply", faces));
      ADD_FAILURE() << "accepted: " << faces;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << faces << " -> " << e.what();
    }
  }
}
