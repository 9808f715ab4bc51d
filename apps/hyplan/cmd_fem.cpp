// `hyplan verify fem` and `hyplan fem-demo`.
#include <Eigen/SVD>
#include <cmath>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/fem/static_solve.hpp"
#include "hyplan/io/fem_case.hpp"

namespace hyplan::cli {

namespace {
struct VerifyFemArgs {
  std::string path;
  std::string rotation = "polar";
  int load_steps = 20;
};

// Best-fit rotation (Kabsch) taking the rest points P to the current points Q.
Mat3 fit_rotation(const MatX3& P, const MatX3& Q) {
  const Eigen::RowVector3d cp = P.colwise().mean(), cq = Q.colwise().mean();
  const Mat3 H = (P.rowwise() - cp).transpose() * (Q.rowwise() - cq);
  Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixV() * svd.matrixU().transpose()).determinant() < 0 ? -1 : 1;
  return svd.matrixV() * D * svd.matrixU().transpose();
}
}  // namespace

void add_verify_fem(CLI::App& verify) {
  auto args = std::make_shared<VerifyFemArgs>();
  CLI::App* c = verify.add_subcommand(
      "fem",
      "Solve a static FEM case (format hyplan-fem-case-1, or a reference file with a \"case\" "
      "object) with hyplan's 8-node hexahedron; prints {\"displacements\": #N×3 [m], ...} as JSON. "
      "nlgeom: false -> linear small-displacement solve; true -> co-rotational Newton.");
  c->add_option("CASE", args->path, "case JSON file")->required()->check(CLI::ExistingFile);
  c->add_option("--rotation", args->rotation, "element rotation for nlgeom cases")
      ->check(CLI::IsMember({"polar", "large"}))
      ->capture_default_str();
  c->add_option("--load-steps", args->load_steps, "load increments for nlgeom cases")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  c->callback([args] {
    const StaticProblem p = read_fem_case(args->path);
    StaticOptions o;
    o.rotation = args->rotation == "large" ? RotationMethod::large : RotationMethod::polar;
    o.load_steps = args->load_steps;
    const StaticResult r = solve_static(p, o);
    nlohmann::json out;
    out["case"] = args->path;
    out["model"] = p.nlgeom ? std::string("corotational-") + to_string(o.rotation) : "linear";
    out["status"] = to_string(r.status.status);
    if (!r.status.ok()) out["cause"] = r.status.cause;
    out["iterations"] = r.iterations;
    out["residual_N"] = r.residual;
    out["displacements"] = matrix_rows(r.displacements);
    print_json(out);
    exit_code = r.status.ok() ? kExitOk : kExitFailed;
  });
}

void add_fem_demo(CLI::App& app) {
  auto young = std::make_shared<std::vector<double>>(std::vector<double>{18e6, 0.8e6, 0.08e6});
  auto probe_mass = std::make_shared<double>(0.15);
  CLI::App* c = app.add_subcommand(
      "fem-demo",
      "The paper's soft silicone cylinder (radius 30 mm, length 60 mm, 11 layers x 16 nodes) held "
      "horizontally at its first layer, sagging under gravity and the probe's weight spread over "
      "its last layer; co-rotational static solve for each Young's modulus. Prints JSON.");
  c->add_option("--young", *young, "Young's moduli [Pa]")->capture_default_str();
  c->add_option("--probe-mass", *probe_mass, "probe mass [kg] hung on the last layer")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  c->callback([young, probe_mass] {
    nlohmann::json runs = nlohmann::json::array();
    bool ok = true;
    for (double E : *young) {
      StaticProblem p;
      p.mesh = make_cylinder_mesh();
      // axis along +x (horizontal), gravity along -z
      for (int i = 0; i < p.mesh.num_nodes(); ++i) {
        const Vec3 X = p.mesh.nodes.row(i);
        p.mesh.nodes.row(i) = Vec3(X.z(), X.y(), -X.x());
      }
      p.material = Material{E, 0.45, 1100.0};
      p.nlgeom = true;
      p.gravity = Vec3(0, 0, -9.81);
      for (int n : p.mesh.node_set("first_layer"))
        for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, 0.0});
      const auto& last = p.mesh.node_set("last_layer");
      for (int n : last)
        p.loads.push_back({n, 2, -*probe_mass * 9.81 / static_cast<double>(last.size())});
      const StaticResult r = solve_static(p);
      MatX3 P(last.size(), 3), Q(last.size(), 3);
      for (size_t k = 0; k < last.size(); ++k) {
        P.row(k) = p.mesh.nodes.row(last[k]);
        Q.row(k) = P.row(k) + r.displacements.row(last[k]);
      }
      const double sag = (Q.colwise().mean() - P.colwise().mean())(2);
      nlohmann::json run;
      run["young_modulus_Pa"] = E;
      run["status"] = to_string(r.status.status);
      run["newton_iterations"] = r.iterations;
      run["end_sag_m"] = sag;
      run["end_rotation_rad"] = so3_log(fit_rotation(P, Q)).norm();
      run["max_displacement_m"] = r.displacements.rowwise().norm().maxCoeff();
      runs.push_back(run);
      ok = ok && r.status.ok();
    }
    print_json({{"cylinder", {{"radius_m", 0.03}, {"length_m", 0.06}, {"nodes", 176}}},
                {"probe_mass_kg", *probe_mass}, {"runs", runs}});
    exit_code = ok ? kExitOk : kExitFailed;
  });
}

}  // namespace hyplan::cli
