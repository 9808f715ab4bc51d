#include "hyplan/scene/image_frame.hpp"

#include "hyplan/core/check.hpp"

namespace hyplan::scene {

double unit_scale(const std::string& units) {
  if (units == "m") return 1.0;
  if (units == "mm") return 1e-3;
  HYPLAN_THROW_UNLESS(false, "image units: expected m or mm, got '" << units << "'");
}

std::string image_frame_label(const ImageFrameSpec& frame) {
  return frame.coordinates + " " + frame.units;
}

Vec3 image_to_patient(const ImageFrameSpec& frame, const Vec3& p_I) {
  return frame.X_PI * Vec3(unit_scale(frame.units) * p_I);
}

Vec3 patient_to_image(const ImageFrameSpec& frame, const Vec3& p_P) {
  return Vec3(frame.X_PI.inverse() * p_P) / unit_scale(frame.units);
}

Vec3 markup_to_image(const ImageFrameSpec& frame, const MarkupPointList& list, const Vec3& p,
                     const std::string& what) {
  // units: only the ratio matters, and mm → mm must stay exact (factor 1)
  const double s =
      list.units == frame.units ? 1.0 : unit_scale(list.units) / unit_scale(frame.units);
  Vec3 q = s * p;
  if (frame.coordinates == "P") {
    HYPLAN_THROW_UNLESS(list.coordinate_system == "LPS",
                        what << ": expected LPS coordinates (patient.image_coordinates is P: the "
                                "points are taken as written), got a RAS point list; set "
                                "patient.image_coordinates to RAS or LPS with an image_to_patient");
    return q;
  }
  // LPS ↔ RAS: the same anatomical axes with x and y reversed
  if (list.coordinate_system != frame.coordinates) {
    q.x() = -q.x();
    q.y() = -q.y();
  }
  return q;
}

TriangleMesh read_mesh_in_patient_frame(const std::string& path, const ImageFrameSpec& frame) {
  MeshReadOptions opts;
  opts.scale = unit_scale(frame.units);
  TriangleMesh m = read_triangle_mesh(path, opts);
  const Mat3 R = frame.X_PI.linear();
  const Vec3 t = frame.X_PI.translation();
  for (Eigen::Index i = 0; i < m.V.rows(); ++i)
    m.V.row(i) = (R * m.V.row(i).transpose() + t).transpose();
  return m;
}

}  // namespace hyplan::scene
