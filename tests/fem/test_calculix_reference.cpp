// hyplan's hexahedron against CalculiX 2.20 C3D8 (full integration, the same element):
// reference solutions in tests/data/reference/fem (see tests/data/reference/README.md), and a
// deck written here for a mesh generated here, solved by ccx at test time.
#include <gtest/gtest.h>

#include <cstdlib>
#include <filesystem>
#include <unistd.h>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/static_solve.hpp"
#include "hyplan/io/calculix.hpp"
#include "hyplan/io/fem_case.hpp"
#include "test_fem_util.hpp"

using namespace hyplan;
using namespace hyplan::test;

namespace {
double max_abs(const MatX3& A) { return A.cwiseAbs().maxCoeff(); }
}  // namespace

TEST(CalculixReference, LinearCantileverMatchesTo1e6) {
  const std::string path = data_path("reference/fem/cantilever_linear.json");
  const StaticProblem p = read_fem_case(path);
  ASSERT_FALSE(p.nlgeom);
  const StaticResult r = solve_static(p);
  ASSERT_TRUE(r.status.ok()) << r.status.cause;
  const MatX3 ccx = rows_to_matrix(load_json(path)["displacements_ccx"]);
  const MatX3 np = rows_to_matrix(load_json(path)["displacements_numpy_hex8"]);
  const double rel = max_abs(r.displacements - ccx) / max_abs(ccx);
  RecordProperty("rel_error_vs_ccx", std::to_string(rel));
  EXPECT_LE(rel, 1e-6);
  // against the double-precision numpy hex8 of the reference tools: 1e-8 of max|u|
  EXPECT_LE(max_abs(r.displacements - np) / max_abs(np), 1e-8);
  // tip centre uz = -3.502821e-3 m (CalculiX, reference README)
  EXPECT_NEAR(r.displacements(104, 2), -3.502821e-3, 1e-9);
}

TEST(CalculixReference, CubeCompressionReproducesExactField) {
  const std::string path = data_path("reference/fem/cube_compression.json");
  const StaticProblem p = read_fem_case(path);
  const StaticResult r = solve_static(p);
  ASSERT_TRUE(r.status.ok()) << r.status.cause;
  const MatX3 ccx = rows_to_matrix(load_json(path)["displacements_ccx"]);
  EXPECT_LE(max_abs(r.displacements - ccx), 1e-6 * max_abs(ccx));
  // exact field uz = -0.1 z, ux = uy = 0 (patch test); total reaction 0.2 N
  for (int i = 0; i < p.mesh.num_nodes(); ++i) {
    EXPECT_NEAR(r.displacements(i, 2), -0.1 * p.mesh.nodes(i, 2), 1e-15);
    EXPECT_NEAR(r.displacements(i, 0), 0.0, 1e-15);
    EXPECT_NEAR(r.displacements(i, 1), 0.0, 1e-15);
  }
  double top = 0;
  for (const DofValue& d : p.dirichlet)
    if (d.dof == 2 && d.value != 0) top += r.reactions(3 * d.node + 2);
  EXPECT_NEAR(top, -0.2, 1e-12);
}

TEST(CalculixReference, NlgeomCantileverCorotationalWithinHalfPercentAtTip) {
  const std::string path = data_path("reference/fem/cantilever_nlgeom.json");
  const StaticProblem p = read_fem_case(path);
  ASSERT_TRUE(p.nlgeom);
  const auto ref = load_json(path);
  const MatX3 ccx = rows_to_matrix(ref["displacements_ccx"]);
  const int tip = ref["results_summary"]["tip_center_node"].get<int>();
  for (RotationMethod m : {RotationMethod::polar, RotationMethod::large}) {
    StaticOptions o;
    o.rotation = m;
    const StaticResult r = solve_static(p, o);
    ASSERT_TRUE(r.status.ok()) << r.status.cause;
    const double tip_err = (r.displacements.row(tip) - ccx.row(tip)).norm() / ccx.row(tip).norm();
    const double field_err = max_abs(r.displacements - ccx) / max_abs(ccx);
    std::printf("  %s: tip uz %.7e (ccx %.7e), tip rel err %.2e, field %.2e of max|u|, %d solves\n",
                to_string(m), r.displacements(tip, 2), ccx(tip, 2), tip_err, field_err,
                r.iterations);
    EXPECT_LE(tip_err, 5e-3);
    EXPECT_LE(field_err, 5e-3);
    if (m == RotationMethod::polar) {
      // the reference tools' own co-rotational (polar at the centre, f = R K (Rᵀx − X)) is the
      // same model: agreement to solver tolerance, not model form
      const MatX3 corot = rows_to_matrix(ref["displacements_numpy_corotational"]);
      EXPECT_LE(max_abs(r.displacements - corot) / max_abs(corot), 1e-6);
    }
  }
}

TEST(CalculixReference, GeneratedMeshSolvedByCcxAtTestTime) {
  const std::string ccx = HYPLAN_CCX;
  if (ccx.empty()) GTEST_FAIL() << "ccx not found at configure time (scripts/setup.sh installs calculix-ccx)";
  // a mesh none of the fixtures has: a skewed, tapered block, two load components, ν = 0.38
  StaticProblem p;
  p.mesh = make_box_mesh(Vec3(0, 0, 0), Vec3(0.05, 0.012, 0.008), 10, 3, 2);
  for (int i = 0; i < p.mesh.num_nodes(); ++i) {
    const Vec3 X = p.mesh.nodes.row(i);
    const double taper = 1.0 - 4.0 * X.x();  // 1 at the root, 0.8 at the tip
    p.mesh.nodes.row(i) = Vec3(X.x() + 0.15 * X.z(), taper * X.y() + 0.1 * X.x(), taper * X.z());
  }
  p.material = Material{2.5e6, 0.38, 0.0};
  for (int n : p.mesh.node_set("x_min"))
    for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, 0.0});
  for (int n : p.mesh.node_set("x_max")) {
    p.loads.push_back({n, 2, -2e-3});
    p.loads.push_back({n, 1, 7e-4});
  }
  for (bool nlgeom : {false, true}) {
    p.nlgeom = nlgeom;
    if (nlgeom)  // 6x the load: tip deflection ~ 9 % of the length, rotation ~ 0.15 rad
      for (DofValue& l : p.loads) l.value *= 6.0;
    const auto dir = std::filesystem::temp_directory_path() /
                     ("hyplan_ccx_" + std::to_string(::getpid()) + (nlgeom ? "_nl" : "_lin"));
    std::filesystem::create_directories(dir);
    write_calculix_deck((dir / "job.inp").string(), p, 20);
    const std::string cmd = "cd '" + dir.string() + "' && '" + ccx + "' job > ccx.log 2>&1";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << "ccx failed, see " << dir;
    const MatX3 u_ccx = read_calculix_displacements((dir / "job.dat").string(), p.mesh.num_nodes());
    const StaticResult r = solve_static(p);
    ASSERT_TRUE(r.status.ok()) << r.status.cause;
    const double rel = max_abs(r.displacements - u_ccx) / max_abs(u_ccx);
    Vec3 tip = Vec3::Zero(), tip_ccx = Vec3::Zero();
    for (int n : p.mesh.node_set("x_max")) {
      tip += r.displacements.row(n).transpose();
      tip_ccx += u_ccx.row(n).transpose();
    }
    const double tip_rel = (tip - tip_ccx).norm() / tip_ccx.norm();
    std::printf("  generated mesh, %s: max|u| %.4e m, field diff %.3e of max|u|, tip %.3e\n",
                nlgeom ? "nlgeom (co-rotational vs SVK)" : "linear", max_abs(u_ccx), rel, tip_rel);
    // ccx prints 7 significant digits: 2e-6 covers its rounding for the linear solve; the
    // co-rotational model differs from CalculiX's St.Venant-Kirchhoff by model form: 0.5 % at
    // the tip, 1 % of max|u| anywhere
    EXPECT_LE(rel, nlgeom ? 1e-2 : 2e-6);
    EXPECT_LE(tip_rel, nlgeom ? 5e-3 : 2e-6);
    std::filesystem::remove_all(dir);
  }
}

TEST(FemCaseReader, ErrorsNameTheField) {
  auto expect_error = [](const std::string& text, const std::string& needle) {
    try {
      parse_fem_case(text, "case.json");
      ADD_FAILURE() << "no error for " << text;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  const std::string nodes =
      R"("nodes": [[0,0,0],[1,0,0],[1,1,0],[0,1,0],[0,0,1],[1,0,1],[1,1,1],[0,1,1]])";
  const std::string hex = R"("hexes": [[0,1,2,3,4,5,6,7]])";
  const std::string mat = R"("material": {"young_modulus": 1e3, "poisson_ratio": 0.3})";
  const std::string dir = R"("dirichlet": [{"node":0,"dof":0,"value":0}])";
  expect_error("{", "not valid JSON");
  expect_error("{" + hex + "," + mat + "," + dir + "}", "nodes: missing field");
  expect_error("{" + nodes + "," + hex + "," +
                   R"("material": {"young_modulus": -1, "poisson_ratio": 0.3})" + "," + dir + "}",
               "young_modulus");
  expect_error("{" + nodes + "," + hex + "," +
                   R"("material": {"young_modulus": 1, "poisson_ratio": 0.5})" + "," + dir + "}",
               "poisson_ratio");
  expect_error("{" + nodes + "," + R"("hexes": [[0,1,2,3,4,5,6,9]])" + "," + mat + "," + dir + "}",
               "hexahedron 0 node 7 is 9");
  expect_error("{" + nodes + "," + R"("hexes": [[4,5,6,7,0,1,2,3]])" + "," + mat + "," + dir + "}",
               "inverted");
  expect_error("{" + nodes + "," + hex + "," + mat + "," +
                   R"("dirichlet": [{"node":0,"dof":3,"value":0}])" + "}",
               "dirichlet[0].dof");
  expect_error("{" + nodes + "," + hex + "," + mat + "," + R"("dirichlet": [])" + "}",
               "at least one");
  expect_error("{" + nodes + "," + hex + "," + mat + "," + dir + R"(, "loads": [{"node":0}])" + "}",
               "loads[0].dof: missing field");
  expect_error(R"({"format": "other", )" + nodes + "," + hex + "," + mat + "," + dir + "}",
               "format");
}
