#pragma once
// JSON output helpers of the CLI (nlohmann-json writes doubles with the shortest text that
// round-trips to the same IEEE double).

#include <iostream>
#include <nlohmann/json.hpp>

#include "hyplan/core/types.hpp"

namespace hyplan::cli {

template <typename Derived>
nlohmann::json matrix_rows(const Eigen::MatrixBase<Derived>& M) {
  nlohmann::json rows = nlohmann::json::array();
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    nlohmann::json row = nlohmann::json::array();
    for (Eigen::Index j = 0; j < M.cols(); ++j) row.push_back(static_cast<double>(M(i, j)));
    rows.push_back(std::move(row));
  }
  return rows;
}

template <typename Derived>
nlohmann::json vector_list(const Eigen::MatrixBase<Derived>& v) {
  nlohmann::json out = nlohmann::json::array();
  for (Eigen::Index i = 0; i < v.size(); ++i) out.push_back(static_cast<double>(v(i)));
  return out;
}

inline void print_json(const nlohmann::json& j) { std::cout << j.dump(2) << "\n"; }

}  // namespace hyplan::cli
