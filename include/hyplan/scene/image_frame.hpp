#pragma once
/// @file image_frame.hpp
/// From a scene's image data (organ meshes, markups points, in millimetres and LPS/RAS) to the
/// patient frame P of DESIGN.md §2c, and back (docs/clinical-inputs.md gives the equations).

#include <string>

#include "hyplan/io/triangle_mesh.hpp"
#include "hyplan/scene/markups.hpp"
#include "hyplan/scene/scene.hpp"

namespace hyplan::scene {

/// 1 for "m", 1e-3 for "mm" (the only spellings a validated scene holds).
double unit_scale(const std::string& units);

/// The image frame's name in reports, e.g. "LPS mm" or "P m".
std::string image_frame_label(const ImageFrameSpec& frame);

/// p_P [m] of a point with coordinates p_I written in the image frame's units and axes.
Vec3 image_to_patient(const ImageFrameSpec& frame, const Vec3& p_I);

/// The inverse: coordinates in the image frame's units and axes of a point p_P [m] in P.
Vec3 patient_to_image(const ImageFrameSpec& frame, const Vec3& p_P);

/// A markups point in the image frame's axes and units: the file's units → the scene's
/// (`frame.units`), the file's LPS/RAS → `frame.coordinates` (x, y negated when they differ).
/// @throws InputError (naming `what`) when frame.coordinates is P and the file is RAS: a P scene
///   takes markups coordinates as written, which only an LPS label (Slicer's default) may claim.
Vec3 markup_to_image(const ImageFrameSpec& frame, const MarkupPointList& list, const Vec3& p,
                     const std::string& what);

/// Reads an organ mesh (read_triangle_mesh) and maps its vertices to P [m].
TriangleMesh read_mesh_in_patient_frame(const std::string& path, const ImageFrameSpec& frame);

}  // namespace hyplan::scene
