#include "hyplan/fem/assembler.hpp"

#include <algorithm>

#include "hyplan/core/check.hpp"

namespace hyplan {

HexAssembler::HexAssembler(const MatX8i& hexes, const std::vector<int>& dof_map, int num_rows)
    : dof_map_(dof_map), hexes_(hexes), num_rows_(num_rows) {
  const int H = static_cast<int>(hexes.rows());
  std::vector<Triplet> t;
  t.reserve(static_cast<size_t>(H) * 576);
  auto row_of = [&](int e, int i) { return dof_map_[3 * hexes_(e, i / 3) + i % 3]; };
  for (int e = 0; e < H; ++e)
    for (int j = 0; j < 24; ++j) {
      const int cj = row_of(e, j);
      if (cj < 0) continue;
      for (int i = 0; i < 24; ++i) {
        const int ri = row_of(e, i);
        if (ri >= 0) t.emplace_back(ri, cj, 0.0);
      }
    }
  pattern_.resize(num_rows, num_rows);
  pattern_.setFromTriplets(t.begin(), t.end());
  pattern_.makeCompressed();
  slots_.assign(static_cast<size_t>(H) * 576, -1);
  const int* outer = pattern_.outerIndexPtr();
  const int* inner = pattern_.innerIndexPtr();
  for (int e = 0; e < H; ++e)
    for (int j = 0; j < 24; ++j) {
      const int cj = row_of(e, j);
      if (cj < 0) continue;
      for (int i = 0; i < 24; ++i) {
        const int ri = row_of(e, i);
        if (ri < 0) continue;
        const int* p = std::lower_bound(inner + outer[cj], inner + outer[cj + 1], ri);
        HYPLAN_DEMAND(p != inner + outer[cj + 1] && *p == ri);
        slots_[static_cast<size_t>(e) * 576 + j * 24 + i] = static_cast<int>(p - inner);
      }
    }
}

void HexAssembler::set_zero(SpMat& A) {
  std::fill(A.valuePtr(), A.valuePtr() + A.nonZeros(), 0.0);
}

void HexAssembler::add(SpMat& A, int e, const Matrix24d& Ke, double scale) const {
  HYPLAN_ASSERT(A.nonZeros() == pattern_.nonZeros());
  double* val = A.valuePtr();
  const int* s = slots_.data() + static_cast<size_t>(e) * 576;
  for (int j = 0; j < 24; ++j)
    for (int i = 0; i < 24; ++i) {
      const int k = s[j * 24 + i];
      if (k >= 0) val[k] += scale * Ke(i, j);
    }
}

void HexAssembler::add_vector(Ref<VecX> v, int e, const Vector24d& fe) const {
  for (int i = 0; i < 24; ++i) {
    const int r = dof_map_[3 * hexes_(e, i / 3) + i % 3];
    if (r >= 0) v(r) += fe(i);
  }
}

std::vector<int> all_dofs(int num_nodes) {
  std::vector<int> m(3 * static_cast<size_t>(num_nodes));
  for (size_t i = 0; i < m.size(); ++i) m[i] = static_cast<int>(i);
  return m;
}

std::vector<int> dof_map_excluding(int num_nodes, const std::vector<int>& excluded, int* num_rows) {
  std::vector<char> out(3 * static_cast<size_t>(num_nodes), 0);
  for (int d : excluded) {
    HYPLAN_DEMAND(d >= 0 && d < 3 * num_nodes);
    out[d] = 1;
  }
  std::vector<int> m(out.size(), -1);
  int r = 0;
  for (size_t i = 0; i < out.size(); ++i)
    if (!out[i]) m[i] = r++;
  if (num_rows) *num_rows = r;
  return m;
}

}  // namespace hyplan
