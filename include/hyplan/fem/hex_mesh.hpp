#pragma once
/// @file hex_mesh.hpp
/// Hexahedral meshes: nodes #N×3 [m], hexahedra #H×8 in VTK_HEXAHEDRON order (the Abaqus /
/// CalculiX C3D8 order): the bottom face 0-1-2-3 counter-clockwise seen from the top, then the top
/// face 4-5-6-7 above it. Natural coordinates of node a: (ξ,η,ζ) = kHexNatural[a].

#include <map>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan {

/// Natural coordinates (ξ,η,ζ) ∈ {-1,1}³ of the 8 nodes, VTK order.
inline constexpr double kHexNatural[8][3] = {{-1, -1, -1}, {1, -1, -1}, {1, 1, -1}, {-1, 1, -1},
                                             {-1, -1, 1},  {1, -1, 1},  {1, 1, 1},  {-1, 1, 1}};

struct HexMesh {
  MatX3 nodes;   ///< #N×3 rest positions [m]
  MatX8i hexes;  ///< #H×8 node indices, VTK order
  /// Named node sets (sorted, unique indices), e.g. "first_layer", "x_min".
  std::map<std::string, std::vector<int>> node_sets;

  int num_nodes() const { return static_cast<int>(nodes.rows()); }
  int num_hexes() const { return static_cast<int>(hexes.rows()); }
  /// The named node set; throws InputError listing the available names if absent.
  const std::vector<int>& node_set(const std::string& name) const;
  /// Rest positions of element e, one node per row (8×3).
  Eigen::Matrix<double, 8, 3> element_nodes(int e) const;
};

/// Structured box [lo, hi] with nx×ny×nz hexahedra. Node index n = i + (nx+1)(j + (ny+1)k) at
/// x = lo + (i/nx)(hi-lo) (same numbering as the CalculiX references), element e = ei + nx(ej + ny ek).
/// Node sets: x_min, x_max, y_min, y_max, z_min, z_max (the six faces), all.
HexMesh make_box_mesh(const Vec3& lo, const Vec3& hi, int nx, int ny, int nz);

/// The paper's soft cylinder (Fig. 3): `layers` layers of `nodes_per_layer` nodes along +z, the
/// first layer at z = 0, the last at z = length. Each layer is an m×m node grid (m² =
/// nodes_per_layer, m ≥ 2) mapped onto the disc of radius `radius` by the elliptical
/// square-to-disc map (x√(1−y²/2), y√(1−x²/2)), so the grid's corner nodes lie on the circle.
/// Default 11 × 16 = 176 nodes, 9 hexahedra per layer, 90 in all. Node index = k·m² + i + m·j.
/// Node sets: first_layer, last_layer, all.
struct CylinderSpec {
  double radius = 0.03;  ///< [m]
  double length = 0.06;  ///< [m]
  int layers = 11;
  int nodes_per_layer = 16;
};
HexMesh make_cylinder_mesh(const CylinderSpec& spec = {});

/// Throws InputError (prefixed by `what`) for an empty mesh, out-of-range or repeated node
/// indices in an element, non-finite coordinates, or an element that is inverted or degenerate
/// (Jacobian determinant ≤ 0 at a Gauss point or at the centre).
void validate_hex_mesh(const HexMesh& mesh, const std::string& what = "mesh");

}  // namespace hyplan
