#include "hyplan/scene/voxelize.hpp"

#include <cmath>
#include <vector>

#include "hyplan/collision/signed_distance.hpp"
#include "hyplan/core/check.hpp"

namespace hyplan {

HexMesh voxelize_closed_surface(const TriangleMesh& surface, double voxel_size,
                                const std::string& what) {
  validate_triangle_mesh(surface, what);
  require_closed_manifold(surface, what);
  HYPLAN_THROW_UNLESS(std::isfinite(voxel_size) && voxel_size > 0.0,
                      what << ": expected a positive voxel size, got " << voxel_size);
  const Vec3 lo = surface.V.colwise().minCoeff().transpose();
  const Vec3 hi = surface.V.colwise().maxCoeff().transpose();
  const Vec3 extent = hi - lo;

  // grid: n cells per axis, centred on the bbox; the slack of 1e-5 cell keeps a multiple of
  // voxel_size from gaining a cell to round-off — also to the float32 rounding of mesh files, so
  // the same organ stored in mm or m, LPS or P, voxelizes the same (docs/clinical-inputs.md)
  Eigen::Vector3i n;
  double cells = 1.0;
  for (int d = 0; d < 3; ++d) {
    n(d) = std::max(1, static_cast<int>(std::ceil(extent(d) / voxel_size - 1e-5)));
    cells *= n(d);
  }
  HYPLAN_THROW_UNLESS(cells <= 2e7, what << ": voxel size " << voxel_size << " m gives "
                                         << n.transpose() << " cells over the bbox, more than 2e7");
  const Vec3 origin = 0.5 * (lo + hi) - 0.5 * voxel_size * n.cast<double>();

  MeshSignedDistance sd;
  sd.build(surface.V, surface.F, what);

  // inside cells
  const Eigen::Vector3i nn = n.array() + 1;  // nodes per axis
  auto node_id = [&](int i, int j, int k) { return i + nn(0) * (j + nn(1) * k); };
  std::vector<Eigen::Vector3i> kept;
  for (int k = 0; k < n(2); ++k)
    for (int j = 0; j < n(1); ++j)
      for (int i = 0; i < n(0); ++i) {
        const Vec3 c = origin + voxel_size * Vec3(i + 0.5, j + 0.5, k + 0.5);
        if (sd.inside(c)) kept.emplace_back(i, j, k);
      }
  HYPLAN_THROW_UNLESS(!kept.empty(),
                      what << ": no voxel centre inside the surface with voxel size " << voxel_size
                           << " m (bbox [" << lo.transpose() << "] to [" << hi.transpose()
                           << "] m); use a smaller voxel size");

  // shared nodes, numbered in grid order
  std::vector<char> used(static_cast<size_t>(nn.prod()), 0);
  static constexpr int kCorner[8][3] = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0},
                                        {0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}};
  for (const auto& c : kept)
    for (const auto& o : kCorner) used[node_id(c(0) + o[0], c(1) + o[1], c(2) + o[2])] = 1;
  std::vector<int> compact(used.size(), -1);
  int num_nodes = 0;
  for (size_t g = 0; g < used.size(); ++g)
    if (used[g]) compact[g] = num_nodes++;

  HexMesh mesh;
  mesh.nodes.resize(num_nodes, 3);
  for (int k = 0; k < nn(2); ++k)
    for (int j = 0; j < nn(1); ++j)
      for (int i = 0; i < nn(0); ++i) {
        const int id = compact[node_id(i, j, k)];
        if (id >= 0) mesh.nodes.row(id) = origin + voxel_size * Vec3(i, j, k);
      }
  mesh.hexes.resize(static_cast<Eigen::Index>(kept.size()), 8);
  for (size_t e = 0; e < kept.size(); ++e)
    for (int a = 0; a < 8; ++a)
      mesh.hexes(static_cast<Eigen::Index>(e), a) =
          compact[node_id(kept[e](0) + kCorner[a][0], kept[e](1) + kCorner[a][1],
                          kept[e](2) + kCorner[a][2])];
  std::vector<int> all(num_nodes);
  for (int i = 0; i < num_nodes; ++i) all[i] = i;
  mesh.node_sets["all"] = std::move(all);
  validate_hex_mesh(mesh, what + " voxels");
  return mesh;
}

}  // namespace hyplan
