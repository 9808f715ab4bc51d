#include "hyplan/scene/phantom.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <system_error>

#include "hyplan/collision/signed_distance.hpp"
#include "hyplan/core/check.hpp"

namespace hyplan {

namespace {

constexpr double kPi = std::numbers::pi;

// Collects vertices and faces; rings are n consecutive vertices.
struct MeshBuilder {
  std::vector<Vec3> V;
  std::vector<Eigen::Vector3i> F;

  int add(const Vec3& p) {
    V.push_back(p);
    return static_cast<int>(V.size()) - 1;
  }
  void tri(int a, int b, int c) { F.emplace_back(a, b, c); }
  // Quad strip between rings r0 and r1 (first vertex indices, n each). With the ring points going
  // counter-clockwise about the direction from r0 to r1, `outward` gives normals away from the
  // ring centres.
  void strip(int r0, int r1, int n, bool outward) {
    for (int j = 0; j < n; ++j) {
      const int a = r0 + j, b = r0 + (j + 1) % n, c = r1 + (j + 1) % n, d = r1 + j;
      if (outward) {
        tri(a, b, c);
        tri(a, c, d);
      } else {
        tri(a, c, b);
        tri(a, d, c);
      }
    }
  }
  // Fan from a pole to a ring. `before`: the pole precedes the ring along the travel direction.
  void fan(int pole, int ring, int n, bool before) {
    for (int j = 0; j < n; ++j) {
      const int a = ring + j, b = ring + (j + 1) % n;
      if (before)
        tri(pole, b, a);
      else
        tri(pole, a, b);
    }
  }
  TriangleMesh mesh() const {
    TriangleMesh m;
    m.V.resize(static_cast<Eigen::Index>(V.size()), 3);
    m.F.resize(static_cast<Eigen::Index>(F.size()), 3);
    for (size_t i = 0; i < V.size(); ++i) m.V.row(static_cast<Eigen::Index>(i)) = V[i];
    for (size_t i = 0; i < F.size(); ++i) m.F.row(static_cast<Eigen::Index>(i)) = F[i];
    return m;
  }
};

// A closed surface lofted through rings (each n points, counter-clockwise about the travel
// direction) capped by two poles; outward by construction (checked by the caller's tests and
// by HYPLAN_DEMAND on the signed volume).
TriangleMesh loft_closed(const std::vector<std::vector<Vec3>>& rings, const Vec3& pole_begin,
                         const Vec3& pole_end) {
  MeshBuilder b;
  const int n = static_cast<int>(rings.front().size());
  const int p0 = b.add(pole_begin);
  std::vector<int> first;
  for (const auto& ring : rings) {
    first.push_back(static_cast<int>(b.V.size()));
    for (const Vec3& p : ring) b.add(p);
  }
  const int p1 = b.add(pole_end);
  b.fan(p0, first.front(), n, true);
  for (size_t k = 0; k + 1 < first.size(); ++k) b.strip(first[k], first[k + 1], n, true);
  b.fan(p1, first.back(), n, false);
  TriangleMesh m = b.mesh();
  HYPLAN_DEMAND(mesh_check(m).signed_volume > 0.0);
  return m;
}

// max over u ∈ [-1, 1] of (1 + τu)√(1 − u²): the ovoid's largest section scale.
double ovoid_max_section(double taper) {
  if (taper == 0.0) return 1.0;
  const double u = (-1.0 + std::sqrt(1.0 + 8.0 * taper * taper)) / (4.0 * taper);
  return (1.0 + taper * u) * std::sqrt(1.0 - u * u);
}

double c_down_of(const OvoidSpec& s) {
  return s.semi_axis_z_down > 0.0 ? s.semi_axis_z_down : s.semi_axes.z();
}

}  // namespace

TriangleMesh make_ovoid_surface(const OvoidSpec& s) {
  HYPLAN_THROW_UNLESS(s.semi_axes.minCoeff() > 0.0 && s.semi_axes.allFinite(),
                      "ovoid: expected positive semi-axes, got " << s.semi_axes.transpose());
  HYPLAN_THROW_UNLESS(std::abs(s.taper) < 1.0, "ovoid: expected |taper| < 1, got " << s.taper);
  HYPLAN_THROW_UNLESS(s.n_around >= 3 && s.n_rings >= 1,
                      "ovoid: expected n_around >= 3 and n_rings >= 1, got "
                          << s.n_around << " and " << s.n_rings);
  const double a = s.semi_axes.x(), b = s.semi_axes.y(), c_up = s.semi_axes.z();
  const double c_down = c_down_of(s);
  std::vector<std::vector<Vec3>> rings;
  for (int k = 1; k <= s.n_rings; ++k) {
    // rings spaced evenly in polar angle from the −x pole
    const double u = -std::cos(kPi * k / (s.n_rings + 1));
    const double r = std::sqrt(1.0 - u * u) * (1.0 + s.taper * u);
    std::vector<Vec3> ring;
    for (int j = 0; j < s.n_around; ++j) {
      // counter-clockwise about +x: from +y towards +z
      const double phi = 2.0 * kPi * j / s.n_around;
      const double w = std::sin(phi);
      ring.push_back(s.centre + Vec3(a * u, b * r * std::cos(phi), (w >= 0 ? c_up : c_down) * r * w));
    }
    rings.push_back(std::move(ring));
  }
  return loft_closed(rings, s.centre - Vec3(a, 0, 0), s.centre + Vec3(a, 0, 0));
}

double ovoid_volume(const OvoidSpec& s) {
  const double a = s.semi_axes.x(), b = s.semi_axes.y(), c_up = s.semi_axes.z();
  return 2.0 * kPi / 3.0 * a * b * (c_up + c_down_of(s)) * (1.0 + s.taper * s.taper / 5.0);
}

std::vector<PhantomTarget> default_phantom_targets() {
  // posterior (peripheral-zone) lesions ~5–7 mm above the posterior capsule, both lobes, base and
  // apex; T4 anterior (docs/phantom.md)
  return {{"T1", Vec3(0.036, 0.010, 0.029), 0.005},
          {"T2", Vec3(0.023, -0.008, 0.030), 0.005},
          {"T3", Vec3(0.033, -0.011, 0.031), 0.005},
          {"T4", Vec3(0.028, 0.002, 0.046), 0.005}};
}

namespace {

// Closed tube shell between radii r_in < r_out along x ∈ [x0, x1]; outward (so the inner
// surface faces the axis). Also returns the inner surface alone (normals to the axis).
void make_tube_shell(double r_in, double r_out, double x0, double x1, int n_around, int n_along,
                     TriangleMesh& shell, TriangleMesh& inner) {
  MeshBuilder s, w;
  std::vector<int> outer_rings, inner_rings, wall_rings;
  auto ring_point = [&](double r, double x, int j) {
    const double phi = 2.0 * kPi * j / n_around;
    return Vec3(x, r * std::cos(phi), r * std::sin(phi));
  };
  for (int k = 0; k <= n_along; ++k) {
    const double x = x0 + (x1 - x0) * k / n_along;
    outer_rings.push_back(static_cast<int>(s.V.size()));
    for (int j = 0; j < n_around; ++j) s.add(ring_point(r_out, x, j));
    inner_rings.push_back(static_cast<int>(s.V.size()));
    for (int j = 0; j < n_around; ++j) s.add(ring_point(r_in, x, j));
    wall_rings.push_back(static_cast<int>(w.V.size()));
    for (int j = 0; j < n_around; ++j) w.add(ring_point(r_in, x, j));
  }
  for (int k = 0; k < n_along; ++k) {
    s.strip(outer_rings[k], outer_rings[k + 1], n_around, true);
    s.strip(inner_rings[k], inner_rings[k + 1], n_around, false);
    w.strip(wall_rings[k], wall_rings[k + 1], n_around, false);
  }
  // annular end caps: normal −x at x0, +x at x1
  for (int j = 0; j < n_around; ++j) {
    const int jn = (j + 1) % n_around;
    int o = outer_rings.front(), i = inner_rings.front();
    s.tri(o + j, i + j, o + jn);
    s.tri(i + j, i + jn, o + jn);
    o = outer_rings.back();
    i = inner_rings.back();
    s.tri(o + j, o + jn, i + j);
    s.tri(i + j, o + jn, i + jn);
  }
  shell = s.mesh();
  inner = w.mesh();
  HYPLAN_DEMAND(mesh_check(shell).signed_volume > 0.0);
}

// Tube of radius r swept along an arc in the y–z plane (centre `top` − R e_z, angles ±alpha
// from +z), with hemispherical caps.
TriangleMesh make_arc_capsule(const Vec3& top, double R, double alpha, double r, int n_around,
                              int n_along) {
  const Vec3 c0 = top - Vec3(0, 0, R);
  const int n_cap = std::max(2, n_around / 4);
  auto frame = [&](double theta, Vec3& p, Vec3& t, Vec3& e1, Vec3& e2) {
    p = c0 + R * Vec3(0, std::sin(theta), std::cos(theta));
    t = Vec3(0, std::cos(theta), -std::sin(theta));
    e1 = Vec3::UnitX();
    e2 = t.cross(e1);  // e1 × e2 = t: rings counter-clockwise about the travel direction
  };
  auto ring = [&](const Vec3& centre, const Vec3& e1, const Vec3& e2, double radius) {
    std::vector<Vec3> pts;
    for (int j = 0; j < n_around; ++j) {
      const double phi = 2.0 * kPi * j / n_around;
      pts.push_back(centre + radius * (std::cos(phi) * e1 + std::sin(phi) * e2));
    }
    return pts;
  };
  std::vector<std::vector<Vec3>> rings;
  Vec3 p, t, e1, e2;
  frame(-alpha, p, t, e1, e2);
  for (int k = 1; k < n_cap; ++k) {  // start cap, from the pole to the equator
    const double beta = 0.5 * kPi * (1.0 - static_cast<double>(k) / n_cap);
    rings.push_back(ring(p - r * std::sin(beta) * t, e1, e2, r * std::cos(beta)));
  }
  const Vec3 pole_begin = p - r * t;
  for (int k = 0; k <= n_along; ++k) {
    frame(-alpha + 2.0 * alpha * k / n_along, p, t, e1, e2);
    rings.push_back(ring(p, e1, e2, r));
  }
  for (int k = 1; k < n_cap; ++k) {  // end cap, from the equator to the pole
    const double beta = 0.5 * kPi * static_cast<double>(k) / n_cap;
    rings.push_back(ring(p + r * std::sin(beta) * t, e1, e2, r * std::cos(beta)));
  }
  return loft_closed(rings, pole_begin, p + r * t);
}

}  // namespace

Phantom make_pelvic_phantom(const PhantomParams& P) {
  HYPLAN_THROW_UNLESS(P.rectum_inner_radius > 0.0 && P.rectum_wall_thickness > 0.0,
                      "phantom: expected positive rectum radius and wall thickness, got "
                          << P.rectum_inner_radius << " and " << P.rectum_wall_thickness);
  HYPLAN_THROW_UNLESS(P.rectum_x_end > P.rectum_x_begin,
                      "phantom: expected rectum_x_end > rectum_x_begin, got "
                          << P.rectum_x_end << " <= " << P.rectum_x_begin);
  HYPLAN_THROW_UNLESS(P.rectum_n_around >= 3 && P.rectum_n_along >= 1 && P.pubic_n_along >= 1,
                      "phantom: too few facets (rectum " << P.rectum_n_around << "×"
                                                         << P.rectum_n_along << ", pubic "
                                                         << P.pubic_n_along << ")");
  HYPLAN_THROW_UNLESS(P.prostate_rectum_gap > 0.0,
                      "phantom: expected a positive prostate–rectum gap, got "
                          << P.prostate_rectum_gap);
  HYPLAN_THROW_UNLESS(P.pubic_tube_radius > 0.0 && P.pubic_arc_radius > P.pubic_tube_radius &&
                          P.pubic_half_angle > 0.0 && P.pubic_half_angle < kPi / 2,
                      "phantom: expected 0 < pubic_tube_radius < pubic_arc_radius and "
                      "0 < pubic_half_angle < π/2");
  Phantom ph;
  const double r_out = P.rectum_inner_radius + P.rectum_wall_thickness;
  make_tube_shell(P.rectum_inner_radius, r_out, P.rectum_x_begin, P.rectum_x_end,
                  P.rectum_n_around, P.rectum_n_along, ph.rectum, ph.rectum_wall);

  // prostate: lowest point of the smooth surface at r_out + gap (on the plane y = centre y)
  OvoidSpec ps;
  ps.semi_axes = P.prostate_semi_axes;
  ps.semi_axis_z_down = P.prostate_semi_axis_posterior;
  ps.taper = P.prostate_taper;
  ps.n_around = P.organ_n_around;
  ps.n_rings = P.organ_n_rings;
  HYPLAN_THROW_UNLESS(ps.semi_axis_z_down > 0.0,
                      "phantom: expected a positive posterior prostate semi-axis, got "
                          << ps.semi_axis_z_down);
  HYPLAN_THROW_UNLESS(std::abs(ps.taper) < 1.0,
                      "phantom: expected |prostate_taper| < 1, got " << ps.taper);
  ps.centre = Vec3(P.prostate_centre_x, P.prostate_centre_y,
                   r_out + P.prostate_rectum_gap +
                       ps.semi_axis_z_down * ovoid_max_section(ps.taper));
  ph.prostate = make_ovoid_surface(ps);
  ph.prostate_spec = ps;

  OvoidSpec bs;
  bs.centre = P.bladder_centre;
  bs.semi_axes = P.bladder_semi_axes;
  bs.n_around = P.organ_n_around;
  bs.n_rings = P.organ_n_rings;
  ph.bladder = make_ovoid_surface(bs);

  ph.pubic_bone = make_arc_capsule(P.pubic_top, P.pubic_arc_radius, P.pubic_half_angle,
                                   P.pubic_tube_radius, P.organ_n_around / 2, P.pubic_n_along);

  // targets must lie inside the prostate
  ph.targets = P.targets.empty() ? default_phantom_targets() : P.targets;
  MeshSignedDistance sd;
  sd.build(ph.prostate.V, ph.prostate.F, "prostate");
  for (const PhantomTarget& t : ph.targets) {
    HYPLAN_THROW_UNLESS(t.radius > 0.0, "phantom: target " << t.name
                                                           << ": expected a positive radius, got "
                                                           << t.radius);
    HYPLAN_THROW_UNLESS(sd.inside(t.p_PC), "phantom: target "
                                               << t.name << " at " << t.p_PC.transpose()
                                               << " is not inside the prostate");
  }
  return ph;
}

std::vector<std::filesystem::path> write_phantom(const Phantom& ph, const std::filesystem::path& dir,
                                                 const std::string& format) {
  HYPLAN_THROW_UNLESS(format == "stl" || format == "obj" || format == "ply",
                      "phantom: expected format stl, obj or ply, got '" << format << "'");
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  HYPLAN_THROW_UNLESS(!ec && std::filesystem::is_directory(dir),
                      "phantom: cannot create the output directory '"
                          << dir.string() << "'" << (ec ? ": " + ec.message() : std::string()));
  std::vector<std::filesystem::path> written;
  const std::pair<const char*, const TriangleMesh*> meshes[] = {
      {"rectum", &ph.rectum},
      {"rectum_wall", &ph.rectum_wall},
      {"prostate", &ph.prostate},
      {"bladder", &ph.bladder},
      {"pubic_bone", &ph.pubic_bone}};
  for (const auto& [name, mesh] : meshes) {
    const std::filesystem::path path = dir / (std::string(name) + "." + format);
    write_triangle_mesh(path, *mesh);
    written.push_back(path);
  }
  nlohmann::json targets = nlohmann::json::array();
  for (const PhantomTarget& t : ph.targets)
    targets.push_back({{"name", t.name},
                       {"center", {t.p_PC.x(), t.p_PC.y(), t.p_PC.z()}},
                       {"radius", t.radius}});
  const nlohmann::json doc = {{"format", 1}, {"frame", "P"}, {"units", "m"}, {"targets", targets}};
  const std::filesystem::path tpath = dir / "targets.json";
  {
    std::ofstream out(tpath);
    out << doc.dump(2) << "\n";
    HYPLAN_THROW_UNLESS(out.good(), "phantom: cannot write '" << tpath.string() << "'");
  }
  written.push_back(tpath);
  return written;
}

std::vector<PhantomTarget> read_phantom_targets(const std::filesystem::path& path) {
  std::ifstream in(path);
  HYPLAN_THROW_UNLESS(in.good(), path.string() << ": cannot open");
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    HYPLAN_THROW_UNLESS(false, path.string() << ": not valid JSON: " << e.what());
  }
  HYPLAN_THROW_UNLESS(doc.is_object() && doc.value("format", 0) == 1,
                      path.string() << ": expected \"format\": 1");
  HYPLAN_THROW_UNLESS(doc.value("frame", "") == "P" && doc.value("units", "") == "m",
                      path.string() << ": expected \"frame\": \"P\" and \"units\": \"m\"");
  HYPLAN_THROW_UNLESS(doc.contains("targets") && doc["targets"].is_array(),
                      path.string() << ": expected an array \"targets\"");
  std::vector<PhantomTarget> out;
  for (size_t i = 0; i < doc["targets"].size(); ++i) {
    const nlohmann::json& t = doc["targets"][i];
    const bool ok = t.is_object() && t.contains("name") && t["name"].is_string() &&
                    t.contains("center") && t["center"].is_array() && t["center"].size() == 3 &&
                    t.contains("radius") && t["radius"].is_number();
    HYPLAN_THROW_UNLESS(ok, path.string() << ": targets[" << i
                                          << "]: expected {\"name\": string, \"center\": [x, y, "
                                             "z], \"radius\": number}");
    PhantomTarget pt;
    pt.name = t["name"].get<std::string>();
    for (int d = 0; d < 3; ++d) {
      HYPLAN_THROW_UNLESS(t["center"][d].is_number(),
                          path.string() << ": targets[" << i << "].center[" << d
                                        << "]: expected a number");
      pt.p_PC(d) = t["center"][d].get<double>();
    }
    pt.radius = t["radius"].get<double>();
    HYPLAN_THROW_UNLESS(pt.radius > 0.0, path.string() << ": targets[" << i
                                                       << "].radius: expected > 0, got "
                                                       << pt.radius);
    out.push_back(std::move(pt));
  }
  return out;
}

}  // namespace hyplan
