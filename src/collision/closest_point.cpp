#include "hyplan/collision/closest_point.hpp"

#include <algorithm>

namespace hyplan {

double closest_point_on_segment(const Vec3& p, const Vec3& a, const Vec3& b, Vec3& point) {
  const Vec3 ab = b - a;
  const double l2 = ab.squaredNorm();
  double t = 0.0;
  if (l2 > 0.0) t = std::clamp((p - a).dot(ab) / l2, 0.0, 1.0);
  point = a + t * ab;
  return t;
}

namespace {

// zero-area triangle: the best of its three edges
ClosestPoint degenerate_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  ClosestPoint best;
  best.squared_distance = -1.0;
  const Vec3* v[3] = {&a, &b, &c};
  const TriangleRegion edge[3] = {TriangleRegion::kEdgeAB, TriangleRegion::kEdgeBC,
                                  TriangleRegion::kEdgeCA};
  for (int e = 0; e < 3; ++e) {
    Vec3 q;
    const double t = closest_point_on_segment(p, *v[e], *v[(e + 1) % 3], q);
    const double d2 = (p - q).squaredNorm();
    if (best.squared_distance < 0.0 || d2 < best.squared_distance) {
      best.point = q;
      best.squared_distance = d2;
      best.bary.setZero();
      best.bary[e] = 1.0 - t;
      best.bary[(e + 1) % 3] = t;
      best.region = edge[e];
    }
  }
  return best;
}

}  // namespace

ClosestPoint closest_point_on_triangle(const Vec3& p, const Vec3& a, const Vec3& b, const Vec3& c) {
  ClosestPoint r;
  const Vec3 ab = b - a, ac = c - a;
  auto finish = [&](double u, double v, double w, TriangleRegion region) {
    r.bary = Vec3(u, v, w);
    r.point = u * a + v * b + w * c;
    r.squared_distance = (p - r.point).squaredNorm();
    r.region = region;
    return r;
  };

  // vertex a: p − a points away from both edges leaving a
  const Vec3 ap = p - a;
  const double d1 = ab.dot(ap), d2 = ac.dot(ap);
  if (d1 <= 0.0 && d2 <= 0.0) return finish(1, 0, 0, TriangleRegion::kVertexA);

  // vertex b
  const Vec3 bp = p - b;
  const double d3 = ab.dot(bp), d4 = ac.dot(bp);
  if (d3 >= 0.0 && d4 <= d3) return finish(0, 1, 0, TriangleRegion::kVertexB);

  // edge ab: between the two vertex slabs and outside the face across ab
  // (vc is the signed area coordinate of c, scaled by |ab × ac|²)
  const double vc = d1 * d4 - d3 * d2;
  // (each edge's denominator is its squared length: zero for a collapsed edge, which the
  // degenerate path handles — 0/0 here would give NaN)
  if (vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0) {
    if (!(d1 - d3 > 0.0)) return degenerate_triangle(p, a, b, c);
    const double t = d1 / (d1 - d3);
    return finish(1 - t, t, 0, TriangleRegion::kEdgeAB);
  }

  // vertex c
  const Vec3 cp = p - c;
  const double d5 = ab.dot(cp), d6 = ac.dot(cp);
  if (d6 >= 0.0 && d5 <= d6) return finish(0, 0, 1, TriangleRegion::kVertexC);

  // edge ca
  const double vb = d5 * d2 - d1 * d6;
  if (vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0) {
    if (!(d2 - d6 > 0.0)) return degenerate_triangle(p, a, b, c);
    const double t = d2 / (d2 - d6);
    return finish(1 - t, 0, t, TriangleRegion::kEdgeCA);
  }

  // edge bc
  const double va = d3 * d6 - d5 * d4;
  if (va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0) {
    if (!((d4 - d3) + (d5 - d6) > 0.0)) return degenerate_triangle(p, a, b, c);
    const double t = (d4 - d3) / ((d4 - d3) + (d5 - d6));
    return finish(0, 1 - t, t, TriangleRegion::kEdgeBC);
  }

  // face: va + vb + vc = |ab × ac|²
  const double sum = va + vb + vc;
  if (!(sum > 0.0)) return degenerate_triangle(p, a, b, c);
  const double v = vb / sum, w = vc / sum;
  return finish(1 - v - w, v, w, TriangleRegion::kFace);
}

}  // namespace hyplan
