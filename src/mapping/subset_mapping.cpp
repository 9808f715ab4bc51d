#include "hyplan/mapping/subset_mapping.hpp"

#include <algorithm>
#include <numeric>

#include "hyplan/core/check.hpp"

namespace hyplan::mapping {

SubsetMapping::SubsetMapping(int num_nodes, std::vector<int> indices)
    : num_nodes_(num_nodes), indices_(std::move(indices)) {
  HYPLAN_THROW_UNLESS(num_nodes >= 0,
                      "subset mapping: node count expected >= 0, got " << num_nodes);
  std::vector<char> seen(num_nodes, 0);
  for (std::size_t a = 0; a < indices_.size(); ++a) {
    const int g = indices_[a];
    HYPLAN_THROW_UNLESS(g >= 0 && g < num_nodes, "subset mapping: index " << a << " is node " << g
                                                                          << ", expected in [0, "
                                                                          << num_nodes << ")");
    HYPLAN_THROW_UNLESS(!seen[g],
                        "subset mapping: node " << g << " selected twice (index " << a << ")");
    seen[g] = 1;
  }
  std::vector<Triplet> t;
  t.reserve(3 * indices_.size());
  for (std::size_t a = 0; a < indices_.size(); ++a)
    for (int d = 0; d < 3; ++d)
      t.emplace_back(3 * static_cast<int>(a) + d, 3 * indices_[a] + d, 1.0);
  S_.resize(3 * out_nodes(), 3 * num_nodes_);
  S_.setFromTriplets(t.begin(), t.end());
}

SubsetMapping SubsetMapping::identity(int num_nodes) {
  std::vector<int> all(std::max(num_nodes, 0));
  std::iota(all.begin(), all.end(), 0);
  return SubsetMapping(num_nodes, std::move(all));
}

VecX SubsetMapping::apply(ConstRef<VecX> x) const {
  HYPLAN_THROW_UNLESS(x.size() == 3 * num_nodes_, "subset mapping apply: expected "
                                                      << 3 * num_nodes_ << " values, got "
                                                      << x.size());
  VecX y(3 * out_nodes());
  for (int a = 0; a < out_nodes(); ++a) y.segment<3>(3 * a) = x.segment<3>(3 * indices_[a]);
  return y;
}

VecX SubsetMapping::apply_jt(ConstRef<VecX> f) const {
  HYPLAN_THROW_UNLESS(f.size() == 3 * out_nodes(), "subset mapping apply_jt: expected "
                                                       << 3 * out_nodes() << " values, got "
                                                       << f.size());
  VecX x = VecX::Zero(3 * num_nodes_);
  for (int a = 0; a < out_nodes(); ++a) x.segment<3>(3 * indices_[a]) += f.segment<3>(3 * a);
  return x;
}

}  // namespace hyplan::mapping
