#include "hyplan/constraint/lcp_io.hpp"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hyplan/core/check.hpp"

namespace hyplan::constraint {

LcpCase parse_lcp_case(const std::string& text, const std::string& name) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    HYPLAN_THROW_UNLESS(false, name << ": not valid JSON: " << e.what());
  }
  HYPLAN_THROW_UNLESS(j.is_object() && j.contains("q") && j["q"].is_array(),
                      name << ": field \"q\": expected a list of numbers");
  HYPLAN_THROW_UNLESS(j.contains("M") && j["M"].is_array(),
                      name << ": field \"M\": expected a list of rows");
  const auto& q = j["q"];
  const auto& M = j["M"];
  const std::size_t n = q.size();
  HYPLAN_THROW_UNLESS(n > 0, name << ": field \"q\": expected at least one number");
  HYPLAN_THROW_UNLESS(M.size() == n,
                      name << ": field \"M\": expected " << n << " rows, got " << M.size());
  // Every entry is checked before the dense matrix exists: n rows of n numbers must be in the text.
  for (std::size_t i = 0; i < n; ++i) {
    HYPLAN_THROW_UNLESS(q[i].is_number(), name << ": field \"q[" << i << "]\": expected a number");
    HYPLAN_THROW_UNLESS(M[i].is_array() && M[i].size() == n,
                        name << ": field \"M[" << i << "]\": expected a row of " << n << " numbers");
    for (std::size_t k = 0; k < n; ++k)
      HYPLAN_THROW_UNLESS(M[i][k].is_number(),
                          name << ": field \"M[" << i << "][" << k << "]\": expected a number");
  }
  const auto ni = static_cast<Eigen::Index>(n);
  LcpCase c{MatX(ni, ni), VecX(ni)};
  for (std::size_t i = 0; i < n; ++i) {
    c.q(static_cast<Eigen::Index>(i)) = q[i].get<double>();
    for (std::size_t k = 0; k < n; ++k)
      c.M(static_cast<Eigen::Index>(i), static_cast<Eigen::Index>(k)) = M[i][k].get<double>();
  }
  HYPLAN_THROW_UNLESS(c.M.allFinite(), name << ": field \"M\": not finite");
  HYPLAN_THROW_UNLESS(c.q.allFinite(), name << ": field \"q\": not finite");
  return c;
}

LcpCase read_lcp_case(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot open file");
  std::ostringstream s;
  s << in.rdbuf();
  return parse_lcp_case(s.str(), path);
}

}  // namespace hyplan::constraint
