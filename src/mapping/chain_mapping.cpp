#include "hyplan/mapping/chain_mapping.hpp"

namespace hyplan::mapping {

using kinematics::ChainData;

ChainMapping::ChainMapping(kinematics::SerialChain chain, const SE3& X_WB, const SE3& X_TE)
    : chain_(std::move(chain)), X_WB_(X_WB), X_TE_(X_TE) {}

SE3 ChainMapping::apply(ConstRef<VecX> q, ChainData& data) const {
  kinematics::forward_kinematics(chain_, q, data);
  return pose(data);
}

SE3 ChainMapping::pose(const ChainData& data) const {
  return X_WB_ * data.X_BT * X_TE_;
}

void ChainMapping::jacobian_dense(const ChainData& data, MatX& J) const {
  const Vec3 p_BE = data.X_BT * X_TE_.translation();
  kinematics::point_jacobian(chain_, data, chain_.num_joints() - 1, p_BE, J);
  const Mat3& R = X_WB_.linear();
  for (Eigen::Index j = 0; j < J.cols(); ++j) {  // column by column: no aliasing temporary
    J.block<3, 1>(0, j) = (R * J.block<3, 1>(0, j)).eval();
    J.block<3, 1>(3, j) = (R * J.block<3, 1>(3, j)).eval();
  }
}

SpMat ChainMapping::jacobian(const ChainData& data) const {
  MatX J;
  jacobian_dense(data, J);
  const int k = in_size();
  SpMat S(6, k);
  S.reserve(Eigen::VectorXi::Constant(k, 6));
  for (int j = 0; j < k; ++j)
    for (int i = 0; i < 6; ++i) S.insert(i, j) = J(i, j);  // explicit zeros kept: fixed pattern
  S.makeCompressed();
  return S;
}

VecX ChainMapping::apply_jt(const ChainData& data, const Vec6& w) const {
  MatX J;
  jacobian_dense(data, J);
  return J.transpose() * w;
}

}  // namespace hyplan::mapping
