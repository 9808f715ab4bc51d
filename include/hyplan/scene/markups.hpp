#pragma once
/// @file markups.hpp
/// 3D Slicer point lists ("markups fiducials"): the JSON format `.mrk.json` (Slicer ≥ 4.11) and the
/// legacy CSV format `.fcsv`. Points stay as written (numbers, units and coordinate system of the
/// file); image_frame.hpp maps them to the patient frame.
///
/// `.mrk.json`: `{"markups": [{"type": "Fiducial", "coordinateSystem": "LPS"|"RAS",
///   "coordinateUnits": "mm", "controlPoints": [{"label": ..., "position": [x, y, z], ...}]}]}`.
/// Every markup of type Fiducial is read (in order); other types (Line, Curve, ...) are skipped.
/// coordinateSystem defaults to LPS and coordinateUnits to mm (the schema's defaults); a control
/// point whose positionStatus is present and not "defined" is an error (it has no position).
///
/// `.fcsv`: `#` header lines, among them `# CoordinateSystem = LPS|RAS|0|1` (0 = RAS, 1 = LPS,
/// Slicer's legacy enumeration; RAS when the line is missing, as Slicer reads old files) and
/// optionally `# columns = id,x,y,z,...,label,...` naming the columns (default order
/// id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID); fields may be double-quoted
/// (Slicer quotes labels containing commas). Units are mm.

#include <filesystem>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::scene {

struct MarkupPoint {
  std::string label;  ///< non-empty, unique in the file
  Vec3 position;      ///< as written, in `units` and `coordinate_system`
};

struct MarkupPointList {
  std::string coordinate_system = "LPS";  ///< "LPS" or "RAS"
  std::string units = "mm";               ///< "mm" or "m"
  std::vector<MarkupPoint> points;        ///< at least one
};

/// Reads a `.mrk.json` or `.fcsv` file (chosen by the extension; `.json` reads as markups JSON).
/// @throws InputError naming the file and the line (`.fcsv`, JSON syntax errors) or the JSON
///   field path (`markups[0].controlPoints[2].position`), what was expected and what came.
MarkupPointList read_markups(const std::filesystem::path& path);

/// Writes a `.mrk.json` (full precision: the numbers read back to the same doubles).
void write_markups_json(const std::filesystem::path& path, const MarkupPointList& list);

/// Writes a legacy `.fcsv` (version 4.11 header, `# CoordinateSystem = LPS|RAS`, 17 digits).
void write_markups_fcsv(const std::filesystem::path& path, const MarkupPointList& list);

}  // namespace hyplan::scene
