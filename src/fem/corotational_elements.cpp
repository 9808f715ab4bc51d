#include "hyplan/fem/corotational_elements.hpp"

#include <algorithm>
#include <cmath>

#include "hyplan/core/check.hpp"
#include "hyplan/fem/fem_model.hpp"
#include "hyplan/fem/hex_mesh.hpp"

namespace hyplan {

namespace {
constexpr int kSymRow[6] = {0, 1, 2, 0, 0, 1};
constexpr int kSymCol[6] = {0, 1, 2, 1, 2, 2};
}  // namespace

CorotationalElements::CorotationalElements(const SpMat& pattern) : blocks_(pattern) {}

int CorotationalElements::add(const HexRestData& rest, RotationMethod method, const Matrix83d& X,
                              ConstRef<MatX> W, const std::vector<int>& nodes, ConstRef<MatX> K) {
  const int g = static_cast<int>(nodes.size());
  // the block assembler checks the nodes and the tangent's entries against the pattern, and is
  // left as it was when it throws; nothing here is touched before it accepted the element
  blocks_.add_element(K, nodes);
  // M(:, r + 3c) = K_e z_rc with (z_rc)_b = X̄(b, c) e_r, X̄ about the centroid. z_rc − z_cr is an
  // infinitesimal rotation of X̄, which K_e annihilates as it does translations: M vec(A) = 0 for
  // antisymmetric A, so only the symmetric part of I − Rᵀ matters, six columns:
  // (0,0) (1,1) (2,2) (0,1) (0,2) (1,2), an off-diagonal one M(:, r+3c) + M(:, c+3r).
  const Matrix83d Xc = X.rowwise() - X.colwise().mean();
  Eigen::Matrix<double, 24, 9> M9;
  for (int c = 0; c < 3; ++c)
    for (int r = 0; r < 3; ++r) {
      Vector24d z = Vector24d::Zero();
      for (int b = 0; b < 8; ++b) z(3 * b + r) = Xc(b, c);
      M9.col(r + 3 * c).noalias() = rest.K * z;
    }
  Eigen::Matrix<double, 24, 6> M;
  for (int k = 0; k < 6; ++k) {
    const int r = kSymRow[k], c = kSymCol[k];
    M.col(k) = r == c ? M9.col(r + 3 * c) : (M9.col(r + 3 * c) + M9.col(c + 3 * r)).eval();
  }
  // F = Σ_a x_a b_aᵀ, b_a = E₀⁻ᵀ g_a (g_a = natural(a)/4: E = Σ_a x_a g_aᵀ are the mean edges)
  Matrix83d Bm;
  for (int a = 0; a < 8; ++a) {
    const Vec3 ga(0.25 * kHexNatural[a][0], 0.25 * kHexNatural[a][1], 0.25 * kHexNatural[a][2]);
    Bm.row(a) = (rest.E0_inv.transpose() * ga).transpose();
  }
  for (int i = 0; i < g; ++i) {
    Vec3 hi = Vec3::Zero();
    Eigen::Matrix<double, 3, 6> Mi = Eigen::Matrix<double, 3, 6>::Zero();
    for (int a = 0; a < 8; ++a) {
      hi += W(a, i) * Bm.row(a).transpose();
      Mi += W(a, i) * M.block<3, 6>(3 * a, 0);
    }
    node_.push_back(3 * nodes[i]);
    h_.insert(h_.end(), hi.data(), hi.data() + 3);
    m_.insert(m_.end(), Mi.data(), Mi.data() + 18);
  }
  offset_.push_back(offset_.back() + g);
  frame_.push_back({rest.E0, rest.R0_large, method});
  return elements() - 1;
}

int CorotationalElements::add_hexes(const FemModel& fem) {
  const int first = elements();
  std::vector<int> nodes(8);
  const MatX I8 = MatX::Identity(8, 8);
  for (int e = 0; e < fem.mesh.num_hexes(); ++e) {
    for (int a = 0; a < 8; ++a) nodes[a] = fem.mesh.hexes(e, a);
    add(fem.element_rest(e), fem.options.rotation, fem.X[e], I8, nodes, fem.element_rest(e).K);
  }
  return first;
}

int CorotationalElements::add_embedded(const FemModel& fem, int e, ConstRef<MatX> W,
                                       const std::vector<int>& nodes) {
  const int g = static_cast<int>(nodes.size());
  HYPLAN_THROW_UNLESS(e >= 0 && e < fem.mesh.num_hexes(),
                      "CorotationalElements: element " << e << " outside the " << fem.mesh.num_hexes()
                                                       << "-element model");
  HYPLAN_THROW_UNLESS(g > 0 && W.rows() == 8 && W.cols() == g,
                      "CorotationalElements: expected 8 x " << g << " embedding weights, got " << W.rows()
                                                            << "x" << W.cols());
  HYPLAN_THROW_UNLESS(W.allFinite(), "CorotationalElements: embedding weights of element " << e
                                                                                         << " are not finite");
  MatX B = MatX::Zero(24, 3 * g);
  for (int a = 0; a < 8; ++a)
    for (int i = 0; i < g; ++i)
      for (int c = 0; c < 3; ++c) B(3 * a + c, 3 * i + c) = W(a, i);
  const HexRestData& rest = fem.element_rest(e);
  MatX K = B.transpose() * rest.K * B;
  K = (0.5 * (K + K.transpose())).eval();  // symmetric to rounding, then exactly
  return add(rest, fem.options.rotation, fem.X[e], W, nodes, K);
}

void CorotationalElements::evaluate(const double* d, double* acc, double* f, Mat3* R_out) const {
  const int E = elements();
  // in batches: the deformation gradients, their rotations (the polar ones four at a time,
  // polar_rotations), then each element's rotated blocks and forces
  constexpr int kBatch = 32;
  Mat3 Fb[kBatch], Rb[kBatch];
  for (int e0 = 0; e0 < E; e0 += kBatch) {
    const int nb = std::min(kBatch, E - e0);
    bool all_polar = true;
    for (int b = 0; b < nb; ++b) {
      const int e = e0 + b;
      const int o = offset_[e], g = offset_[e + 1] - o;
      const int* node = node_.data() + o;
      const double* h = h_.data() + 3 * o;
      // F = I + Σ_i d_i h_iᵀ (column-major)
      double* Fv = Fb[b].data();
      for (int k = 0; k < 9; ++k) Fv[k] = k % 4 == 0 ? 1.0 : 0.0;
      for (int i = 0; i < g; ++i) {
        const double* di = d + node[i];
        const double* hi = h + 3 * i;
        for (int c = 0; c < 3; ++c)
          for (int r = 0; r < 3; ++r) Fv[r + 3 * c] += di[r] * hi[c];
      }
      all_polar = all_polar && frame_[static_cast<size_t>(e)].method == RotationMethod::polar;
    }
    if (all_polar) {
      polar_rotations(Fb, nb, Rb);
    } else {
      for (int b = 0; b < nb; ++b) {
        const Frame& fr = frame_[static_cast<size_t>(e0 + b)];
        Rb[b] = rotation_from_gradient(Fb[b], fr.E0, fr.R0, fr.method);
      }
    }
    for (int b = 0; b < nb; ++b) {
      const int e = e0 + b;
      const int o = offset_[e], g = offset_[e + 1] - o;
      const int* node = node_.data() + o;
      const Mat3& R = Rb[b];
      blocks_.add(e, R, acc);
      // the symmetric part of I − R, in the order of kSymRow/kSymCol
      double w[6];
      for (int k = 0; k < 6; ++k) {
        const int r = kSymRow[k], c = kSymCol[k];
        w[k] = (r == c ? 1.0 : 0.0) - 0.5 * (R(r, c) + R(c, r));
      }
      const double* m = m_.data() + 18 * o;
      for (int i = 0; i < g; ++i, m += 18) {
        double y[3] = {0, 0, 0};
        for (int k = 0; k < 6; ++k)
          for (int s = 0; s < 3; ++s) y[s] += m[3 * k + s] * w[k];
        double* fi = f + node[i];
        for (int s = 0; s < 3; ++s) fi[s] += R(s, 0) * y[0] + R(s, 1) * y[1] + R(s, 2) * y[2];
      }
      if (R_out) R_out[e] = R;
    }
  }
}

}  // namespace hyplan
