#include "hyplan/model/tissue.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>

#include "hyplan/core/check.hpp"

namespace hyplan {


namespace {
std::uint64_t next_tissue_id() {
  static std::atomic<std::uint64_t> last{0};
  return ++last;
}
}  // namespace

Tissue::Tissue(TissueParams params) : params_(std::move(params)), id_(next_tissue_id()) {
  params_.grid.validate();
  HYPLAN_THROW_UNLESS(std::isfinite(params_.bed_height),
                      "patient.bed_height: expected a finite value [m]");
  HYPLAN_THROW_UNLESS(std::isfinite(params_.spring_stiffness) && params_.spring_stiffness > 0,
                      "patient.spring_stiffness: expected > 0 N/m, got " << params_.spring_stiffness);
  validate_damping(params_.fem.damping, "patient.damping");
  HYPLAN_THROW_UNLESS(params_.tangent_refresh_angle >= 0 && params_.tangent_refresh_angle < M_PI,
                      "patient.tangent_refresh_angle: expected a number in [0, pi) rad, got "
                          << params_.tangent_refresh_angle);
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
  p_rest_ = flatten_rows3(mesh.nodes);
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
  // embedded elements: the grid nodes each touches and its 8 × g trilinear weights
  std::vector<Triplet> pt;
  for (int k = 0; k < grid_assembler_.pattern().outerSize(); ++k)
    for (SpMat::InnerIterator it(grid_assembler_.pattern(), k); it; ++it) pt.emplace_back(it.row(), it.col(), 0.0);
  struct Embedded {
    int volume, element;
    std::vector<int> grid;  // touched grid nodes
    MatX W;                 // 8 × g trilinear weights
  };
  std::vector<Embedded> embedded;
  for (size_t v = 0; v < vol_fem_.size(); ++v) {
    const FemModel& fm = vol_fem_[v];
    const Eigen::SparseMatrix<double, Eigen::RowMajor, int> Wrow = vol_map_[v].weights();
    for (int e = 0; e < fm.mesh.num_hexes(); ++e) {
      Embedded em;
      em.volume = static_cast<int>(v);
      em.element = e;
      for (int a = 0; a < 8; ++a)
        for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Wrow, fm.mesh.hexes(e, a)); it; ++it)
          em.grid.push_back(static_cast<int>(it.col()));
      std::sort(em.grid.begin(), em.grid.end());
      em.grid.erase(std::unique(em.grid.begin(), em.grid.end()), em.grid.end());
      const int g = static_cast<int>(em.grid.size());
      em.W = MatX::Zero(8, g);
      for (int a = 0; a < 8; ++a)
        for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Wrow, fm.mesh.hexes(e, a)); it; ++it)
          em.W(a, std::lower_bound(em.grid.begin(), em.grid.end(), static_cast<int>(it.col())) - em.grid.begin()) += it.value();
      for (int i = 0; i < g; ++i)
        for (int j = 0; j < g; ++j)
          for (int c = 0; c < 3; ++c)
            for (int d = 0; d < 3; ++d) pt.emplace_back(3 * em.grid[i] + c, 3 * em.grid[j] + d, 0.0);
      embedded.push_back(std::move(em));
    }
  }
  pattern_.resize(num_dofs(), num_dofs());
  pattern_.setFromTriplets(pt.begin(), pt.end());
  pattern_.makeCompressed();
  auto slot = [&](int r, int c) {
    const int* inner = pattern_.innerIndexPtr();
    const int* p = std::lower_bound(inner + pattern_.outerIndexPtr()[c], inner + pattern_.outerIndexPtr()[c + 1], r);
    HYPLAN_DEMAND(*p == r);
    return static_cast<int>(p - inner);
  };
  elements_ = CorotationalElements(pattern_);
  elements_.add_hexes(grid_fem_);  // elements 0 … #hexes − 1, then the embedded ones
  for (const Embedded& em : embedded) elements_.add_embedded(vol_fem_[em.volume], em.element, em.W, em.grid);
  for (int n : held_)
    for (int c = 0; c < 3; ++c) spring_slots_.push_back(slot(3 * n + c, 3 * n + c));
  // the mass on the same pattern (A_p = c₁ M_p + c₂ K_p entry by entry)
  SpMat M = pattern_;
  for (int k = 0; k < M_p_.outerSize(); ++k)
    for (SpMat::InnerIterator it(M_p_, k); it; ++it) M.valuePtr()[slot(it.row(), it.col())] += it.value();
  M_p_ = M;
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
  ws.K_p = pattern_;
  ws.A = pattern_;
  elements_.clear(ws.blocks);
  return ws;
}

void Tissue::compute_forces_stiffness(const TissueState& s, TissueWorkspace& ws) const {
  // rotations, Σ R K Rᵀ node block by node block and the rotation part of the forces of the grid
  // and the embedded organ elements (eq. 10), then f = that − K_p (p − p_rest): the elastic forces
  // and the springs' in one product with the tangent (CorotationalElements)
  rotation_part(s, ws);
  elements_.write(ws.blocks.data(), ws.K_p.valuePtr());
  ws.f.noalias() -= ws.K_p * ws.d;
}

void Tissue::rotation_part(const TissueState& s, TissueWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(s.p.size() == num_dofs(), "tissue state: expected " << num_dofs() << " values");
  ws.assembled_for = 0;  // f, K_p and R change here
  ws.d = s.p - p_rest_;
  ws.f.setZero(num_dofs());
  elements_.clear(ws.blocks);
  ws.R.resize(static_cast<size_t>(elements_.elements()));
  elements_.evaluate(ws.d.data(), ws.blocks.data(), ws.f.data(), ws.R.data());
  // the springs go into the accumulator's diagonal entries (each pattern value has its own entry)
  const std::vector<int>& src = elements_.value_sources();
  for (size_t k = 0; k < spring_slots_.size(); ++k) ws.blocks[static_cast<size_t>(src[spring_slots_[k]])] += params_.spring_stiffness;
}

bool Tissue::holds_factor(const TissueWorkspace& ws, double h) const {
  return ws.factored_for == id_ && ws.h_factored == h && ws.inertia_factored == ws.inertia &&
         ws.chol.holds_factor(ws.factor_id);
}

void Tissue::remember_state(const TissueState& s, TissueWorkspace& ws) const {
  ws.p_assembled = s.p;
  ws.v_assembled = s.v;
  ws.assembled_for = id_;
}

StatusReport Tissue::assemble(const TissueState& s, double h, TissueWorkspace& ws) const {
  HYPLAN_THROW_UNLESS(std::isfinite(h) && h > 0, "time_step: expected a finite value > 0 s, got " << h);
  HYPLAN_THROW_UNLESS(s.v.size() == num_dofs(), "tissue state: expected " << num_dofs() << " velocities");
  // the state of the last complete call (made with the factor, hence with its h), the factor still
  // in the solver: nothing changed
  if (ws.assembled_for == id_ && holds_factor(ws, h) && ws.p_assembled.size() == s.p.size() &&
      ws.p_assembled == s.p && ws.v_assembled == s.v) {
    ++ws.assemblies_skipped;
    ws.t_factor_ms = 0;
    return {};
  }
  rotation_part(s, ws);  // ws.f: the rotation part of the forces so far
  ws.h = h;
  const double alpha = params_.fem.damping.mass, beta = params_.fem.damping.stiffness;
  const double mu = ws.inertia;  // 1: backward Euler; 0: static frames
  const double c1 = mu * (1 + h * alpha), c2 = mu * h * beta + h * h;
  // One pass over the columns of the common pattern of K_p, M_p and A_p (column j's entries K_ij
  // add K_ij w_j to (K w)_i): K_p's values from the accumulator, A = c₁ M + c₂ K, f = f_rot − K d, and
  // b = h f − hα M v − c₂ K v = h f_rot − K (h d + c₂ v) − M (hα v).
  const int n = num_dofs();
  ws.Kd.setZero(n);
  ws.damping.setZero(n);
  const int* outer = pattern_.outerIndexPtr();
  const int* inner = pattern_.innerIndexPtr();
  const int* src = elements_.value_sources().data();
  const double* acc = ws.blocks.data();
  double* kv = ws.K_p.valuePtr();  // written here (CorotationalElements::write fused in)
  const double* mv = M_p_.valuePtr();
  double* av = ws.A.valuePtr();
  const double* d = ws.d.data();
  const double* v = s.v.data();
  double* kd = ws.Kd.data();
  double* y = ws.damping.data();
  // keep the factored A_p? (the tangent is a function of the element rotations, h and constants)
  bool refresh = !holds_factor(ws, h) || ws.R_factored.size() != ws.R.size();
  double min_trace = 3;  // min over elements of tr(R_factoredᵀ R) = 1 + 2 cos(turn); NaN stays
  if (!refresh) {
    bool identical = true;
    for (size_t e = 0; e < ws.R.size(); ++e) {
      identical = identical && (ws.R[e].array() == ws.R_factored[e].array()).all();
      const double t = (ws.R[e].array() * ws.R_factored[e].array()).sum();
      if (!std::isnan(min_trace) && !(t >= min_trace)) min_trace = t;
    }
    const double angle = params_.tangent_refresh_angle;
    refresh = !identical && (angle <= 0 || !(min_trace >= 1 + 2 * std::cos(angle)));
  }
  ws.turn = std::isnan(min_trace) ? min_trace : std::acos(std::clamp(0.5 * (min_trace - 1), -1.0, 1.0));
  if (refresh) ws.factored_for = 0;  // A is overwritten below: no longer the factored matrix
  for (int j = 0; j < n; ++j) {
    const double dj = d[j], wj = h * dj + c2 * v[j], uj = mu * h * alpha * v[j];
    for (int p = outer[j]; p < outer[j + 1]; ++p) {
      const int i = inner[p];
      const double k = kv[p] = acc[src[p]];
      if (refresh) av[p] = c1 * mv[p] + c2 * k;
      kd[i] += k * dj;
      y[i] += k * wj + mv[p] * uj;
    }
  }
  ws.b = h * ws.f - ws.damping;
  ws.f -= ws.Kd;
  ws.z_b_factor = 0;  // b is new
  if (!ws.b.allFinite()) return {NumericStatus::not_finite, "tissue right-hand side b_p is not finite"};
  if (!refresh) {
    ws.t_factor_ms = 0;
    remember_state(s, ws);
    return {};
  }
  ++ws.factorizations;
  const auto t0 = std::chrono::steady_clock::now();
  StatusReport st = ws.chol.compute(ws.A, ws.b, ws.z_b);  // with z_b = L⁻¹ P b in the same sweep
  ws.t_factor_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!st.ok()) {
    st.cause = "tissue system A_p: " + st.cause;
    return st;
  }
  ws.z_b_factor = ws.chol.factor_id();
  ws.h_factored = h;
  ws.inertia_factored = mu;
  ws.factored_for = id_;
  ws.factor_id = ws.chol.factor_id();
  ws.R_factored = ws.R;
  remember_state(s, ws);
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
  double E = hyplan::elastic_energy(grid_fem_, as_rows3(s.p));
  const VecX d = s.p - p_rest_;
  E += 0.5 * d.dot(K_springs_ * d);
  for (size_t v = 0; v < vol_fem_.size(); ++v)
    E += hyplan::elastic_energy(vol_fem_[v], as_rows3(vol_map_[v].jacobian() * s.p));
  return E;
}

}  // namespace hyplan
