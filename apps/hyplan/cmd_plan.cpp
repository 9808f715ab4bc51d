// `hyplan plan`: the three-step biopsy plan on a scene file.
#include <atomic>
#include <csignal>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "commands.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/io/vtk.hpp"
#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"
#include "plan_output.hpp"

namespace hyplan::cli {

namespace {
std::atomic<bool> g_interrupt{false};
extern "C" void on_sigint(int) { g_interrupt.store(true); }
}  // namespace

const std::atomic<bool>* install_sigint_handler() {
  std::signal(SIGINT, on_sigint);
  return &g_interrupt;
}

void write_text_atomically(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp = path.string() + ".tmp";
  {
    std::ofstream o(tmp, std::ios::binary);
    HYPLAN_THROW_UNLESS(o.good(), tmp.string() << ": cannot write");
    o << text;
    o.flush();
    HYPLAN_THROW_UNLESS(o.good(), tmp.string() << ": write failed");
  }
  std::filesystem::rename(tmp, path);
}

void add_plan(CLI::App& app) {
  struct Args {
    std::string scene, out = "hyplan_out";
    std::vector<std::string> set;
    bool quiet = false, no_vtk = false, no_certificate = false;
    int vtk_every = 10;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "plan",
      "Plan the whole biopsy for every target of a scene: insertion, alignment (at rest, with the "
      "least contact force that keeps the needle on the target), needle shot; the smallest bed "
      "move for a target not reached at the scene's bed height; a robustness certificate of every "
      "reached target (its plan replayed on perturbed patient models). Writes DIR/report.json "
      "(docs/report-format.md: every status and its exit code), ParaView series under DIR/vtk/ "
      "and the final configuration of each target as DIR/final_<target>.glb. Exit code 0: every "
      "target reached; 1: some target not reached (its status says why); 2: bad input; 3: "
      "numerical failure; 130: interrupted (the report says \"complete\": false).");
  c->add_option("SCENE", a->scene, "scene file (YAML, docs/scene-format.md)")->required();
  c->add_option("--out,-o", a->out, "output directory")->capture_default_str();
  c->add_option("--set", a->set, "override a scene field: path=value (repeatable)");
  c->add_flag("--quiet,-q", a->quiet, "no progress on stderr");
  c->add_flag("--no-vtk", a->no_vtk, "do not write the ParaView series");
  c->add_flag("--no-certificate", a->no_certificate,
              "skip the robustness certificate (the same as --set planning.robustness.enabled=false)");
  c->add_option("--vtk-every", a->vtk_every, "write every N-th frame to the ParaView series")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  c->callback([a] {
    PlanOptions opt;
    // first: a Ctrl-C while the scene and its meshes load still ends in an incomplete report
    opt.interrupt = install_sigint_handler();
    std::vector<std::string> set = a->set;
    if (a->no_certificate) set.push_back("planning.robustness.enabled=false");
    const scene::SceneSpec sc = scene::load_scene(a->scene, set);
    const scene::SceneAssets assets = scene::load_scene_assets(sc);
    std::filesystem::create_directories(a->out);
    if (!a->quiet) opt.progress = [](const std::string& s) { std::cerr << "hyplan: " << s << "\n"; };
    std::unique_ptr<VtkSeriesWriter> vtk;
    if (!a->no_vtk) {
      vtk = std::make_unique<VtkSeriesWriter>(std::filesystem::path(a->out) / "vtk", a->vtk_every);
      opt.observer = [&vtk](const std::string& step, int frame, const PlanModel& m,
                            const CoupledState& s, const FrameReport& f) {
        vtk->frame(step, frame, m, s, f);
      };
    }
    const PlanSettings ps = scene::plan_settings(sc);
    const PlanModelFactory factory = scene::plan_model_factory(sc, assets);
    const PlanReport rep = run_biopsy_plan(factory, ps, opt);
    // the report first: an error writing the meshes below still leaves it
    write_text_atomically(std::filesystem::path(a->out) / "report.json",
                          report_to_json(rep, a->scene));
    if (vtk) vtk->finish();
    write_final_configurations(std::filesystem::path(a->out), factory, rep);
    if (!a->quiet) {
      std::cerr << "hyplan:";
      const char* sep = " ";
      for (const auto& [word, n] : rep.counts)
        if (n > 0) {
          std::cerr << sep << n << " " << word;
          sep = ", ";
        }
      std::cerr << " (plan " << rep.status << ", exit " << rep.exit_code << "); report "
                << (std::filesystem::path(a->out) / "report.json").string() << "\n";
    }
    exit_code = rep.exit_code;
  });
}

}  // namespace hyplan::cli
