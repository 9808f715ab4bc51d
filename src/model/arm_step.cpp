#include "hyplan/model/arm_step.hpp"

#include <Eigen/Cholesky>

#include "hyplan/core/check.hpp"

namespace hyplan {

ArmStepResult step_arm(const HybridArm& arm, ArmState& s, double h, const VecX* q_target,
                       ArmWorkspace& ws, ArmStepWorkspace& sws) {
  ArmStepResult r;
  const int k = arm.num_joints(), n = arm.num_dofs();
  if (q_target)
    HYPLAN_THROW_UNLESS(q_target->size() == k && q_target->allFinite(),
                        "joint targets: expected " << k << " finite values");
  r.status = arm.assemble(s, h, ws);
  if (!r.status.ok()) return r;
  // free motion
  sws.du_free.resize(n);
  ws.chol.solve(ws.b, sws.du_free);
  sws.du = sws.du_free;
  if (q_target) {
    // actuator rows through the Schur complement
    sws.Ht.setZero(n, k);
    for (int i = 0; i < k; ++i) sws.Ht(i, i) = 1.0;
    sws.X.resize(n, k);
    ws.chol.solve_multi(sws.Ht, sws.X);
    const MatX W = h * h * sws.X.topRows(k);
    const VecX delta0 = (s.q_r - *q_target) + h * (s.qd_r + sws.du_free.head(k));
    Eigen::LDLT<MatX> ldlt(0.5 * (W + W.transpose()));
    if (ldlt.info() != Eigen::Success || !ldlt.isPositive()) {
      r.status = {NumericStatus::not_spd, "actuator compliance W_aa is not positive definite"};
      return r;
    }
    r.lambda_a = -ldlt.solve(delta0);
    sws.du.noalias() += h * sws.X * r.lambda_a;
  }
  if (!sws.du.allFinite()) {
    r.status = {NumericStatus::not_finite, "velocity correction is not finite"};
    return r;
  }
  s.set_velocity(s.velocity() + sws.du);  // eq. 8
  arm.integrate_positions(s, h);           // eq. 9
  return r;
}

}  // namespace hyplan
