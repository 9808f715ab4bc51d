#pragma once
// Helpers shared by the FEM tests.
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "hyplan/core/types.hpp"

namespace hyplan::test {

inline nlohmann::json load_json(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return nlohmann::json::parse(ss.str());
}

inline MatX3 rows_to_matrix(const nlohmann::json& rows) {
  MatX3 M(rows.size(), 3);
  for (size_t i = 0; i < rows.size(); ++i)
    for (int d = 0; d < 3; ++d) M(i, d) = rows[i][d].get<double>();
  return M;
}

inline std::string data_path(const std::string& rel) {
  return std::string(HYPLAN_TEST_DATA_DIR) + "/" + rel;
}

}  // namespace hyplan::test
