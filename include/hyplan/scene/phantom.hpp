#pragma once
/// @file phantom.hpp
/// A procedural pelvic phantom (issue 4, paper section III-A / Fig. 6): rectum, prostate, bladder,
/// pubic bone and four lesion targets, sized like an adult male pelvis (figures and their sources
/// in docs/phantom.md).
///
/// Frame: the patient frame P of DESIGN.md §2c, metres. x is the insertion axis (cranial +x; the
/// anal verge is at x = rectum_x_begin), z up = anterior, y = z × x = the patient's right. The
/// rectum axis is the x axis (y = z = 0).
///
/// Orientation: every closed mesh is consistently oriented with outward normals (positive signed
/// volume, face (i,j,k) normal (V_j − V_i) × (V_k − V_i)). For the rectum, a closed tube shell
/// (the wall tissue), "outward" means that its inner surface faces the lumen: the inner-wall
/// triangles' normals point towards the rectum axis, as the contact module wants
/// (docs/collision.md: wall normals point into the lumen, no flip). `rectum_wall` is that inner
/// surface alone, an open tube with the same inward-facing normals.

#include <filesystem>
#include <string>
#include <vector>

#include "hyplan/io/triangle_mesh.hpp"

namespace hyplan {

/// A lesion sphere in the prostate (a biopsy target).
struct PhantomTarget {
  std::string name;
  Vec3 p_PC = Vec3::Zero();  ///< centre in the patient frame P [m]
  double radius = 0.005;     ///< [m]
};

/// An ellipsoid-like closed surface: centre c, semi-axes (a, b, c_up) along x, y, +z, a different
/// semi-axis below the centre (c_down, the posterior side), and a linear taper of the y/z section
/// along x: a point of the unit sphere (u, v, w) maps to
///   c + (a u, b (1 + taper u) v, c_± (1 + taper u) w),   c_± = c_up for w ≥ 0, c_down for w < 0.
/// Tessellated as a latitude-longitude grid with its poles on the x axis (n_rings rings between
/// the poles, n_around vertices per ring).
struct OvoidSpec {
  Vec3 centre = Vec3::Zero();
  Vec3 semi_axes = Vec3(0.01, 0.01, 0.01);  ///< (a, b, c_up) [m]
  double semi_axis_z_down = -1.0;           ///< c_down [m]; ≤ 0 → c_up (a plain ellipsoid)
  double taper = 0.0;                       ///< |taper| < 1; > 0 widens the +x end
  int n_around = 32;
  int n_rings = 23;
};

/// Closed, outward-oriented surface of an OvoidSpec.
/// @throws InputError for non-positive semi-axes, |taper| ≥ 1, n_around < 3, n_rings < 1.
TriangleMesh make_ovoid_surface(const OvoidSpec& spec);

/// Volume of the smooth (untessellated) ovoid [m³]: (2π/3) a b (c_up + c_down) (1 + taper²/5).
double ovoid_volume(const OvoidSpec& spec);

struct PhantomParams {
  // rectum: a straight tube shell along x, centred on the x axis
  double rectum_inner_radius = 0.013;     ///< lumen radius [m] (probe radius 10 mm)
  double rectum_wall_thickness = 0.0035;  ///< [m]
  double rectum_x_begin = -0.06;          ///< anal verge / entry [m]
  double rectum_x_end = 0.08;             ///< [m]
  int rectum_n_around = 32;
  int rectum_n_along = 28;

  // prostate: an ovoid; its centre z follows from the gap to the rectum's outer wall
  double prostate_centre_x = 0.03;
  double prostate_centre_y = 0.0;
  Vec3 prostate_semi_axes = Vec3(0.018, 0.022, 0.016);  ///< (length/2, width/2, anterior AP) [m]
  double prostate_semi_axis_posterior = 0.014;          ///< posterior AP semi-axis [m]
  double prostate_taper = 0.1;                          ///< base (+x) wider than apex
  double prostate_rectum_gap = 0.005;  ///< posterior surface ↔ rectum outer wall (Denonvilliers)
  int organ_n_around = 32;
  int organ_n_rings = 23;

  // bladder: an ellipsoid cranial and anterior to the prostate
  Vec3 bladder_centre = Vec3(0.075, 0.0, 0.06);
  Vec3 bladder_semi_axes = Vec3(0.03, 0.035, 0.028);

  // pubic bone: a tube of circular section swept along an arc in the y–z plane (concave
  // downwards, the symphysis at its top) with hemispherical end caps
  Vec3 pubic_top = Vec3(0.02, 0.0, 0.085);  ///< centre of the tube at the symphysis [m]
  double pubic_arc_radius = 0.06;           ///< radius of the arc [m]
  double pubic_half_angle = 0.7;            ///< half opening of the arc [rad]
  double pubic_tube_radius = 0.008;         ///< [m]
  int pubic_n_along = 24;

  /// Lesion targets; empty → the four defaults of default_phantom_targets().
  std::vector<PhantomTarget> targets;
};

/// The four default lesions T1–T4 (docs/phantom.md): three posterior (peripheral zone) lesions
/// spread over both lobes and base/apex, and T4 anterior (z = 0.046), the one needing a bed move.
std::vector<PhantomTarget> default_phantom_targets();

struct Phantom {
  TriangleMesh rectum;       ///< closed tube shell (wall tissue), outward ⇒ inner surface faces the lumen
  TriangleMesh rectum_wall;  ///< inner wall alone, open at both ends, normals into the lumen
  TriangleMesh prostate;     ///< closed, outward
  TriangleMesh bladder;      ///< closed, outward
  TriangleMesh pubic_bone;   ///< closed, outward
  std::vector<PhantomTarget> targets;
  OvoidSpec prostate_spec;   ///< the prostate's smooth shape (for volumes and tests)
};

/// Builds the phantom. @throws InputError for inconsistent parameters (non-positive sizes, a
/// prostate or bladder intersecting the rectum shell, too few facets).
Phantom make_pelvic_phantom(const PhantomParams& params = {});

/// Writes rectum, rectum_wall, prostate, bladder, pubic_bone as `<name>.<format>` (format "stl"
/// (binary), "obj" or "ply") and targets.json into `dir` (created if missing):
///   {"format": 1, "frame": "P", "units": "m",
///    "targets": [{"name": "T1", "center": [x, y, z], "radius": 0.005}, ...]}
/// @return the written paths, in that order.
/// @throws InputError if the directory cannot be created or a file cannot be written, or for an
///         unknown format.
std::vector<std::filesystem::path> write_phantom(const Phantom& phantom,
                                                 const std::filesystem::path& dir,
                                                 const std::string& format = "stl");

/// Reads a targets.json written by write_phantom.
/// @throws InputError naming the file and the field.
std::vector<PhantomTarget> read_phantom_targets(const std::filesystem::path& path);

}  // namespace hyplan
