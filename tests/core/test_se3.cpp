#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"

using namespace hyplan;

namespace {
Vec3 random_vec(std::mt19937& g, double scale) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  return scale * Vec3(u(g), u(g), u(g));
}
}  // namespace

TEST(Se3, SkewIsCrossProduct) {
  std::mt19937 g(1);
  for (int k = 0; k < 20; ++k) {
    const Vec3 a = random_vec(g, 2.0), b = random_vec(g, 2.0);
    EXPECT_LT((skew(a) * b - a.cross(b)).norm(), 1e-15);
    EXPECT_LT((unskew(skew(a)) - a).norm(), 1e-15);
  }
}

TEST(Se3, So3ExpMatchesEigenAngleAxis) {
  std::mt19937 g(2);
  for (int k = 0; k < 50; ++k) {
    const Vec3 w = random_vec(g, 3.0);
    const Mat3 ref = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
    EXPECT_LT((so3_exp(w) - ref).cwiseAbs().maxCoeff(), 1e-14);
    EXPECT_TRUE(is_rotation(so3_exp(w), 1e-13));
  }
  EXPECT_LT((so3_exp(Vec3::Zero()) - Mat3::Identity()).norm(), 1e-16);
}

TEST(Se3, So3LogInvertsExpIncludingNearPiAndZero) {
  std::mt19937 g(3);
  for (int k = 0; k < 200; ++k) {
    Vec3 w = random_vec(g, 1.0);
    const double angle = (k % 4 == 0) ? M_PI - 1e-7 : (k % 4 == 1) ? 1e-9 : 3.0 * std::abs(w.x());
    w = angle * w.normalized();
    EXPECT_LT((so3_log(so3_exp(w)) - w).norm(), 1e-9 * std::max(1.0, angle)) << "angle " << angle;
  }
}

TEST(Se3, LeftJacobianMatchesFiniteDifferences) {
  // d/de exp(w + e v) exp(w)^T at e=0 equals [J_l(w) v]x
  std::mt19937 g(4);
  for (int k = 0; k < 20; ++k) {
    const Vec3 w = random_vec(g, 2.5), v = random_vec(g, 1.0);
    const double e = 1e-6;
    const Mat3 D = (so3_exp(w + e * v) - so3_exp(w - e * v)) / (2 * e) * so3_exp(w).transpose();
    EXPECT_LT((unskew(D) - so3_left_jacobian(w) * v).norm(), 1e-8);
    EXPECT_LT((so3_left_jacobian_inverse(w) * so3_left_jacobian(w) - Mat3::Identity()).norm(),
              1e-12);
  }
}

TEST(Se3, Se3ExpLogRoundTrip) {
  std::mt19937 g(5);
  for (int k = 0; k < 50; ++k) {
    Vec6 xi;
    xi << random_vec(g, 0.5), random_vec(g, 1.7);  // |w| < pi: log is unique there
    const SE3 X = se3_exp(xi);
    EXPECT_LT((se3_log(X) - xi).norm(), 1e-12);
    // exp of a pure translation is that translation
    Vec6 t = Vec6::Zero();
    t.head<3>() = xi.head<3>();
    EXPECT_LT((se3_exp(t).translation() - xi.head<3>()).norm(), 1e-15);
  }
}

TEST(Se3, QuaternionIntegrationStaysUnitAndMatchesExp) {
  std::mt19937 g(6);
  Quat q = Quat::Identity();
  Mat3 R = Mat3::Identity();
  for (int k = 0; k < 10000; ++k) {
    const Vec3 w = random_vec(g, 10.0);
    q = quat_integrate_world(q, w, 1e-2);
    R = so3_exp(w * 1e-2) * R;
  }
  EXPECT_NEAR(q.norm(), 1.0, 1e-14);
  EXPECT_LT((q.toRotationMatrix() - R).cwiseAbs().maxCoeff(), 1e-10);
  const Vec3 w = random_vec(g, 1.0);
  const Quat qb = quat_integrate_body(Quat::Identity(), w, 0.5);
  EXPECT_LT((qb.toRotationMatrix() - so3_exp(0.5 * w)).norm(), 1e-14);
  EXPECT_GE(quat_canonical(Quat(-0.5, 0.5, 0.5, 0.5)).w(), 0.0);
}

TEST(Checks, ThrowUnlessCarriesTheMessage) {
  try {
    const double E = -1.0;
    HYPLAN_THROW_UNLESS(E > 0, "young_modulus: expected > 0 Pa, got " << E);
    FAIL() << "no throw";
  } catch (const InputError& e) {
    EXPECT_STREQ(e.what(), "young_modulus: expected > 0 Pa, got -1");
  }
}

TEST(ChecksDeathTest, DemandAborts) {
  EXPECT_DEATH(HYPLAN_DEMAND(1 + 1 == 3), "internal invariant failed");
}
