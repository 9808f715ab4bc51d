#pragma once
/// @file se3.hpp
/// SO(3)/SE(3) helpers. Twists are 6-vectors [v; w] (linear first, then angular), matching the
/// row order of KDL's geometric Jacobian (vx, vy, vz, wx, wy, wz).

#include "hyplan/core/types.hpp"

namespace hyplan {

/// [w]x such that skew(w) * v = w.cross(v).
Mat3 skew(const Vec3& w);
/// Inverse of skew for the skew-symmetric part of M: returns 0.5 * (M - M^T) as a vector.
Vec3 unskew(const Mat3& M);

/// Rodrigues: R = exp([w]x). Accurate near w = 0 (Taylor expansion below 1e-8 rad).
Mat3 so3_exp(const Vec3& w);
/// Rotation vector w with |w| <= pi such that exp([w]x) = R. R must be a rotation matrix.
/// Accurate near the identity and near |w| = pi.
Vec3 so3_log(const Mat3& R);
/// Left Jacobian of SO(3): d/dt exp([w]x) = [J_l(w) dw/dt]x exp([w]x).
Mat3 so3_left_jacobian(const Vec3& w);
/// Inverse of the left Jacobian.
Mat3 so3_left_jacobian_inverse(const Vec3& w);

/// exp of a twist xi = [v; w] in se(3): the rigid transform reached after unit time.
SE3 se3_exp(const Vec6& xi);
/// log of a rigid transform: xi with se3_exp(xi) = X.
Vec6 se3_log(const SE3& X);

/// Quaternion from a rotation vector (unit, w >= 0 only when |w| <= pi).
Quat quat_exp(const Vec3& w);
/// Advance an orientation by a world-frame angular velocity w over dt: q <- exp(w dt) * q,
/// renormalized so that it stays unit to round-off.
Quat quat_integrate_world(const Quat& q, const Vec3& w, double dt);
/// Same with a body-frame angular velocity: q <- q * exp(w dt).
Quat quat_integrate_body(const Quat& q, const Vec3& w, double dt);
/// Canonical sign (w >= 0) for quaternions used in outputs.
Quat quat_canonical(const Quat& q);

/// Is R a rotation matrix to tolerance tol (orthonormal, det +1)?
bool is_rotation(const Mat3& R, double tol = 1e-9);

}  // namespace hyplan
