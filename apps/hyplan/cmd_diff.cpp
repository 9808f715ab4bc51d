// `hyplan diff A.json B.json`: compares two plan reports (format 2) target by target, within
// tolerances — the regression check of a scenario (docs/cli.md, docs/report-format.md).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "commands.hpp"
#include "hyplan/core/check.hpp"

namespace hyplan::cli {

namespace {

using nlohmann::json;

// The tolerances, by key (units in the help text).
struct Tolerances {
  std::map<std::string, double> v{{"alignment", 2e-5}, {"joints", 1e-3}, {"entry", 5e-4},
                                  {"force", 0.05},     {"bed", 5e-4},    {"miss", 2e-5}};
};

json read_report(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path << ": cannot read the report");
  std::stringstream text;
  text << in.rdbuf();
  json j;
  try {
    j = json::parse(text.str());
  } catch (const json::exception& e) {
    throw InputError(path + ": expected a JSON plan report, got a parse error: " + e.what());
  }
  HYPLAN_THROW_UNLESS(j.is_object() && j.contains("format") && j["format"].is_number_integer(),
                      path << ": expected a plan report with a \"format\" field");
  HYPLAN_THROW_UNLESS(j["format"].get<int>() == 2,
                      path << ": format: expected 2 (hyplan plan's report), got " << j["format"].dump());
  HYPLAN_THROW_UNLESS(j.contains("targets") && j["targets"].is_array(),
                      path << ": targets: expected a list");
  for (const json& t : j["targets"])
    HYPLAN_THROW_UNLESS(t.is_object() && t.contains("name") && t["name"].is_string() && t.contains("status") &&
                            t["status"].is_string(),
                        path << ": targets: expected objects with a name and a status");
  return j;
}

double number(const json& j, const char* key, const std::string& where) {
  HYPLAN_THROW_UNLESS(j.contains(key) && j[key].is_number(), where << "." << key << ": expected a number");
  return j[key].get<double>();
}

// |a − b| over the entries of two equally long number lists (or +inf when the lengths differ)
double max_abs_diff(const json& a, const json& b) {
  if (!a.is_array() || !b.is_array() || a.size() != b.size()) return INFINITY;
  double d = 0;
  for (size_t i = 0; i < a.size(); ++i) {
    if (!a[i].is_number() || !b[i].is_number()) return INFINITY;
    d = std::max(d, std::abs(a[i].get<double>() - b[i].get<double>()));
  }
  return d;
}
double distance(const json& a, const json& b) {
  if (a.is_null() && b.is_null()) return 0;
  if (!a.is_array() || !b.is_array() || a.size() != 3 || b.size() != 3) return INFINITY;
  double s = 0;
  for (size_t i = 0; i < 3; ++i) {
    if (!a[i].is_number() || !b[i].is_number()) return INFINITY;
    s += std::pow(a[i].get<double>() - b[i].get<double>(), 2);
  }
  return std::sqrt(s);
}

struct Row {
  std::string target, field, a, b;
  double delta = 0, tol = 0;
  bool ok = true;
};

std::string text(double v) {
  std::ostringstream o;
  o << std::setprecision(6) << v;
  return o.str();
}

}  // namespace

void add_diff(CLI::App& app) {
  struct Args {
    std::string a, b;
    std::vector<std::string> tols;
    bool json_out = false;
  };
  auto args = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "diff",
      "Compare two plan reports (report.json, format 2) target by target: status, alignment error, "
      "final joints, needle entry point and miss distance, contact force and bed height, each "
      "within a tolerance. Prints one line per compared figure; exit code 0 when every figure "
      "agrees, 1 when any differs (or a target is missing from one report), 2 on unreadable input. "
      "Tolerances (--tol KEY=VALUE, repeatable): alignment [m] 2e-5, joints [rad] 1e-3, entry [m] "
      "5e-4, miss [m] 2e-5, force [N] 0.05, bed [m] 5e-4.");
  c->add_option("A", args->a, "the reference report (e.g. the committed one)")->required();
  c->add_option("B", args->b, "the report to check")->required();
  c->add_option("--tol", args->tols, "KEY=VALUE tolerance override (repeatable)");
  c->add_flag("--json", args->json_out, "print the comparison as JSON instead of a table");
  c->callback([args] {
    Tolerances tol;
    for (const std::string& t : args->tols) {
      const auto eq = t.find('=');
      HYPLAN_THROW_UNLESS(eq != std::string::npos, "--tol " << t << ": expected KEY=VALUE");
      const std::string key = t.substr(0, eq), value = t.substr(eq + 1);
      HYPLAN_THROW_UNLESS(tol.v.count(key), "--tol " << t << ": unknown key '" << key
                                                     << "'; expected alignment, joints, entry, miss, force or bed");
      double x = 0;
      size_t used = 0;
      try {
        x = std::stod(value, &used);
      } catch (const std::exception&) {
        used = 0;
      }
      HYPLAN_THROW_UNLESS(used == value.size() && std::isfinite(x) && x >= 0,
                          "--tol " << t << ": expected a finite number >= 0, got '" << value << "'");
      tol.v[key] = x;
    }
    const json A = read_report(args->a), B = read_report(args->b);
    std::vector<Row> rows;
    auto add = [&](const std::string& target, const std::string& field, const std::string& a,
                   const std::string& b, double delta, const char* key) {
      Row r{target, field, a, b, delta, key ? tol.v[key] : 0.0, true};
      r.ok = key ? delta <= r.tol : a == b;
      rows.push_back(r);
    };
    add("(plan)", "status", A.value("status", "?"), B.value("status", "?"), 0, nullptr);
    std::map<std::string, const json*> in_b;
    for (const json& t : B["targets"]) in_b[t["name"].get<std::string>()] = &t;
    for (const json& ta : A["targets"]) {
      const std::string name = ta["name"];
      const auto it = in_b.find(name);
      if (it == in_b.end()) {
        add(name, "present", "yes", "no", 0, nullptr);
        continue;
      }
      const json& tb = *it->second;
      in_b.erase(it);
      const std::string wa = args->a + ": " + name, wb = args->b + ": " + name;
      add(name, "status", ta["status"], tb["status"], 0, nullptr);
      const double ea = number(ta, "alignment_error_m", wa), eb = number(tb, "alignment_error_m", wb);
      add(name, "alignment_error_m", text(ea), text(eb), std::abs(ea - eb), "alignment");
      const json qa = ta.value("joint_angles_rad", json()), qb = tb.value("joint_angles_rad", json());
      add(name, "joint_angles_rad", qa.dump(), qb.dump(), max_abs_diff(qa, qb), "joints");
      json na = ta.value("needle", json::object()), nb = tb.value("needle", json::object());
      if (!na.is_object()) na = json::object();  // (then "expected a number" below names it)
      if (!nb.is_object()) nb = json::object();
      add(name, "needle.entry_point_P_m", na.value("entry_point_P_m", json()).dump(),
          nb.value("entry_point_P_m", json()).dump(),
          distance(na.value("entry_point_P_m", json()), nb.value("entry_point_P_m", json())), "entry");
      const double ma = number(na, "miss_distance_m", wa + ".needle"), mb = number(nb, "miss_distance_m", wb + ".needle");
      add(name, "needle.miss_distance_m", text(ma), text(mb), std::abs(ma - mb), "miss");
      const double fa = number(ta, "contact_force_N", wa), fb = number(tb, "contact_force_N", wb);
      add(name, "contact_force_N", text(fa), text(fb), std::abs(fa - fb), "force");
      const double ba = number(ta, "bed_height_m", wa), bb = number(tb, "bed_height_m", wb);
      add(name, "bed_height_m", text(ba), text(bb), std::abs(ba - bb), "bed");
    }
    for (const auto& [name, t] : in_b) add(name, "present", "no", "yes", 0, nullptr);
    bool same = true;
    for (const Row& r : rows) same = same && r.ok;
    if (args->json_out) {
      json out;
      out["a"] = args->a;
      out["b"] = args->b;
      out["same"] = same;
      json rs = json::array();
      for (const Row& r : rows) {
        json o{{"target", r.target}, {"field", r.field}, {"a", r.a}, {"b", r.b}, {"ok", r.ok}};
        if (r.tol > 0 || std::isfinite(r.delta)) o["delta"] = std::isfinite(r.delta) ? json(r.delta) : json(nullptr);
        o["tolerance"] = r.tol;
        rs.push_back(o);
      }
      out["rows"] = rs;
      std::cout << out.dump(2) << "\n";
    } else {
      for (const Row& r : rows)
        std::cout << (r.ok ? "  same  " : "  DIFF  ") << r.target << " " << r.field << ": " << r.a << " | " << r.b
                  << (r.tol > 0 || r.delta != 0 ? " (|d| " + text(r.delta) + ", tol " + text(r.tol) + ")" : "")
                  << "\n";
      std::cout << (same ? "hyplan diff: the reports agree" : "hyplan diff: the reports differ") << "\n";
    }
    exit_code = same ? kExitOk : kExitDiffers;
  });
}

}  // namespace hyplan::cli
