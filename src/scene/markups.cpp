#include "hyplan/scene/markups.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <charconv>
#include <fstream>
#include <iomanip>
#include <set>
#include <sstream>
#include <system_error>

#include "hyplan/core/check.hpp"

namespace hyplan::scene {

namespace {

namespace fs = std::filesystem;
using json = nlohmann::json;

[[noreturn]] void fail(const fs::path& file, const std::string& where, const std::string& msg) {
  throw InputError(file.string() + ":" + where + ": " + msg);
}

std::string read_text(const fs::path& path) {
  std::error_code ec;
  HYPLAN_THROW_UNLESS(fs::is_regular_file(path, ec),
                      path.string()
                          << ": expected a markups file, got a path that does not name a file");
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path.string() << ": expected a readable markups file, got a file "
                                                  "that cannot be opened");
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char ch) { return std::tolower(ch); });
  return s;
}

std::string got(const json& j) {
  std::string d = j.dump();
  if (d.size() > 60) d = d.substr(0, 57) + "...";
  return std::string(j.type_name()) + " " + d;
}

void check_labels(const fs::path& file, const MarkupPointList& list,
                  const std::vector<std::string>& where) {
  std::set<std::string> seen;
  for (std::size_t i = 0; i < list.points.size(); ++i) {
    if (list.points[i].label.empty())
      fail(file, where[i], "expected a non-empty label (it names the target), got an empty one");
    if (!seen.insert(list.points[i].label).second)
      fail(file, where[i],
           "expected unique labels (they name the targets), got '" + list.points[i].label +
               "' twice");
  }
}

// ------------------------------------------------------------------------------------------
// .mrk.json

MarkupPointList read_json(const fs::path& file, const std::string& text) {
  json root;
  try {
    root = json::parse(text);
  } catch (const json::parse_error& e) {
    const std::size_t at = std::min<std::size_t>(e.byte == 0 ? 0 : e.byte - 1, text.size());
    const long line = 1 + std::count(text.begin(), text.begin() + static_cast<long>(at), '\n');
    fail(file, std::to_string(line),
         std::string("expected markups JSON, got a syntax error: ") + e.what());
  } catch (const json::exception& e) {
    // out_of_range: a number literal beyond double (found by fuzzing: fuzz_regressions/markups)
    fail(file, "", std::string("expected markups JSON, got ") + e.what());
  }
  if (!root.is_object() || !root.contains("markups") || !root["markups"].is_array())
    fail(file, " markups",
         "expected an object with a 'markups' list (Slicer .mrk.json), got " +
             (root.is_object() ? std::string("no 'markups' list") : got(root)));
  MarkupPointList out;
  std::vector<std::string> where;
  bool have_list = false;
  const json& markups = root["markups"];
  for (std::size_t m = 0; m < markups.size(); ++m) {
    const std::string mp = " markups[" + std::to_string(m) + "]";
    const json& mk = markups[m];
    if (!mk.is_object()) fail(file, mp, "expected a markup object, got " + got(mk));
    if (!mk.contains("type") || !mk["type"].is_string())
      fail(file, mp + ".type",
           "expected a string (Fiducial for a point list), got " +
               (mk.contains("type") ? got(mk["type"]) : "nothing"));
    if (mk["type"] != "Fiducial") continue;  // lines, curves, planes: not targets
    std::string cs = "LPS", units = "mm";
    if (mk.contains("coordinateSystem")) {
      const json& c = mk["coordinateSystem"];
      if (!c.is_string() || (c != "LPS" && c != "RAS"))
        fail(file, mp + ".coordinateSystem", "expected \"LPS\" or \"RAS\", got " + got(c));
      cs = c.get<std::string>();
    }
    if (mk.contains("coordinateUnits")) {
      const json& u = mk["coordinateUnits"];
      if (!u.is_string() || (u != "mm" && u != "m"))
        fail(file, mp + ".coordinateUnits", "expected \"mm\" (or \"m\"), got " + got(u));
      units = u.get<std::string>();
    }
    if (have_list && (cs != out.coordinate_system || units != out.units))
      fail(file, mp + ".coordinateSystem",
           "expected every point list in " + out.coordinate_system + " " + out.units + ", got " +
               cs + " " + units);
    have_list = true;
    out.coordinate_system = cs;
    out.units = units;
    if (!mk.contains("controlPoints") || !mk["controlPoints"].is_array())
      fail(file, mp + ".controlPoints",
           "expected a list of control points, got " +
               (mk.contains("controlPoints") ? got(mk["controlPoints"]) : "nothing"));
    const json& cps = mk["controlPoints"];
    for (std::size_t i = 0; i < cps.size(); ++i) {
      const std::string pp = mp + ".controlPoints[" + std::to_string(i) + "]";
      const json& cp = cps[i];
      if (!cp.is_object()) fail(file, pp, "expected a control point object, got " + got(cp));
      if (cp.contains("positionStatus") && cp["positionStatus"] != "defined")
        fail(file, pp + ".positionStatus",
             "expected \"defined\" (a placed point), got " + got(cp["positionStatus"]));
      MarkupPoint p;
      if (cp.contains("label") && !cp["label"].is_string())
        fail(file, pp + ".label", "expected a string, got " + got(cp["label"]));
      p.label = cp.value("label", "");
      if (!cp.contains("position") || !cp["position"].is_array() || cp["position"].size() != 3)
        fail(file, pp + ".position",
             "expected 3 numbers [mm], got " +
                 (cp.contains("position") ? got(cp["position"]) : "nothing"));
      for (int k = 0; k < 3; ++k) {
        const json& v = cp["position"][static_cast<std::size_t>(k)];
        if (!v.is_number() || !std::isfinite(v.get<double>()))
          fail(file, pp + ".position[" + std::to_string(k) + "]",
               "expected a finite number, got " + got(v));
        p.position(k) = v.get<double>();
      }
      out.points.push_back(std::move(p));
      where.push_back(pp + ".label");
    }
  }
  if (!have_list)
    fail(file, " markups", "expected a markup of type Fiducial (a point list), got none");
  if (out.points.empty())
    fail(file, " markups", "expected at least one control point, got an empty point list");
  check_labels(file, out, where);
  return out;
}

// ------------------------------------------------------------------------------------------
// .fcsv

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t\r") - b + 1);
}

/// CSV fields; "..." quoting with "" for a quote. Returns false on an unterminated quote.
bool split_csv(const std::string& line, std::vector<std::string>& fields) {
  fields.assign(1, "");
  bool quoted = false;
  for (std::size_t i = 0; i < line.size(); ++i) {
    const char ch = line[i];
    if (quoted) {
      if (ch == '"' && i + 1 < line.size() && line[i + 1] == '"') {
        fields.back() += '"';
        ++i;
      } else if (ch == '"') {
        quoted = false;
      } else {
        fields.back() += ch;
      }
    } else if (ch == '"') {
      quoted = true;
    } else if (ch == ',') {
      fields.emplace_back();
    } else if (ch != '\r') {
      fields.back() += ch;
    }
  }
  return !quoted;
}

bool parse_number(const std::string& text, double& v) {
  const std::string s = trim(text);
  const char* b = s.data() + (!s.empty() && s[0] == '+' ? 1 : 0);
  const auto [end, ec] = std::from_chars(b, s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size() && std::isfinite(v);
}

MarkupPointList read_fcsv(const fs::path& file, const std::string& text) {
  MarkupPointList out;
  out.coordinate_system = "RAS";  // files without the line predate LPS support (Slicer < 4.11)
  std::vector<std::string> columns{"id", "x",   "y",   "z",    "ow",    "ox",   "oy",
                                   "oz", "vis", "sel", "lock", "label", "desc", "associatedNodeID"};
  std::vector<std::string> where;
  std::istringstream in(text);
  std::string line;
  int ln = 0;
  auto column = [&](const std::string& name, int l) {
    const auto it = std::find(columns.begin(), columns.end(), name);
    if (it == columns.end())
      fail(file, std::to_string(l), "expected a '" + name + "' column in '# columns =', got none");
    return static_cast<std::size_t>(it - columns.begin());
  };
  while (std::getline(in, line)) {
    ++ln;
    const std::string t = trim(line);
    if (t.empty()) continue;
    if (t[0] == '#') {
      const std::string body = trim(t.substr(1));
      const auto eq = body.find('=');
      if (eq == std::string::npos) continue;
      const std::string key = lower(trim(body.substr(0, eq))), value = trim(body.substr(eq + 1));
      if (key == "coordinatesystem") {
        if (value == "LPS" || value == "1")
          out.coordinate_system = "LPS";
        else if (value == "RAS" || value == "0")
          out.coordinate_system = "RAS";
        else
          fail(file, std::to_string(ln) + ": CoordinateSystem",
               "expected LPS, RAS, 0 (RAS) or 1 (LPS), got '" + value + "'");
      } else if (key == "columns") {
        std::vector<std::string> cols;
        split_csv(value, cols);
        for (std::string& c : cols) c = trim(c);
        columns = cols;
        for (const char* need : {"x", "y", "z", "label"}) column(need, ln);
      }
      continue;
    }
    std::vector<std::string> f;
    if (!split_csv(line, f))
      fail(file, std::to_string(ln), "expected CSV fields, got an unterminated \" quote");
    const std::size_t ix = column("x", ln), iy = column("y", ln), iz = column("z", ln),
                      il = column("label", ln);
    const std::size_t need = std::max({ix, iy, iz, il}) + 1;
    if (f.size() < need)
      fail(file, std::to_string(ln),
           "expected at least " + std::to_string(need) + " comma-separated fields (" +
               std::to_string(columns.size()) + " columns), got " + std::to_string(f.size()));
    MarkupPoint p;
    const std::size_t idx[3] = {ix, iy, iz};
    for (int k = 0; k < 3; ++k)
      if (!parse_number(f[idx[k]], p.position(k)))
        fail(file, std::to_string(ln) + ": " + columns[idx[k]],
             "expected a finite number [mm], got '" + f[idx[k]] + "'");
    p.label = trim(f[il]);
    out.points.push_back(std::move(p));
    where.push_back(std::to_string(ln) + ": label");
  }
  if (out.points.empty())
    fail(file, std::to_string(std::max(ln, 1)),
         "expected at least one point line (id,x,y,z,...), got none");
  check_labels(file, out, where);
  return out;
}

std::string g17(double v) {
  std::ostringstream s;
  s << std::setprecision(17) << v;
  return s.str();
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

}  // namespace

MarkupPointList read_markups(const fs::path& path) {
  const std::string name = lower(path.filename().string());
  const std::string text = read_text(path);
  if (ends_with(name, ".fcsv")) return read_fcsv(path, text);
  if (ends_with(name, ".json")) return read_json(path, text);
  fail(path, " extension",
       "expected a .mrk.json or .fcsv markups file, got '" + path.filename().string() + "'");
}

void write_markups_json(const fs::path& path, const MarkupPointList& list) {
  using json = nlohmann::ordered_json;  // Slicer's key order, for people reading the file
  json cps = json::array();
  for (std::size_t i = 0; i < list.points.size(); ++i) {
    const MarkupPoint& p = list.points[i];
    cps.push_back({{"id", std::to_string(i + 1)},
                   {"label", p.label},
                   {"description", ""},
                   {"associatedNodeID", ""},
                   {"position", {p.position.x(), p.position.y(), p.position.z()}},
                   {"orientation", {-1.0, -0.0, -0.0, -0.0, -1.0, -0.0, 0.0, 0.0, 1.0}},
                   {"selected", true},
                   {"locked", false},
                   {"visibility", true},
                   {"positionStatus", "defined"}});
  }
  json root = {{"@schema",
                "https://raw.githubusercontent.com/slicer/slicer/master/Modules/Loadable/Markups/"
                "Resources/Schema/markups-schema-v1.0.3.json#"},
               {"markups",
                {{{"type", "Fiducial"},
                  {"coordinateSystem", list.coordinate_system},
                  {"coordinateUnits", list.units},
                  {"locked", false},
                  {"labelFormat", "%N-%d"},
                  {"controlPoints", cps}}}}};
  std::ofstream out(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(out.good(), path.string() << ": cannot open for writing");
  out << root.dump(4) << "\n";  // nlohmann prints doubles with round-trip precision
  HYPLAN_THROW_UNLESS(out.good(), path.string() << ": write failed");
}

void write_markups_fcsv(const fs::path& path, const MarkupPointList& list) {
  HYPLAN_THROW_UNLESS(list.units == "mm", path.string() << ": .fcsv holds millimetres, got a point "
                                                           "list in "
                                                        << list.units);
  std::ofstream out(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(out.good(), path.string() << ": cannot open for writing");
  out << "# Markups fiducial file version = 4.11\n"
      << "# CoordinateSystem = " << list.coordinate_system << "\n"
      << "# columns = id,x,y,z,ow,ox,oy,oz,vis,sel,lock,label,desc,associatedNodeID\n";
  for (std::size_t i = 0; i < list.points.size(); ++i) {
    const MarkupPoint& p = list.points[i];
    out << i + 1 << "," << g17(p.position.x()) << "," << g17(p.position.y()) << ","
        << g17(p.position.z()) << ",0,0,0,1,1,1,0," << csv_field(p.label) << ",,\n";
  }
  HYPLAN_THROW_UNLESS(out.good(), path.string() << ": write failed");
}

}  // namespace hyplan::scene
