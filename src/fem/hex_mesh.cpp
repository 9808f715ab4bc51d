#include "hyplan/fem/hex_mesh.hpp"

#include <algorithm>
#include <cmath>
#include <numeric>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/corotational_hex.hpp"

namespace hyplan {

const std::vector<int>& HexMesh::node_set(const std::string& name) const {
  auto it = node_sets.find(name);
  if (it == node_sets.end()) {
    std::string names;
    for (const auto& [k, v] : node_sets) names += (names.empty() ? "" : ", ") + k;
    HYPLAN_THROW_UNLESS(false, "node set '" << name << "': no such set (available: " << names << ")");
  }
  return it->second;
}

Eigen::Matrix<double, 8, 3> HexMesh::element_nodes(int e) const {
  Eigen::Matrix<double, 8, 3> X;
  for (int a = 0; a < 8; ++a) X.row(a) = nodes.row(hexes(e, a));
  return X;
}

HexMesh make_box_mesh(const Vec3& lo, const Vec3& hi, int nx, int ny, int nz) {
  HYPLAN_THROW_UNLESS(nx >= 1 && ny >= 1 && nz >= 1,
                      "box mesh: expected at least 1 element per axis, got " << nx << "x" << ny
                                                                             << "x" << nz);
  HYPLAN_THROW_UNLESS(lo.allFinite() && hi.allFinite() && (hi - lo).minCoeff() > 0,
                      "box mesh: expected hi > lo on every axis, got lo = "
                          << lo.transpose() << ", hi = " << hi.transpose());
  HexMesh m;
  const int NX = nx + 1, NY = ny + 1, NZ = nz + 1;
  m.nodes.resize(NX * NY * NZ, 3);
  auto id = [&](int i, int j, int k) { return i + NX * (j + NY * k); };
  const Vec3 L = hi - lo;
  for (int k = 0; k < NZ; ++k)
    for (int j = 0; j < NY; ++j)
      for (int i = 0; i < NX; ++i)
        m.nodes.row(id(i, j, k)) = Vec3(lo.x() + (i * L.x()) / nx, lo.y() + (j * L.y()) / ny,
                                        lo.z() + (k * L.z()) / nz);
  m.hexes.resize(nx * ny * nz, 8);
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const int e = i + nx * (j + ny * k);
        m.hexes.row(e) << id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k),
            id(i, j, k + 1), id(i + 1, j, k + 1), id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1);
      }
  auto& s = m.node_sets;
  for (int k = 0; k < NZ; ++k)
    for (int j = 0; j < NY; ++j)
      for (int i = 0; i < NX; ++i) {
        const int n = id(i, j, k);
        if (i == 0) s["x_min"].push_back(n);
        if (i == nx) s["x_max"].push_back(n);
        if (j == 0) s["y_min"].push_back(n);
        if (j == ny) s["y_max"].push_back(n);
        if (k == 0) s["z_min"].push_back(n);
        if (k == nz) s["z_max"].push_back(n);
      }
  s["all"].resize(m.num_nodes());
  std::iota(s["all"].begin(), s["all"].end(), 0);
  return m;
}

HexMesh make_cylinder_mesh(const CylinderSpec& c) {
  const int m = static_cast<int>(std::lround(std::sqrt(static_cast<double>(c.nodes_per_layer))));
  HYPLAN_THROW_UNLESS(m >= 2 && m * m == c.nodes_per_layer,
                      "cylinder: nodes_per_layer must be a square m*m with m >= 2, got "
                          << c.nodes_per_layer);
  HYPLAN_THROW_UNLESS(c.layers >= 2, "cylinder: layers must be >= 2, got " << c.layers);
  HYPLAN_THROW_UNLESS(std::isfinite(c.radius) && c.radius > 0,
                      "cylinder: radius must be > 0 m, got " << c.radius);
  HYPLAN_THROW_UNLESS(std::isfinite(c.length) && c.length > 0,
                      "cylinder: length must be > 0 m, got " << c.length);
  HexMesh mesh;
  const int per = m * m;
  mesh.nodes.resize(per * c.layers, 3);
  for (int k = 0; k < c.layers; ++k) {
    const double z = (k * c.length) / (c.layers - 1);
    for (int j = 0; j < m; ++j)
      for (int i = 0; i < m; ++i) {
        const double s = -1.0 + (2.0 * i) / (m - 1), t = -1.0 + (2.0 * j) / (m - 1);
        // elliptical grid mapping of the square [-1,1]² onto the unit disc
        const double u = s * std::sqrt(1.0 - 0.5 * t * t), v = t * std::sqrt(1.0 - 0.5 * s * s);
        mesh.nodes.row(k * per + i + m * j) = Vec3(c.radius * u, c.radius * v, z);
      }
  }
  const int ne = (m - 1) * (m - 1);
  mesh.hexes.resize(ne * (c.layers - 1), 8);
  for (int k = 0; k + 1 < c.layers; ++k)
    for (int j = 0; j + 1 < m; ++j)
      for (int i = 0; i + 1 < m; ++i) {
        auto id = [&](int ii, int jj, int kk) { return kk * per + ii + m * jj; };
        const int e = k * ne + i + (m - 1) * j;
        mesh.hexes.row(e) << id(i, j, k), id(i + 1, j, k), id(i + 1, j + 1, k), id(i, j + 1, k),
            id(i, j, k + 1), id(i + 1, j, k + 1), id(i + 1, j + 1, k + 1), id(i, j + 1, k + 1);
      }
  auto& first = mesh.node_sets["first_layer"];
  auto& last = mesh.node_sets["last_layer"];
  for (int n = 0; n < per; ++n) {
    first.push_back(n);
    last.push_back((c.layers - 1) * per + n);
  }
  auto& all = mesh.node_sets["all"];
  all.resize(mesh.num_nodes());
  std::iota(all.begin(), all.end(), 0);
  return mesh;
}

void validate_hex_mesh(const HexMesh& mesh, const std::string& what) {
  HYPLAN_THROW_UNLESS(mesh.num_nodes() > 0, what << ": mesh has no nodes");
  HYPLAN_THROW_UNLESS(mesh.num_hexes() > 0, what << ": mesh has no hexahedra");
  for (int n = 0; n < mesh.num_nodes(); ++n)
    HYPLAN_THROW_UNLESS(mesh.nodes.row(n).allFinite(),
                        what << ": node " << n << " has a non-finite coordinate");
  for (int e = 0; e < mesh.num_hexes(); ++e) {
    for (int a = 0; a < 8; ++a) {
      const int n = mesh.hexes(e, a);
      HYPLAN_THROW_UNLESS(n >= 0 && n < mesh.num_nodes(),
                          what << ": hexahedron " << e << " node " << a << " is " << n
                               << ", expected an index in [0, " << mesh.num_nodes() << ")");
      for (int b = 0; b < a; ++b)
        HYPLAN_THROW_UNLESS(mesh.hexes(e, b) != n, what << ": hexahedron " << e
                                                        << " is degenerate (node " << n
                                                        << " appears twice)");
    }
    const auto dets = hex_jacobian_determinants(mesh.element_nodes(e));
    const double scale = std::pow(std::abs(dets.maxCoeff()) + 1e-300, 1.0);
    HYPLAN_THROW_UNLESS(dets.minCoeff() > 1e-12 * scale,
                        what << ": hexahedron " << e
                             << " is inverted or degenerate (Jacobian determinant "
                             << dets.minCoeff()
                             << " at a Gauss point; expected > 0 with VTK node order)");
  }
  for (const auto& [name, set] : mesh.node_sets)
    for (int n : set)
      HYPLAN_THROW_UNLESS(n >= 0 && n < mesh.num_nodes(),
                          what << ": node set '" << name << "' holds node " << n
                               << ", expected an index in [0, " << mesh.num_nodes() << ")");
}

}  // namespace hyplan
