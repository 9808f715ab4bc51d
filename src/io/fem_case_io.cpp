#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "hyplan/core/check.hpp"
#include "hyplan/io/fem_case.hpp"

namespace hyplan {

namespace {
using nlohmann::json;

const json& field(const json& obj, const char* key, const std::string& where) {
  HYPLAN_THROW_UNLESS(obj.is_object(), where << ": expected an object");
  auto it = obj.find(key);
  HYPLAN_THROW_UNLESS(it != obj.end(), where << "." << key << ": missing field");
  return *it;
}

double number(const json& v, const std::string& where) {
  HYPLAN_THROW_UNLESS(v.is_number(), where << ": expected a number, got " << v.type_name());
  const double d = v.get<double>();
  HYPLAN_THROW_UNLESS(std::isfinite(d), where << ": expected a finite number");
  return d;
}

int integer(const json& v, const std::string& where) {
  HYPLAN_THROW_UNLESS(v.is_number_integer(), where << ": expected an integer, got " << v.type_name());
  const auto i = v.get<long long>();
  HYPLAN_THROW_UNLESS(i >= -2147483647LL && i <= 2147483647LL, where << ": integer out of range");
  return static_cast<int>(i);
}

std::vector<DofValue> dof_values(const json& arr, const std::string& where) {
  HYPLAN_THROW_UNLESS(arr.is_array(), where << ": expected a list of {node, dof, value}");
  std::vector<DofValue> out;
  for (size_t k = 0; k < arr.size(); ++k) {
    const std::string w = where + "[" + std::to_string(k) + "]";
    out.push_back({integer(field(arr[k], "node", w), w + ".node"),
                   integer(field(arr[k], "dof", w), w + ".dof"),
                   number(field(arr[k], "value", w), w + ".value")});
  }
  return out;
}
}  // namespace

StaticProblem parse_fem_case(const std::string& text, const std::string& source) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    // parse_error, and out_of_range for a number literal beyond double (e.g. 1e400)
    HYPLAN_THROW_UNLESS(false, source << ": not valid JSON (" << e.what() << ")");
  }
  const json* c = &doc;
  std::string where = source;
  if (doc.is_object() && doc.contains("case")) {
    c = &doc["case"];
    where += ": case";
  }
  HYPLAN_THROW_UNLESS(c->is_object(), where << ": expected a JSON object");
  if (c->contains("format")) {
    const json& f = (*c)["format"];
    HYPLAN_THROW_UNLESS(f.is_string() && f.get<std::string>() == "hyplan-fem-case-1",
                        where << ".format: expected \"hyplan-fem-case-1\", got " << f.dump());
  }
  StaticProblem p;
  const json& nodes = field(*c, "nodes", where);
  HYPLAN_THROW_UNLESS(nodes.is_array() && !nodes.empty(), where << ".nodes: expected a non-empty "
                                                                   "list of [x, y, z]");
  p.mesh.nodes.resize(static_cast<Eigen::Index>(nodes.size()), 3);
  for (size_t i = 0; i < nodes.size(); ++i) {
    const std::string w = where + ".nodes[" + std::to_string(i) + "]";
    HYPLAN_THROW_UNLESS(nodes[i].is_array() && nodes[i].size() == 3, w << ": expected [x, y, z]");
    for (int d = 0; d < 3; ++d) p.mesh.nodes(i, d) = number(nodes[i][d], w);
  }
  const json& hexes = field(*c, "hexes", where);
  HYPLAN_THROW_UNLESS(hexes.is_array() && !hexes.empty(),
                      where << ".hexes: expected a non-empty list of 8 node indices each");
  p.mesh.hexes.resize(static_cast<Eigen::Index>(hexes.size()), 8);
  for (size_t e = 0; e < hexes.size(); ++e) {
    const std::string w = where + ".hexes[" + std::to_string(e) + "]";
    HYPLAN_THROW_UNLESS(hexes[e].is_array() && hexes[e].size() == 8, w << ": expected 8 node indices");
    for (int a = 0; a < 8; ++a) p.mesh.hexes(e, a) = integer(hexes[e][a], w);
  }
  const json& mat = field(*c, "material", where);
  p.material.young_modulus = number(field(mat, "young_modulus", where + ".material"),
                                    where + ".material.young_modulus");
  p.material.poisson_ratio = number(field(mat, "poisson_ratio", where + ".material"),
                                    where + ".material.poisson_ratio");
  p.material.density = mat.contains("density") ? number(mat["density"], where + ".material.density")
                                               : 0.0;
  if (c->contains("nlgeom")) {
    HYPLAN_THROW_UNLESS((*c)["nlgeom"].is_boolean(), where << ".nlgeom: expected true or false");
    p.nlgeom = (*c)["nlgeom"].get<bool>();
  }
  p.dirichlet = dof_values(field(*c, "dirichlet", where), where + ".dirichlet");
  p.loads = c->contains("loads") ? dof_values((*c)["loads"], where + ".loads")
                                 : std::vector<DofValue>{};
  validate_hex_mesh(p.mesh, where);
  validate_material(p.material, where + ".material");
  validate_static_problem(p, where);
  return p;
}

StaticProblem read_fem_case(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot open the FEM case file");
  std::stringstream ss;
  ss << in.rdbuf();
  return parse_fem_case(ss.str(), path);
}

}  // namespace hyplan
