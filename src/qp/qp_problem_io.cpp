#include "hyplan/qp/qp_problem_io.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>

#include "hyplan/core/check.hpp"

namespace hyplan::qp {

namespace {

using nlohmann::json;

const json& field(const json& j, const char* key, const std::string& file) {
  HYPLAN_THROW_UNLESS(j.is_object() && j.contains(key),
                      file << ": field \"" << key << "\": missing");
  return j.at(key);
}

double number(const json& j, const std::string& file, const std::string& what) {
  HYPLAN_THROW_UNLESS(j.is_number(), file << ": field \"" << what << "\": expected a number, got "
                                          << j.type_name());
  const double v = j.get<double>();
  HYPLAN_THROW_UNLESS(std::isfinite(v), file << ": field \"" << what << "\": not finite");
  return v;
}

// An int field. json's get<int>() of a float like 1e30 is a float-to-int overflow (undefined
// behaviour, found by UBSan on tests/data/fuzz_regressions/qp_case/), and of 2.5 a silent truncation.
int integer(const json& j, const std::string& file, const std::string& what) {
  HYPLAN_THROW_UNLESS(j.is_number_integer(), file << ": field \"" << what
                                                  << "\": expected an integer, got " << j.dump());
  const auto v = j.get<long long>();
  HYPLAN_THROW_UNLESS(j.is_number_unsigned() ? j.get<unsigned long long>() <= 2147483647ULL
                                             : (v >= -2147483647LL && v <= 2147483647LL),
                      file << ": field \"" << what << "\": integer out of range: " << j.dump());
  return static_cast<int>(v);
}

// a list of numbers; null means `null_value` (±inf) when allowed
VecX vector_field(const json& j, const char* key, const std::string& file, Eigen::Index size,
                  double null_value, bool allow_null) {
  const json& a = field(j, key, file);
  HYPLAN_THROW_UNLESS(a.is_array(), file << ": field \"" << key << "\": expected a list");
  HYPLAN_THROW_UNLESS(static_cast<Eigen::Index>(a.size()) == size,
                      file << ": field \"" << key << "\": expected " << size << " entries, got "
                           << a.size());
  VecX v(size);
  for (Eigen::Index i = 0; i < size; ++i) {
    const json& e = a[i];
    const std::string what = std::string(key) + "[" + std::to_string(i) + "]";
    if (e.is_null()) {
      HYPLAN_THROW_UNLESS(allow_null, file << ": field \"" << what << "\": null not allowed");
      v(i) = null_value;
    } else {
      v(i) = number(e, file, what);
    }
  }
  return v;
}

SpMat triplets(const json& j, const char* key, const std::string& file, int rows, int cols) {
  const json& t = field(j, key, file);
  const std::string k(key);
  const int r = integer(field(t, "rows", file), file, k + ".rows");
  const int c = integer(field(t, "cols", file), file, k + ".cols");
  HYPLAN_THROW_UNLESS(r == rows && c == cols, file << ": field \"" << k << "\": expected " << rows
                                                   << "x" << cols << ", got " << r << "x" << c);
  const json &I = field(t, "i", file), &Jc = field(t, "j", file), &V = field(t, "v", file);
  HYPLAN_THROW_UNLESS(I.is_array() && Jc.is_array() && V.is_array() && I.size() == Jc.size() &&
                          I.size() == V.size(),
                      file << ": field \"" << k << "\": i, j, v expected lists of equal length");
  std::vector<Triplet> tr;
  tr.reserve(I.size());
  for (size_t e = 0; e < I.size(); ++e) {
    const std::string at = k + "[" + std::to_string(e) + "]";
    const int ii = integer(I[e], file, at + ".i"), jj = integer(Jc[e], file, at + ".j");
    HYPLAN_THROW_UNLESS(ii >= 0 && ii < rows && jj >= 0 && jj < cols,
                        file << ": field \"" << k << "\": entry " << e << " index (" << ii << ", "
                             << jj << ") out of range");
    tr.emplace_back(ii, jj, number(V[e], file, k + ".v[" + std::to_string(e) + "]"));
  }
  SpMat M(rows, cols);
  M.setFromTriplets(tr.begin(), tr.end());
  return M;
}

}  // namespace

QpCase read_qp_case(const std::string& path) {
  std::ifstream in(path);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot open file");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    HYPLAN_THROW_UNLESS(false, path << ": not valid JSON: " << e.what());
  }
  QpCase c;
  try {
    c.name = j.value("name", std::string());
    const int n = integer(field(j, "n", path), path, "n");
    const int m = integer(field(j, "m", path), path, "m");
    HYPLAN_THROW_UNLESS(n > 0 && m >= 0, path << ": fields \"n\"/\"m\": expected n > 0, m >= 0");
    // the active-set solver is dense: H (n×n) and the general rows (≤ m×n) are stored in full, so
    // the sizes are capped before anything is allocated (n = 20 000 would ask for 3.2 GB)
    constexpr long long kMaxDense = 4000;
    HYPLAN_THROW_UNLESS(n <= kMaxDense && static_cast<long long>(m) * n <= 25000000LL,
                        path << ": fields \"n\"/\"m\": n = " << n << ", m = " << m
                             << ": the dense active-set solver takes n <= " << kMaxDense
                             << " and m*n <= 25 000 000 (200 MB of dense rows)");
    const SpMat P = triplets(j, "P", path, n, n);
    c.A_file = triplets(j, "A", path, m, n);
    const VecX q = vector_field(j, "q", path, n, 0, false);
    c.l_file = vector_field(j, "l", path, m, -kInf, true);
    c.u_file = vector_field(j, "u", path, m, kInf, true);
    c.r = number(field(j, "r", path), path, "r");
    for (int i = 0; i < m; ++i)
      HYPLAN_THROW_UNLESS(c.l_file(i) <= c.u_file(i), path << ": fields \"l\"/\"u\" [" << i
                                                           << "]: l = " << c.l_file(i)
                                                           << " > u = " << c.u_file(i));
    if (j.contains("f_opt") && j["f_opt"].is_number()) c.f_opt = j["f_opt"].get<double>();
    if (j.contains("P_positive_definite") && j["P_positive_definite"].is_boolean())
      c.positive_definite = j["P_positive_definite"].get<bool>();
    if (j.contains("cvxopt") && j["cvxopt"].is_object() && j["cvxopt"].contains("x") &&
        j["cvxopt"]["x"].is_array())
      c.x_ref = vector_field(j["cvxopt"], "x", path + " (cvxopt)", n, 0, false);

    // split rows: single-variable rows → bounds, the rest general
    QpProblem& p = c.problem;
    p.H = MatX(P);
    p.g = q;
    p.lb = VecX::Constant(n, -kInf);
    p.ub = VecX::Constant(n, kInf);
    const Eigen::SparseMatrix<double, Eigen::RowMajor, int> Ar(c.A_file);
    std::vector<int> general;
    std::vector<std::vector<int>> bound_rows(n);
    for (int i = 0; i < m; ++i) {
      const int nnz = Ar.outerIndexPtr()[i + 1] - Ar.outerIndexPtr()[i];
      if (nnz == 1) {
        Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Ar, i);
        const double a = it.value();
        const int col = it.col();
        if (a == 0.0) {
          general.push_back(i);
          continue;
        }
        double lo = c.l_file(i) / a, hi = c.u_file(i) / a;
        if (a < 0) std::swap(lo, hi);
        p.lb(col) = std::max(p.lb(col), lo);
        p.ub(col) = std::min(p.ub(col), hi);
        bound_rows[col].push_back(i);
      } else if (nnz == 0 && c.l_file(i) <= 0.0 && c.u_file(i) >= 0.0) {
        continue;  // 0 within its bounds: no constraint
      } else {
        general.push_back(i);
      }
    }
    // single-variable rows whose bounds cross make the problem infeasible, not malformed: keep
    // them as general rows so that the solver reports `infeasible`
    for (int col = 0; col < n; ++col) {
      if (p.lb(col) <= p.ub(col)) continue;
      p.lb(col) = -kInf;
      p.ub(col) = kInf;
      general.insert(general.end(), bound_rows[col].begin(), bound_rows[col].end());
    }
    std::sort(general.begin(), general.end());
    const int mg = static_cast<int>(general.size());
    p.A = MatX::Zero(mg, n);
    p.lbA.resize(mg);
    p.ubA.resize(mg);
    for (int k = 0; k < mg; ++k) {
      const int i = general[k];
      for (Eigen::SparseMatrix<double, Eigen::RowMajor, int>::InnerIterator it(Ar, i); it; ++it)
        p.A(k, it.col()) = it.value();
      p.lbA(k) = c.l_file(i);
      p.ubA(k) = c.u_file(i);
    }
  } catch (const json::exception& e) {
    HYPLAN_THROW_UNLESS(false, path << ": malformed field: " << e.what());
  }
  return c;
}

double constraint_violation(const QpCase& c, ConstRef<VecX> x, bool scaled) {
  const VecX Ax = c.A_file * x;
  double v = 0;
  for (Eigen::Index i = 0; i < Ax.size(); ++i) {
    if (std::isfinite(c.l_file(i))) {
      const double e = c.l_file(i) - Ax(i);
      v = std::max(v, scaled ? e / std::max(1.0, std::abs(c.l_file(i))) : e);
    }
    if (std::isfinite(c.u_file(i))) {
      const double e = Ax(i) - c.u_file(i);
      v = std::max(v, scaled ? e / std::max(1.0, std::abs(c.u_file(i))) : e);
    }
  }
  return v;
}

}  // namespace hyplan::qp
