#include "hyplan/model/tissue.hpp"

#include <algorithm>
#include <cmath>

#include "hyplan/core/check.hpp"

namespace hyplan {

namespace {
VecX flat(const MatX3& x) {
  VecX v(3 * x.rows());
  for (Eigen::Index i = 0; i < x.rows(); ++i) v.segment<3>(3 * i) = x.row(i).transpose();
  return v;
}
MatX3 rows(const VecX& v) {
  MatX3 x(v.size() / 3, 3);
  for (Eigen::Index i = 0; i < x.rows(); ++i) x.row(i) = v.segment<3>(3 * i).transpose();
  return x;
}
}  // namespace

Tissue::Tissue(TissueParams params) : params_(std::move(params)) {
  params_.grid.validate();
  HYPLAN_THROW_UNLESS(std::isfinite(params_.bed_height),
                      "patient.bed_height: expected a finite value [m]");
  HYPLAN_THROW_UNLESS(std::isfinite(params_.spring_stiffness) && params_.spring_stiffness > 0,
                      "patient.spring_stiffness: expected > 0 N/m, got " << params_.spring_stiffness);
  validate_damping(params_.fem.damping, "patient.damping");
  grid_W_ = params_.grid;
  grid_W_.origin.z() += params_.bed_height;
  const mapping::RegularGrid& g = grid_W_;
  const Vec3 hi = g.origin + Vec3((g.nx - 1) * g.spacing.x(), (g.ny - 1) * g.spacing.y(),
                                  (g.nz - 1) * g.spacing.z());
  HexMesh mesh = make_box_mesh(g.origin, hi, g.nx - 1, g.ny - 1, g.nz - 1);
  // the box mesh numbers nodes i + nx(j + ny k), like the grid; use the grid's exact positions
  mesh.nodes = g.node_positions();
  grid_fem_ = build_fem_model(mesh, params_.material, params_.fem, "patient.grid");
  grid_assembler_ = HexAssembler(mesh.hexes, all_dofs(num_nodes()), num_dofs());
  p_rest_ = flat(mesh.nodes);
  // springs on the held faces
  std::vector<char> held(num_nodes(), 0);
  for (const std::string& face : params_.fixed_faces) {
    HYPLAN_THROW_UNLESS(mesh.node_sets.count(face) && face != "all",
                        "patient.fixed_sides: unknown face '"
                            << face << "' (expected x_min, x_max, y_min, y_max, z_min, z_max)");
    for (int n : mesh.node_set(face)) held[n] = 1;
  }
  for (int n = 0; n < num_nodes(); ++n)
    if (held[n]) held_.push_back(n);
  // mass and constant parts
  M_p_ = mass_matrix(grid_fem_, grid_assembler_);
  std::vector<Triplet> ts;
  for (int n : held_)
    for (int c = 0; c < 3; ++c) ts.emplace_back(3 * n + c, 3 * n + c, params_.spring_stiffness);
  K_springs_.resize(num_dofs(), num_dofs());
  K_springs_.setFromTriplets(ts.begin(), ts.end());
  // embedded volumes
  for (const EmbeddedVolume& v : params_.volumes) {
    HexMesh vm = v.mesh;
    vm.nodes = to_world(v.mesh.nodes);
    vol_fem_.push_back(build_fem_model(vm, v.material, params_.fem, "patient.organs." + v.name));
    vol_map_.push_back(mapping::BarycentricMapping(grid_W_, vm.nodes));
    vol_assembler_.emplace_back(vm.hexes, all_dofs(vm.num_nodes()), 3 * vm.num_nodes());
    const SpMat& B = vol_map_.back().jacobian();
    const SpMat Mv = mass_matrix(vol_fem_.back(), vol_assembler_.back());
    M_p_ = M_p_ + SpMat(B.transpose() * Mv * B);
  }
}

MatX3 Tissue::to_world(ConstRef<MatX3> points_P) const {
  MatX3 x = points_P;
  x.col(2).array() += params_.bed_height;
  return x;
}

mapping::BarycentricMapping Tissue::embed(ConstRef<MatX3> points_P, const std::string& what) const {
  try {
    return mapping::BarycentricMapping(grid_W_, to_world(points_P));
  } catch (const InputError& e) {
    HYPLAN_THROW_UNLESS(false, what << ": " << e.what());
  }
  return mapping::BarycentricMapping(grid_W_, to_world(points_P));  // unreachable
}

TissueState Tissue::rest_state() const { return {p_rest_, VecX::Zero(num_dofs())}; }

TissueWorkspace Tissue::make_workspace() const {
  TissueWorkspace ws;
  ws.K_grid = grid_assembler_.pattern();
  ws.volume_forces.resize(vol_fem_.size());
  ws.volume_x.resize(vol_fem_.size());
  for (const HexAssembler& a : vol_assembler_) ws.K_vol.push_back(a.pattern());
  return ws;
}

void Tissue::compute_forces_stiffness(const TissueState& s, TissueWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(s.p.size() == num_dofs(), "tissue state: expected " << num_dofs() << " values");
  const MatX3 P = rows(s.p);
  compute_elastic_forces(grid_fem_, P, ws.grid_forces);
  HexAssembler::set_zero(ws.K_grid);
  assemble_stiffness_mass(grid_fem_, ws.grid_forces.R, grid_assembler_, 1.0, 0.0, ws.K_grid);
  ws.f = ws.grid_forces.f - K_springs_ * (s.p - p_rest_);
  ws.K_p = ws.K_grid + K_springs_;
  for (size_t v = 0; v < vol_fem_.size(); ++v) {
    const SpMat& B = vol_map_[v].jacobian();
    ws.volume_x[v] = rows(B * s.p);
    compute_elastic_forces(vol_fem_[v], ws.volume_x[v], ws.volume_forces[v]);
    HexAssembler::set_zero(ws.K_vol[v]);
    assemble_stiffness_mass(vol_fem_[v], ws.volume_forces[v].R, vol_assembler_[v], 1.0, 0.0,
                            ws.K_vol[v]);
    ws.f += B.transpose() * ws.volume_forces[v].f;
    ws.K_p = ws.K_p + SpMat(B.transpose() * ws.K_vol[v] * B);
  }
}

StatusReport Tissue::assemble(const TissueState& s, double h, TissueWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(std::isfinite(h) && h > 0, "time_step: expected a finite value > 0 s, got " << h);
  compute_forces_stiffness(s, ws);
  ws.h = h;
  const double alpha = params_.fem.damping.mass, beta = params_.fem.damping.stiffness;
  const double c2 = h * beta + h * h;
  ws.A = (1 + h * alpha) * M_p_ + c2 * ws.K_p;
  ws.b = h * ws.f - (h * alpha) * (M_p_ * s.v) - c2 * (ws.K_p * s.v);
  if (!ws.b.allFinite()) return {NumericStatus::not_finite, "tissue right-hand side b_p is not finite"};
  StatusReport st = ws.chol.compute(ws.A);
  if (!st.ok()) st.cause = "tissue system A_p: " + st.cause;
  return st;
}

StatusReport Tissue::solve_static(TissueState& s, const VecX& f_ext, TissueWorkspace& ws,
                                  int max_iterations, double tol) const {
  HYPLAN_THROW_UNLESS(f_ext.size() == num_dofs(), "tissue external forces: wrong size");
  const double scale = std::max(f_ext.norm(), 1e-300);
  for (int it = 0; it < max_iterations; ++it) {
    compute_forces_stiffness(s, ws);
    const VecX r = ws.f + f_ext;
    if (!r.allFinite()) return {NumericStatus::not_finite, "tissue residual is not finite"};
    if (r.norm() <= tol * scale) return {};
    StatusReport st = ws.chol.compute(ws.K_p);
    if (!st.ok()) {
      st.cause = "tissue stiffness K_p: " + st.cause;
      return st;
    }
    s.p += ws.chol.solve(r);
  }
  return {NumericStatus::max_iterations,
          "tissue static solve did not converge in " + std::to_string(max_iterations) + " iterations"};
}

double Tissue::elastic_energy(const TissueState& s) const {
  double E = hyplan::elastic_energy(grid_fem_, rows(s.p));
  const VecX d = s.p - p_rest_;
  E += 0.5 * d.dot(K_springs_ * d);
  for (size_t v = 0; v < vol_fem_.size(); ++v)
    E += hyplan::elastic_energy(vol_fem_[v], rows(vol_map_[v].jacobian() * s.p));
  return E;
}

}  // namespace hyplan
