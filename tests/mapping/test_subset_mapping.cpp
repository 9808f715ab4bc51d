#include "hyplan/mapping/subset_mapping.hpp"

#include <gtest/gtest.h>

#include "hyplan/core/check.hpp"
#include "mapping/fd_util.hpp"

using namespace hyplan;
using namespace hyplan::mapping;

TEST(SubsetMapping, SelectsAndScatters) {
  const SubsetMapping m(6, {4, 0, 2});
  std::mt19937 g(1);
  const VecX x = test::random_vecx(g, 18, 1.0);
  const VecX y = m.apply(x);
  ASSERT_EQ(y.size(), 9);
  EXPECT_EQ(y.segment<3>(0), x.segment<3>(12));
  EXPECT_EQ(y.segment<3>(3), x.segment<3>(0));
  EXPECT_EQ(y.segment<3>(6), x.segment<3>(6));
  EXPECT_EQ((m.jacobian() * x - y).norm(), 0.0);
  const VecX dx = test::random_vecx(g, 18, 1.0);
  EXPECT_EQ((m.apply(x + dx) - m.apply(x) - m.jacobian() * dx).norm(), 0.0);
  const VecX f = test::random_vecx(g, 9, 1.0);
  const VecX jt = m.apply_jt(f);
  EXPECT_NEAR(f.dot(m.jacobian() * dx), jt.dot(dx), 1e-15);
  EXPECT_EQ(jt.segment<3>(3).norm(), 0.0);  // node 1 not selected
  EXPECT_EQ(jt.segment<3>(12), f.segment<3>(0));
}

TEST(SubsetMapping, IdentityAndErrors) {
  const SubsetMapping id = SubsetMapping::identity(5);
  std::mt19937 g(2);
  const VecX x = test::random_vecx(g, 15, 1.0);
  EXPECT_EQ(id.apply(x), x);
  EXPECT_EQ(id.apply_jt(x), x);
  EXPECT_EQ(id.jacobian().nonZeros(), 15);
  EXPECT_THROW(SubsetMapping(3, {0, 3}), InputError);
  EXPECT_THROW(SubsetMapping(3, {1, 1}), InputError);
  EXPECT_THROW(id.apply(VecX::Zero(3)), InputError);
}
