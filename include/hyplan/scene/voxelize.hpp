#pragma once
/// @file voxelize.hpp
/// Hexahedral volume of a closed triangle surface (the prostate's FEM volume, issue 4 / paper
/// section III-A): a regular grid of cubes over the surface's bounding box, keeping the cubes whose
/// centre is inside the surface.

#include <string>

#include "hyplan/fem/hex_mesh.hpp"
#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan {

/// Voxelizes the closed surface `surface` with cubes of edge `voxel_size` [m].
///
/// Grid: n_d = ceil(extent_d / voxel_size) cells along each axis d, centred on the bounding box
/// (so a box whose extents are multiples of voxel_size is tiled exactly). A cell is kept iff its
/// centre is strictly inside the surface (MeshSignedDistance: exact sign for closed manifolds).
/// Kept cells share their nodes; only nodes used by a kept cell are stored, in grid order
/// (x fastest, then y, then z). Hexahedra are in VTK order (bottom face z_k counter-clockwise
/// seen from +z, then the top face), in grid order of their cells. Node sets: "all".
/// The result passes validate_hex_mesh.
///
/// @param what  names the surface in error messages (e.g. "prostate.stl")
/// @throws InputError if the surface is not a closed manifold (require_closed_manifold), if
///         voxel_size is not positive and finite, if the grid would exceed 2·10⁷ cells, or if no
///         cell centre is inside (voxel too big): the message names the voxel size and the bbox.
HexMesh voxelize_closed_surface(const TriangleMesh& surface, double voxel_size,
                                const std::string& what = "surface");

}  // namespace hyplan
