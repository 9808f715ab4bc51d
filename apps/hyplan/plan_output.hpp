#pragma once
// Output writers of the planning subcommands: ParaView series per step and the final
// configuration of each target as glTF.
#include <atomic>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "hyplan/io/vtk.hpp"
#include "hyplan/planning/biopsy_plan.hpp"
#include "hyplan/scene/scene_build.hpp"

namespace hyplan::cli {

/// Writes, every `every`-th frame and always at frame 0, DIR/<step>/{cylinder,grid}_NNNN.vtu and
/// {organs,probe}_NNNN.vtp; finish() writes DIR/<step>.pvd for every step seen.
class VtkSeriesWriter {
 public:
  VtkSeriesWriter(std::filesystem::path dir, int every);
  void frame(const std::string& step, int frame, const PlanModel& m, const CoupledState& s,
             const FrameReport& f);
  void finish();

 private:
  std::filesystem::path dir_;
  int every_;
  std::map<std::string, std::vector<std::vector<PvdEntry>>> series_;  // step -> 4 series
  std::map<std::string, int> last_written_;
};

/// Geometry of the whole scene at a state, as one triangle mesh (cylinder surface, probe, organs).
TriangleMesh scene_mesh(const PlanModel& m, const CoupledState& s);

/// DIR/final_<target>.glb: the scene at the end of each target's alignment (through assimp).
void write_final_configurations(const std::filesystem::path& dir, const PlanModelFactory& factory,
                                const PlanReport& rep);

const std::atomic<bool>* install_sigint_handler();
void write_text_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace hyplan::cli
