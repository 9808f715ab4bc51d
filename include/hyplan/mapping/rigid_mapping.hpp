#pragma once
/// @file rigid_mapping.hpp
/// Rigid mappings: points attached to a moving frame F (DESIGN.md §2, the rigidified layers of the
/// soft cylinder and the probe's collision points).
///
///   x_i = p_WF + R_WF r_i,   i = 0..N-1,   r_i (the rows of r_F, #N×3) fixed in F.
///
/// Point vectors are flattened node-major, x = (x0, y0, z0, x1, ...) of size 3N (the memory layout
/// of a row-major #N×3 MatX3). The frame's velocity is a world twist ξ = [v; ω] (6-vector, linear
/// first), so δx_i = v + ω × (R r_i) and the frame is updated with the exponential map:
///   p ← p + v h,  R ← exp([ω h]×) R   (integrate_frame).
///
/// Geometric stiffness: for fixed point forces f (3N), ∂(Jᵀf)/∂ξ = [[0, 0], [0, Σ [f_i]×[a_i]×]]
/// with a_i = R r_i. It is not symmetric in general (its symmetric part is the Hessian of the
/// potential −Σ f_i·x_i on SO(3), the skew rest comes from the non-commuting rotation tangents);
/// DESIGN.md §2: the caller decides whether to keep it (or its symmetric part) in A_q.

#include "hyplan/core/types.hpp"
#include "hyplan/mapping/chain_mapping.hpp"

namespace hyplan::mapping {

/// p ← p + v, R ← exp([ω]×) R for a twist increment ξ = [v; ω] (already multiplied by h); the
/// quaternion is renormalized so it stays unit to round-off however often this is applied.
void integrate_frame(Vec3& p_WF, Quat& q_WF, const Vec6& xi);

class RigidMapping {
 public:
  RigidMapping() = default;
  /// r_F: #N×3 offsets of the points in F [m].
  explicit RigidMapping(MatX3 r_F);
  /// Offsets from a rest configuration: r_i = X_WF0⁻¹ p_i for the rest points p_W0 (#N×3).
  static RigidMapping from_rest(const SE3& X_WF0, ConstRef<MatX3> p_W0);

  int num_points() const { return static_cast<int>(r_F_.rows()); }
  const MatX3& offsets() const { return r_F_; }

  /// x (3N) for the frame (p_WF, q_WF); q_WF must be a unit quaternion (InputError otherwise).
  VecX apply(const Vec3& p_WF, const Quat& q_WF) const;
  /// The same into x (3N entries; no allocation).
  void apply(const Vec3& p_WF, const Quat& q_WF, Ref<VecX> x) const;
  /// 3N×6 Jacobian w.r.t. the world twist [v; ω]: block i = [I₃, −[R r_i]×]. The pattern holds
  /// all 12 entries per point (including the zero diagonal of the skew block) at any rotation.
  SpMat jacobian(const Quat& q_WF) const;
  /// Jᵀ f = [Σ f_i; Σ (R r_i) × f_i] for point forces f (3N) [N] → wrench at F's origin in W.
  Vec6 apply_jt(const Quat& q_WF, ConstRef<VecX> f) const;
  /// ∂(Jᵀf)/∂ξ for fixed f (6×6, see the file comment).
  Mat6 geometric_stiffness(const Quat& q_WF, ConstRef<VecX> f) const;

 private:
  MatX3 r_F_;
};

/// Points attached to the end-effector frame E of a chain: x_i = X_WE(q) r_i, i.e. the
/// composition RigidMapping ∘ ChainMapping. J = J_rigid(R_WE) · J_chain(q) (3N×k).
class ChainRigidMapping {
 public:
  ChainRigidMapping(ChainMapping chain, RigidMapping rigid);

  const ChainMapping& chain_mapping() const { return chain_; }
  const RigidMapping& rigid_mapping() const { return rigid_; }
  int in_size() const { return chain_.in_size(); }
  int num_points() const { return rigid_.num_points(); }

  /// x (3N); runs forward kinematics into data.
  VecX apply(ConstRef<VecX> q, kinematics::ChainData& data) const;
  /// The same into x (3N entries; no allocation).
  void apply(ConstRef<VecX> q, kinematics::ChainData& data, Ref<VecX> x) const;
  /// 3N×k Jacobian at the configuration last passed to apply().
  SpMat jacobian(const kinematics::ChainData& data) const;
  /// τ = Jᵀ f (k) for point forces f (3N).
  VecX apply_jt(const kinematics::ChainData& data, ConstRef<VecX> f) const;
  /// ∂(Jᵀf)/∂q (k×k) for fixed f: the Hessian of Σ f_i·x_i(q), symmetric (q are plain joint
  /// coordinates). Exact for revolute, continuous and prismatic joints.
  MatX geometric_stiffness(const kinematics::ChainData& data, ConstRef<VecX> f) const;

 private:
  ChainMapping chain_;
  RigidMapping rigid_;
};

}  // namespace hyplan::mapping
