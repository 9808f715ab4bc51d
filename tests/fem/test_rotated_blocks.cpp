// RotatedBlockAssembler against the dense sum Σ_e P_eᵀ (I ⊗ R_e) K_e (I ⊗ R_e)ᵀ P_e on random
// elements (random node sets in random order, random symmetric stiffness, random rotations), with
// the portable, the AVX2 and the AVX-512 kernels; plus its input checks.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <algorithm>
#include <numeric>
#include <random>

#include "hyplan/core/check.hpp"
#include "hyplan/core/cpu.hpp"
#include "hyplan/fem/rotated_blocks.hpp"

using namespace hyplan;

namespace {
struct Element {
  std::vector<int> nodes;
  MatX K;
};

std::vector<Element> random_elements(int nodes, int count, std::mt19937& g) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  // block counts g(g+1)/2 = 1, 6, 36, 78, 171, 10, 15, 21, 28, 136: every residue mod 8
  const int sizes[] = {1, 3, 8, 12, 18, 4, 5, 6, 7, 16};
  std::vector<Element> els;
  for (int e = 0; e < count; ++e) {
    Element el;
    std::vector<int> all(nodes);
    std::iota(all.begin(), all.end(), 0);
    std::shuffle(all.begin(), all.end(), g);  // distinct nodes, in no particular order
    el.nodes.assign(all.begin(), all.begin() + sizes[e % 10]);
    const int n = 3 * static_cast<int>(el.nodes.size());
    MatX M(n, n);
    for (Eigen::Index k = 0; k < M.size(); ++k) M.data()[k] = u(g);
    el.K = M + M.transpose();
    els.push_back(std::move(el));
  }
  return els;
}

Mat3 random_rotation(std::mt19937& g) {
  std::normal_distribution<double> n(0.0, 1.0);
  return Quat(n(g), n(g), n(g), n(g)).normalized().toRotationMatrix();
}

// the pattern of all elements' node blocks, both triangles
SpMat element_pattern(int nodes, const std::vector<Element>& els) {
  std::vector<Triplet> t;
  for (const Element& el : els)
    for (int a : el.nodes)
      for (int b : el.nodes)
        for (int c = 0; c < 3; ++c)
          for (int d = 0; d < 3; ++d) t.emplace_back(3 * a + c, 3 * b + d, 0.0);
  SpMat P(3 * nodes, 3 * nodes);
  P.setFromTriplets(t.begin(), t.end());
  P.makeCompressed();
  return P;
}
// an assembler on the kernel of `level`: 0 portable, 1 AVX2, 2 AVX-512
RotatedBlockAssembler at_level(const SpMat& pattern, int level) {
  RotatedBlockAssembler a(pattern);
  a.use_simd(level >= 1);
  a.use_wide(level == 2);
  return a;
}

// Σ_e P_eᵀ (I ⊗ R_e) K_e (I ⊗ R_e)ᵀ P_e, dense
MatX dense_rotated_sum(int nodes, const std::vector<Element>& els, const std::vector<Mat3>& R) {
  MatX ref = MatX::Zero(3 * nodes, 3 * nodes);
  for (size_t e = 0; e < els.size(); ++e) {
    const int gsz = static_cast<int>(els[e].nodes.size());
    MatX Rb = MatX::Zero(3 * gsz, 3 * gsz);
    for (int a = 0; a < gsz; ++a) Rb.block<3, 3>(3 * a, 3 * a) = R[e];
    const MatX Ke = Rb * els[e].K * Rb.transpose();
    for (int a = 0; a < gsz; ++a)
      for (int b = 0; b < gsz; ++b)
        ref.block<3, 3>(3 * els[e].nodes[a], 3 * els[e].nodes[b]) += Ke.block<3, 3>(3 * a, 3 * b);
  }
  return ref;
}
}  // namespace

TEST(RotatedBlockAssembler, MatchesTheDenseRotatedSumAndIsExactlySymmetric) {
  std::mt19937 g(31);
  const int nodes = 40;
  const std::vector<Element> els = random_elements(nodes, 25, g);
  const SpMat pattern = element_pattern(nodes, els);
  std::vector<Mat3> R;
  for (size_t e = 0; e < els.size(); ++e) R.push_back(random_rotation(g));
  // reference: the full rotated element matrices added densely
  const MatX ref = dense_rotated_sum(nodes, els, R);
  // the portable loop, the AVX2 kernel, the AVX-512 one (the same operations per block as AVX2:
  // the same bits; the element sizes give block counts of every residue mod 4 and several mod 8)
  std::vector<double> acc_avx2;
  for (int level : {0, 1, 2}) {
    if (level >= 1 && !cpu_has_avx2_fma()) continue;
    if (level == 2 && !cpu_has_avx512f()) continue;
    RotatedBlockAssembler asmb = at_level(pattern, level);
    ASSERT_EQ(asmb.uses_wide(), level == 2);
    for (const Element& el : els) asmb.add_element(el.K, el.nodes);
    ASSERT_EQ(asmb.elements(), static_cast<int>(els.size()));
    std::vector<double> acc(asmb.accumulator_size(), 0.0);
    for (int e = 0; e < asmb.elements(); ++e) asmb.add(e, R[static_cast<size_t>(e)], acc.data());
    SpMat A = pattern;
    asmb.write(acc.data(), A.valuePtr());
    const MatX Ad = MatX(A);
    EXPECT_LT((Ad - ref).cwiseAbs().maxCoeff(), 1e-13 * ref.cwiseAbs().maxCoeff()) << "level " << level;
    EXPECT_TRUE((Ad.array() == Ad.transpose().array()).all()) << "level " << level;  // bit for bit
    if (level == 1) acc_avx2 = acc;
    if (level == 2) {
      EXPECT_EQ(acc, acc_avx2);  // bit for bit
    }
  }
}

// Elements whose oriented blocks are equal bit for bit share one stored set: a row of 8-node cells
// with one stiffness (as on a regular grid) stores it once per orientation of their node numbers,
// and each element still gets its own rotation. Against the dense sum, at every kernel level.
TEST(RotatedBlockAssembler, SharesEqualRestBlocksAndStillRotatesEachElement) {
  std::mt19937 g(33);
  const int cells = 12, nodes = 4 * (cells + 1);
  MatX M = MatX::Random(24, 24);
  const MatX K = M + M.transpose();
  std::vector<Element> els;
  for (int c = 0; c < cells; ++c) {
    // the cell between node layers c and c + 1 (4 nodes each); the odd cells list their nodes in
    // another order relative to the numbering, so their oriented blocks differ from the even ones'
    std::vector<int> n;
    for (int a = 0; a < 4; ++a) n.push_back(4 * c + a);
    for (int a = 0; a < 4; ++a) n.push_back(4 * (c + 1) + a);
    if (c % 2) std::reverse(n.begin(), n.end());
    els.push_back({n, K});
  }
  std::vector<Element> one_more = random_elements(nodes, 1, g);  // a 1-node element: its own set
  els.push_back(one_more[0]);
  const SpMat pattern = element_pattern(nodes, els);
  std::vector<Mat3> R;
  for (size_t e = 0; e < els.size(); ++e) R.push_back(random_rotation(g));
  const MatX ref = dense_rotated_sum(nodes, els, R);
  for (int level : {0, 1, 2}) {
    if (level >= 1 && !cpu_has_avx2_fma()) continue;
    if (level == 2 && !cpu_has_avx512f()) continue;
    RotatedBlockAssembler asmb = at_level(pattern, level);
    for (const Element& el : els) asmb.add_element(el.K, el.nodes);
    EXPECT_EQ(asmb.stored_blocks(), 2 * 36 + 1) << "two orientations of the cell, and the 1-node element";
    std::vector<double> acc(asmb.accumulator_size(), 0.0);
    for (int e = 0; e < asmb.elements(); ++e) asmb.add(e, R[static_cast<size_t>(e)], acc.data());
    SpMat A = pattern;
    asmb.write(acc.data(), A.valuePtr());
    EXPECT_LT((MatX(A) - ref).cwiseAbs().maxCoeff(), 1e-13 * ref.cwiseAbs().maxCoeff()) << "level " << level;
    // the same bits as without sharing: each element from an assembler of its own (one stored set
    // each, the same pattern, hence the same accumulator layout), added in the same order
    std::vector<double> unshared(asmb.accumulator_size(), 0.0);
    for (size_t e = 0; e < els.size(); ++e) {
      RotatedBlockAssembler alone = at_level(pattern, level);
      alone.add_element(els[e].K, els[e].nodes);
      alone.add(0, R[e], unshared.data());
    }
    EXPECT_EQ(acc, unshared) << "level " << level;
  }
}

TEST(RotatedBlockAssembler, RejectsBadElementsAndPatterns) {
  std::mt19937 g(32);
  const std::vector<Element> els = random_elements(10, 3, g);  // sizes 1, 3, 8
  const SpMat pattern = element_pattern(10, els);
  RotatedBlockAssembler asmb(pattern);
  EXPECT_NO_THROW(asmb.add_element(els[2].K, els[2].nodes));
  EXPECT_THROW(asmb.add_element(els[1].K, {els[1].nodes[0], els[1].nodes[0], els[1].nodes[1]}), InputError);
  EXPECT_THROW(asmb.add_element(els[0].K, {10}), InputError);             // outside the 10 nodes
  EXPECT_THROW(asmb.add_element(els[1].K, {0, 1}), InputError);            // 9×9 stiffness on 2 nodes
  // nodes 0 and 3 share no element of this pattern: their block is not in it
  const SpMat two = element_pattern(5, {Element{{0, 1, 2}, MatX::Zero(9, 9)}, Element{{3, 4}, MatX::Zero(6, 6)}});
  RotatedBlockAssembler apart(two);
  EXPECT_NO_THROW(apart.add_element(MatX::Identity(6, 6), {4, 3}));
  EXPECT_THROW(apart.add_element(MatX::Identity(6, 6), {0, 3}), InputError);
  // a rejected element leaves the assembler as it was: the next one assembles as in a fresh one
  RotatedBlockAssembler fresh(two);
  fresh.add_element(MatX::Identity(6, 6), {4, 3});
  const MatX K9 = 2.0 * MatX::Identity(9, 9);
  ASSERT_EQ(apart.add_element(K9, {2, 0, 1}), 1);
  ASSERT_EQ(fresh.add_element(K9, {2, 0, 1}), 1);
  std::vector<double> acc_a(apart.accumulator_size(), 0.0), acc_f(fresh.accumulator_size(), 0.0);
  const Mat3 Rz = Eigen::AngleAxisd(0.3, Vec3::UnitZ()).toRotationMatrix();
  for (int e = 0; e < 2; ++e) {
    apart.add(e, Rz, acc_a.data());
    fresh.add(e, Rz, acc_f.data());
  }
  EXPECT_EQ(acc_a, acc_f);
  // an upper entry whose lower node pair holds nothing: not a symmetric pattern
  SpMat upper(6, 6);
  upper.insert(0, 0) = 0;
  upper.insert(0, 4) = 0;
  upper.insert(4, 4) = 0;
  upper.makeCompressed();
  EXPECT_THROW(RotatedBlockAssembler{upper}, InputError);
  EXPECT_THROW(RotatedBlockAssembler{SpMat(4, 4)}, InputError);  // not 3 rows per node
}
