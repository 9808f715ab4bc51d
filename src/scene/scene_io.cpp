#include "hyplan/scene/scene_io.hpp"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <initializer_list>
#include <limits>
#include <map>
#include <numbers>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/scene/image_frame.hpp"
#include "hyplan/scene/markups.hpp"

namespace hyplan::scene {

namespace {

namespace fs = std::filesystem;

// ------------------------------------------------------------------------------------------
// error context

/// Where a message points: the file shown to the user, the directory relative paths are resolved
/// against, and the fields that came from `--set` overrides (display path → "path=value").
struct Ctx {
  std::string file;
  fs::path base_dir;
  std::map<std::string, std::string> overrides;
  std::string note;  ///< appended to every message (e.g. which scene line named this file)
};

/// The override that produced `path` (or a parent of it), if any.
const std::string* override_for(const Ctx& c, const std::string& path) {
  for (const auto& [p, text] : c.overrides) {
    if (path == p) return &text;
    if (path.size() > p.size() && path.compare(0, p.size(), p) == 0 &&
        (path[p.size()] == '.' || path[p.size()] == '['))
      return &text;
  }
  return nullptr;
}

[[noreturn]] void fail(const Ctx& c, const YAML::Node& n, const std::string& path,
                       const std::string& msg) {
  std::ostringstream os;
  os << c.file;
  if (const std::string* o = override_for(c, path)) {
    os << ": --set " << *o;
  } else if (n.IsDefined() && n.Mark().line >= 0) {
    os << ":" << n.Mark().line + 1;
  }
  os << ": " << (path.empty() ? "<top level>" : path) << ": " << msg << c.note;
  throw InputError(os.str());
}

std::string child_path(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}
std::string index_path(const std::string& parent, std::size_t i) {
  return parent + "[" + std::to_string(i) + "]";
}

/// What a node is, for "got ..." in messages.
std::string describe(const YAML::Node& n) {
  if (!n.IsDefined()) return "nothing (field missing)";
  switch (n.Type()) {
    case YAML::NodeType::Null:
      return "null (empty value)";
    case YAML::NodeType::Scalar:
      return n.Tag() == "!" ? "the quoted string \"" + n.Scalar() + "\"" : n.Scalar();
    case YAML::NodeType::Sequence:
      return "a sequence of " + std::to_string(n.size()) + " entries";
    case YAML::NodeType::Map:
      return "a map";
    default:
      return "an undefined value";
  }
}

// ------------------------------------------------------------------------------------------
// scalars

/// Shortest text that reads back to the same double (YAML spellings for NaN and infinities).
std::string num(double v) {
  if (std::isnan(v)) return ".nan";
  if (std::isinf(v)) return v > 0 ? ".inf" : "-.inf";
  char buf[64];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v);
  HYPLAN_DEMAND(ec == std::errc());
  return std::string(buf, end);
}

bool is_plain_scalar(const YAML::Node& n) {
  return n.IsScalar() && n.Tag() != "!";
}

/// YAML 1.2 core-schema float: decimal/exponent notation, .inf, -.inf, .nan (any case form).
bool parse_double(const YAML::Node& n, double& v) {
  if (!is_plain_scalar(n)) return false;
  std::string s = n.Scalar();
  if (s == ".nan" || s == ".NaN" || s == ".NAN") {
    v = std::nan("");
    return true;
  }
  bool neg = false;
  std::string body = s;
  if (!body.empty() && (body[0] == '+' || body[0] == '-')) {
    neg = body[0] == '-';
    body = body.substr(1);
  }
  if (body == ".inf" || body == ".Inf" || body == ".INF") {
    v = neg ? -INFINITY : INFINITY;
    return true;
  }
  if (body.empty() || !(std::isdigit(static_cast<unsigned char>(body[0])) || body[0] == '.'))
    return false;
  double x = 0.0;
  const auto [end, ec] = std::from_chars(body.data(), body.data() + body.size(), x);
  if (ec != std::errc() || end != body.data() + body.size()) return false;
  v = neg ? -x : x;
  return true;
}

bool parse_int(const YAML::Node& n, int& v) {
  if (!is_plain_scalar(n)) return false;
  std::string s = n.Scalar();
  if (!s.empty() && s[0] == '+') s = s.substr(1);
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  return !s.empty() && ec == std::errc() && end == s.data() + s.size();
}

bool parse_bool(const YAML::Node& n, bool& v) {
  if (!is_plain_scalar(n)) return false;
  const std::string& s = n.Scalar();
  if (s == "true" || s == "True" || s == "TRUE") {
    v = true;
    return true;
  }
  if (s == "false" || s == "False" || s == "FALSE") {
    v = false;
    return true;
  }
  return false;
}

using Pred = std::function<bool(double)>;
bool any_finite(double v) {
  return std::isfinite(v);
}

/// A number node checked against `ok` (always rejecting NaN/Inf unless allow_nan).
double read_number(const Ctx& c, const YAML::Node& n, const std::string& path, const Pred& ok,
                   const std::string& expected, bool allow_nan = false) {
  double v = 0.0;
  if (!parse_double(n, v)) fail(c, n, path, "expected " + expected + ", got " + describe(n));
  if (allow_nan && std::isnan(v)) return v;
  if (!std::isfinite(v) || !ok(v)) fail(c, n, path, "expected " + expected + ", got " + n.Scalar());
  return v;
}

VecX read_vector(const Ctx& c, const YAML::Node& n, const std::string& path, int size,
                 const std::string& expected, bool allow_nan = false) {
  const std::string what = size >= 0 ? "a sequence of " + std::to_string(size) + " " + expected
                                     : "a sequence of " + expected;
  if (!n.IsSequence() || (size >= 0 && static_cast<int>(n.size()) != size))
    fail(c, n, path, "expected " + what + ", got " + describe(n));
  VecX v(static_cast<Eigen::Index>(n.size()));
  for (std::size_t i = 0; i < n.size(); ++i)
    v(static_cast<Eigen::Index>(i)) =
        read_number(c, n[i], index_path(path, i), any_finite,
                    allow_nan ? "a number or .nan" : "a finite number", allow_nan);
  return v;
}

Vec3 read_vec3(const Ctx& c, const YAML::Node& n, const std::string& path,
               const std::string& unit) {
  return read_vector(c, n, path, 3, "finite numbers " + unit);
}

// ------------------------------------------------------------------------------------------
// maps

/// A YAML map with a fixed set of allowed keys: unknown and duplicate keys are rejected up front;
/// getters return defaults for missing optional keys.
class MapReader {
 public:
  MapReader(const Ctx& c, const YAML::Node& n, std::string path,
            std::initializer_list<const char*> allowed)
      : c_(c), node_(n), path_(std::move(path)), allowed_(allowed.begin(), allowed.end()) {
    if (n.IsNull()) return;  // `section:` with nothing after it = all defaults
    if (!n.IsMap()) fail(c_, n, path_, "expected a map, got " + describe(n));
    std::set<std::string> seen;
    for (auto it = n.begin(); it != n.end(); ++it) {
      const std::string key = it->first.Scalar();
      const std::string kp = child_path(path_, key);
      if (std::find(allowed_.begin(), allowed_.end(), key) == allowed_.end()) {
        std::string list;
        for (const std::string& a : allowed_) list += (list.empty() ? "" : ", ") + a;
        fail(c_, it->first, kp, "unknown field '" + key + "'; allowed: " + list);
      }
      if (!seen.insert(key).second) fail(c_, it->first, kp, "duplicate field '" + key + "'");
    }
  }

  const std::string& path() const { return path_; }
  const YAML::Node& node() const { return node_; }
  std::string sub(const std::string& key) const { return child_path(path_, key); }

  bool has(const std::string& key) const {
    demand_allowed(key);
    return node_.IsMap() && node_[key].IsDefined();
  }
  YAML::Node get(const std::string& key) const {
    demand_allowed(key);
    if (!node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    return node_[key];
  }
  YAML::Node required(const std::string& key, const std::string& expected) const {
    if (!has(key))
      fail(c_, node_, sub(key), "expected " + expected + ", got nothing (required field missing)");
    return get(key);
  }

  double number(const std::string& key, double def, const Pred& ok,
                const std::string& expected) const {
    return has(key) ? read_number(c_, get(key), sub(key), ok, expected) : def;
  }
  int integer(const std::string& key, int def, int min, const std::string& unit) const {
    if (!has(key)) return def;
    const YAML::Node n = get(key);
    int v = 0;
    const std::string expected = "an integer >= " + std::to_string(min) + unit;
    if (!parse_int(n, v) || v < min)
      fail(c_, n, sub(key), "expected " + expected + ", got " + describe(n));
    return v;
  }
  bool boolean(const std::string& key, bool def) const {
    if (!has(key)) return def;
    bool v = false;
    if (!parse_bool(get(key), v))
      fail(c_, get(key), sub(key), "expected true or false, got " + describe(get(key)));
    return v;
  }
  std::string string(const std::string& key, const std::string& def) const {
    if (!has(key)) return def;
    return read_string(get(key), sub(key));
  }
  std::string read_string(const YAML::Node& n, const std::string& p) const {
    if (!n.IsScalar() || n.Scalar().empty())
      fail(c_, n, p, "expected a non-empty string, got " + describe(n));
    return n.Scalar();
  }
  Vec3 vec3(const std::string& key, const Vec3& def, const std::string& unit) const {
    return has(key) ? read_vec3(c_, get(key), sub(key), unit) : def;
  }
  /// A file path, resolved against the scene directory; must name an existing regular file.
  std::string file(const YAML::Node& n, const std::string& p, const std::string& what) const {
    if (!n.IsScalar() || n.Scalar().empty())
      fail(c_, n, p, "expected a path to " + what + ", got " + describe(n));
    fs::path f(n.Scalar());
    if (f.is_relative()) f = c_.base_dir / f;
    f = f.lexically_normal();
    std::error_code ec;
    if (!fs::is_regular_file(f, ec))
      fail(c_, n, p,
           "expected a path to " + what + ", got '" + n.Scalar() + "', which does not exist (" +
               f.string() + ")");
    return f.string();
  }

 private:
  void demand_allowed(const std::string& key) const {
    HYPLAN_DEMAND(std::find(allowed_.begin(), allowed_.end(), key) != allowed_.end());
  }
  const Ctx& c_;
  YAML::Node node_;
  std::string path_;
  std::vector<std::string> allowed_;
};

const Pred kPositive = [](double v) { return v > 0; };
const Pred kNonNegative = [](double v) { return v >= 0; };

// ------------------------------------------------------------------------------------------
// rotations and poses

/// R from rpy (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)).
Mat3 rpy_rotation(const Vec3& rpy) {
  return (Eigen::AngleAxisd(rpy.z(), Vec3::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Vec3::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Vec3::UnitX()))
      .toRotationMatrix();
}

/// The rotation taking z to the unit vector a with the least angle (for a = −z: π about y), then
/// rolled by `roll` about a. R = I + [w]× + [w]×² / (1 + c), w = z × a, c = z · a (exact for the
/// coordinate axes, so `axis: [1, 0, 0]` gives R_y(π/2) with exact zeros).
Mat3 axis_rotation(const Vec3& a, double roll) {
  const Vec3 w = Vec3::UnitZ().cross(a);
  const double cosang = a.z();
  Mat3 R;
  if (cosang < -1.0 + 1e-12) {
    R = Mat3(Eigen::AngleAxisd(std::numbers::pi, Vec3::UnitY()));
    R = R.array().round();  // diag(-1, 1, -1)
  } else {
    const Mat3 W = skew(w);
    R = Mat3::Identity() + W + W * W / (1.0 + cosang);
  }
  if (roll != 0.0) R = Eigen::AngleAxisd(roll, a).toRotationMatrix() * R;
  return R;
}

/// Orientation keys of a pose map: at most one of rpy, quaternion, rotation (and axis + roll when
/// allow_axis). Returns `def` when none is given.
Mat3 read_orientation(const Ctx& c, const MapReader& m, bool allow_axis, const Mat3& def) {
  std::vector<std::string> given;
  for (const char* k : {"rpy", "quaternion", "rotation", "axis"})
    if ((allow_axis || std::string(k) != "axis") && m.has(k)) given.push_back(k);
  if (given.size() > 1)
    fail(c, m.get(given[1]), m.sub(given[1]),
         "expected one orientation (" +
             std::string(allow_axis ? "rpy, quaternion, rotation or axis"
                                    : "rpy, quaternion or rotation") +
             "), got both '" + given[0] + "' and '" + given[1] + "'");
  if (allow_axis && m.has("roll") && (given.empty() || given[0] != "axis"))
    fail(c, m.get("roll"), m.sub("roll"),
         "expected 'roll' only together with 'axis', got it without");
  if (given.empty()) return def;
  const std::string& k = given[0];
  const YAML::Node n = m.get(k);
  if (k == "rpy") return rpy_rotation(read_vec3(c, n, m.sub(k), "[rad] (roll, pitch, yaw)"));
  if (k == "quaternion") {
    const VecX q = read_vector(c, n, m.sub(k), 4, "finite numbers (w, x, y, z)");
    if (q.norm() < 1e-9)
      fail(c, n, m.sub(k), "expected a non-zero quaternion (w, x, y, z), got zero");
    return Quat(q(0), q(1), q(2), q(3)).normalized().toRotationMatrix();
  }
  if (k == "axis") {
    const Vec3 a = read_vec3(c, n, m.sub(k), "(direction of the probe z axis)");
    if (a.norm() < 1e-12) fail(c, n, m.sub(k), "expected a non-zero direction, got [0, 0, 0]");
    const double roll = m.number("roll", 0.0, any_finite, "a finite angle [rad]");
    return axis_rotation(a.normalized(), roll);
  }
  // rotation: 3 rows of 3
  if (!n.IsSequence() || n.size() != 3)
    fail(c, n, m.sub(k), "expected 3 rows of 3 numbers (a rotation matrix), got " + describe(n));
  Mat3 R;
  for (std::size_t i = 0; i < 3; ++i)
    R.row(static_cast<Eigen::Index>(i)) =
        read_vec3(c, n[i], index_path(m.sub(k), i), "(a rotation matrix row)").transpose();
  if (!is_rotation(R, 1e-6))
    fail(c, n, m.sub(k),
         "expected a rotation matrix (orthonormal rows, det +1, to 1e-6), got a "
         "matrix with det " +
             num(R.determinant()));
  if (!is_rotation(R, 1e-12)) {
    // hand-typed rows (0.7071...): snap to the nearest rotation so downstream code sees one
    const Eigen::JacobiSVD<Mat3> svd(R, Eigen::ComputeFullU | Eigen::ComputeFullV);
    R = svd.matrixU() * svd.matrixV().transpose();
  }
  return R;
}

SE3 read_pose(const Ctx& c, const YAML::Node& n, const std::string& path) {
  MapReader m(c, n, path, {"position", "rpy", "quaternion", "rotation"});
  SE3 X = SE3::Identity();
  X.linear() = read_orientation(c, m, false, Mat3::Identity());
  X.translation() = m.vec3("position", Vec3::Zero(), "[m]");
  return X;
}

// ------------------------------------------------------------------------------------------
// sections

Material read_material(const Ctx& c, const YAML::Node& n, const std::string& path,
                       const Material& def) {
  MapReader m(c, n, path, {"young_modulus", "poisson_ratio", "density"});
  Material out;
  out.young_modulus = m.number("young_modulus", def.young_modulus, kPositive, "a number > 0 Pa");
  out.poisson_ratio = m.number(
      "poisson_ratio", def.poisson_ratio, [](double v) { return v > -1.0 && v < 0.5; },
      "a number in (-1, 0.5) (Poisson's ratio)");
  out.density = m.number("density", def.density, kNonNegative, "a number >= 0 kg/m^3");
  return out;
}

RayleighDamping read_damping(const Ctx& c, const YAML::Node& n, const std::string& path,
                             const RayleighDamping& def) {
  MapReader m(c, n, path, {"mass", "stiffness"});
  RayleighDamping d;
  d.mass = m.number("mass", def.mass, kNonNegative, "a number >= 0 1/s (Rayleigh mass factor)");
  d.stiffness = m.number("stiffness", def.stiffness, kNonNegative,
                         "a number >= 0 s (Rayleigh stiffness factor)");
  return d;
}

RobotSpec read_robot(const Ctx& c, const YAML::Node& n) {
  MapReader m(c, n, "robot",
              {"urdf", "base_link", "tip_link", "base_pose", "initial_joints", "joint_lower",
               "joint_upper", "max_joint_step", "cylinder_pose"});
  RobotSpec r;
  const YAML::Node urdf_node = m.required("urdf", "a path to the URDF file");
  r.urdf = m.file(urdf_node, m.sub("urdf"), "the URDF file");
  r.base_link = m.string("base_link", r.base_link);
  r.tip_link = m.string("tip_link", r.tip_link);
  if (m.has("base_pose")) r.X_WB = read_pose(c, m.get("base_pose"), m.sub("base_pose"));
  if (m.has("cylinder_pose")) r.X_TE = read_pose(c, m.get("cylinder_pose"), m.sub("cylinder_pose"));
  r.max_joint_step =
      m.number("max_joint_step", r.max_joint_step, kPositive, "a number > 0 rad/frame");

  // the chain decides the joint count and the limits
  kinematics::SerialChain chain;
  try {
    chain = kinematics::load_serial_chain(r.urdf, r.base_link, r.tip_link);
  } catch (const InputError& e) {
    fail(c, m.has("tip_link") ? m.get("tip_link") : urdf_node,
         m.has("tip_link") ? m.sub("tip_link") : m.sub("urdf"),
         "expected a URDF with a serial chain '" + r.base_link + "' -> '" + r.tip_link +
             "', got: " + e.what());
  }
  const int nj = chain.num_joints();
  const std::string count = std::to_string(nj) + " joint values";
  r.initial_joints = m.has("initial_joints")
                         ? read_vector(c, m.get("initial_joints"), m.sub("initial_joints"), nj,
                                       "finite numbers [rad] (the chain has " + count + ")")
                         : VecX::Zero(nj);
  for (const char* k : {"joint_lower", "joint_upper"}) {
    if (!m.has(k)) continue;
    (std::string(k) == "joint_lower" ? r.joint_lower : r.joint_upper) = read_vector(
        c, m.get(k), m.sub(k), nj,
        "numbers [rad] or .nan to keep the URDF limit (the chain has " + count + ")", true);
  }
  VecX lo = chain.lower_limits(), hi = chain.upper_limits();
  apply_joint_limit_overrides(r, lo, hi);
  for (int i = 0; i < nj; ++i) {
    if (!(lo(i) < hi(i)))
      fail(c, m.has("joint_lower") ? m.get("joint_lower") : m.get("joint_upper"),
           m.has("joint_lower") ? m.sub("joint_lower") : m.sub("joint_upper"),
           "expected lower < upper for joint '" + chain.joints[i].name + "', got lower " +
               num(lo(i)) + " >= upper " + num(hi(i)));
    if (r.initial_joints(i) < lo(i) || r.initial_joints(i) > hi(i)) {
      std::ostringstream os;
      os << "expected joint '" << chain.joints[i].name << "' within its limits [" << lo(i) << ", "
         << hi(i) << "] rad, got " << r.initial_joints(i);
      fail(c, m.get("initial_joints"), m.sub("initial_joints"), os.str());
    }
  }
  return r;
}

SoftPartSpec read_soft_part(const Ctx& c, const YAML::Node& n) {
  MapReader m(c, n, "soft_part", {"cylinder", "mesh", "material", "damping", "rotation"});
  SoftPartSpec s;
  if (m.has("cylinder")) {
    MapReader cy(c, m.get("cylinder"), m.sub("cylinder"),
                 {"radius", "length", "layers", "nodes_per_layer"});
    s.cylinder.radius = cy.number("radius", s.cylinder.radius, kPositive, "a number > 0 m");
    s.cylinder.length = cy.number("length", s.cylinder.length, kPositive, "a number > 0 m");
    s.cylinder.layers = cy.integer("layers", s.cylinder.layers, 2, " (node layers)");
    s.cylinder.nodes_per_layer = cy.integer("nodes_per_layer", s.cylinder.nodes_per_layer, 4, "");
    const int k = static_cast<int>(std::lround(std::sqrt(double(s.cylinder.nodes_per_layer))));
    if (k * k != s.cylinder.nodes_per_layer)
      fail(c, cy.get("nodes_per_layer"), cy.sub("nodes_per_layer"),
           "expected a square k*k >= 4 (a k x k node grid on the disc), got " +
               std::to_string(s.cylinder.nodes_per_layer));
  }
  if (m.has("mesh"))
    fail(c, m.get("mesh"), m.sub("mesh"),
         "expected no mesh (reserved: format 1 supports only the procedural cylinder), got " +
             describe(m.get("mesh")));
  if (m.has("material"))
    s.material = read_material(c, m.get("material"), m.sub("material"), s.material);
  if (m.has("damping")) s.damping = read_damping(c, m.get("damping"), m.sub("damping"), s.damping);
  if (m.has("rotation")) {
    const std::string v = m.string("rotation", "polar");
    if (v == "polar")
      s.rotation = RotationMethod::polar;
    else if (v == "large")
      s.rotation = RotationMethod::large;
    else
      fail(c, m.get("rotation"), m.sub("rotation"), "expected polar or large, got " + v);
  }
  return s;
}

ProbeSpec read_probe(const Ctx& c, const YAML::Node& n) {
  MapReader m(c, n, "probe",
              {"mass", "length", "radius", "mesh", "tip", "needle_origin", "needle_direction",
               "needle_max_depth", "collision_samples", "contact_sides", "contact_side_angle"});
  ProbeSpec p;
  p.mass = m.number("mass", p.mass, kPositive, "a number > 0 kg");
  p.length = m.number("length", p.length, kPositive, "a number > 0 m");
  p.radius = m.number("radius", p.radius, kPositive, "a number > 0 m");
  if (m.has("mesh")) p.mesh = m.file(m.get("mesh"), m.sub("mesh"), "the probe mesh");
  p.tip = m.vec3("tip", p.tip, "[m] in the probe frame");
  p.needle_origin = m.vec3("needle_origin", p.needle_origin, "[m] in the probe frame");
  if (m.has("needle_direction")) {
    const Vec3 d =
        m.vec3("needle_direction", p.needle_direction, "(a direction in the probe frame)");
    const double len = d.norm();
    if (len < 1e-12)
      fail(c, m.get("needle_direction"), m.sub("needle_direction"),
           "expected a non-zero direction, got [0, 0, 0]");
    // normalize only when needed, so a written (already unit) direction reads back unchanged
    p.needle_direction =
        std::abs(len - 1.0) > 4 * std::numeric_limits<double>::epsilon() ? Vec3(d / len) : d;
  }
  p.needle_max_depth =
      m.number("needle_max_depth", p.needle_max_depth, kPositive, "a number > 0 m");
  p.collision_samples = m.integer("collision_samples", p.collision_samples, 2, " (points)");
  p.contact_sides = m.integer("contact_sides", p.contact_sides, 1, " (wall sides per sample)");
  p.contact_side_angle =
      m.number("contact_side_angle", p.contact_side_angle, [](double v) { return v > 0 && v < M_PI; },
               "a number in (0, pi) rad");
  return p;
}

bool inside_box(const Vec3& p, const Vec3& lo, const Vec3& hi) {
  return (p.array() >= lo.array()).all() && (p.array() <= hi.array()).all();
}
std::string fmt_vec(const Vec3& v) {
  std::ostringstream os;
  os << "[" << v.x() << ", " << v.y() << ", " << v.z() << "]";
  return os.str();
}

PatientSpec read_patient(const Ctx& c, const YAML::Node& n) {
  MapReader m(
      c, n, "patient",
      {"grid_min", "grid_max", "grid_margin", "grid_nodes", "tissue", "damping", "fixed_sides",
       "spring_stiffness", "organs", "bed_height", "bed_height_min", "bed_height_max",
       "prostate_voxel_size", "tangent_refresh_angle", "image_units", "image_coordinates",
       "image_to_patient"});
  PatientSpec p;

  // the image frame of the organ meshes (and of markups targets)
  p.image.units = m.string("image_units", p.image.units);
  if (p.image.units != "m" && p.image.units != "mm")
    fail(c, m.get("image_units"), m.sub("image_units"), "expected m or mm, got " + p.image.units);
  p.image.coordinates = m.string("image_coordinates", p.image.coordinates);
  if (p.image.coordinates != "LPS" && p.image.coordinates != "RAS" && p.image.coordinates != "P")
    fail(c, m.get("image_coordinates"), m.sub("image_coordinates"),
         "expected LPS, RAS or P (already the patient frame), got " + p.image.coordinates);
  if (m.has("image_to_patient"))
    p.image.X_PI = read_pose(c, m.get("image_to_patient"), m.sub("image_to_patient"));
  else if (p.image.coordinates != "P")
    fail(c, m.node(), m.sub("image_to_patient"),
         "expected the pose of the image frame in P ({position: [m], rpy|quaternion|rotation}) "
         "with image_coordinates " +
             p.image.coordinates + ", got nothing (required field missing)");

  // the grid box: given, or derived from the organs below
  const bool derive_grid = !m.has("grid_min") && !m.has("grid_max");
  if (m.has("grid_min") != m.has("grid_max"))
    fail(c, m.has("grid_min") ? m.get("grid_min") : m.get("grid_max"),
         m.has("grid_min") ? m.sub("grid_max") : m.sub("grid_min"),
         "expected both grid_min and grid_max, or neither (then the organs' bounding box plus "
         "grid_margin), got only one");
  if (derive_grid)
    p.grid_margin = m.number("grid_margin", kDefaultGridMargin, kNonNegative, "a number >= 0 m");
  if (m.has("grid_margin") && !derive_grid)
    fail(c, m.get("grid_margin"), m.sub("grid_margin"),
         "expected no grid_margin with an explicit grid_min/grid_max (it only sizes a derived "
         "grid), got one");
  p.grid_min = m.vec3("grid_min", p.grid_min, "[m] in the patient frame");
  p.grid_max = m.vec3("grid_max", p.grid_max, "[m] in the patient frame");
  if (!(p.grid_max.array() > p.grid_min.array()).all())
    fail(c, m.has("grid_max") ? m.get("grid_max") : m.get("grid_min"),
         m.has("grid_max") ? m.sub("grid_max") : m.sub("grid_min"),
         "expected grid_max > grid_min " + fmt_vec(p.grid_min) + " in every component, got " +
             fmt_vec(p.grid_max));
  if (m.has("grid_nodes")) {
    const YAML::Node g = m.get("grid_nodes");
    if (!g.IsSequence() || g.size() != 3)
      fail(c, g, m.sub("grid_nodes"),
           "expected 3 integers >= 2 (nodes along x, y, z), got " + describe(g));
    for (std::size_t i = 0; i < 3; ++i)
      if (!parse_int(g[i], p.grid_nodes[i]) || p.grid_nodes[i] < 2)
        fail(c, g[i], index_path(m.sub("grid_nodes"), i),
             "expected an integer >= 2, got " + describe(g[i]));
  }
  if (m.has("tissue")) p.tissue = read_material(c, m.get("tissue"), m.sub("tissue"), p.tissue);
  if (m.has("damping")) p.damping = read_damping(c, m.get("damping"), m.sub("damping"), p.damping);
  if (m.has("fixed_sides")) {
    const YAML::Node s = m.get("fixed_sides");
    const std::string allowed = "x_min, x_max, y_min, y_max, z_min, z_max";
    const std::set<std::string> faces{"x_min", "x_max", "y_min", "y_max", "z_min", "z_max"};
    if (!s.IsSequence() || s.size() == 0)
      fail(c, s, m.sub("fixed_sides"),
           "expected a non-empty list of faces (" + allowed + "), got " + describe(s));
    p.fixed_sides.clear();
    for (std::size_t i = 0; i < s.size(); ++i) {
      const std::string f = s[i].IsScalar() ? s[i].Scalar() : "";
      if (!faces.count(f))
        fail(c, s[i], index_path(m.sub("fixed_sides"), i),
             "expected one of " + allowed + ", got " + describe(s[i]));
      if (std::find(p.fixed_sides.begin(), p.fixed_sides.end(), f) != p.fixed_sides.end())
        fail(c, s[i], index_path(m.sub("fixed_sides"), i),
             "expected each face once, got " + f + " twice");
      p.fixed_sides.push_back(f);
    }
  }
  p.spring_stiffness =
      m.number("spring_stiffness", p.spring_stiffness, kPositive, "a number > 0 N/m");
  p.prostate_voxel_size =
      m.number("prostate_voxel_size", p.prostate_voxel_size, kPositive, "a number > 0 m");
  p.tangent_refresh_angle = m.number(
      "tangent_refresh_angle", p.tangent_refresh_angle,
      [](double v) { return v >= 0 && v < std::numbers::pi; }, "a number in [0, pi) rad");

  // bed
  p.bed_height = m.number("bed_height", p.bed_height, any_finite, "a finite number [m]");
  p.bed_height_min =
      m.number("bed_height_min", p.bed_height_min, any_finite, "a finite number [m]");
  p.bed_height_max =
      m.number("bed_height_max", p.bed_height_max, any_finite, "a finite number [m]");
  if (!(p.bed_height_min < p.bed_height_max) || p.bed_height < p.bed_height_min ||
      p.bed_height > p.bed_height_max) {
    std::ostringstream os;
    os << "expected bed_height_min < bed_height_max and bed_height within them, got bed_height "
       << p.bed_height << " and range [" << p.bed_height_min << ", " << p.bed_height_max << "]";
    // blame the range when it is empty, else the height outside it
    const char* k = !(p.bed_height_min < p.bed_height_max)
                        ? (m.has("bed_height_min") ? "bed_height_min" : "bed_height_max")
                        : "bed_height";
    fail(c, m.has(k) ? m.get(k) : m.node(), m.sub(k), os.str());
  }

  // organs
  const YAML::Node organs = m.required("organs", "a list of organs (at least the rectum)");
  if (!organs.IsSequence() || organs.size() == 0)
    fail(c, organs, m.sub("organs"),
         "expected a non-empty list of organs, got " + describe(organs));
  for (std::size_t i = 0; i < organs.size(); ++i) {
    const std::string op = index_path(m.sub("organs"), i);
    MapReader om(c, organs[i], op, {"name", "role", "mesh", "material"});
    OrganSpec o;
    o.name = om.read_string(om.required("name", "an organ name"), om.sub("name"));
    for (const OrganSpec& prev : p.organs)
      if (prev.name == o.name)
        fail(c, om.get("name"), om.sub("name"),
             "expected a unique organ name, got '" + o.name + "' twice");
    o.role = om.read_string(om.required("role", "rectum, prostate, bone, bladder or other"),
                            om.sub("role"));
    if (o.role != "rectum" && o.role != "prostate" && o.role != "bone" && o.role != "bladder" &&
        o.role != "other")
      fail(c, om.get("role"), om.sub("role"),
           "expected rectum, prostate, bone, bladder or other, got " + o.role);
    o.mesh = om.file(om.required("mesh", "a path to the organ's surface mesh"), om.sub("mesh"),
                     "the organ's surface mesh");
    const bool volume = o.role == "prostate" || o.role == "bone";
    const Material def = o.role == "bone" ? Material{1e9, 0.3, 1900.0} : Material{1e3, 0.3, 1000.0};
    if (om.has("material")) {
      if (!volume)
        fail(c, om.get("material"), om.sub("material"),
             "expected no material for a surface-only organ (role " + o.role +
                 "; only prostate and bone have a volume), got a material");
      o.material = read_material(c, om.get("material"), om.sub("material"), def);
    } else if (volume) {
      o.material = def;
    }
    p.organs.push_back(std::move(o));
  }
  const auto rectums = std::count_if(p.organs.begin(), p.organs.end(),
                                     [](const OrganSpec& o) { return o.role == "rectum"; });
  if (rectums != 1)
    fail(c, organs, m.sub("organs"),
         "expected exactly one organ with role rectum (the contact surface), got " +
             std::to_string(rectums));
  if (derive_grid) {
    // bounding box of every organ in P, grown by the margin
    Vec3 lo = Vec3::Constant(INFINITY), hi = Vec3::Constant(-INFINITY);
    for (std::size_t i = 0; i < p.organs.size(); ++i) {
      TriangleMesh mesh;
      try {
        mesh = read_mesh_in_patient_frame(p.organs[i].mesh, p.image);
      } catch (const InputError& e) {
        fail(c, organs[i]["mesh"], index_path(m.sub("organs"), i) + ".mesh",
             std::string("expected a readable surface mesh (to size the grid), got: ") + e.what());
      }
      lo = lo.cwiseMin(Vec3(mesh.V.colwise().minCoeff().transpose()));
      hi = hi.cwiseMax(Vec3(mesh.V.colwise().maxCoeff().transpose()));
    }
    p.grid_min = lo - Vec3::Constant(*p.grid_margin);
    p.grid_max = hi + Vec3::Constant(*p.grid_margin);
    if (!(p.grid_max.array() > p.grid_min.array()).all())
      fail(c, organs, m.sub("organs"),
           "expected organs spanning a box of non-zero size (or a grid_margin > 0) to derive the "
           "grid, got " +
               fmt_vec(p.grid_min) + " .. " + fmt_vec(p.grid_max));
  }
  return p;
}

void read_target_list(const Ctx& c, const YAML::Node& list, const std::string& path,
                      const PatientSpec& patient, std::vector<TargetSpec>& out) {
  if (!list.IsSequence() || list.size() == 0)
    fail(c, list, path, "expected a non-empty list of targets, got " + describe(list));
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string tp = index_path(path, i);
    MapReader m(c, list[i], tp, {"name", "center", "radius"});
    TargetSpec t;
    t.name = m.read_string(m.required("name", "a target name"), m.sub("name"));
    for (const TargetSpec& prev : out)
      if (prev.name == t.name)
        fail(c, m.get("name"), m.sub("name"),
             "expected a unique target name, got '" + t.name + "' twice");
    t.center_P = read_vec3(c, m.required("center", "the target centre [m] in the patient frame"),
                           m.sub("center"), "[m] in the patient frame");
    if (!inside_box(t.center_P, patient.grid_min, patient.grid_max))
      fail(c, m.get("center"), m.sub("center"),
           "expected a point inside the patient grid " + fmt_vec(patient.grid_min) + " .. " +
               fmt_vec(patient.grid_max) + ", got " + fmt_vec(t.center_P));
    t.radius = m.number("radius", t.radius, kPositive, "a number > 0 m");
    out.push_back(std::move(t));
  }
}

/// Targets from a 3D Slicer point list: labels name them, positions go through the image frame.
void read_markups_targets(const Ctx& c, const MapReader& m, const PatientSpec& patient,
                          std::vector<TargetSpec>& out) {
  const YAML::Node fn = m.get("targets_markups");
  const std::string file =
      m.file(fn, "targets_markups", "a 3D Slicer markups file (.mrk.json or .fcsv)");
  const double radius = m.number("targets_radius", 0.005, kPositive, "a number > 0 m");
  const std::string named_at =
      " (in the targets_markups named at " + c.file +
      (fn.Mark().line >= 0 ? ":" + std::to_string(fn.Mark().line + 1) : "") + ")";
  MarkupPointList list;
  try {
    list = read_markups(file);
  } catch (const InputError& e) {
    throw InputError(e.what() + named_at);
  }
  for (const MarkupPoint& mp : list.points) {
    const std::string what = file + ": point '" + mp.label + "'";
    TargetSpec t;
    t.name = mp.label;
    try {
      t.center_P =
          image_to_patient(patient.image, markup_to_image(patient.image, list, mp.position, what));
    } catch (const InputError& e) {
      throw InputError(e.what() + named_at);
    }
    t.radius = radius;
    if (!inside_box(t.center_P, patient.grid_min, patient.grid_max))
      throw InputError(what + ": expected a point inside the patient grid " +
                       fmt_vec(patient.grid_min) + " .. " + fmt_vec(patient.grid_max) +
                       " [m in P], got " + fmt_vec(t.center_P) + " (" + fmt_vec(mp.position) + " " +
                       list.units + " " + list.coordinate_system +
                       " in the file; check patient.image_to_patient)" + named_at);
    out.push_back(std::move(t));
  }
}

PlanningSpec read_planning(const Ctx& c, const YAML::Node& n, const PatientSpec& patient,
                           double needle_max_depth) {
  MapReader m(c, n, "planning",
              {"insertion_waypoints", "waypoint_step", "waypoint_step_angle", "insertion_tolerance",
               "insertion_tolerance_angle", "alignment_tolerance", "insertion_frame_cap",
               "alignment_frame_cap", "epsilon", "w_rot", "force_max", "force_min", "bed_search",
               "bed_search_evaluations", "rest_velocity_tol", "rest_tip_step", "rest_target_step",
               "rest_frames", "stall_frames", "force_weight", "motion_weight", "depth_range", "max_penetration",
               "max_withdrawal", "bed_step", "bed_tolerance", "min_force_margin", "min_lesion_margin",
               "robustness"});
  PlanningSpec p;
  const YAML::Node wps = m.required("insertion_waypoints", "a list of probe tip poses");
  if (!wps.IsSequence() || wps.size() == 0)
    fail(c, wps, m.sub("insertion_waypoints"),
         "expected a non-empty list of probe tip poses, got " + describe(wps));
  for (std::size_t i = 0; i < wps.size(); ++i) {
    const std::string wp = index_path(m.sub("insertion_waypoints"), i);
    MapReader w(c, wps[i], wp, {"position", "rpy", "quaternion", "rotation", "axis", "roll"});
    WaypointSpec s;
    s.X_PG.translation() =
        read_vec3(c, w.required("position", "the tip position [m] in the patient frame"),
                  w.sub("position"), "[m] in the patient frame");
    s.X_PG.linear() = read_orientation(c, w, true, axis_rotation(Vec3::UnitX(), 0.0));
    if (i > 0 && !inside_box(s.X_PG.translation(), patient.grid_min, patient.grid_max))
      fail(c, w.get("position"), w.sub("position"),
           "expected a point inside the patient grid " + fmt_vec(patient.grid_min) + " .. " +
               fmt_vec(patient.grid_max) +
               " (only the first, approach waypoint may lie outside), got " +
               fmt_vec(s.X_PG.translation()));
    p.insertion_waypoints.push_back(s);
  }
  p.waypoint_step = m.number("waypoint_step", p.waypoint_step, kPositive, "a number > 0 m/frame");
  p.waypoint_step_angle =
      m.number("waypoint_step_angle", p.waypoint_step_angle, kPositive, "a number > 0 rad/frame");
  p.insertion_tolerance =
      m.number("insertion_tolerance", p.insertion_tolerance, kPositive, "a number > 0 m");
  p.insertion_tolerance_angle = m.number("insertion_tolerance_angle", p.insertion_tolerance_angle,
                                         kPositive, "a number > 0 rad");
  p.alignment_tolerance =
      m.number("alignment_tolerance", p.alignment_tolerance, kPositive, "a number > 0 m");
  p.insertion_frame_cap = m.integer("insertion_frame_cap", p.insertion_frame_cap, 1, " (frames)");
  p.alignment_frame_cap = m.integer("alignment_frame_cap", p.alignment_frame_cap, 1, " (frames)");
  p.epsilon = m.number("epsilon", p.epsilon, kNonNegative, "a number >= 0 (energy weight)");
  p.w_rot = m.number("w_rot", p.w_rot, kPositive, "a number > 0 m/rad");
  // 0 is legal: the probe may then not push on the patient at all (a frame that needs contact
  // force ends with the QPCC's infeasible status, naming the cap)
  p.force_max = m.number("force_max", p.force_max, kNonNegative, "a number >= 0 N");
  if (m.has("force_min")) {
    const double fmax = p.force_max;
    p.force_min = m.number(
        "force_min", 0.0, [fmax](double v) { return v >= 0 && (v < fmax || v == 0); },
        "a number in [0, force_max = " + num(fmax) + ") N");
  }
  p.bed_search = m.boolean("bed_search", p.bed_search);
  p.bed_search_evaluations = m.integer("bed_search_evaluations", p.bed_search_evaluations, 1, "");
  p.rest_velocity_tol =
      m.number("rest_velocity_tol", p.rest_velocity_tol, kPositive, "a number > 0 rad/s");
  p.rest_tip_step = m.number("rest_tip_step", p.rest_tip_step, kPositive, "a number > 0 m/frame");
  p.rest_target_step =
      m.number("rest_target_step", p.rest_target_step, kPositive, "a number > 0 m/frame");
  p.rest_frames = m.integer("rest_frames", p.rest_frames, 1, " (frames)");
  p.stall_frames = m.integer("stall_frames", p.stall_frames, 1, " (frames)");
  p.force_weight = m.number("force_weight", p.force_weight, kNonNegative, "a number >= 0 m/N");
  p.motion_weight = m.number("motion_weight", p.motion_weight, kNonNegative, "a number >= 0 m/rad");
  if (m.has("depth_range")) {
    const VecX r = read_vector(c, m.get("depth_range"), m.sub("depth_range"), 2, "finite numbers [m]");
    if (!(r(0) >= 0 && r(0) < r(1) && r(1) <= needle_max_depth))
      fail(c, m.get("depth_range"), m.sub("depth_range"),
           "expected [min, max] with 0 <= min < max <= probe.needle_max_depth = " + num(needle_max_depth) +
               " m, got [" + num(r(0)) + ", " + num(r(1)) + "]");
    p.depth_range = std::array<double, 2>{r(0), r(1)};
  }
  p.max_penetration = m.number("max_penetration", p.max_penetration, kPositive, "a number > 0 m");
  p.max_withdrawal = m.number("max_withdrawal", p.max_withdrawal, kNonNegative,
                              "a number >= 0 m (tip withdrawal allowed while aligning)");
  p.bed_step = m.number("bed_step", p.bed_step, kPositive, "a number > 0 m");
  // (≥ 10 µm: heights within a micrometre of each other are one plan to the search)
  p.bed_tolerance = m.number(
      "bed_tolerance", p.bed_tolerance, [](double v) { return v >= 1e-5; }, "a number >= 1e-5 m");
  p.min_force_margin = m.number("min_force_margin", p.min_force_margin, kNonNegative, "a number >= 0 N");
  p.min_lesion_margin = m.number("min_lesion_margin", p.min_lesion_margin, kNonNegative, "a number >= 0 m");
  if (m.has("robustness")) {
    MapReader r(c, m.get("robustness"), m.sub("robustness"),
                {"enabled", "tissue_modulus_scales", "prostate_modulus_scales", "cylinder_modulus_scales",
                 "registration_offset", "settle_frame_cap"});
    RobustnessSpec& rs = p.robustness;
    rs.enabled = r.boolean("enabled", rs.enabled);
    for (auto [key, out] : {std::pair{"tissue_modulus_scales", &rs.tissue_modulus_scales},
                            std::pair{"prostate_modulus_scales", &rs.prostate_modulus_scales},
                            std::pair{"cylinder_modulus_scales", &rs.cylinder_modulus_scales}}) {
      if (!r.has(key)) continue;
      const VecX v = read_vector(c, r.get(key), r.sub(key), -1, "numbers > 0 (modulus factors)");
      for (Eigen::Index i = 0; i < v.size(); ++i)
        if (!(v(i) > 0))
          fail(c, r.get(key)[static_cast<std::size_t>(i)], index_path(r.sub(key), static_cast<std::size_t>(i)),
               "expected a number > 0 (a modulus factor), got " + num(v(i)));
      out->assign(v.data(), v.data() + v.size());
    }
    rs.registration_offset =
        r.number("registration_offset", rs.registration_offset, kNonNegative, "a number >= 0 m");
    rs.settle_frame_cap = r.integer("settle_frame_cap", rs.settle_frame_cap, 1, " (frames)");
  }
  return p;
}

SceneSpec read_scene(const Ctx& c, const YAML::Node& root) {
  if (!root.IsMap()) fail(c, root, "", "expected a map of scene sections, got " + describe(root));
  MapReader m(c, root, "",
              {"format", "time_step", "gravity", "robot", "soft_part", "probe", "patient",
               "targets", "targets_file", "targets_markups", "targets_radius", "planning"});
  SceneSpec s;
  const YAML::Node fmt = m.required("format", "format: 1");
  if (!parse_int(fmt, s.format) || s.format != kSceneFormat)
    fail(c, fmt, "format",
         "expected 1 (the only scene format this hyplan reads), got " + describe(fmt));
  s.base_dir = c.base_dir.string();
  s.time_step = m.number("time_step", s.time_step, kPositive, "a number > 0 s");
  s.gravity = m.vec3("gravity", s.gravity, "[m/s^2]");
  s.robot = read_robot(c, m.required("robot", "the robot section (urdf, ...)"));
  if (m.has("soft_part")) s.soft_part = read_soft_part(c, m.get("soft_part"));
  if (m.has("probe")) s.probe = read_probe(c, m.get("probe"));
  s.patient = read_patient(c, m.required("patient", "the patient section (grid, organs, ...)"));

  // targets: inline, from a targets file (the phantom generator's targets.json) or from a 3D
  // Slicer markups file
  std::vector<std::string> sources;
  for (const char* k : {"targets", "targets_file", "targets_markups"})
    if (m.has(k)) sources.push_back(k);
  if (sources.size() > 1)
    fail(c, m.get(sources[1]), sources[1],
         "expected one of targets, targets_file or targets_markups, got both " + sources[0] +
             " and " + sources[1]);
  if (sources.empty())
    fail(c, root, "targets",
         "expected a list of targets, a targets_file or a targets_markups, got nothing (required "
         "field missing)");
  if (m.has("targets_radius") && sources[0] != "targets_markups")
    fail(c, m.get("targets_radius"), "targets_radius",
         "expected targets_radius only with targets_markups (the other target sources give "
         "each radius), got it with " +
             sources[0]);
  // a derived grid grows to hold the targets and waypoints: check them against it afterwards
  PatientSpec bounds = s.patient;
  if (s.patient.grid_margin) {
    bounds.grid_min = Vec3::Constant(-INFINITY);
    bounds.grid_max = Vec3::Constant(INFINITY);
  }
  if (sources[0] == "targets_markups") {
    read_markups_targets(c, m, bounds, s.targets);
  } else if (m.has("targets")) {
    read_target_list(c, m.get("targets"), "targets", bounds, s.targets);
  } else {
    const std::string tf =
        m.file(m.get("targets_file"), "targets_file", "a targets file (JSON or YAML)");
    const YAML::Node tf_node = m.get("targets_file");
    Ctx tc{tf,
           fs::path(tf).parent_path(),
           {},
           " (in the targets_file named at " + c.file +
               (tf_node.Mark().line >= 0 ? ":" + std::to_string(tf_node.Mark().line + 1) : "") +
               ")"};
    YAML::Node troot;
    try {
      troot = YAML::LoadFile(tf);
    } catch (const YAML::Exception& e) {
      fail(tc, YAML::Node(), "",
           "expected JSON or YAML, got a syntax error at line " + std::to_string(e.mark.line + 1) +
               ": " + e.msg);
    }
    // other top-level keys (units, provenance, ...) are the generator's business
    if (!troot.IsMap() || !troot["targets"])
      fail(tc, troot, "targets", "expected a map with a 'targets' list, got " + describe(troot));
    read_target_list(tc, troot["targets"], "targets", bounds, s.targets);
  }
  s.planning = read_planning(
      c, m.required("planning", "the planning section (insertion_waypoints, ...)"), bounds,
      s.probe.needle_max_depth);
  if (s.patient.grid_margin) {
    // targets and inner waypoints lie in the organs in any sensible scene; this only makes sure
    const Vec3 margin = Vec3::Constant(*s.patient.grid_margin);
    auto grow = [&](const Vec3& p) {
      s.patient.grid_min = s.patient.grid_min.cwiseMin(Vec3(p - margin));
      s.patient.grid_max = s.patient.grid_max.cwiseMax(Vec3(p + margin));
    };
    for (const TargetSpec& t : s.targets) grow(t.center_P);
    for (std::size_t i = 1; i < s.planning.insertion_waypoints.size(); ++i)
      grow(s.planning.insertion_waypoints[i].X_PG.translation());
  }
  return s;
}

// ------------------------------------------------------------------------------------------
// overrides

void apply_override(Ctx& c, YAML::Node& root, const std::string& text) {
  const std::size_t eq = text.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == text.size())
    throw InputError(c.file + ": --set " + text +
                     ": expected path=value (e.g. soft_part.material.young_modulus=18e6)");
  const std::string dotted = text.substr(0, eq), value_text = text.substr(eq + 1);
  YAML::Node value;
  try {
    value = YAML::Load(value_text);
  } catch (const YAML::Exception& e) {
    throw InputError(c.file + ": --set " + text +
                     ": expected a YAML value, got a syntax error: " + e.msg);
  }
  std::vector<std::string> parts;
  for (std::size_t start = 0;;) {
    const std::size_t dot = dotted.find('.', start);
    parts.push_back(
        dotted.substr(start, dot == std::string::npos ? std::string::npos : dot - start));
    if (dot == std::string::npos) break;
    start = dot + 1;
  }
  YAML::Node cur = root;
  std::string display;
  for (std::size_t k = 0; k < parts.size(); ++k) {
    const std::string& part = parts[k];
    const bool last = k + 1 == parts.size();
    if (part.empty())
      throw InputError(c.file + ": --set " + text + ": expected a dotted path without empty parts");
    if (cur.IsSequence()) {
      std::size_t idx = 0;
      const auto [end, ec] = std::from_chars(part.data(), part.data() + part.size(), idx);
      if (ec != std::errc() || end != part.data() + part.size() || idx >= cur.size())
        throw InputError(c.file + ": --set " + text + ": " + display +
                         ": expected an index in [0, " + std::to_string(cur.size()) + "), got '" +
                         part + "'");
      display = index_path(display, idx);
      if (last) {
        cur[idx] = value;
      } else {
        YAML::Node next = cur[idx];
        cur.reset(next);
      }
    } else if (cur.IsMap() || cur.IsNull()) {
      display = child_path(display, part);
      if (last) {
        cur[part] = value;
      } else {
        if (!cur[part]) {
          cur[part] = YAML::Node(YAML::NodeType::Map);
          c.overrides[display] = text;  // a field the override created: errors in it name it
        }
        YAML::Node next = cur[part];
        cur.reset(next);
      }
    } else {
      throw InputError(c.file + ": --set " + text + ": " + display + " is a value (" +
                       describe(cur) + "), it has no field '" + part + "'");
    }
  }
  c.overrides[display] = text;
}

SceneSpec parse_root(Ctx& c, YAML::Node root, const std::vector<std::string>& overrides) {
  if (!root.IsDefined() || root.IsNull())
    throw InputError(c.file +
                     ":1: <top level>: expected a map of scene sections (format: 1, "
                     "robot, patient, ...), got an empty document");
  for (const std::string& o : overrides) {
    if (!root.IsMap()) break;  // read_scene reports it
    // targets read from a targets_file are not in this tree: say so rather than "got both"
    for (const char* src : {"targets_file", "targets_markups"})
      if ((o.rfind("targets.", 0) == 0 || o.rfind("targets=", 0) == 0) &&
          std::as_const(root)[src] && !std::as_const(root)["targets"])
        throw InputError(c.file + ": --set " + o +
                         ": targets: expected inline targets to override, got a scene that reads "
                         "them from " +
                         src + " (override " + src + ", or list the targets inline)");
    apply_override(c, root, o);
  }
  return read_scene(c, root);
}

SceneSpec parse_with_ctx(Ctx& c, const std::string& text,
                         const std::vector<std::string>& overrides) {
  YAML::Node root;
  try {
    root = YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(c.file + ":" + std::to_string(e.mark.line + 1) +
                     ": expected YAML, got a syntax error: " + e.msg);
  }
  return parse_root(c, root, overrides);
}

// ------------------------------------------------------------------------------------------
// writer

template <typename V>
std::string list(const V& v) {
  std::string s = "[";
  for (Eigen::Index i = 0; i < v.size(); ++i) s += (i ? ", " : "") + num(v(i));
  return s + "]";
}
std::string quoted(const std::string& s) {
  std::string out = "\"";
  for (char ch : s) {
    if (ch == '"' || ch == '\\') out += '\\';
    out += ch;
  }
  return out + "\"";
}
std::string rotation_rows(const Mat3& R) {
  return "[" + list(Vec3(R.row(0).transpose())) + ", " + list(Vec3(R.row(1).transpose())) + ", " +
         list(Vec3(R.row(2).transpose())) + "]";
}
std::string pose(const SE3& X) {
  return "{position: " + list(Vec3(X.translation())) + ", rotation: " + rotation_rows(X.linear()) +
         "}";
}
std::string material(const Material& m) {
  return "{young_modulus: " + num(m.young_modulus) + ", poisson_ratio: " + num(m.poisson_ratio) +
         ", density: " + num(m.density) + "}";
}
std::string damping(const RayleighDamping& d) {
  return "{mass: " + num(d.mass) + ", stiffness: " + num(d.stiffness) + "}";
}

}  // namespace

SceneSpec parse_scene(const std::string& yaml_text, const std::string& source_path,
                      const std::vector<std::string>& overrides) {
  Ctx c{source_path.empty() ? "<string>" : source_path,
        source_path.empty() ? fs::current_path() : fs::absolute(source_path).parent_path(),
        {},
        ""};
  SceneSpec s = parse_with_ctx(c, yaml_text, overrides);
  s.source_path = source_path;
  return s;
}

SceneSpec load_scene(const std::string& path, const std::vector<std::string>& overrides) {
  std::error_code ec;
  HYPLAN_THROW_UNLESS(fs::is_regular_file(path, ec),
                      path << ": expected a scene file, got a path that does not name a file");
  std::ifstream in(path, std::ios::binary);
  HYPLAN_THROW_UNLESS(in.good(), path << ": expected a readable scene file, got a file that "
                                         "cannot be opened");
  std::ostringstream text;
  text << in.rdbuf();
  return parse_scene(text.str(), path, overrides);
}

std::string scene_to_yaml(const SceneSpec& s) {
  std::ostringstream o;
  o << "# effective hyplan scene (all fields, paths resolved)\n";
  o << "format: " << s.format << "\n";
  o << "time_step: " << num(s.time_step) << "\n";
  o << "gravity: " << list(s.gravity) << "\n";
  const RobotSpec& r = s.robot;
  o << "robot:\n"
    << "  urdf: " << quoted(r.urdf) << "\n"
    << "  base_link: " << quoted(r.base_link) << "\n"
    << "  tip_link: " << quoted(r.tip_link) << "\n"
    << "  base_pose: " << pose(r.X_WB) << "\n"
    << "  initial_joints: " << list(r.initial_joints) << "\n";
  if (r.joint_lower.size() > 0) o << "  joint_lower: " << list(r.joint_lower) << "\n";
  if (r.joint_upper.size() > 0) o << "  joint_upper: " << list(r.joint_upper) << "\n";
  o << "  max_joint_step: " << num(r.max_joint_step) << "\n"
    << "  cylinder_pose: " << pose(r.X_TE) << "\n";
  const SoftPartSpec& sp = s.soft_part;
  o << "soft_part:\n"
    << "  cylinder: {radius: " << num(sp.cylinder.radius) << ", length: " << num(sp.cylinder.length)
    << ", layers: " << sp.cylinder.layers << ", nodes_per_layer: " << sp.cylinder.nodes_per_layer
    << "}\n"
    << "  material: " << material(sp.material) << "\n"
    << "  damping: " << damping(sp.damping) << "\n"
    << "  rotation: " << to_string(sp.rotation) << "\n";
  const ProbeSpec& p = s.probe;
  o << "probe:\n"
    << "  mass: " << num(p.mass) << "\n"
    << "  length: " << num(p.length) << "\n"
    << "  radius: " << num(p.radius) << "\n";
  if (!p.mesh.empty()) o << "  mesh: " << quoted(p.mesh) << "\n";
  o << "  tip: " << list(p.tip) << "\n"
    << "  needle_origin: " << list(p.needle_origin) << "\n"
    << "  needle_direction: " << list(p.needle_direction) << "\n"
    << "  needle_max_depth: " << num(p.needle_max_depth) << "\n"
    << "  collision_samples: " << p.collision_samples << "\n"
    << "  contact_sides: " << p.contact_sides << "\n"
    << "  contact_side_angle: " << num(p.contact_side_angle) << "\n";
  const PatientSpec& pa = s.patient;
  o << "patient:\n"
    << "  image_units: " << pa.image.units << "\n"
    << "  image_coordinates: " << pa.image.coordinates << "\n"
    << "  image_to_patient: " << pose(pa.image.X_PI) << "\n";
  // a derived grid box is derived again on reading (same meshes, same box, bit for bit)
  if (pa.grid_margin)
    o << "  grid_margin: " << num(*pa.grid_margin)
      << "   # grid box derived from the organs: " << list(pa.grid_min) << " .. "
      << list(pa.grid_max) << "\n";
  else
    o << "  grid_min: " << list(pa.grid_min) << "\n"
      << "  grid_max: " << list(pa.grid_max) << "\n";
  o << "  grid_nodes: [" << pa.grid_nodes[0] << ", " << pa.grid_nodes[1] << ", " << pa.grid_nodes[2]
    << "]\n"
    << "  tissue: " << material(pa.tissue) << "\n"
    << "  damping: " << damping(pa.damping) << "\n"
    << "  fixed_sides: [";
  for (std::size_t i = 0; i < pa.fixed_sides.size(); ++i) o << (i ? ", " : "") << pa.fixed_sides[i];
  o << "]\n"
    << "  spring_stiffness: " << num(pa.spring_stiffness) << "\n"
    << "  bed_height: " << num(pa.bed_height) << "\n"
    << "  bed_height_min: " << num(pa.bed_height_min) << "\n"
    << "  bed_height_max: " << num(pa.bed_height_max) << "\n"
    << "  prostate_voxel_size: " << num(pa.prostate_voxel_size) << "\n"
    << "  tangent_refresh_angle: " << num(pa.tangent_refresh_angle) << "\n"
    << "  organs:\n";
  for (const OrganSpec& og : pa.organs) {
    o << "    - {name: " << quoted(og.name) << ", role: " << og.role
      << ", mesh: " << quoted(og.mesh);
    if (og.material) o << ", material: " << material(*og.material);
    o << "}\n";
  }
  o << "targets:\n";
  for (const TargetSpec& t : s.targets)
    o << "  - {name: " << quoted(t.name) << ", center: " << list(t.center_P)
      << ", radius: " << num(t.radius) << "}\n";
  const PlanningSpec& pl = s.planning;
  o << "planning:\n  insertion_waypoints:\n";
  for (const WaypointSpec& w : pl.insertion_waypoints) o << "    - " << pose(w.X_PG) << "\n";
  o << "  waypoint_step: " << num(pl.waypoint_step) << "\n"
    << "  waypoint_step_angle: " << num(pl.waypoint_step_angle) << "\n"
    << "  insertion_tolerance: " << num(pl.insertion_tolerance) << "\n"
    << "  insertion_tolerance_angle: " << num(pl.insertion_tolerance_angle) << "\n"
    << "  alignment_tolerance: " << num(pl.alignment_tolerance) << "\n"
    << "  insertion_frame_cap: " << pl.insertion_frame_cap << "\n"
    << "  alignment_frame_cap: " << pl.alignment_frame_cap << "\n"
    << "  epsilon: " << num(pl.epsilon) << "\n"
    << "  w_rot: " << num(pl.w_rot) << "\n"
    << "  force_max: " << num(pl.force_max) << "\n";
  if (pl.force_min) o << "  force_min: " << num(*pl.force_min) << "\n";
  o << "  bed_search: " << (pl.bed_search ? "true" : "false") << "\n"
    << "  bed_search_evaluations: " << pl.bed_search_evaluations << "\n"
    << "  rest_velocity_tol: " << num(pl.rest_velocity_tol) << "\n"
    << "  rest_tip_step: " << num(pl.rest_tip_step) << "\n"
    << "  rest_target_step: " << num(pl.rest_target_step) << "\n"
    << "  rest_frames: " << pl.rest_frames << "\n"
    << "  stall_frames: " << pl.stall_frames << "\n"
    << "  force_weight: " << num(pl.force_weight) << "\n"
    << "  motion_weight: " << num(pl.motion_weight) << "\n";
  if (pl.depth_range)
    o << "  depth_range: [" << num((*pl.depth_range)[0]) << ", " << num((*pl.depth_range)[1]) << "]\n";
  o << "  max_penetration: " << num(pl.max_penetration) << "\n"
    << "  max_withdrawal: " << num(pl.max_withdrawal) << "\n"
    << "  bed_step: " << num(pl.bed_step) << "\n"
    << "  bed_tolerance: " << num(pl.bed_tolerance) << "\n"
    << "  min_force_margin: " << num(pl.min_force_margin) << "\n"
    << "  min_lesion_margin: " << num(pl.min_lesion_margin) << "\n";
  const RobustnessSpec& rb = pl.robustness;
  auto scales = [](const std::vector<double>& v) {
    std::string t = "[";
    for (size_t i = 0; i < v.size(); ++i) t += (i ? ", " : "") + num(v[i]);
    return t + "]";
  };
  o << "  robustness:\n"
    << "    enabled: " << (rb.enabled ? "true" : "false") << "\n"
    << "    tissue_modulus_scales: " << scales(rb.tissue_modulus_scales) << "\n"
    << "    prostate_modulus_scales: " << scales(rb.prostate_modulus_scales) << "\n"
    << "    cylinder_modulus_scales: " << scales(rb.cylinder_modulus_scales) << "\n"
    << "    registration_offset: " << num(rb.registration_offset) << "\n"
    << "    settle_frame_cap: " << rb.settle_frame_cap << "\n";
  return o.str();
}

std::string scene_summary(const SceneSpec& s) {
  std::ostringstream o;
  const Vec3 pb = s.robot.X_WB.translation();
  o << "scene " << (s.source_path.empty() ? "<string>" : s.source_path) << ": OK (format "
    << s.format << ")\n";
  o << "  robot: " << s.robot.urdf << " (" << s.robot.base_link << " -> " << s.robot.tip_link
    << "), " << s.robot.initial_joints.size() << " joints, initial " << list(s.robot.initial_joints)
    << " rad, base at " << list(pb) << " m\n";
  const int cyl_nodes = s.soft_part.cylinder.layers * s.soft_part.cylinder.nodes_per_layer;
  o << "  soft part: cylinder r " << num(s.soft_part.cylinder.radius) << " m, L "
    << num(s.soft_part.cylinder.length) << " m, " << cyl_nodes << " nodes ("
    << s.soft_part.cylinder.layers << " layers x " << s.soft_part.cylinder.nodes_per_layer
    << "), E " << num(s.soft_part.material.young_modulus) << " Pa, nu "
    << num(s.soft_part.material.poisson_ratio) << "\n";
  o << "  probe: " << num(s.probe.length) << " m x r " << num(s.probe.radius) << " m, "
    << num(s.probe.mass) << " kg, needle depth " << num(s.probe.needle_max_depth) << " m\n";
  const auto& g = s.patient.grid_nodes;
  o << "  patient grid: " << g[0] << "x" << g[1] << "x" << g[2] << " = " << g[0] * g[1] * g[2]
    << " nodes, " << list(s.patient.grid_min) << " .. " << list(s.patient.grid_max) << " m"
    << (s.patient.grid_margin ? " (organs' box + " + num(*s.patient.grid_margin) + " m)" : "")
    << ", E " << num(s.patient.tissue.young_modulus) << " Pa; bed " << num(s.patient.bed_height)
    << " m in [" << num(s.patient.bed_height_min) << ", " << num(s.patient.bed_height_max) << "]\n";
  o << "  organs (" << s.patient.organs.size() << ")";
  if (s.patient.image.coordinates != "P" || s.patient.image.units != "m" ||
      !s.patient.image.X_PI.matrix().isIdentity(0.0))
    o << " in the image frame " << image_frame_label(s.patient.image) << " (image_to_patient "
      << list(Vec3(s.patient.image.X_PI.translation())) << " m)";
  o << ":";
  for (const OrganSpec& og : s.patient.organs) o << " " << og.name << " [" << og.role << "]";
  o << "\n  targets (" << s.targets.size() << "):";
  for (const TargetSpec& t : s.targets) o << " " << t.name;
  o << "\n  insertion waypoints: " << s.planning.insertion_waypoints.size() << "\n";
  o << "  contact force cap: " << num(s.planning.force_max) << " N";
  if (s.planning.force_min) o << " (min " << num(*s.planning.force_min) << " N)";
  o << "; time step " << num(s.time_step) << " s\n";
  return o.str();
}

}  // namespace hyplan::scene
