#include "hyplan/collision/probe_contact.hpp"

#include <algorithm>
#include <cmath>

#include "hyplan/core/check.hpp"

namespace hyplan {

MatX3 capsule_samples(const Vec3& p0, const Vec3& p1, int n) {
  HYPLAN_THROW_UNLESS(n >= 2, "capsule_samples: expected n ≥ 2, got " << n);
  MatX3 S(n, 3);
  for (int i = 0; i < n; ++i) {
    const double t = double(i) / double(n - 1);
    S.row(i) = ((1.0 - t) * p0 + t * p1).transpose();
  }
  return S;
}

namespace {
// The contact's normal and gap from its closest wall point c.p_wall: on the triangle's face, the
// face normal n and the plane gap n·(x − p) − r; on an edge or a vertex (ContactOptions::
// edge_normals), the direction from p to x (signed by the face's side) and the distance ±‖x − p‖ − r,
// the gradient and value of the distance to the triangle — the face plane's gap there would count
// the plane beyond the triangle's edge, which the probe does not touch.
void set_normal_gap(const Vec3& x, const Vec3& face_normal, TriangleRegion region, double radius,
                    const ContactOptions& opts, Contact& c) {
  const Vec3 d = x - c.p_wall;
  const double dn = d.norm();
  if (opts.edge_normals && region != TriangleRegion::kFace && dn > 1e-12 * (1.0 + radius)) {
    const double side = face_normal.dot(d) < 0 ? -1.0 : 1.0;
    c.normal = side * d / dn;
    c.gap = side * dn - radius;
    return;
  }
  c.normal = face_normal;
  c.gap = face_normal.dot(d) - radius;
}
}  // namespace

void detect_contacts(const TriangleBvh& wall, ConstRef<MatX3> samples, double radius,
                     const ContactOptions& opts, std::vector<Contact>& contacts) {
  HYPLAN_THROW_UNLESS(std::isfinite(radius) && radius >= 0.0,
                      "detect_contacts: radius: expected ≥ 0, got " << radius);
  HYPLAN_THROW_UNLESS(std::isfinite(opts.alarm_distance) && opts.alarm_distance >= 0.0,
                      "detect_contacts: alarm_distance: expected ≥ 0, got " << opts.alarm_distance);
  HYPLAN_THROW_UNLESS(samples.allFinite(), "detect_contacts: expected finite probe sample points");
  contacts.clear();
  const double reach = opts.alarm_distance + radius;
  const double sign = opts.flip_normals ? -1.0 : 1.0;
  HYPLAN_THROW_UNLESS(opts.max_per_sample >= 1,
                      "detect_contacts: max_per_sample: expected ≥ 1, got " << opts.max_per_sample);
  const double cos_side = std::cos(opts.side_angle);
  thread_local TriangleBvh::SideScratch scratch;  // kept between calls: no per-frame allocation
  thread_local std::vector<TriangleHit> sides;
  for (int i = 0; i < samples.rows(); ++i) {
    const Vec3 x = samples.row(i).transpose();
    if (opts.max_per_sample > 1) {
      // the nearest wall point, then the nearest of a triangle facing at least side_angle away
      // from every side taken, and so on (TriangleBvh::nearest_sides)
      wall.nearest_sides(x, reach, opts.max_per_sample, cos_side, sign, scratch, sides);
      for (const TriangleHit& h : sides) {
        Contact c;
        c.sample = i;
        c.triangle = h.triangle;
        c.bary = h.bary;
        c.p_wall = h.point;
        set_normal_gap(x, sign * wall.face_normal(h.triangle), h.region, radius, opts, c);
        contacts.push_back(c);
      }
      continue;
    }
    TriangleHit hit;
    if (!wall.closest(x, reach, hit)) continue;
    Contact c;
    c.sample = i;
    c.triangle = hit.triangle;
    c.bary = hit.bary;
    c.p_wall = hit.point;
    set_normal_gap(x, sign * wall.face_normal(hit.triangle), hit.region, radius, opts, c);
    contacts.push_back(c);
  }
  if (!opts.one_contact_per_triangle || contacts.size() < 2) return;

  // per triangle keep the smallest gap, then restore sample order (in-place sorts, no allocation)
  std::sort(contacts.begin(), contacts.end(), [](const Contact& a, const Contact& b) {
    if (a.triangle != b.triangle) return a.triangle < b.triangle;
    if (a.gap != b.gap) return a.gap < b.gap;
    return a.sample < b.sample;
  });
  auto last = std::unique(contacts.begin(), contacts.end(), [](const Contact& a, const Contact& b) {
    return a.triangle == b.triangle;
  });
  contacts.erase(last, contacts.end());
  std::sort(contacts.begin(), contacts.end(),
            [](const Contact& a, const Contact& b) { return a.sample < b.sample; });
}

}  // namespace hyplan
