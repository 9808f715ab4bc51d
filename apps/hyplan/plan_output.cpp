#include "plan_output.hpp"

#include "hyplan/core/check.hpp"

namespace hyplan::cli {

namespace {
char step_buf[64];
std::string numbered(const std::string& base, int frame, const char* ext) {
  std::snprintf(step_buf, sizeof step_buf, "_%05d.", frame);
  return base + step_buf + ext;
}

// Safe folder name for a step (target names come from users).
std::string folder(const std::string& step) {
  std::string s;
  for (char c : step) s += (std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_') ? c : '_';
  return s.empty() ? "_" : s;
}

// Boundary quads of a hexahedral mesh as triangles (faces used by exactly one element).
MatX3i hex_surface(const MatX8i& hexes) {
  static const int kFaces[6][4] = {{0, 3, 2, 1}, {4, 5, 6, 7}, {0, 1, 5, 4},
                                   {1, 2, 6, 5}, {2, 3, 7, 6}, {3, 0, 4, 7}};
  std::map<std::array<int, 4>, std::pair<int, std::array<int, 4>>> count;
  for (Eigen::Index e = 0; e < hexes.rows(); ++e)
    for (const auto& f : kFaces) {
      std::array<int, 4> q{hexes(e, f[0]), hexes(e, f[1]), hexes(e, f[2]), hexes(e, f[3])};
      std::array<int, 4> key = q;
      std::sort(key.begin(), key.end());
      auto& slot = count[key];
      slot.first += 1;
      slot.second = q;
    }
  std::vector<std::array<int, 3>> tris;
  for (const auto& [key, v] : count)
    if (v.first == 1) {
      const auto& q = v.second;
      tris.push_back({q[0], q[1], q[2]});
      tris.push_back({q[0], q[2], q[3]});
    }
  MatX3i F(tris.size(), 3);
  for (size_t i = 0; i < tris.size(); ++i) F.row(i) << tris[i][0], tris[i][1], tris[i][2];
  return F;
}

// The probe as a closed cylinder surface in W.
TriangleMesh probe_mesh(const PlanModel& m, const CoupledState& s, int sides = 16) {
  const ProbeParams& p = m.arm->params().probe;
  const SE3 X = s.arm.X_WP();
  TriangleMesh t;
  t.V.resize(2 * sides + 2, 3);
  for (int i = 0; i < sides; ++i) {
    const double a = 2 * M_PI * i / sides;
    t.V.row(i) = (X * Vec3(p.radius * std::cos(a), p.radius * std::sin(a), 0)).transpose();
    t.V.row(sides + i) = (X * Vec3(p.radius * std::cos(a), p.radius * std::sin(a), p.length)).transpose();
  }
  t.V.row(2 * sides) = (X * Vec3(0, 0, 0)).transpose();
  t.V.row(2 * sides + 1) = (X * Vec3(0, 0, p.length)).transpose();
  t.F.resize(4 * sides, 3);
  for (int i = 0; i < sides; ++i) {
    const int j = (i + 1) % sides;
    t.F.row(4 * i) << i, j, sides + j;
    t.F.row(4 * i + 1) << i, sides + j, sides + i;
    t.F.row(4 * i + 2) << 2 * sides, j, i;
    t.F.row(4 * i + 3) << 2 * sides + 1, sides + i, sides + j;
  }
  return t;
}


void append(TriangleMesh& dst, const MatX3& V, const MatX3i& F) {
  const Eigen::Index n0 = dst.V.rows(), f0 = dst.F.rows();
  dst.V.conservativeResize(n0 + V.rows(), 3);
  dst.V.bottomRows(V.rows()) = V;
  dst.F.conservativeResize(f0 + F.rows(), 3);
  dst.F.bottomRows(F.rows()) = F.array() + static_cast<int>(n0);
}
}  // namespace

VtkSeriesWriter::VtkSeriesWriter(std::filesystem::path dir, int every)
    : dir_(std::move(dir)), every_(every) {
  std::filesystem::create_directories(dir_);
}

void VtkSeriesWriter::frame(const std::string& step, int frame, const PlanModel& m,
                            const CoupledState& s, const FrameReport& f) {
  if (frame % every_ != 0) return;
  const std::string sub = folder(step);
  const std::filesystem::path d = dir_ / sub;
  std::filesystem::create_directories(d);
  auto& series = series_[step];
  series.resize(4);
  const double t = frame * 1.0;  // frame index as the ParaView time
  // cylinder and grid
  ArmWorkspace ws = m.arm->make_workspace();
  m.arm->update_kinematics(s.arm, ws);
  const std::string c = numbered("cylinder", frame, "vtu"), g = numbered("grid", frame, "vtu"),
                    o = numbered("organs", frame, "vtp"), p = numbered("probe", frame, "vtp");
  write_vtu(d / c, ws.x, m.arm->cylinder().mesh.hexes);
  write_vtu(d / g, as_rows3(s.tissue.p), m.tissue->grid_fem().mesh.hexes);
  // organs with an organ-id cell field
  VtpGeometry og;
  std::vector<double> ids;
  TriangleMesh all;
  all.V.resize(0, 3);
  all.F.resize(0, 3);
  for (size_t i = 0; i < m.surfaces.size(); ++i) {
    append(all, as_rows3(m.surfaces[i].map.apply(s.tissue.p)), m.surfaces[i].mesh_P.F);
    ids.insert(ids.end(), m.surfaces[i].mesh_P.F.rows(), static_cast<double>(i));
  }
  og.points = all.V;
  og.triangles = all.F;
  write_vtp(d / o, og, {}, {{"organ", Eigen::Map<const VecX>(ids.data(), ids.size())}});
  // probe surface, needle segment, targets
  VtpGeometry pg;
  TriangleMesh pm = probe_mesh(m, s);
  const ProbeParams& pp = m.arm->params().probe;
  const Mat3 R = s.arm.q_WP.toRotationMatrix();
  const Vec3 no = s.arm.p_WP + R * pp.needle_origin_P, nd = R * pp.needle_dir_P;
  MatX3 pts(pm.V.rows() + 2 + m.targets.size(), 3);
  pts.topRows(pm.V.rows()) = pm.V;
  pts.row(pm.V.rows()) = no.transpose();
  pts.row(pm.V.rows() + 1) = (no + pp.needle_max_depth * nd).transpose();
  for (size_t i = 0; i < m.targets.size(); ++i)
    pts.row(pm.V.rows() + 2 + i) = m.targets[i].map.apply(s.tissue.p).transpose();
  pg.points = pts;
  pg.triangles = pm.F;
  pg.lines = {{static_cast<int>(pm.V.rows()), static_cast<int>(pm.V.rows()) + 1}};
  for (size_t i = 0; i < m.targets.size(); ++i) pg.verts.push_back(static_cast<int>(pm.V.rows() + 2 + i));
  write_vtp(d / p, pg, {}, {});
  (void)f;
  series[0].push_back({t, sub + "/" + c, 0});
  series[1].push_back({t, sub + "/" + g, 0});
  series[2].push_back({t, sub + "/" + o, 0});
  series[3].push_back({t, sub + "/" + p, 0});
}

void VtkSeriesWriter::finish() {
  static const char* kNames[4] = {"cylinder", "grid", "organs", "probe"};
  for (const auto& [step, series] : series_)
    for (int k = 0; k < 4; ++k)
      write_pvd(dir_ / (folder(step) + "_" + kNames[k] + ".pvd"), series[k]);
}

TriangleMesh scene_mesh(const PlanModel& m, const CoupledState& s) {
  TriangleMesh all;
  all.V.resize(0, 3);
  all.F.resize(0, 3);
  ArmWorkspace ws = m.arm->make_workspace();
  m.arm->update_kinematics(s.arm, ws);
  append(all, ws.x, hex_surface(m.arm->cylinder().mesh.hexes));
  const TriangleMesh pm = probe_mesh(m, s);
  append(all, pm.V, pm.F);
  for (const MappedSurface& su : m.surfaces) append(all, as_rows3(su.map.apply(s.tissue.p)), su.mesh_P.F);
  return all;
}

void write_final_configurations(const std::filesystem::path& dir, const PlanModelFactory& factory,
                                const PlanReport& rep) {
  std::map<double, std::unique_ptr<PlanModel>> models;
  for (const TargetReport& t : rep.targets) {
    if (!t.final_state) continue;
    const double bed = rep.nominal_bed_height + t.bed_height;
    auto& m = models[bed];
    if (!m) m = factory(bed, ModelVariant{});
    write_triangle_mesh(dir / ("final_" + folder(t.name) + ".glb"), scene_mesh(*m, *t.final_state));
  }
}

}  // namespace hyplan::cli
