// The procedural pelvic phantom: closed organs, inward rectum wall, no intersections, anatomy
// figures of docs/phantom.md, targets, STL/OBJ equivalence, the CLI.
#include <gtest/gtest.h>

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numbers>

#include "hyplan/collision/signed_distance.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/scene/phantom.hpp"

namespace hyplan {
namespace {

namespace fs = std::filesystem;

fs::path tmp_dir(const std::string& tag) {
  const fs::path d = fs::temp_directory_path() /
                     ("hyplan_test_phantom_" + tag + "_" + std::to_string(::getpid()));
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

struct RunResult {
  int exit_code = -1;
  std::string out;
};

RunResult run_cli(const std::string& args) {
  const std::string cmd = std::string(HYPLAN_CLI) + " " + args + " 2>&1";
  RunResult r;
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return r;
  std::array<char, 4096> buf{};
  std::size_t k;
  while ((k = fread(buf.data(), 1, buf.size(), p)) > 0) r.out.append(buf.data(), k);
  const int st = pclose(p);
  r.exit_code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}

const Phantom& phantom() {
  static const Phantom ph = make_pelvic_phantom();
  return ph;
}

Vec3 face_normal(const TriangleMesh& m, int f) {
  const Vec3 a = m.V.row(m.F(f, 0)), b = m.V.row(m.F(f, 1)), c = m.V.row(m.F(f, 2));
  return (b - a).cross(c - a);
}
Vec3 face_centroid(const TriangleMesh& m, int f) {
  return (m.V.row(m.F(f, 0)) + m.V.row(m.F(f, 1)) + m.V.row(m.F(f, 2))).transpose() / 3.0;
}

// Smallest distance from the rectum axis (the x axis) over the vertices of m.
double min_axis_distance(const TriangleMesh& m) {
  return m.V.rightCols<2>().rowwise().norm().minCoeff();
}

TEST(Phantom, ClosedOrgansOutward) {
  const Phantom& ph = phantom();
  const std::pair<const char*, const TriangleMesh*> organs[] = {{"rectum", &ph.rectum},
                                                                {"prostate", &ph.prostate},
                                                                {"bladder", &ph.bladder},
                                                                {"pubic_bone", &ph.pubic_bone}};
  for (const auto& [name, m] : organs) {
    const MeshCheckReport r = mesh_check(*m);
    EXPECT_TRUE(r.closed_manifold()) << name << ": " << r.summary();
    EXPECT_GT(r.signed_volume, 0.0) << name;
    EXPECT_NO_THROW(require_closed_manifold(*m, name));
  }
}

TEST(Phantom, RectumShellInnerSurfaceFacesTheLumen) {
  const Phantom& ph = phantom();
  const PhantomParams P;
  const double r_out = P.rectum_inner_radius + P.rectum_wall_thickness;
  EXPECT_NEAR(mesh_check(ph.rectum).signed_volume,
              std::numbers::pi * (r_out * r_out - P.rectum_inner_radius * P.rectum_inner_radius) *
                  (P.rectum_x_end - P.rectum_x_begin),
              0.01 * mesh_check(ph.rectum).signed_volume);  // chords: polygon area < circle
  int inner = 0;
  for (int f = 0; f < ph.rectum.F.rows(); ++f) {
    bool on_inner = true;
    for (int k = 0; k < 3; ++k)
      on_inner = on_inner && std::abs(ph.rectum.V.row(ph.rectum.F(f, k)).tail<2>().norm() -
                                      P.rectum_inner_radius) < 1e-12;
    if (!on_inner) continue;
    ++inner;
    const Vec3 c = face_centroid(ph.rectum, f);
    EXPECT_LT(face_normal(ph.rectum, f).dot(c - Vec3(c.x(), 0, 0)), 0.0) << "face " << f;
  }
  EXPECT_EQ(inner, 2 * P.rectum_n_around * P.rectum_n_along);
}

TEST(Phantom, RectumWallOpenTubeNormalsToTheAxis) {
  const Phantom& ph = phantom();
  const PhantomParams P;
  const TriangleMesh& w = ph.rectum_wall;
  const MeshCheckReport r = mesh_check(w);
  EXPECT_EQ(r.boundary_edges, 2 * P.rectum_n_around);
  EXPECT_EQ(r.nonmanifold_edges, 0);
  EXPECT_EQ(r.inconsistent_edges, 0);
  EXPECT_EQ(r.degenerate_faces, 0);
  EXPECT_EQ(r.num_faces, 2 * P.rectum_n_around * P.rectum_n_along);
  for (int f = 0; f < w.F.rows(); ++f) {
    const Vec3 c = face_centroid(w, f);
    EXPECT_LT(face_normal(w, f).dot(c - Vec3(c.x(), 0, 0)), 0.0) << "face " << f;
  }
  // boundary only at the two ends: every vertex on a boundary edge is at x_begin or x_end
  std::map<std::pair<int, int>, int> count;
  for (int f = 0; f < w.F.rows(); ++f)
    for (int k = 0; k < 3; ++k) {
      const int a = w.F(f, k), b = w.F(f, (k + 1) % 3);
      ++count[{std::min(a, b), std::max(a, b)}];
    }
  for (const auto& [e, n] : count) {
    if (n != 1) continue;
    for (int v : {e.first, e.second}) {
      const double x = w.V(v, 0);
      EXPECT_TRUE(std::abs(x - P.rectum_x_begin) < 1e-12 || std::abs(x - P.rectum_x_end) < 1e-12)
          << "boundary vertex at x = " << x;
    }
  }
  // the lumen admits the 10 mm probe, with the wall's inner radius in 12–14 mm
  EXPECT_GE(min_axis_distance(w), 0.012 * std::cos(std::numbers::pi / P.rectum_n_around));
  EXPECT_LE(w.V.rightCols<2>().rowwise().norm().maxCoeff(), 0.014);
  EXPECT_GT(min_axis_distance(w), 0.010 + 0.002);
}

TEST(Phantom, OrgansDoNotIntersect) {
  const Phantom& ph = phantom();
  const std::pair<const char*, const TriangleMesh*> organs[] = {{"rectum", &ph.rectum},
                                                                {"prostate", &ph.prostate},
                                                                {"bladder", &ph.bladder},
                                                                {"pubic_bone", &ph.pubic_bone}};
  for (const auto& [na, a] : organs) {
    MeshSignedDistance sd;
    sd.build(a->V, a->F, na);
    for (const auto& [nb, b] : organs) {
      if (a == b) continue;
      double closest = 1e9;
      for (int v = 0; v < b->V.rows(); ++v) closest = std::min(closest, sd.signed_distance(b->V.row(v)));
      EXPECT_GT(closest, 0.001) << nb << " comes within " << closest << " m of " << na;
      std::cout << nb << " vertices to " << na << ": >= " << closest * 1e3 << " mm\n";
    }
  }
  // nothing inside the lumen either (the annular shell's "outside" includes the lumen)
  const double r_out = PhantomParams{}.rectum_inner_radius + PhantomParams{}.rectum_wall_thickness;
  for (const TriangleMesh* m : {&ph.prostate, &ph.bladder, &ph.pubic_bone})
    EXPECT_GT(min_axis_distance(*m), r_out + 0.001);
}

TEST(Phantom, ProstateGapToRectumIsDenonvilliers) {
  const Phantom& ph = phantom();
  const PhantomParams P;
  const double r_out = P.rectum_inner_radius + P.rectum_wall_thickness;
  const double gap = min_axis_distance(ph.prostate) - r_out;
  EXPECT_GE(gap, 0.004);
  EXPECT_LE(gap, 0.006);
  // the posterior surface is right above the rectum, within the rectum's x range
  const Eigen::Index lowest = [&] {
    Eigen::Index i;
    ph.prostate.V.col(2).minCoeff(&i);
    return i;
  }();
  EXPECT_GT(ph.prostate.V(lowest, 0), P.rectum_x_begin);
  EXPECT_LT(ph.prostate.V(lowest, 0), P.rectum_x_end);
  EXPECT_NEAR(ph.prostate.V(lowest, 2) - r_out, gap, 1e-9);
}

TEST(Phantom, SizesInDocumentedRanges) {
  const Phantom& ph = phantom();
  const double v_prostate = mesh_check(ph.prostate).signed_volume;
  EXPECT_GT(v_prostate, 20e-6);  // 20–30 cm³ (docs/phantom.md)
  EXPECT_LT(v_prostate, 30e-6);
  // the inscribed polyhedron of a 32 × 23 latitude-longitude grid loses ~1 %
  EXPECT_NEAR(v_prostate, ovoid_volume(ph.prostate_spec), 0.02 * v_prostate);
  const Vec3 ext = (ph.prostate.V.colwise().maxCoeff() - ph.prostate.V.colwise().minCoeff()).transpose();
  EXPECT_GE(ext.x(), 0.035);  // length 35–40 mm
  EXPECT_LE(ext.x(), 0.040);
  EXPECT_GE(ext.y(), 0.040);  // width 40–50 mm
  EXPECT_LE(ext.y(), 0.050);
  EXPECT_GE(ext.z(), 0.028);  // AP ~30 mm
  EXPECT_LE(ext.z(), 0.032);
  const double v_bladder = mesh_check(ph.bladder).signed_volume;
  EXPECT_GT(v_bladder, 100e-6);  // moderately filled: 100–150 mL
  EXPECT_LT(v_bladder, 150e-6);
  // bladder cranial and anterior of the prostate, pubic bone anterior of both
  EXPECT_GT(ph.bladder.V.col(0).mean(), ph.prostate.V.col(0).mean());
  EXPECT_GT(ph.bladder.V.col(2).mean(), ph.prostate.V.col(2).mean());
  EXPECT_GT(ph.pubic_bone.V.col(2).minCoeff(), ph.prostate.V.col(2).maxCoeff());
}

TEST(Phantom, TargetsInsideProstateNearItsSurface) {
  const Phantom& ph = phantom();
  ASSERT_EQ(ph.targets.size(), 4u);
  MeshSignedDistance sd;
  sd.build(ph.prostate.V, ph.prostate.F, "prostate");
  const double r_out = PhantomParams{}.rectum_inner_radius + PhantomParams{}.rectum_wall_thickness;
  double max_z = -1.0;
  for (const PhantomTarget& t : ph.targets) {
    EXPECT_EQ(t.radius, 0.005) << t.name;
    const double d = sd.signed_distance(t.p_PC);
    EXPECT_LT(d, 0.0) << t.name << " outside the prostate";
    EXPECT_GE(d, -0.010) << t.name << " deeper than 10 mm";
    EXPECT_GT(winding_number(ph.prostate.V, ph.prostate.F, t.p_PC), 0.5) << t.name;
    EXPECT_GT(t.p_PC.z(), r_out) << t.name;
    // elevation from the anal verge on the axis: shallow enough for a probe pivoting in the lumen
    const double elev = std::atan2(t.p_PC.z(), t.p_PC.x() - PhantomParams{}.rectum_x_begin);
    EXPECT_GT(elev, 0.0);
    EXPECT_LT(elev, 30.0 * std::numbers::pi / 180.0) << t.name;
    const double elev_20 = std::atan2(t.p_PC.z(), t.p_PC.x() + 0.02);
    const double yaw = std::atan2(t.p_PC.y(), t.p_PC.x() - PhantomParams{}.rectum_x_begin);
    std::cout << t.name << ": depth below the capsule " << -d * 1e3
              << " mm, elevation from the anal verge " << elev * 180 / std::numbers::pi
              << " deg (yaw " << yaw * 180 / std::numbers::pi << " deg), from x = -20 mm "
              << elev_20 * 180 / std::numbers::pi << " deg\n";
    max_z = std::max(max_z, t.p_PC.z());
  }
  // T4 the anterior one; the others posterior, spread over both lobes and base/apex
  EXPECT_EQ(ph.targets[3].name, "T4");
  EXPECT_EQ(ph.targets[3].p_PC.z(), max_z);
  EXPECT_GE(ph.targets[3].p_PC.z(), 0.045);
  EXPECT_LE(ph.targets[3].p_PC.z(), 0.050);
  bool left = false, right = false;
  for (int i = 0; i < 3; ++i) {
    EXPECT_LT(ph.targets[i].p_PC.z(), ph.prostate_spec.centre.z()) << ph.targets[i].name;
    left = left || ph.targets[i].p_PC.y() < 0;
    right = right || ph.targets[i].p_PC.y() > 0;
  }
  EXPECT_TRUE(left && right);
}

TEST(Phantom, TargetOutsideProstateRejected) {
  PhantomParams P;
  P.targets = {{"bad", Vec3(0.0, 0.0, 0.0), 0.005}};
  EXPECT_THROW(make_pelvic_phantom(P), InputError);
  P = {};
  P.prostate_rectum_gap = 0.0;
  EXPECT_THROW(make_pelvic_phantom(P), InputError);
}

TEST(Phantom, StlAndObjLoadTheSameModel) {
  const Phantom& ph = phantom();
  const fs::path d = tmp_dir("formats");
  write_phantom(ph, d / "stl", "stl");
  write_phantom(ph, d / "obj", "obj");
  const std::pair<const char*, const TriangleMesh*> meshes[] = {
      {"rectum", &ph.rectum},       {"rectum_wall", &ph.rectum_wall}, {"prostate", &ph.prostate},
      {"bladder", &ph.bladder},     {"pubic_bone", &ph.pubic_bone}};
  for (const auto& [name, m] : meshes) {
    const TriangleMesh a = read_triangle_mesh(d / "stl" / (std::string(name) + ".stl"));
    const TriangleMesh b = read_triangle_mesh(d / "obj" / (std::string(name) + ".obj"));
    EXPECT_TRUE(same_mesh_up_to_order(a, b, 1e-6)) << name;
    EXPECT_TRUE(same_mesh_up_to_order(a, *m, 1e-6)) << name;
    EXPECT_EQ(mesh_check(a).closed_manifold(), mesh_check(*m).closed_manifold()) << name;
  }
  const auto targets = read_phantom_targets(d / "stl" / "targets.json");
  ASSERT_EQ(targets.size(), ph.targets.size());
  for (size_t i = 0; i < targets.size(); ++i) {
    EXPECT_EQ(targets[i].name, ph.targets[i].name);
    EXPECT_EQ(targets[i].p_PC, ph.targets[i].p_PC);  // JSON doubles round-trip exactly
    EXPECT_EQ(targets[i].radius, ph.targets[i].radius);
  }
  fs::remove_all(d);
}

TEST(Phantom, ShippedMeshesAreTheGeneratedOnes) {
  const Phantom& ph = phantom();
  const fs::path dir = fs::path(HYPLAN_SOURCE_DIR) / "data" / "meshes";
  const std::pair<const char*, const TriangleMesh*> meshes[] = {
      {"rectum", &ph.rectum},       {"rectum_wall", &ph.rectum_wall}, {"prostate", &ph.prostate},
      {"bladder", &ph.bladder},     {"pubic_bone", &ph.pubic_bone}};
  for (const auto& [name, m] : meshes)
    EXPECT_TRUE(same_mesh_up_to_order(read_triangle_mesh(dir / (std::string(name) + ".stl")), *m,
                                      1e-6))
        << name << ".stl differs from make_pelvic_phantom(): rerun `hyplan phantom --out "
                   "data/meshes`";
  const auto targets = read_phantom_targets(dir / "targets.json");
  ASSERT_EQ(targets.size(), ph.targets.size());
  for (size_t i = 0; i < targets.size(); ++i) EXPECT_EQ(targets[i].p_PC, ph.targets[i].p_PC);
}

TEST(Phantom, ReadTargetsErrors) {
  const fs::path d = tmp_dir("targets");
  EXPECT_THROW(read_phantom_targets(d / "missing.json"), InputError);
  const auto write = [&](const std::string& text) {
    std::ofstream(d / "t.json") << text;
    return d / "t.json";
  };
  EXPECT_THROW(read_phantom_targets(write("{")), InputError);
  EXPECT_THROW(read_phantom_targets(write(R"({"format": 2, "frame": "P", "units": "m", "targets": []})")),
               InputError);
  try {
    read_phantom_targets(write(
        R"({"format": 1, "frame": "P", "units": "m", "targets": [{"name": "a", "center": [0, 0], "radius": 0.005}]})"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("targets[0]"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

TEST(PhantomCli, WritesAllFiles) {
  const fs::path d = tmp_dir("cli");
  for (const std::string fmt : {"stl", "obj", "ply"}) {
    const fs::path out = d / fmt;
    const RunResult r = run_cli("phantom --out " + out.string() + " --format " + fmt);
    ASSERT_EQ(r.exit_code, 0) << r.out;
    for (const char* name : {"rectum", "rectum_wall", "prostate", "bladder", "pubic_bone"})
      EXPECT_TRUE(fs::is_regular_file(out / (std::string(name) + "." + fmt))) << name << "." << fmt;
    EXPECT_TRUE(fs::is_regular_file(out / "targets.json"));
    EXPECT_TRUE(same_mesh_up_to_order(read_triangle_mesh(out / ("prostate." + fmt)),
                                      phantom().prostate, 1e-6))
        << fmt;
  }
  fs::remove_all(d);
}

TEST(PhantomCli, BadOutExitsTwo) {
  const fs::path d = tmp_dir("cli_bad");
  std::ofstream(d / "file") << "x";
  const RunResult r = run_cli("phantom --out " + (d / "file" / "sub").string());
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_NE(r.out.find("cannot create the output directory"), std::string::npos) << r.out;
  EXPECT_EQ(run_cli("phantom --out " + d.string() + " --format xyz").exit_code, 2);
  EXPECT_EQ(run_cli("phantom").exit_code, 2);
  fs::remove_all(d);
}

}  // namespace
}  // namespace hyplan
