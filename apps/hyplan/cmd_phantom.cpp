// `hyplan phantom --out DIR [--format stl|obj|ply]`: writes the procedural pelvic phantom.
#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/scene/phantom.hpp"

namespace hyplan::cli {

void add_phantom(CLI::App& app) {
  auto out = std::make_shared<std::string>();
  auto format = std::make_shared<std::string>("stl");
  CLI::App* c = app.add_subcommand(
      "phantom",
      "Write the procedural pelvic phantom (patient frame P, metres; docs/phantom.md): rectum "
      "(closed tube shell), rectum_wall (its inner wall, normals into the lumen), prostate, "
      "bladder, pubic_bone as mesh files, and targets.json (four lesion spheres). Prints the "
      "written files and mesh sizes as JSON.");
  c->add_option("--out", *out, "output directory (created if missing)")->required();
  c->add_option("--format", *format, "mesh file format")
      ->check(CLI::IsMember({"stl", "obj", "ply"}))
      ->capture_default_str();
  c->callback([out, format] {
    const Phantom ph = make_pelvic_phantom();
    const auto paths = write_phantom(ph, *out, *format);
    nlohmann::json files = nlohmann::json::array();
    for (const auto& p : paths) files.push_back(p.string());
    nlohmann::json meshes;
    const std::pair<const char*, const TriangleMesh*> list[] = {{"rectum", &ph.rectum},
                                                                {"rectum_wall", &ph.rectum_wall},
                                                                {"prostate", &ph.prostate},
                                                                {"bladder", &ph.bladder},
                                                                {"pubic_bone", &ph.pubic_bone}};
    for (const auto& [name, m] : list) {
      const MeshCheckReport r = mesh_check(*m);
      meshes[name] = {{"vertices", r.num_vertices},
                      {"faces", r.num_faces},
                      {"closed_manifold", r.closed_manifold()},
                      {"volume_m3", r.closed_manifold() ? nlohmann::json(r.signed_volume)
                                                        : nlohmann::json(nullptr)}};
    }
    print_json({{"out", *out}, {"files", files}, {"meshes", meshes}});
    exit_code = kExitOk;
  });
}

}  // namespace hyplan::cli
