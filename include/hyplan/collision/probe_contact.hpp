#pragma once
/// @file probe_contact.hpp
/// Probe-vs-rectum-wall contact detection (DESIGN.md §2b contact rows, §3 step 3).
///
/// Probe collision shape: sample points x_i with one radius r — either the centres of a capsule
/// (points along its axis segment, r = capsule radius) or the vertices of a probe mesh (r = 0).
///
/// Wall orientation convention: the normal n of a wall triangle (i, j, k) is its face normal
/// (V_j − V_i) × (V_k − V_i), normalized, which must point from the wall INTO THE LUMEN (the side
/// the probe is on). A rectum tube meshed with inward-facing triangles uses it as is; a closed
/// lumen surface with the usual outward orientation (positive signed volume, see mesh_check) needs
/// ContactOptions::flip_normals = true.
///
/// Gap: δ = n·(x_i − x_wall) − r, with x_wall the closest point of the wall to x_i and n the face
/// normal (or, with ContactOptions::edge_normals, the direction from an edge or vertex closest
/// point to x_i). δ > 0 is separation, δ < 0 penetration.

#include <vector>

#include "hyplan/collision/triangle_bvh.hpp"
#include "hyplan/core/types.hpp"

namespace hyplan {

struct ContactOptions {
  /// A sample is in contact when its surface is within this distance of the wall, i.e. when the
  /// wall is within alarm_distance + r of its centre [m]. Penetrations deeper than that are missed:
  /// keep it above the per-frame motion.
  double alarm_distance = 0.005;
  /// Use −(face normal) (for walls whose triangles face away from the lumen).
  bool flip_normals = false;
  /// Keep only the contact with the smallest gap among those sharing a wall triangle
  /// (ties → smaller sample index).
  bool one_contact_per_triangle = false;
  /// Contacts kept per sample: 1 keeps the closest wall point only; more keeps, in increasing
  /// distance, the closest point of each wall side whose normal is at least `side_angle` away from
  /// those already kept (a probe in a narrow lumen touches the wall on several sides: one contact
  /// per sample would let the frame push the probe through the side it does not see).
  int max_per_sample = 1;
  double side_angle = 1.0471975511965976;  ///< [rad] (60°)
  /// A closest point on a triangle's edge or vertex takes the direction to the sample as its
  /// normal and the distance as its gap (the distance to the triangle and its gradient, so the
  /// frame's linearized gap is first-order exact); false: the face normal and the face plane's
  /// gap everywhere, which counts the plane beyond the triangle's edges (a probe rolling off a
  /// triangle is pushed by a plane it does not touch).
  bool edge_normals = true;
};

struct Contact {
  int sample = -1;              ///< probe sample index (row of the sample points)
  int triangle = -1;            ///< wall triangle index (row of the wall faces)
  Vec3 bary = Vec3::Zero();     ///< barycentric coordinates of x_wall on that triangle
  Vec3 p_wall = Vec3::Zero();   ///< x_wall [m]
  Vec3 normal = Vec3::UnitZ();  ///< unit n, wall → lumen (zero if the triangle has collapsed)
  double gap = 0.0;             ///< δ = n·(x_i − x_wall) − r [m]
};

/// Capsule sample centres: n ≥ 2 points evenly spaced on the segment from p0 to p1 (both ends
/// included). @throws InputError if n < 2.
MatX3 capsule_samples(const Vec3& p0, const Vec3& p1, int n);

/// For each sample, the closest wall point within alarm_distance + radius — or, with
/// max_per_sample > 1, the closest point of each wall side (TriangleBvh::nearest_sides), nearest
/// first — in increasing sample order. The wall is the BVH at its last refit.
/// `contacts` is cleared first; its capacity is reused (no allocation once it is large enough).
/// @param samples  #S×3 sample centres x_i in the wall's frame [m]
/// @param radius   r ≥ 0 [m]
/// @throws InputError on negative radius / alarm distance or non-finite samples.
void detect_contacts(const TriangleBvh& wall, ConstRef<MatX3> samples, double radius,
                     const ContactOptions& opts, std::vector<Contact>& contacts);

}  // namespace hyplan
