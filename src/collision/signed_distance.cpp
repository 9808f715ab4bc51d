#include "hyplan/collision/signed_distance.hpp"

#include <cmath>
#include <cstdint>
#include <limits>
#include <unordered_map>

#include "hyplan/core/check.hpp"

namespace hyplan {

void MeshSignedDistance::build(ConstRef<MatX3> V, const MatX3i& F, const std::string& what) {
  const TriangleMesh mesh{V, F};
  require_closed_manifold(mesh, what);
  orientation_ = mesh_check(mesh).signed_volume >= 0.0 ? 1.0 : -1.0;

  // undirected edge ids per face edge
  std::unordered_map<std::uint64_t, int> ids;
  ids.reserve(size_t(3 * F.rows()));
  face_edges_.assign(size_t(F.rows()), {-1, -1, -1});
  for (int t = 0; t < F.rows(); ++t)
    for (int e = 0; e < 3; ++e) {
      const int a = F(t, e), b = F(t, (e + 1) % 3);
      const auto key = (std::uint64_t(std::min(a, b)) << 32) | std::uint64_t(std::max(a, b));
      face_edges_[size_t(t)][size_t(e)] = ids.try_emplace(key, int(ids.size())).first->second;
    }
  face_n_.resize(F.rows(), 3);
  edge_n_.resize(Eigen::Index(ids.size()), 3);
  vertex_n_.resize(V.rows(), 3);
  bvh_.build(V, F);
  update_normals();
}

void MeshSignedDistance::refit(ConstRef<MatX3> V) {
  bvh_.refit(V);
  update_normals();
}

void MeshSignedDistance::update_normals() {
  const MatX3& V = bvh_.vertices();
  const MatX3i& F = bvh_.faces();
  edge_n_.setZero();
  vertex_n_.setZero();
  for (int t = 0; t < F.rows(); ++t) {
    const Vec3 n = bvh_.face_normal(t);
    face_n_.row(t) = n.transpose();
    for (int k = 0; k < 3; ++k) {
      edge_n_.row(face_edges_[size_t(t)][size_t(k)]) += n.transpose();
      // the face's interior angle at vertex k weights its normal there
      const Vec3 p = V.row(F(t, k)).transpose();
      const Vec3 u = V.row(F(t, (k + 1) % 3)).transpose() - p;
      const Vec3 w = V.row(F(t, (k + 2) % 3)).transpose() - p;
      const double angle = std::atan2(u.cross(w).norm(), u.dot(w));
      vertex_n_.row(F(t, k)) += angle * n.transpose();
    }
  }
}

bool MeshSignedDistance::signed_distance(const Vec3& p, double max_distance, double& sd,
                                         TriangleHit* hit) const {
  TriangleHit h;
  if (!bvh_.closest(p, max_distance, h)) return false;
  const MatX3i& F = bvh_.faces();
  const int t = h.triangle;
  Vec3 n = Vec3::Zero();
  switch (h.region) {
    case TriangleRegion::kFace:
      n = face_n_.row(t).transpose();
      break;
    case TriangleRegion::kEdgeAB:
      n = edge_n_.row(face_edges_[size_t(t)][0]).transpose();
      break;
    case TriangleRegion::kEdgeBC:
      n = edge_n_.row(face_edges_[size_t(t)][1]).transpose();
      break;
    case TriangleRegion::kEdgeCA:
      n = edge_n_.row(face_edges_[size_t(t)][2]).transpose();
      break;
    case TriangleRegion::kVertexA:
      n = vertex_n_.row(F(t, 0)).transpose();
      break;
    case TriangleRegion::kVertexB:
      n = vertex_n_.row(F(t, 1)).transpose();
      break;
    case TriangleRegion::kVertexC:
      n = vertex_n_.row(F(t, 2)).transpose();
      break;
  }
  const double d = std::sqrt(h.squared_distance);
  sd = (orientation_ * n.dot(p - h.point) < 0.0) ? -d : d;
  if (hit) *hit = h;
  return true;
}

double MeshSignedDistance::signed_distance(const Vec3& p) const {
  double sd = 0.0;
  const bool found = signed_distance(p, std::numeric_limits<double>::infinity(), sd);
  HYPLAN_DEMAND(found);
  return sd;
}

double winding_number(ConstRef<MatX3> V, const MatX3i& F, const Vec3& p) {
  double sum = 0.0;
  for (int t = 0; t < F.rows(); ++t) {
    const Vec3 a = V.row(F(t, 0)).transpose() - p, b = V.row(F(t, 1)).transpose() - p,
               c = V.row(F(t, 2)).transpose() - p;
    const double la = a.norm(), lb = b.norm(), lc = c.norm();
    // solid angle of the triangle seen from p (Van Oosterom & Strackee)
    sum += 2.0 * std::atan2(a.dot(b.cross(c)),
                            la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb);
  }
  return sum / (4.0 * M_PI);
}

}  // namespace hyplan
