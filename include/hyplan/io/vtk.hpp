#pragma once
/// @file vtk.hpp
/// Plain ASCII VTK XML writers for ParaView: .vtu (hexahedra), .vtp (points, polylines,
/// triangles) and .pvd (time series). Every file is written atomically (temporary file in the same
/// directory, then rename), numbers in the shortest form that reads back to the same double.
/// NaN/Inf are refused with an InputError naming the array, before anything is written.

#include <filesystem>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"
#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan {

/// A named data array attached to points or cells: values is #N×k (k = 1 scalars, 3 vectors;
/// any k ≥ 1 is written with NumberOfComponents = k).
struct VtkField {
  std::string name;
  MatX values;
};

/// Writes an unstructured grid of hexahedra (VTK_HEXAHEDRON, cell type 12).
/// @param points      #N×3 node positions [m]
/// @param hexes       #H×8 connectivity in VTK_HEXAHEDRON order (bottom face counter-clockwise seen
///                    from the top, then the top face)
/// @param point_data  fields with N rows
/// @param cell_data   fields with H rows
/// @throws InputError on shape/index errors, duplicate or empty names, NaN/Inf, or a failed write.
void write_vtu(const std::filesystem::path& path, ConstRef<MatX3> points, const MatX8i& hexes,
               const std::vector<VtkField>& point_data = {},
               const std::vector<VtkField>& cell_data = {});

/// Geometry of a .vtp file; any part may be empty.
struct VtpGeometry {
  MatX3 points;                         ///< #N×3 [m]
  std::vector<int> verts;               ///< point indices drawn as vertices (one cell each)
  std::vector<std::vector<int>> lines;  ///< polylines, ≥ 2 point indices each
  MatX3i triangles;                     ///< #T×3
};

/// Writes polydata. Cell data, if any, is ordered as VTK orders the cells: verts, lines, triangles.
/// @throws InputError as write_vtu.
void write_vtp(const std::filesystem::path& path, const VtpGeometry& geometry,
               const std::vector<VtkField>& point_data = {},
               const std::vector<VtkField>& cell_data = {});

/// A triangle mesh as .vtp (convenience).
void write_vtp(const std::filesystem::path& path, const TriangleMesh& mesh,
               const std::vector<VtkField>& point_data = {});

/// One dataset of a ParaView collection.
struct PvdEntry {
  double time = 0.0;  ///< [s]
  std::string file;   ///< path as written into the file (relative to the .pvd, usually)
  int part = 0;
};

/// Writes a .pvd collection (time series). @throws InputError on NaN/Inf times or a failed write.
void write_pvd(const std::filesystem::path& path, const std::vector<PvdEntry>& entries);

}  // namespace hyplan
