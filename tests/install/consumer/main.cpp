// An outside program using the installed library: a cantilever solved with hyplan's FEM.
#include <hyplan/core/se3.hpp>
#include <hyplan/fem/hex_mesh.hpp>
#include <hyplan/fem/static_solve.hpp>

#include <cmath>
#include <cstdio>

int main() {
  using namespace hyplan;
  const Vec3 w(0.1, -0.2, 0.3);
  if ((so3_log(so3_exp(w)) - w).norm() > 1e-12) return 1;
  StaticProblem p;
  p.mesh = make_box_mesh(Vec3(0, 0, 0), Vec3(0.1, 0.01, 0.01), 10, 1, 1);
  p.material = Material{1e6, 0.3, 1000.0};
  for (int n : p.mesh.node_set("x_min"))
    for (int d = 0; d < 3; ++d) p.dirichlet.push_back({n, d, 0.0});
  for (int n : p.mesh.node_set("x_max")) p.loads.push_back({n, 2, -1e-3});
  const StaticResult r = solve_linear_static(p);
  const double tip = r.displacements(p.mesh.node_set("x_max")[0], 2);
  std::printf("tip deflection %.6e m\n", tip);
  return (r.status.ok() && tip < 0 && std::isfinite(tip)) ? 0 : 1;
}
