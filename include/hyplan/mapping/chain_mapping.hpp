#pragma once
/// @file chain_mapping.hpp
/// Chain mapping q_r → X_WE: joint coordinates of a serial chain to the pose of its end-effector
/// frame E in world W (DESIGN.md §2 "Robot"), with the 6×k Jacobian and its transpose product.
///
/// E is the chain's tip frame T offset by a constant X_TE; the chain's base frame B is placed in W
/// by a constant X_WB (the scene's robot base pose). Twists and wrenches are 6-vectors [linear;
/// angular] expressed in W with E's origin as reference point:
///   [v_WE; w_WE] = J(q) q̇,   τ = J(q)ᵀ [f; m]  (force f and moment m about E's origin, in W).
/// The perturbation that J describes is X_WE(q + δq) ≈ (p_WE + J_v δq, exp([J_w δq]×) R_WE).

#include "hyplan/core/types.hpp"
#include "hyplan/kinematics/serial_chain.hpp"

namespace hyplan::mapping {

class ChainMapping {
 public:
  explicit ChainMapping(kinematics::SerialChain chain, const SE3& X_WB = SE3::Identity(),
                        const SE3& X_TE = SE3::Identity());

  const kinematics::SerialChain& chain() const { return chain_; }
  const SE3& X_WB() const { return X_WB_; }
  const SE3& X_TE() const { return X_TE_; }
  /// k, the number of joint coordinates.
  int in_size() const { return chain_.num_joints(); }

  /// A ChainData sized for this chain (the workspace of apply/jacobian).
  kinematics::ChainData make_data() const { return kinematics::ChainData(chain_); }

  /// X_WE(q); runs forward kinematics into `data` (validates q: InputError).
  SE3 apply(ConstRef<VecX> q, kinematics::ChainData& data) const;
  /// X_WE of the configuration last passed to apply().
  SE3 pose(const kinematics::ChainData& data) const;

  /// 6×k Jacobian at the configuration last passed to apply(), dense.
  void jacobian_dense(const kinematics::ChainData& data, MatX& J) const;
  /// Same as a sparse matrix whose pattern is all 6×k entries (constant across configurations, so
  /// that a symbolic factorization downstream never sees a changing pattern).
  SpMat jacobian(const kinematics::ChainData& data) const;
  /// τ = Jᵀ w for a wrench w = [f; m] at E's origin, in W [N, N·m] → k-vector [N·m or N].
  VecX apply_jt(const kinematics::ChainData& data, const Vec6& w) const;

 private:
  kinematics::SerialChain chain_;
  SE3 X_WB_;
  SE3 X_TE_;
};

}  // namespace hyplan::mapping
