#include "hyplan/mapping/rigid_mapping.hpp"

#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"

namespace hyplan::mapping {

using kinematics::ChainData;
using kinematics::JointType;

namespace {

Mat3 checked_rotation(const Quat& q) {
  HYPLAN_THROW_UNLESS(std::isfinite(q.norm()) && std::abs(q.norm() - 1.0) < 1e-6,
                      "rigid mapping: expected a unit quaternion, got norm " << q.norm());
  return q.normalized().toRotationMatrix();
}

void check_size(ConstRef<VecX> f, int expected, const char* what) {
  HYPLAN_THROW_UNLESS(f.size() == expected,
                      what << ": expected a vector of size " << expected << ", got " << f.size());
}

}  // namespace

void integrate_frame(Vec3& p_WF, Quat& q_WF, const Vec6& xi) {
  p_WF += xi.head<3>();
  q_WF = quat_integrate_world(q_WF, xi.tail<3>(), 1.0);
}

RigidMapping::RigidMapping(MatX3 r_F) : r_F_(std::move(r_F)) {
  HYPLAN_THROW_UNLESS(r_F_.allFinite(), "rigid mapping: offsets must be finite");
}

RigidMapping RigidMapping::from_rest(const SE3& X_WF0, ConstRef<MatX3> p_W0) {
  MatX3 r(p_W0.rows(), 3);
  const SE3 X_FW = X_WF0.inverse();
  for (int i = 0; i < p_W0.rows(); ++i) r.row(i) = (X_FW * p_W0.row(i).transpose()).transpose();
  return RigidMapping(std::move(r));
}

VecX RigidMapping::apply(const Vec3& p_WF, const Quat& q_WF) const {
  VecX x(3 * num_points());
  apply(p_WF, q_WF, x);
  return x;
}

void RigidMapping::apply(const Vec3& p_WF, const Quat& q_WF, Ref<VecX> x) const {
  HYPLAN_THROW_UNLESS(x.size() == 3 * num_points(),
                      "rigid mapping apply: expected an output of size " << 3 * num_points());
  const Mat3 R = checked_rotation(q_WF);
  for (int i = 0; i < num_points(); ++i) x.segment<3>(3 * i) = p_WF + R * r_F_.row(i).transpose();
}

SpMat RigidMapping::jacobian(const Quat& q_WF) const {
  const Mat3 R = checked_rotation(q_WF);
  std::vector<Triplet> t;
  t.reserve(12 * num_points());
  for (int i = 0; i < num_points(); ++i) {
    const Mat3 A = -skew(R * r_F_.row(i).transpose());
    for (int c = 0; c < 3; ++c) {
      t.emplace_back(3 * i + c, c, 1.0);
      for (int d = 0; d < 3; ++d) t.emplace_back(3 * i + c, 3 + d, A(c, d));
    }
  }
  SpMat J(3 * num_points(), 6);
  J.setFromTriplets(t.begin(), t.end());  // zeros of the skew diagonal stay in the pattern
  return J;
}

Vec6 RigidMapping::apply_jt(const Quat& q_WF, ConstRef<VecX> f) const {
  check_size(f, 3 * num_points(), "rigid mapping apply_jt");
  const Mat3 R = checked_rotation(q_WF);
  Vec6 w = Vec6::Zero();
  for (int i = 0; i < num_points(); ++i) {
    const Vec3 fi = f.segment<3>(3 * i);
    w.head<3>() += fi;
    w.tail<3>() += (R * r_F_.row(i).transpose()).cross(fi);
  }
  return w;
}

Mat6 RigidMapping::geometric_stiffness(const Quat& q_WF, ConstRef<VecX> f) const {
  check_size(f, 3 * num_points(), "rigid mapping geometric_stiffness");
  const Mat3 R = checked_rotation(q_WF);
  Mat6 K = Mat6::Zero();
  // d/dθ [(R r) × f] with R ← exp([δθ]×) R: (δθ × a) × f = [f]× [a]× δθ
  for (int i = 0; i < num_points(); ++i)
    K.block<3, 3>(3, 3) += skew(f.segment<3>(3 * i)) * skew(R * r_F_.row(i).transpose());
  return K;
}

ChainRigidMapping::ChainRigidMapping(ChainMapping chain, RigidMapping rigid)
    : chain_(std::move(chain)), rigid_(std::move(rigid)) {}

VecX ChainRigidMapping::apply(ConstRef<VecX> q, ChainData& data) const {
  const SE3 X_WE = chain_.apply(q, data);
  return rigid_.apply(X_WE.translation(), Quat(X_WE.linear()));
}

void ChainRigidMapping::apply(ConstRef<VecX> q, ChainData& data, Ref<VecX> x) const {
  const SE3 X_WE = chain_.apply(q, data);
  rigid_.apply(X_WE.translation(), Quat(X_WE.linear()), x);
}

SpMat ChainRigidMapping::jacobian(const ChainData& data) const {
  const SE3 X_WE = chain_.pose(data);
  MatX Jc;
  chain_.jacobian_dense(data, Jc);
  const int k = in_size(), n = num_points();
  // rows of point i: J_v + ω × (R r_i) = J_v − [R r_i]× J_w; dense (every joint moves every point
  // of E), so the pattern is all 3N×k entries at any configuration
  SpMat S(3 * n, k);
  S.reserve(Eigen::VectorXi::Constant(k, 3 * n));
  for (int j = 0; j < k; ++j) {
    const Vec3 v = Jc.block<3, 1>(0, j), w = Jc.block<3, 1>(3, j);
    for (int i = 0; i < n; ++i) {
      const Vec3 c = v + w.cross(X_WE.linear() * rigid_.offsets().row(i).transpose());
      for (int d = 0; d < 3; ++d) S.insert(3 * i + d, j) = c(d);
    }
  }
  S.makeCompressed();
  return S;
}

VecX ChainRigidMapping::apply_jt(const ChainData& data, ConstRef<VecX> f) const {
  const SE3 X_WE = chain_.pose(data);
  return chain_.apply_jt(data, rigid_.apply_jt(Quat(X_WE.linear()), f));
}

MatX ChainRigidMapping::geometric_stiffness(const ChainData& data, ConstRef<VecX> f) const {
  check_size(f, 3 * num_points(), "chain rigid mapping geometric_stiffness");
  const auto& chain = chain_.chain();
  const int k = chain.num_joints();
  const Mat3 R_BW = chain_.X_WB().linear().transpose();
  const SE3 X_BE = data.X_BT * chain_.X_TE();
  MatX H = MatX::Zero(k, k);
  // H(j, l) = Σ_i f_i · ∂c_j(x_i)/∂q_l, c_j the linear Jacobian column of joint j at x_i (in B):
  //   revolute j:  l < j: z_l × c_j (revolute l) or 0;   l >= j: z_j × c_l
  //   prismatic j: l < j: z_l × z_j (revolute l) or 0;   l >= j: 0
  for (int i = 0; i < num_points(); ++i) {
    const Vec3 f_B = R_BW * f.segment<3>(3 * i);
    const Vec3 x_B = X_BE * rigid_.offsets().row(i).transpose();
    for (int j = 0; j < k; ++j) {
      const Vec3 zj = data.z_B.row(j).transpose();
      const bool prism_j = chain.joints[j].type == JointType::prismatic;
      const Vec3 cj = prism_j ? zj : Vec3(zj.cross(x_B - data.p_BJ.row(j).transpose()));
      for (int l = 0; l < k; ++l) {
        const Vec3 zl = data.z_B.row(l).transpose();
        const bool prism_l = chain.joints[l].type == JointType::prismatic;
        Vec3 d = Vec3::Zero();
        if (l < j) {
          if (!prism_l) d = zl.cross(cj);
        } else if (!prism_j) {
          const Vec3 cl = prism_l ? zl : Vec3(zl.cross(x_B - data.p_BJ.row(l).transpose()));
          d = zj.cross(cl);
        }
        H(j, l) += f_B.dot(d);
      }
    }
  }
  return H;
}

}  // namespace hyplan::mapping
