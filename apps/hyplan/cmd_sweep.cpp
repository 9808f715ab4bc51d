// `hyplan sweep` (the paper's Fig. 9 design study) and `hyplan simulate` (direct simulation).
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "commands.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/planning/simulate.hpp"
#include "hyplan/scene/scene_build.hpp"
#include "hyplan/scene/scene_io.hpp"
#include "plan_output.hpp"

namespace hyplan::cli {

namespace {
// "path=v1,v2,[a,b],v3" -> path and the values, split at commas outside brackets.
std::pair<std::string, std::vector<std::string>> split_sweep(const std::string& s) {
  const auto eq = s.find('=');
  HYPLAN_THROW_UNLESS(eq != std::string::npos && eq > 0,
                      "--set " << s << ": expected path=value[,value...]");
  std::vector<std::string> values;
  std::string cur;
  int depth = 0;
  for (char c : s.substr(eq + 1)) {
    if (c == '[' || c == '{') ++depth;
    if (c == ']' || c == '}') --depth;
    if (c == ',' && depth == 0) {
      values.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  values.push_back(cur);
  for (const std::string& v : values)
    HYPLAN_THROW_UNLESS(!v.empty(), "--set " << s << ": empty value in the list");
  return {s.substr(0, eq), values};
}

}  // namespace

void add_sweep(CLI::App& app) {
  struct Args {
    std::string scene, out = "hyplan_sweep";
    std::vector<std::string> set;
    int threads = 0;
    bool quiet = false;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "sweep",
      "Plan every variant of a scene (the paper's Fig. 9 design study): each --set path=v1,v2,... "
      "is a sweep dimension, variants are all combinations (the first --set varies slowest). "
      "Writes DIR/variant_<i>/report.json and DIR/summary.json (reproducible: no timing). "
      "Variants run in parallel threads; the results do not depend on the thread count.");
  c->add_option("SCENE", a->scene, "scene file")->required();
  c->add_option("--set", a->set, "path=v1,v2,... (repeatable; brackets keep vectors whole)")->required();
  c->add_option("--out,-o", a->out, "output directory")->capture_default_str();
  c->add_option("--threads,-j", a->threads, "threads (0: one per variant, at most the cores)")
      ->check(CLI::NonNegativeNumber);
  c->add_flag("--quiet,-q", a->quiet, "no progress on stderr");
  c->callback([a] {
    std::vector<std::pair<std::string, std::vector<std::string>>> dims;
    for (const std::string& s : a->set) dims.push_back(split_sweep(s));
    std::vector<std::vector<std::string>> variants{{}};
    for (const auto& [path, values] : dims) {
      std::vector<std::vector<std::string>> next;
      for (const auto& v : variants)
        for (const std::string& val : values) {
          auto w = v;
          w.push_back(path + "=" + val);
          next.push_back(w);
        }
      variants = next;
    }
    // before loading anything: a Ctrl-C from here on ends in an incomplete summary
    const std::atomic<bool>* interrupt = install_sigint_handler();
    // validate every variant before planning any (bad input: exit 2, nothing planned)
    std::vector<scene::SceneSpec> specs;
    for (const auto& v : variants) specs.push_back(scene::load_scene(a->scene, v));
    std::filesystem::create_directories(a->out);
    const int n = static_cast<int>(variants.size());
    const unsigned hw = std::max(1u, std::thread::hardware_concurrency());
    const int threads = a->threads > 0 ? a->threads : std::min<int>(n, static_cast<int>(hw));
    std::vector<PlanReport> reports(n);
    std::vector<std::string> errors(n);
    std::atomic<int> next{0};
    std::mutex io;
    auto worker = [&] {
      for (int i = next++; i < n; i = next++) {
        try {
          const scene::SceneAssets assets = scene::load_scene_assets(specs[i]);
          PlanOptions opt;
          opt.interrupt = interrupt;
          if (!a->quiet)
            opt.progress = [&, i](const std::string& s) {
              std::lock_guard<std::mutex> l(io);
              std::cerr << "hyplan: [variant " << i << "] " << s << "\n";
            };
          const PlanSettings ps = scene::plan_settings(specs[i]);
          reports[i] = run_biopsy_plan(scene::plan_model_factory(specs[i], assets), ps, opt);
          const std::filesystem::path d = std::filesystem::path(a->out) / ("variant_" + std::to_string(i));
          std::filesystem::create_directories(d);
          write_text_atomically(d / "report.json", report_to_json(reports[i], a->scene));
        } catch (const std::exception& e) {
          errors[i] = e.what();
        }
      }
    };
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) pool.emplace_back(worker);
    for (auto& t : pool) t.join();
    nlohmann::json summary;
    summary["format"] = 2;
    summary["scene"] = a->scene;
    nlohmann::json params = nlohmann::json::array();
    for (const auto& d : dims) params.push_back(d.first);
    summary["parameters"] = params;
    nlohmann::json vs = nlohmann::json::array();
    int code = kExitOk;
    for (int i = 0; i < n; ++i) {
      nlohmann::json v;
      v["index"] = i;
      v["overrides"] = variants[i];
      if (!errors[i].empty()) {
        v["error"] = errors[i];
        code = worse_exit_code(code, kExitFailed);
      } else {
        const PlanReport& r = reports[i];
        v["complete"] = r.complete;
        v["status"] = r.status;
        if (!r.cause.empty()) v["cause"] = r.cause;
        v["by_status"] = r.counts;
        nlohmann::json ts = nlohmann::json::array();
        for (const TargetReport& t : r.targets)
          ts.push_back({{"name", t.name},
                        {"status", to_string(t.status)},
                        {"alignment_error_m", t.alignment_error},
                        {"miss_distance_m", t.needle.miss_distance},
                        {"bed_height_m", t.bed_height},
                        {"contact_force_N", t.alignment.final_contact_force},
                        {"max_contact_force_sum_N", t.max_contact_force_sum}});
        v["targets"] = ts;
        v["exit_code"] = r.exit_code;
        code = worse_exit_code(code, r.exit_code);
      }
      vs.push_back(v);
    }
    summary["variants"] = vs;
    bool complete = true;
    for (int i = 0; i < n; ++i) complete = complete && errors[i].empty() && reports[i].complete;
    summary["complete"] = complete;  // false after a Ctrl-C: the variants say which finished
    write_text_atomically(std::filesystem::path(a->out) / "summary.json", summary.dump(2) + "\n");
    if (!a->quiet)
      for (int i = 0; i < n; ++i)
        std::cerr << "hyplan: variant " << i << " (" << [&] {
          std::string s;
          for (const auto& o : variants[i]) s += (s.empty() ? "" : " ") + o;
          return s;
        }() << "): " << (errors[i].empty() ? std::to_string(reports[i].counts.count("reached") ? reports[i].counts.at("reached") : 0) + "/" + std::to_string(reports[i].targets.size()) + " reached" : "error: " + errors[i]) << "\n";
    exit_code = code;
  });
}

void add_simulate(CLI::App& app) {
  struct Args {
    std::string scene, joints, out = "hyplan_sim";
    std::vector<std::string> set;
    bool no_vtk = false;
    int vtk_every = 10;
  };
  auto a = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "simulate",
      "Direct simulation with contact: the joints follow a trajectory (one row per frame of the "
      "scene's time step; CSV with k columns, optionally a leading t column, or JSON "
      "{\"joints\": [[...], ...]}), frictionless contact by projected Gauss-Seidel. Writes "
      "DIR/simulation.json and ParaView series under DIR/vtk/.");
  c->add_option("SCENE", a->scene, "scene file")->required();
  c->add_option("--joints", a->joints, "joint trajectory file [rad, m]")->required();
  c->add_option("--out,-o", a->out, "output directory")->capture_default_str();
  c->add_option("--set", a->set, "override a scene field: path=value (repeatable)");
  c->add_flag("--no-vtk", a->no_vtk, "do not write the ParaView series");
  c->add_option("--vtk-every", a->vtk_every, "write every N-th frame")->check(CLI::PositiveNumber);
  c->callback([a] {
    const scene::SceneSpec sc = scene::load_scene(a->scene, a->set);
    const scene::SceneAssets assets = scene::load_scene_assets(sc);
    const auto model = scene::build_plan_model(sc, assets, sc.patient.bed_height);
    const std::vector<VecX> traj = read_joint_trajectory(a->joints, model->arm->num_joints());
    std::filesystem::create_directories(a->out);
    PlanOptions opt;
    opt.interrupt = install_sigint_handler();
    std::unique_ptr<VtkSeriesWriter> vtk;
    if (!a->no_vtk) {
      vtk = std::make_unique<VtkSeriesWriter>(std::filesystem::path(a->out) / "vtk", a->vtk_every);
      opt.observer = [&vtk](const std::string& step, int frame, const PlanModel& m,
                            const CoupledState& s, const FrameReport& f) { vtk->frame(step, frame, m, s, f); };
    }
    const SimulationReport r = run_simulation(*model, traj, sc.time_step, opt);
    if (vtk) vtk->finish();
    write_text_atomically(std::filesystem::path(a->out) / "simulation.json", simulation_to_json(r, a->scene));
    exit_code = !r.complete ? kExitInterrupted : r.status.ok() ? kExitOk : kExitFailed;
  });
}

}  // namespace hyplan::cli
