// Joint trajectories for `hyplan simulate` / `hyplan sweep` (CSV or JSON; simulate.hpp). Kept apart
// from the simulation so the fuzz build (tests/fuzz) links the reader alone.
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hyplan/core/check.hpp"
#include "hyplan/planning/simulate.hpp"

namespace hyplan {

namespace {
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::istringstream ss(line);
  while (std::getline(ss, cell, ',')) {
    const auto a = cell.find_first_not_of(" \t\r"), b = cell.find_last_not_of(" \t\r");
    out.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  return out;
}

bool parse_double(const std::string& s, double& v) {
  if (s.empty()) return false;
  char* end = nullptr;
  v = std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}
}  // namespace

std::vector<VecX> read_joint_trajectory(const std::string& path, int k) {
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot open the joint trajectory file");
  std::stringstream ss;
  ss << in.rdbuf();
  const std::string text = ss.str();
  std::vector<VecX> rows;
  const auto first = text.find_first_not_of(" \t\r\n");
  HYPLAN_THROW_UNLESS(first != std::string::npos, path << ": empty joint trajectory");
  if (text[first] == '{' || text[first] == '[') {
    nlohmann::json j;
    try {
      j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {  // parse_error, out_of_range (numbers beyond double)
      HYPLAN_THROW_UNLESS(false, path << ": not valid JSON (" << e.what() << ")");
    }
    const nlohmann::json* list = &j;
    if (j.is_object()) {
      HYPLAN_THROW_UNLESS(j.contains("joints"), path << ": expected a \"joints\" list of rows");
      list = &j["joints"];
    }
    HYPLAN_THROW_UNLESS(list->is_array(), path << ": joints: expected a list of rows");
    for (size_t r = 0; r < list->size(); ++r) {
      const nlohmann::json& row = (*list)[r];
      HYPLAN_THROW_UNLESS(row.is_array() && static_cast<int>(row.size()) == k,
                          path << ": joints[" << r << "]: expected " << k << " numbers");
      VecX q(k);
      for (int i = 0; i < k; ++i) {
        HYPLAN_THROW_UNLESS(row[i].is_number() && std::isfinite(row[i].get<double>()),
                            path << ": joints[" << r << "][" << i << "]: expected a finite number");
        q(i) = row[i].get<double>();
      }
      rows.push_back(q);
    }
  } else {
    std::istringstream ls(text);
    std::string line;
    int lineno = 0;
    bool skip_first_col = false;
    while (std::getline(ls, line)) {
      ++lineno;
      if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
      std::vector<std::string> cells = split_csv(line);
      double v;
      if (rows.empty() && !parse_double(cells[0], v)) {  // header
        skip_first_col = cells[0] == "t" || cells[0] == "time";
        continue;
      }
      const size_t off = skip_first_col ? 1 : 0;
      HYPLAN_THROW_UNLESS(cells.size() == off + static_cast<size_t>(k),
                          path << ":" << lineno << ": expected " << k << " joint values"
                               << (off ? " after the time column" : "") << ", got "
                               << cells.size() - off);
      VecX q(k);
      for (int i = 0; i < k; ++i) {
        HYPLAN_THROW_UNLESS(parse_double(cells[off + i], q(i)) && std::isfinite(q(i)),
                            path << ":" << lineno << ": column " << off + i + 1
                                 << ": expected a finite number, got '" << cells[off + i] << "'");
      }
      rows.push_back(q);
    }
  }
  HYPLAN_THROW_UNLESS(!rows.empty(), path << ": the joint trajectory has no rows");
  return rows;
}

}  // namespace hyplan
