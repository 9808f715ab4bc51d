#include <cmath>
#include <set>
#include <vector>

#include <gtest/gtest.h>

#include "collision/mesh_fixtures.hpp"
#include "hyplan/collision/probe_contact.hpp"
#include "hyplan/core/check.hpp"

using namespace hyplan;

namespace {

constexpr double kR = 0.025;  // tube (rectum) radius [m]
constexpr int kAround = 32;
constexpr double kL = 0.3;

// Tessellation bound: the wall polygon's faces lie at R cos(π/N) from the axis; for a sample at
// offset o < R cos(π/N) from the axis, the nearest face plane is at distance d with
//   R cos(π/N) − o ≤ d ≤ (R − o) cos(π/N),
// so gap − (R − o − r) ∈ [−R (1 − cos(π/N)), −(R − o)(1 − cos(π/N))].
double tessellation_bound(double R, int n) {
  return R * (1.0 - std::cos(M_PI / n));
}

double axis_offset(const Vec3& x) {
  return std::hypot(x.y(), x.z());
}

void expect_contact_consistent(const Contact& c, const TriangleBvh& wall, const MatX3& S,
                               double r) {
  const MatX3& V = wall.vertices();
  const auto f = wall.faces().row(c.triangle);
  const Vec3 q = c.bary[0] * V.row(f[0]).transpose() + c.bary[1] * V.row(f[1]).transpose() +
                 c.bary[2] * V.row(f[2]).transpose();
  EXPECT_LT((q - c.p_wall).norm(), 1e-15);
  EXPECT_NEAR(c.normal.norm(), 1.0, 1e-14);
  EXPECT_NEAR(c.gap, c.normal.dot(S.row(c.sample).transpose() - c.p_wall) - r, 1e-15);
}

}  // namespace

TEST(ProbeContact, CapsuleInsideTubeMatchesAnalyticGaps) {
  const TriangleMesh wall_mesh = test::tube(kR, kL, kAround, 60);
  TriangleBvh wall;
  wall.build(wall_mesh.V, wall_mesh.F);
  const double r = 0.01;
  const double bound = tessellation_bound(kR, kAround);  // 120 µm for R = 25 mm, N = 32
  ContactOptions opts;
  opts.alarm_distance = kR;  // every sample reports
  std::vector<Contact> contacts;
  // a capsule tilted in the tube: each sample has its own offset from the axis
  for (double phi : {0.0, 0.3, 1.9, -2.5}) {
    const Vec3 dir(0, std::cos(phi), std::sin(phi));
    const MatX3 S =
        capsule_samples(Vec3(0.05, 0, 0) + 0.002 * dir, Vec3(0.25, 0, 0) + 0.012 * dir, 40);
    detect_contacts(wall, S, r, opts, contacts);
    ASSERT_EQ(contacts.size(), 40u);
    for (size_t i = 0; i < contacts.size(); ++i) {
      const Contact& c = contacts[i];
      EXPECT_EQ(c.sample, int(i));
      expect_contact_consistent(c, wall, S, r);
      const Vec3 x = S.row(c.sample).transpose();
      const double o = axis_offset(x);
      const double analytic = kR - o - r;
      const double lo = -bound, hi = -(kR - o) * (1.0 - std::cos(M_PI / kAround));
      EXPECT_GE(c.gap - analytic, lo - 1e-15) << "sample " << i;
      EXPECT_LE(c.gap - analytic, hi + 1e-15) << "sample " << i;
      // the normal points from the wall to the axis, within half a sector
      const Vec3 inward = -Vec3(0, c.p_wall.y(), c.p_wall.z()).normalized();
      EXPECT_GE(c.normal.dot(inward), std::cos(M_PI / kAround) - 1e-12);
      EXPECT_NEAR(c.normal.x(), 0.0, 1e-12);
      // the nearest wall is on the side the capsule leans to
      if (o > 0.005) {
        EXPECT_GT(c.p_wall.dot(dir), 0.0);
      }
    }
  }
}

TEST(ProbeContact, OutwardWallNeedsFlipAndGivesTheSameContacts) {
  const TriangleMesh in = test::tube(kR, kL, kAround, 20, true);
  const TriangleMesh out = test::tube(kR, kL, kAround, 20, false);
  TriangleBvh wi, wo;
  wi.build(in.V, in.F);
  wo.build(out.V, out.F);
  const MatX3 S = capsule_samples(Vec3(0.05, 0.004, -0.003), Vec3(0.25, 0.01, 0.002), 40);
  ContactOptions oi, oo;
  oi.alarm_distance = oo.alarm_distance = 0.02;
  oo.flip_normals = true;
  std::vector<Contact> ci, co;
  detect_contacts(wi, S, 0.01, oi, ci);
  detect_contacts(wo, S, 0.01, oo, co);
  ASSERT_EQ(ci.size(), co.size());
  ASSERT_FALSE(ci.empty());
  for (size_t k = 0; k < ci.size(); ++k) {
    EXPECT_NEAR(ci[k].gap, co[k].gap, 1e-15);
    EXPECT_LT((ci[k].normal - co[k].normal).norm(), 1e-14);
    EXPECT_LT((ci[k].p_wall - co[k].p_wall).norm(), 1e-15);
  }
  // without the flip the outward mesh gives negative normal offsets: wrong side
  std::vector<Contact> wrong;
  detect_contacts(wo, S, 0.01, oi, wrong);
  for (const Contact& c : wrong) EXPECT_LT(c.gap, -0.01);
}

TEST(ProbeContact, AlarmDistancePenetrationAndMeshVertexShape) {
  const TriangleMesh wall_mesh = test::tube(kR, kL, kAround, 60);
  TriangleBvh wall;
  wall.build(wall_mesh.V, wall_mesh.F);
  const double cosN = std::cos(M_PI / kAround);
  std::vector<Contact> contacts;

  // samples on a line across the tube at increasing offset (along a face's mid-angle, where the
  // polygon's distance is exactly R cos(π/N) − o)
  const double mid = M_PI / kAround;  // mid-angle of the first sector
  const Vec3 dir(0, std::cos(mid), std::sin(mid));
  MatX3 S(6, 3);
  const double offsets[6] = {0.0, 0.005, 0.010, 0.014, 0.016, 0.020};
  for (int i = 0; i < 6; ++i) S.row(i) = (Vec3(0.15, 0, 0) + offsets[i] * dir).transpose();
  ContactOptions opts;
  opts.alarm_distance = 0.002;
  const double r = 0.01;
  detect_contacts(wall, S, r, opts, contacts);
  // gap = R cos(π/N) − o − r: reported when ≤ 2 mm → o ≥ 0.01276
  std::set<int> got;
  for (const Contact& c : contacts) {
    got.insert(c.sample);
    EXPECT_NEAR(c.gap, kR * cosN - offsets[c.sample] - r, 1e-12);
    expect_contact_consistent(c, wall, S, r);
  }
  EXPECT_EQ(got, (std::set<int>{3, 4, 5}));
  EXPECT_LT(contacts.back().gap, 0.0);  // o = 20 mm: 5 mm penetration reported as negative gap

  // the probe as mesh vertices (radius 0): a small sphere off the axis
  TriangleMesh ball = test::icosphere(0.008, 1);
  ball.V.rowwise() += Vec3(0.1, 0.01, 0).transpose();
  opts.alarm_distance = 0.01;
  detect_contacts(wall, ball.V, 0.0, opts, contacts);
  ASSERT_FALSE(contacts.empty());
  for (const Contact& c : contacts) {
    expect_contact_consistent(c, wall, ball.V, 0.0);
    EXPECT_GT(c.gap, 0.0);
    EXPECT_LE(c.gap, 0.01 + 1e-15);
    // inside the tube the gap is the distance
    EXPECT_NEAR(c.gap, (ball.V.row(c.sample).transpose() - c.p_wall).norm(), 1e-15);
  }
}

TEST(ProbeContact, OneContactPerTriangleKeepsTheSmallestGap) {
  // one segment along: each face spans the whole length, so many samples share a face
  const TriangleMesh wall_mesh = test::tube(kR, kL, 8, 1);
  TriangleBvh wall;
  wall.build(wall_mesh.V, wall_mesh.F);
  const MatX3 S = capsule_samples(Vec3(0.05, 0.0, 0.004), Vec3(0.25, 0.0, 0.008), 40);
  ContactOptions opts;
  opts.alarm_distance = 0.02;
  std::vector<Contact> all, dedup;
  detect_contacts(wall, S, 0.01, opts, all);
  opts.one_contact_per_triangle = true;
  detect_contacts(wall, S, 0.01, opts, dedup);
  ASSERT_EQ(all.size(), 40u);
  std::set<int> tris;
  for (const Contact& c : all) tris.insert(c.triangle);
  ASSERT_EQ(dedup.size(), tris.size());
  ASSERT_LT(dedup.size(), all.size());
  for (size_t k = 1; k < dedup.size(); ++k) EXPECT_LT(dedup[k - 1].sample, dedup[k].sample);
  for (const Contact& d : dedup) {
    for (const Contact& c : all) {
      if (c.triangle == d.triangle) {
        EXPECT_LE(d.gap, c.gap);
      }
    }
  }
}

TEST(ProbeContact, RefitFollowsADeformedWall) {
  const TriangleMesh wall_mesh = test::tube(kR, kL, kAround, 30);
  TriangleBvh wall;
  wall.build(wall_mesh.V, wall_mesh.F);
  // squeeze the tube radially by 20 %: gaps shrink by 0.2 R cos(π/N)
  MatX3 W = wall_mesh.V;
  W.col(1) *= 0.8;
  W.col(2) *= 0.8;
  wall.refit(W);
  const MatX3 S = capsule_samples(Vec3(0.05, 0, 0), Vec3(0.25, 0, 0), 40);
  ContactOptions opts;
  opts.alarm_distance = 0.02;
  std::vector<Contact> contacts;
  detect_contacts(wall, S, 0.005, opts, contacts);
  ASSERT_EQ(contacts.size(), 40u);
  for (const Contact& c : contacts)
    EXPECT_NEAR(c.gap, 0.8 * kR * std::cos(M_PI / kAround) - 0.005, 1e-12);
}

TEST(ProbeContact, BadInput) {
  const TriangleMesh wall_mesh = test::tube(kR, kL, 8, 2);
  TriangleBvh wall;
  wall.build(wall_mesh.V, wall_mesh.F);
  std::vector<Contact> c;
  const MatX3 S = capsule_samples(Vec3(0, 0, 0), Vec3(0.1, 0, 0), 3);
  EXPECT_THROW(detect_contacts(wall, S, -1.0, {}, c), InputError);
  ContactOptions o;
  o.alarm_distance = std::nan("");
  EXPECT_THROW(detect_contacts(wall, S, 0.01, o, c), InputError);
  EXPECT_THROW(capsule_samples(Vec3::Zero(), Vec3::UnitX(), 1), InputError);
}
