#include "hyplan/fem/fem_model.hpp"

#include <cmath>
#include <map>

#include "hyplan/core/check.hpp"

namespace hyplan {

namespace {
// Key of an element's rest shape up to translation: node offsets from node 0 rounded to
// 1e-12 of the element's size. Elements with equal keys share K_e, M_e and E₀⁻¹.
std::vector<long long> shape_key(const Matrix83d& X) {
  const double size = (X.colwise().maxCoeff() - X.colwise().minCoeff()).maxCoeff();
  const double q = size * 1e-12;
  std::vector<long long> key;
  key.reserve(21);
  for (int a = 1; a < 8; ++a)
    for (int c = 0; c < 3; ++c) key.push_back(std::llround((X(a, c) - X(0, c)) / q));
  return key;
}
}  // namespace

FemModel build_fem_model(const HexMesh& mesh, const Material& material, const FemOptions& options,
                         const std::string& what) {
  validate_hex_mesh(mesh, what + ".mesh");
  validate_material(material, what + ".material");
  validate_damping(options.damping, what + ".damping");
  FemModel m;
  m.mesh = mesh;
  m.material = material;
  m.options = options;
  const int H = mesh.num_hexes();
  m.rest_index.resize(H);
  m.X.resize(H);
  std::map<std::vector<long long>, int> unique;
  for (int e = 0; e < H; ++e) {
    m.X[e] = mesh.element_nodes(e);
    auto key = shape_key(m.X[e]);
    auto it = unique.find(key);
    if (it == unique.end()) {
      it = unique.emplace(std::move(key), static_cast<int>(m.rest.size())).first;
      m.rest.push_back(hex_rest_data(m.X[e], material));
    }
    m.rest_index[e] = it->second;
    m.total_mass += material.density * m.rest[it->second].volume;
  }
  return m;
}

Matrix83d gather(const FemModel& m, int e, const MatX3& x) {
  Matrix83d xe;
  for (int a = 0; a < 8; ++a) xe.row(a) = x.row(m.mesh.hexes(e, a));
  return xe;
}

void compute_elastic_forces(const FemModel& m, const MatX3& x, FemForces& out) {
  const int H = m.mesh.num_hexes();
  out.f.setZero(m.num_dofs());
  out.R.resize(H);
  for (int e = 0; e < H; ++e) {
    const Matrix83d xe = gather(m, e, x);
    const HexRestData& r = m.element_rest(e);
    out.R[e] = hex_rotation(r, xe, m.options.rotation);
    const Vector24d fe = corotational_force(r, m.X[e], xe, out.R[e]);
    for (int a = 0; a < 8; ++a) out.f.segment<3>(3 * m.mesh.hexes(e, a)) += fe.segment<3>(3 * a);
  }
}

double elastic_energy(const FemModel& m, const MatX3& x) {
  double E = 0;
  for (int e = 0; e < m.mesh.num_hexes(); ++e) {
    const Matrix83d xe = gather(m, e, x);
    const HexRestData& r = m.element_rest(e);
    E += corotational_energy(r, m.X[e], xe, hex_rotation(r, xe, m.options.rotation));
  }
  return E;
}

namespace {
Matrix24d element_mass(const FemModel& m, int e) {
  const Matrix8d& Ms = m.element_rest(e).M;
  Matrix24d Me = Matrix24d::Zero();
  if (m.options.lumped_mass) {
    for (int a = 0; a < 8; ++a)
      for (int c = 0; c < 3; ++c) Me(3 * a + c, 3 * a + c) = Ms.row(a).sum();
  } else {
    for (int a = 0; a < 8; ++a)
      for (int b = 0; b < 8; ++b)
        for (int c = 0; c < 3; ++c) Me(3 * a + c, 3 * b + c) = Ms(a, b);
  }
  return Me;
}
}  // namespace

void assemble_stiffness_mass(const FemModel& m, const std::vector<Mat3>& R,
                             const HexAssembler& assembler, double sK, double sM, SpMat& A) {
  for (int e = 0; e < m.mesh.num_hexes(); ++e) {
    if (sK != 0) assembler.add(A, e, corotational_stiffness(m.element_rest(e), R[e]), sK);
    if (sM != 0) assembler.add(A, e, element_mass(m, e), sM);
  }
}

SpMat rest_stiffness(const FemModel& m, const HexAssembler& assembler) {
  SpMat K = assembler.pattern();
  for (int e = 0; e < m.mesh.num_hexes(); ++e) assembler.add(K, e, m.element_rest(e).K);
  return K;
}

SpMat mass_matrix(const FemModel& m, const HexAssembler& assembler) {
  SpMat M = assembler.pattern();
  for (int e = 0; e < m.mesh.num_hexes(); ++e) assembler.add(M, e, element_mass(m, e));
  return M;
}

VecX gravity_forces(const FemModel& m, const Vec3& g) {
  // M·g with M consistent or lumped: both give node a the load g·Σ_b M_ab
  VecX f = VecX::Zero(m.num_dofs());
  for (int e = 0; e < m.mesh.num_hexes(); ++e) {
    const Matrix8d& Ms = m.element_rest(e).M;
    for (int a = 0; a < 8; ++a) f.segment<3>(3 * m.mesh.hexes(e, a)) += Ms.row(a).sum() * g;
  }
  return f;
}

double kinetic_energy(const FemModel& m, const VecX& v) {
  double T = 0;
  for (int e = 0; e < m.mesh.num_hexes(); ++e) {
    Vector24d ve;
    for (int a = 0; a < 8; ++a) ve.segment<3>(3 * a) = v.segment<3>(3 * m.mesh.hexes(e, a));
    T += 0.5 * ve.dot(element_mass(m, e) * ve);
  }
  return T;
}

}  // namespace hyplan
