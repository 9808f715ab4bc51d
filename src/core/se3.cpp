#include "hyplan/core/se3.hpp"

#include <cmath>

namespace hyplan {

Mat3 skew(const Vec3& w) {
  Mat3 S;
  S << 0.0, -w.z(), w.y(), w.z(), 0.0, -w.x(), -w.y(), w.x(), 0.0;
  return S;
}

Vec3 unskew(const Mat3& M) {
  return 0.5 * Vec3(M(2, 1) - M(1, 2), M(0, 2) - M(2, 0), M(1, 0) - M(0, 1));
}

Mat3 so3_exp(const Vec3& w) {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // R = I + a [w]x + b [w]x^2
  if (t < 1e-8) {
    a = 1.0 - t2 / 6.0;
    b = 0.5 - t2 / 24.0;
  } else {
    a = std::sin(t) / t;
    b = (1.0 - std::cos(t)) / t2;
  }
  const Mat3 W = skew(w);
  return Mat3::Identity() + a * W + b * W * W;
}

Vec3 so3_log(const Mat3& R) {
  // Through the quaternion: numerically well conditioned over the whole range, including
  // angles near pi where the (tr R - 1)/2 formula loses all accuracy.
  Quat q(R);
  q.normalize();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const Vec3 v = q.vec();
  const double s = v.norm();
  if (s < 1e-12) return 2.0 * v;  // small angle: w ~ 2 v
  const double angle = 2.0 * std::atan2(s, q.w());
  return (angle / s) * v;
}

Mat3 so3_left_jacobian(const Vec3& w) {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double a, b;  // J = I + a [w]x + b [w]x^2
  if (t < 1e-6) {
    a = 0.5 - t2 / 24.0;
    b = 1.0 / 6.0 - t2 / 120.0;
  } else {
    a = (1.0 - std::cos(t)) / t2;
    b = (t - std::sin(t)) / (t2 * t);
  }
  const Mat3 W = skew(w);
  return Mat3::Identity() + a * W + b * W * W;
}

Mat3 so3_left_jacobian_inverse(const Vec3& w) {
  const double t2 = w.squaredNorm();
  const double t = std::sqrt(t2);
  double b;  // J^-1 = I - 0.5 [w]x + b [w]x^2
  if (t < 1e-6) {
    b = 1.0 / 12.0 + t2 / 720.0;
  } else {
    b = (1.0 - t * std::sin(t) / (2.0 * (1.0 - std::cos(t)))) / t2;
  }
  const Mat3 W = skew(w);
  return Mat3::Identity() - 0.5 * W + b * W * W;
}

SE3 se3_exp(const Vec6& xi) {
  const Vec3 v = xi.head<3>();
  const Vec3 w = xi.tail<3>();
  SE3 X = SE3::Identity();
  X.linear() = so3_exp(w);
  X.translation() = so3_left_jacobian(w) * v;
  return X;
}

Vec6 se3_log(const SE3& X) {
  Vec6 xi;
  const Vec3 w = so3_log(X.linear());
  xi.tail<3>() = w;
  xi.head<3>() = so3_left_jacobian_inverse(w) * X.translation();
  return xi;
}

Quat quat_exp(const Vec3& w) {
  const double t = w.norm();
  const double half = 0.5 * t;
  // sin(t/2)/t with its Taylor expansion near 0
  const double k = t < 1e-8 ? 0.5 - t * t / 48.0 : std::sin(half) / t;
  return Quat(std::cos(half), k * w.x(), k * w.y(), k * w.z());
}

Quat quat_integrate_world(const Quat& q, const Vec3& w, double dt) {
  Quat r = quat_exp(w * dt) * q;
  r.normalize();
  return r;
}

Quat quat_integrate_body(const Quat& q, const Vec3& w, double dt) {
  Quat r = q * quat_exp(w * dt);
  r.normalize();
  return r;
}

Quat quat_canonical(const Quat& q) {
  Quat r = q;
  if (r.w() < 0) r.coeffs() = -r.coeffs();
  return r;
}

bool is_rotation(const Mat3& R, double tol) {
  if (!R.allFinite()) return false;
  return (R.transpose() * R - Mat3::Identity()).cwiseAbs().maxCoeff() <= tol &&
         std::abs(R.determinant() - 1.0) <= tol;
}

}  // namespace hyplan
