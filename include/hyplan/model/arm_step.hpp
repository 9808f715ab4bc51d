#pragma once
/// @file arm_step.hpp
/// The direct simulation loop of the hybrid arm alone (paper eq. 7–9), with the joints driven by
/// actuator constraints: one equality row per joint, H_a = [I_k 0 0], multipliers λ_a = joint
/// torques [N·m] (DESIGN.md §2b), solved through the Schur complement with the CHOLMOD factors:
///   A Δu = b + h H_aᵀ λ_a,   δ_a = δ⁰_a + W λ_a = 0,
///   δ⁰_a = (q_r − q_target) + h (q̇_r + Δu_free,r),   W = h² H_a A⁻¹ H_aᵀ.

#include "hyplan/model/hybrid_arm.hpp"

namespace hyplan {

struct ArmStepResult {
  StatusReport status;
  VecX lambda_a;  ///< joint torques of the actuator rows [N·m] (empty when the joints are free)
};

/// Scratch of step_arm (kept between frames: no reallocation once sized).
struct ArmStepWorkspace {
  VecX du_free, du;
  MatX Ht, X;  // H_aᵀ and A⁻¹ H_aᵀ
};

/// One frame of size h. q_target: prescribed joint coordinates at the end of the frame, or
/// nullptr for free (unactuated) joints.
ArmStepResult step_arm(const HybridArm& arm, ArmState& s, double h, const VecX* q_target,
                       ArmWorkspace& ws, ArmStepWorkspace& sws);

}  // namespace hyplan
