#pragma once
/// @file triangle_mesh.hpp
/// Triangle surface meshes: import/export through assimp (STL ascii+binary, OBJ, PLY; glTF for
/// export), canonical ordering for comparisons, and a closed/manifold check for organ surfaces.
///
/// Orientation convention: a face (i, j, k) has the right-handed normal (V_j − V_i) × (V_k − V_i).
/// A closed mesh whose faces all point outward encloses a positive signed volume.
///
/// Precision: assimp stores coordinates as 32-bit floats, so a write/read round trip keeps about
/// 7 significant digits (binary STL is float32 by definition). Vertices are welded on read only
/// when their float coordinates are bit-identical.

#include <filesystem>
#include <string>

#include "hyplan/core/types.hpp"

namespace hyplan {

/// #F×3 triangle connectivity, one face per row (0-based vertex indices).
using MatX3i = Eigen::Matrix<int, Eigen::Dynamic, 3, Eigen::RowMajor>;

/// A triangle surface mesh.
struct TriangleMesh {
  MatX3 V;   ///< #V×3 vertex positions [m]
  MatX3i F;  ///< #F×3 faces, indices into the rows of V
};

struct MeshReadOptions {
  /// Faces of (near-)zero area: if false (default) reading throws InputError with their count;
  /// if true they are dropped (and unreferenced vertices removed).
  bool drop_degenerate_faces = false;
  /// A face is degenerate when its area ≤ rel_area_tol · (bounding-box diagonal)².
  double rel_area_tol = 1e-14;
  /// Scale applied to the file's coordinates (e.g. 1e-3 for files in millimetres).
  double scale = 1.0;
};

/// Reads a triangle mesh (format from the file content/extension, through assimp). All meshes of
/// the scene are merged with their node transforms applied; polygons are triangulated, lines and
/// points ignored; vertices with identical positions are welded, unreferenced ones removed.
/// @throws InputError naming the file: missing, unreadable/unsupported (assimp's message), no
///         triangles, NaN/Inf coordinates, degenerate faces (count) unless dropped.
TriangleMesh read_triangle_mesh(const std::filesystem::path& path,
                                const MeshReadOptions& opts = {});

/// Writes a triangle mesh; the format comes from the extension: .stl (binary), .obj, .ply (ascii),
/// .glb, .gltf. Use write_triangle_mesh_ascii_stl for an ASCII STL.
/// @throws InputError on an unknown extension, invalid mesh (indices out of range, NaN), or a
///         failed write (assimp's message).
void write_triangle_mesh(const std::filesystem::path& path, const TriangleMesh& mesh);

/// Writes an ASCII STL through assimp.
void write_triangle_mesh_ascii_stl(const std::filesystem::path& path, const TriangleMesh& mesh);

/// Validates shapes and index ranges and finiteness; `what` names the mesh in the message.
/// @throws InputError
void validate_triangle_mesh(const TriangleMesh& mesh, const std::string& what);

/// Merges vertices with bit-identical positions, remaps faces, drops unreferenced vertices.
/// Vertex order: first appearance in the face list.
TriangleMesh weld_identical_vertices(const TriangleMesh& mesh);

/// Canonical ordering for comparisons: vertices sorted lexicographically by (x, y, z); each face
/// rotated (orientation kept) so its smallest index comes first; faces sorted lexicographically.
/// Two meshes with the same vertex and face sets have identical canonical forms.
TriangleMesh canonical_order(const TriangleMesh& mesh);

/// True if the canonical forms have equal face lists and vertices within `tol` (max norm) [m].
bool same_mesh_up_to_order(const TriangleMesh& a, const TriangleMesh& b, double tol = 0.0);

/// Face areas, #F [m²].
VecX face_areas(const TriangleMesh& mesh);

/// Result of mesh_check.
struct MeshCheckReport {
  int num_vertices = 0;
  int num_faces = 0;
  int boundary_edges = 0;      ///< undirected edges used by exactly one face
  int nonmanifold_edges = 0;   ///< undirected edges used by more than two faces
  int inconsistent_edges = 0;  ///< manifold edges whose two faces traverse it in the same direction
  int degenerate_faces = 0;    ///< faces with a repeated index or (near-)zero area
  bool orientation_consistent = true;  ///< inconsistent_edges == 0
  /// Signed enclosed volume Σ V_i·(V_j × V_k)/6 [m³]; > 0 for a closed outward-oriented mesh,
  /// meaningful only when closed_manifold().
  double signed_volume = 0.0;

  /// Every edge shared by exactly two faces, consistently oriented, no degenerate faces.
  bool closed_manifold() const {
    return boundary_edges == 0 && nonmanifold_edges == 0 && inconsistent_edges == 0 &&
           degenerate_faces == 0 && num_faces > 0;
  }
  /// One line for people, e.g. "12 boundary edges, 0 non-manifold edges, orientation consistent".
  std::string summary() const;
};

/// Topological check of a triangle mesh (edges by vertex index; weld first if needed).
MeshCheckReport mesh_check(const TriangleMesh& mesh, double rel_area_tol = 1e-14);

/// @throws InputError "<what>: expected a closed manifold triangle mesh, got ..." unless
///         mesh_check(mesh).closed_manifold().
void require_closed_manifold(const TriangleMesh& mesh, const std::string& what);

}  // namespace hyplan
