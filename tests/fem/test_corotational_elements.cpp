// CorotationalElements (f = Σ R M̃ vec(I − Rᵀ) − K⁺ d) against the direct co-rotational formula
// f_e = −R K_e (Rᵀx − X) of corotational_hex (itself checked against finite differences of the
// energy and CalculiX elsewhere): on a body's own distorted hexahedra and on organ elements
// embedded in a coarse grid through trilinear weights, both rotation methods, portable and AVX2
// block kernels, at large rotations with strain; rest and rigid motions; its input checks.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/corotational_elements.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/mapping/barycentric_mapping.hpp"

using namespace hyplan;

namespace {
Mat3 ce_random_rotation(std::mt19937& g) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Quat(n(g), n(g), n(g), n(g)).normalized().toRotationMatrix();
}

// a 3×2×2 box with every node moved by up to 15 % of the spacing: no two elements alike
FemModel ce_distorted_body(RotationMethod method, std::mt19937& g) {
  HexMesh mesh = make_box_mesh(Vec3(0.1, -0.2, 0.3), Vec3(0.16, -0.16, 0.34), 3, 2, 2);
  std::uniform_real_distribution<double> u(-0.003, 0.003);
  for (Eigen::Index i = 0; i < mesh.nodes.rows(); ++i)
    for (int c = 0; c < 3; ++c) mesh.nodes(i, c) += u(g);
  FemOptions opt;
  opt.rotation = method;
  return build_fem_model(mesh, Material{2e4, 0.3, 1000.0}, opt, "body");
}

// the full pattern of the body's hexes (both triangles)
SpMat ce_body_pattern(const FemModel& m) {
  std::vector<Triplet> t;
  for (int e = 0; e < m.mesh.num_hexes(); ++e)
    for (int a = 0; a < 8; ++a)
      for (int b = 0; b < 8; ++b)
        for (int c = 0; c < 3; ++c)
          for (int d = 0; d < 3; ++d) t.emplace_back(3 * m.mesh.hexes(e, a) + c, 3 * m.mesh.hexes(e, b) + d, 0.0);
  SpMat P(m.num_dofs(), m.num_dofs());
  P.setFromTriplets(t.begin(), t.end());
  P.makeCompressed();
  return P;
}

// a deformed state: a large rigid rotation and translation on top of a random ~5 % strain field
MatX3 ce_deformed(const MatX3& X, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Mat3 S = Mat3::Identity();
  for (int k = 0; k < 9; ++k) S.data()[k] += 0.05 * u(g);
  const Mat3 Q = ce_random_rotation(g);
  const Vec3 t(0.2 * u(g), 0.2 * u(g), 0.2 * u(g));
  MatX3 x(X.rows(), 3);
  for (Eigen::Index i = 0; i < X.rows(); ++i) {
    Vec3 p = S * X.row(i).transpose();
    for (int c = 0; c < 3; ++c) p(c) += 1e-3 * u(g);
    x.row(i) = (Q * p + t).transpose();
  }
  return x;
}

struct CeResult {
  VecX f;
  MatX K;
  std::vector<Mat3> R;
};

CeResult evaluate_elements(const CorotationalElements& ce, const SpMat& pattern, const VecX& d) {
  CeResult r;
  std::vector<double> acc;
  ce.clear(acc);
  r.f = VecX::Zero(d.size());
  r.R.resize(static_cast<size_t>(ce.elements()));
  ce.evaluate(d.data(), acc.data(), r.f.data(), r.R.data());
  SpMat K = pattern;
  ce.write(acc.data(), K.valuePtr());
  r.f -= K * d;
  r.K = MatX(K);
  return r;
}

double ce_rel(const MatX& a, const MatX& b) { return (a - b).norm() / std::max(b.norm(), 1e-300); }
}  // namespace

class CorotationalElementsKernel : public ::testing::TestWithParam<bool> {};

TEST_P(CorotationalElementsKernel, BodyHexesMatchTheDirectFormula) {
  std::mt19937 g(7);
  for (RotationMethod method : {RotationMethod::polar, RotationMethod::large}) {
    const FemModel m = ce_distorted_body(method, g);
    const SpMat P = ce_body_pattern(m);
    CorotationalElements ce(P);
    ce.use_simd(GetParam());
    ASSERT_EQ(ce.add_hexes(m), 0);
    ASSERT_EQ(ce.elements(), m.mesh.num_hexes());
    const HexAssembler assembler(m.mesh.hexes, all_dofs(m.num_nodes()), m.num_dofs());
    const VecX X = flatten_rows3(m.mesh.nodes);
    for (int trial = 0; trial < 4; ++trial) {
      const MatX3 x = ce_deformed(m.mesh.nodes, g);
      FemForces direct;
      compute_elastic_forces(m, x, direct);
      SpMat Kd = assembler.pattern();
      assemble_stiffness_mass(m, direct.R, assembler, 1.0, 0.0, Kd);
      const CeResult r = evaluate_elements(ce, P, flatten_rows3(x) - X);
      for (int e = 0; e < m.mesh.num_hexes(); ++e)
        EXPECT_LT((r.R[e] - direct.R[e]).norm(), 1e-12) << to_string(method) << " element " << e;
      // forces of order |K| · 5 % strain; agreement to rounding of |K| |x|
      EXPECT_LT(ce_rel(r.f, direct.f), 1e-11) << to_string(method) << " trial " << trial;
      EXPECT_LT(ce_rel(r.K, MatX(Kd)), 1e-13) << to_string(method);
      EXPECT_EQ((r.K - r.K.transpose()).norm(), 0.0);
    }
  }
}

TEST_P(CorotationalElementsKernel, RestIsExactlyZeroAndRigidMotionsGiveNoForce) {
  std::mt19937 g(11);
  for (RotationMethod method : {RotationMethod::polar, RotationMethod::large}) {
    const FemModel m = ce_distorted_body(method, g);
    const SpMat P = ce_body_pattern(m);
    CorotationalElements ce(P);
    ce.use_simd(GetParam());
    ce.add_hexes(m);
    const HexAssembler assembler(m.mesh.hexes, all_dofs(m.num_nodes()), m.num_dofs());
    const CeResult rest = evaluate_elements(ce, P, VecX::Zero(m.num_dofs()));
    EXPECT_EQ(rest.f.lpNorm<Eigen::Infinity>(), 0.0) << to_string(method);  // R = I exactly, d = 0
    EXPECT_LT(ce_rel(rest.K, MatX(rest_stiffness(m, assembler))), 1e-15) << to_string(method);
    const Mat3 Q = ce_random_rotation(g);
    const Vec3 t(0.3, -0.1, 0.2);
    MatX3 x = m.mesh.nodes;
    for (Eigen::Index i = 0; i < x.rows(); ++i) x.row(i) = (Q * m.mesh.nodes.row(i).transpose() + t).transpose();
    const CeResult rigid = evaluate_elements(ce, P, flatten_rows3(x) - flatten_rows3(m.mesh.nodes));
    // |K| ~ E h = 2e4 · 0.02 = 400 N/m, |x| ~ 0.5 m: rounding of a few 1e-13 N
    EXPECT_LT(rigid.f.lpNorm<Eigen::Infinity>(), 1e-10) << to_string(method);
  }
}

TEST_P(CorotationalElementsKernel, EmbeddedElementsMatchTheProjectedDirectFormula) {
  std::mt19937 g(3);
  // a coarse 4×3×3-node grid; an organ of 2×2×2 distorted hexahedra inside it, cutting its cells
  mapping::RegularGrid grid;
  grid.origin = Vec3(0.0, 0.0, 0.0);
  grid.spacing = Vec3(0.02, 0.025, 0.02);
  grid.nx = 4, grid.ny = 3, grid.nz = 3;
  HexMesh organ = make_box_mesh(Vec3(0.013, 0.011, 0.007), Vec3(0.047, 0.039, 0.031), 2, 2, 2);
  std::uniform_real_distribution<double> u(-0.002, 0.002);
  for (Eigen::Index i = 0; i < organ.nodes.rows(); ++i)
    for (int c = 0; c < 3; ++c) organ.nodes(i, c) += u(g);
  for (RotationMethod method : {RotationMethod::polar, RotationMethod::large}) {
    FemOptions opt;
    opt.rotation = method;
    const FemModel fm = build_fem_model(organ, Material{1e3, 0.4, 1000.0}, opt, "organ");
    const mapping::BarycentricMapping map(grid, organ.nodes);
    const Eigen::SparseMatrix<double, Eigen::RowMajor, int> Wrow = map.weights();
    const int G = grid.num_nodes();
    // each element's grid nodes (all of the grid: zero weights are allowed) and weights
    std::vector<int> all(G);
    for (int i = 0; i < G; ++i) all[i] = i;
    SpMat P = MatX::Ones(3 * G, 3 * G).sparseView();
    P.makeCompressed();
    CorotationalElements ce(P);
    ce.use_simd(GetParam());
    for (int e = 0; e < fm.mesh.num_hexes(); ++e) {
      MatX W = MatX::Zero(8, G);
      for (int a = 0; a < 8; ++a)
        for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Wrow, fm.mesh.hexes(e, a)); it; ++it)
          W(a, it.col()) += it.value();
      EXPECT_EQ(ce.add_embedded(fm, e, W, all), e);
    }
    const MatX B = MatX(map.jacobian());
    const VecX p_rest = flatten_rows3(grid.node_positions());
    for (int trial = 0; trial < 3; ++trial) {
      const MatX3 p = ce_deformed(grid.node_positions(), g);
      const VecX pv = flatten_rows3(p);
      // direct: organ node positions x = B p, element forces and tangents, projected by B
      const VecX xv = B * pv;
      const MatX3 x = as_rows3(xv);
      FemForces direct;
      compute_elastic_forces(fm, x, direct);
      const HexAssembler va(fm.mesh.hexes, all_dofs(fm.num_nodes()), fm.num_dofs());
      SpMat Kv = va.pattern();
      assemble_stiffness_mass(fm, direct.R, va, 1.0, 0.0, Kv);
      const VecX f_direct = B.transpose() * direct.f;
      const MatX K_direct = B.transpose() * MatX(Kv) * B;
      const CeResult r = evaluate_elements(ce, P, pv - p_rest);
      for (int e = 0; e < fm.mesh.num_hexes(); ++e)
        EXPECT_LT((r.R[e] - direct.R[e]).norm(), 1e-11) << to_string(method) << " element " << e;
      EXPECT_LT(ce_rel(r.f, f_direct), 1e-10) << to_string(method) << " trial " << trial;
      EXPECT_LT(ce_rel(r.K, K_direct), 1e-12) << to_string(method);
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Kernels, CorotationalElementsKernel, ::testing::Values(false, true),
                         [](const auto& info) { return info.param ? "Simd" : "Portable"; });

TEST(CorotationalElements, BadInputsAreClearErrorsAndChangeNothing) {
  std::mt19937 g(5);
  const FemModel m = ce_distorted_body(RotationMethod::polar, g);
  const SpMat P = ce_body_pattern(m);
  CorotationalElements ce(P);
  ce.add_hexes(m);
  const int before = ce.elements();
  const std::vector<int> nodes{0, 1, 4, 5};
  EXPECT_THROW(ce.add_embedded(m, -1, MatX::Zero(8, 4), nodes), InputError);
  EXPECT_THROW(ce.add_embedded(m, m.mesh.num_hexes(), MatX::Zero(8, 4), nodes), InputError);
  EXPECT_THROW(ce.add_embedded(m, 0, MatX::Zero(7, 4), nodes), InputError);
  EXPECT_THROW(ce.add_embedded(m, 0, MatX::Zero(8, 3), nodes), InputError);
  MatX nan = MatX::Constant(8, 4, 0.25);
  nan(2, 1) = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(ce.add_embedded(m, 0, nan, nodes), InputError);
  EXPECT_THROW(ce.add_embedded(m, 0, MatX::Constant(8, 2, 0.5), std::vector<int>{0, 0}), InputError);
  EXPECT_THROW(ce.add_embedded(m, 0, MatX::Constant(8, 1, 1.0), std::vector<int>{m.num_nodes()}), InputError);
  // nodes 0 and the far corner share no element: their block is not in the pattern
  EXPECT_THROW(ce.add_embedded(m, 0, MatX::Constant(8, 2, 0.5), std::vector<int>{0, m.num_nodes() - 1}),
               InputError);
  EXPECT_EQ(ce.elements(), before);
  // still whole: the rest state gives zero force and the rest stiffness
  const HexAssembler assembler(m.mesh.hexes, all_dofs(m.num_nodes()), m.num_dofs());
  const CeResult rest = evaluate_elements(ce, P, VecX::Zero(m.num_dofs()));
  EXPECT_EQ(rest.f.lpNorm<Eigen::Infinity>(), 0.0);
  EXPECT_LT(ce_rel(rest.K, MatX(rest_stiffness(m, assembler))), 1e-15);
}
