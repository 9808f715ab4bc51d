#include "hyplan/fem/static_solve.hpp"

#include <cmath>
#include <map>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/assembler.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/linalg/cholmod_solver.hpp"

namespace hyplan {

void validate_static_problem(const StaticProblem& p, const std::string& what) {
  const int N = p.mesh.num_nodes();
  std::map<int, double> seen;
  for (size_t k = 0; k < p.dirichlet.size(); ++k) {
    const DofValue& d = p.dirichlet[k];
    HYPLAN_THROW_UNLESS(d.node >= 0 && d.node < N, what << ".dirichlet[" << k << "].node: expected "
                                                        << "an index in [0, " << N << "), got "
                                                        << d.node);
    HYPLAN_THROW_UNLESS(d.dof >= 0 && d.dof < 3, what << ".dirichlet[" << k
                                                      << "].dof: expected 0, 1 or 2, got " << d.dof);
    HYPLAN_THROW_UNLESS(std::isfinite(d.value), what << ".dirichlet[" << k
                                                     << "].value: expected a finite number");
    auto [it, fresh] = seen.emplace(3 * d.node + d.dof, d.value);
    HYPLAN_THROW_UNLESS(fresh || it->second == d.value,
                        what << ".dirichlet[" << k << "]: node " << d.node << " dof " << d.dof
                             << " is prescribed twice with different values");
  }
  HYPLAN_THROW_UNLESS(!p.dirichlet.empty(),
                      what << ".dirichlet: expected at least one prescribed displacement (a free "
                              "body has no static solution)");
  for (size_t k = 0; k < p.loads.size(); ++k) {
    const DofValue& d = p.loads[k];
    HYPLAN_THROW_UNLESS(d.node >= 0 && d.node < N, what << ".loads[" << k << "].node: expected an "
                                                        << "index in [0, " << N << "), got "
                                                        << d.node);
    HYPLAN_THROW_UNLESS(d.dof >= 0 && d.dof < 3,
                        what << ".loads[" << k << "].dof: expected 0, 1 or 2, got " << d.dof);
    HYPLAN_THROW_UNLESS(std::isfinite(d.value),
                        what << ".loads[" << k << "].value: expected a finite number");
  }
  HYPLAN_THROW_UNLESS(p.gravity.allFinite(), what << ".gravity: expected finite components");
}

namespace {
struct Setup {
  FemModel model;
  VecX f_ext;                // 3N
  VecX u_d;                  // 3N, prescribed values (0 elsewhere)
  std::vector<int> fixed;    // prescribed global dofs
  std::vector<int> free_map; // global dof -> free row
  int nfree = 0;
};

Setup setup(const StaticProblem& p) {
  validate_static_problem(p);
  Setup s;
  s.model = build_fem_model(p.mesh, p.material);
  const int n3 = s.model.num_dofs();
  s.f_ext = VecX::Zero(n3);
  for (const DofValue& l : p.loads) s.f_ext(3 * l.node + l.dof) += l.value;
  if (p.gravity.squaredNorm() > 0) s.f_ext += gravity_forces(s.model, p.gravity);
  s.u_d = VecX::Zero(n3);
  std::vector<char> mark(n3, 0);
  for (const DofValue& d : p.dirichlet) {
    const int g = 3 * d.node + d.dof;
    s.u_d(g) = d.value;
    if (!mark[g]) s.fixed.push_back(g);
    mark[g] = 1;
  }
  s.free_map = dof_map_excluding(s.model.num_nodes(), s.fixed, &s.nfree);
  return s;
}

}  // namespace

StaticResult solve_linear_static(const StaticProblem& p) {
  Setup s = setup(p);
  const FemModel& m = s.model;
  const int n3 = m.num_dofs();
  StaticResult res;
  const HexAssembler full(m.mesh.hexes, all_dofs(m.num_nodes()), n3);
  const SpMat K = rest_stiffness(m, full);
  const HexAssembler fr(m.mesh.hexes, s.free_map, s.nfree);
  const SpMat Kff = rest_stiffness(m, fr);
  const VecX Kud = K * s.u_d;
  VecX rhs(s.nfree);
  for (int g = 0; g < n3; ++g)
    if (s.free_map[g] >= 0) rhs(s.free_map[g]) = s.f_ext(g) - Kud(g);
  VecX u = s.u_d;
  if (s.nfree > 0) {
    CholmodSolver chol;
    res.status = chol.compute(Kff);
    if (!res.status.ok()) {
      res.status.cause = "stiffness matrix of the free dofs: " + res.status.cause +
                         " (are enough dofs held to prevent rigid motion?)";
      res.displacements = as_rows3(u);
      return res;
    }
    const VecX uf = chol.solve(rhs);
    res.residual = (Kff * uf - rhs).norm();
    for (int g = 0; g < n3; ++g)
      if (s.free_map[g] >= 0) u(g) = uf(s.free_map[g]);
    res.iterations = 1;
  }
  res.displacements = as_rows3(u);
  const VecX r = K * u - s.f_ext;
  res.reactions = VecX::Zero(n3);
  for (int g : s.fixed) res.reactions(g) = r(g);
  return res;
}

StaticResult solve_corotational_static(const StaticProblem& p, const StaticOptions& o) {
  HYPLAN_THROW_UNLESS(o.load_steps >= 1, "static options: load_steps must be >= 1, got "
                                             << o.load_steps);
  HYPLAN_THROW_UNLESS(o.max_iterations >= 1, "static options: max_iterations must be >= 1");
  HYPLAN_THROW_UNLESS(o.tolerance > 0, "static options: tolerance must be > 0");
  Setup s = setup(p);
  s.model.options.rotation = o.rotation;
  const FemModel& m = s.model;
  const int n3 = m.num_dofs();
  StaticResult res;
  const HexAssembler fr(m.mesh.hexes, s.free_map, s.nfree);
  SpMat Kff = fr.pattern();
  CholmodSolver chol;
  if (s.nfree > 0) chol.analyze(Kff);
  VecX X(n3);
  for (int i = 0; i < m.num_nodes(); ++i) X.segment<3>(3 * i) = m.mesh.nodes.row(i).transpose();
  VecX x = X;
  FemForces forces;
  VecX r(s.nfree), dx(s.nfree);
  auto positions = [&](const VecX& v) { return as_rows3(v); };
  for (int step = 1; step <= o.load_steps; ++step) {
    const double lam = static_cast<double>(step) / o.load_steps;
    for (int g : s.fixed) x(g) = X(g) + lam * s.u_d(g);
    bool converged = false;
    for (int it = 0; it < o.max_iterations; ++it) {
      compute_elastic_forces(m, positions(x), forces);
      double reaction2 = 0;
      for (int g = 0; g < n3; ++g) {
        const int f = s.free_map[g];
        if (f >= 0)
          r(f) = forces.f(g) + lam * s.f_ext(g);
        else
          reaction2 += forces.f(g) * forces.f(g);
      }
      res.residual = r.norm();
      const double scale = std::max({lam * s.f_ext.norm(), std::sqrt(reaction2), 1e-300});
      if (!std::isfinite(res.residual)) {
        res.status = {NumericStatus::not_finite, "residual became non-finite at load step " +
                                                     std::to_string(step)};
        res.displacements = as_rows3(x - X);
        return res;
      }
      if (res.residual <= o.tolerance * scale || s.nfree == 0) {
        converged = true;
        break;
      }
      HexAssembler::set_zero(Kff);
      assemble_stiffness_mass(m, forces.R, fr, 1.0, 0.0, Kff);
      res.status = chol.factorize(Kff);
      if (!res.status.ok()) {
        res.status.cause = "tangent stiffness at load step " + std::to_string(step) + ": " +
                           res.status.cause;
        res.displacements = as_rows3(x - X);
        return res;
      }
      chol.solve(r, dx);
      ++res.iterations;
      for (int g = 0; g < n3; ++g)
        if (s.free_map[g] >= 0) x(g) += dx(s.free_map[g]);
      // stagnation at round-off: the update is 1e-12 of the displacement (stiff bodies, where
      // the residual's round-off floor ~ eps·‖K‖·‖x‖ exceeds tolerance·load)
      if (dx.lpNorm<Eigen::Infinity>() <= 1e-12 * (x - X).lpNorm<Eigen::Infinity>()) {
        converged = true;
        break;
      }
    }
    if (!converged) {
      res.status = {NumericStatus::max_iterations,
                    "Newton did not converge in " + std::to_string(o.max_iterations) +
                        " iterations at load step " + std::to_string(step) + " (residual " +
                        std::to_string(res.residual) + " N)"};
      res.displacements = as_rows3(x - X);
      return res;
    }
  }
  res.status = {};
  res.displacements = as_rows3(x - X);
  compute_elastic_forces(m, positions(x), forces);
  res.reactions = VecX::Zero(n3);
  for (int g : s.fixed) res.reactions(g) = -(forces.f(g) + s.f_ext(g));
  return res;
}

StaticResult solve_static(const StaticProblem& p, const StaticOptions& o) {
  return p.nlgeom ? solve_corotational_static(p, o) : solve_linear_static(p);
}

}  // namespace hyplan
