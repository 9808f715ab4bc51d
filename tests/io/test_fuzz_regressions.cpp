// Every input under tests/data/fuzz_regressions/<target>/ once crashed, hung, leaked or threw
// something other than InputError in the libFuzzer target tests/fuzz/fuzz_<target>.cpp. Each file
// is the raw fuzzer input (for `mesh`: first byte = extension selector, as in the target); each
// reader must now either accept it or reject it with hyplan::InputError.
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>
#include <string>

#include <gtest/gtest.h>
#include <unistd.h>

#include "hyplan/constraint/lcp_io.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/io/fem_case.hpp"
#include "hyplan/io/triangle_mesh.hpp"
#include "hyplan/kinematics/serial_chain.hpp"
#include "hyplan/planning/simulate.hpp"
#include "hyplan/qp/qp_problem_io.hpp"
#include "hyplan/scene/markups.hpp"
#include "hyplan/scene/scene_io.hpp"
#include "test_util.hpp"

namespace fs = std::filesystem;

using namespace hyplan::test;

namespace {


fs::path write_temp(const std::string& bytes, const std::string& ext) {
  const auto path =
      fs::temp_directory_path() / ("hyplan_fuzz_regression_" + std::to_string(::getpid()) + ext);
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  return path;
}

// the same calls as the fuzz targets
const std::map<std::string, std::function<void(const std::string&)>>& readers() {
  static const std::map<std::string, std::function<void(const std::string&)>> r = {
      {"scene",
       [](const std::string& t) {
         hyplan::scene::parse_scene(t, HYPLAN_SOURCE_DIR "/data/scenes/fuzz_input.yaml");
       }},
      {"urdf",
       [](const std::string& t) {
         hyplan::kinematics::parse_serial_chain(t, "base_link", "tool0", "<fuzz>");
       }},
      {"mesh",
       [](const std::string& t) {
         if (t.empty()) return;
         static const char* const kExt[] = {".stl", ".obj", ".ply"};
         const auto path =
             write_temp(t.substr(1), kExt[static_cast<unsigned char>(t[0]) % 3]);
         try {
           hyplan::read_triangle_mesh(path);
         } catch (const hyplan::InputError&) {
         }
         hyplan::MeshReadOptions drop;
         drop.drop_degenerate_faces = true;
         hyplan::read_triangle_mesh(path, drop);
       }},
      {"fem_case", [](const std::string& t) { hyplan::parse_fem_case(t, "<fuzz>"); }},
      {"qp_case",
       [](const std::string& t) { hyplan::qp::read_qp_case(write_temp(t, ".json").string()); }},
      {"lcp_case", [](const std::string& t) { hyplan::constraint::parse_lcp_case(t, "<fuzz>"); }},
      {"markups",
       [](const std::string& t) {
         if (t.empty()) return;
         static const char* const kExt[] = {".mrk.json", ".fcsv"};
         hyplan::scene::read_markups(
             write_temp(t.substr(1), kExt[static_cast<unsigned char>(t[0]) % 2]));
       }},
      {"trajectory",
       [](const std::string& t) {
         if (t.empty()) return;
         hyplan::read_joint_trajectory(write_temp(t.substr(1), ".traj").string(),
                                       1 + static_cast<unsigned char>(t[0]) % 8);
       }},
  };
  return r;
}

}  // namespace

TEST(FuzzRegressions, EveryFindingIsAcceptedOrAnInputError) {
  const fs::path root = fs::path(HYPLAN_TEST_DATA_DIR) / "fuzz_regressions";
  ASSERT_TRUE(fs::is_directory(root)) << root;
  int n = 0;
  for (const auto& dir : fs::directory_iterator(root)) {
    if (!dir.is_directory()) continue;
    const std::string target = dir.path().filename().string();
    ASSERT_TRUE(readers().count(target)) << "no reader for " << dir.path();
    for (const auto& f : fs::directory_iterator(dir.path())) {
      SCOPED_TRACE(f.path().string());
      const std::string bytes = slurp(f.path());
      try {
        readers().at(target)(bytes);
      } catch (const hyplan::InputError&) {
      }  // anything else propagates and fails the test
      ++n;
    }
  }
  RecordProperty("inputs", n);
}
