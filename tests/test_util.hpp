#pragma once
/// @file test_util.hpp
/// Helpers shared by the test executables (one definition, so unity builds and readers see one).

#include <sys/wait.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>

namespace hyplan::test {

/// Runs a shell command; its standard output goes to `out`. Returns the exit code (−1 if the
/// command could not be run or did not exit normally).
inline int run(const std::string& cmd, std::string& out) {
  out.clear();
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return -1;
  char buf[4096];
  size_t k;
  while ((k = fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, k);
  const int st = pclose(f);
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

/// The whole file as bytes ("" if it cannot be read).
inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

/// A per-process scratch folder `hyplan_test_TAG_PID` under the system temp dir, created on first
/// use and removed when the process exits.
inline std::filesystem::path scratch_dir(const std::string& tag) {
  struct Scratch {
    std::filesystem::path dir;
    explicit Scratch(const std::string& t)
        : dir(std::filesystem::temp_directory_path() /
              ("hyplan_test_" + t + "_" + std::to_string(::getpid()))) {
      std::filesystem::create_directories(dir);
    }
    ~Scratch() {
      std::error_code ec;
      std::filesystem::remove_all(dir, ec);
    }
  };
  static std::map<std::string, std::unique_ptr<Scratch>> dirs;  // one per tag
  auto& d = dirs[tag];
  if (!d) d = std::make_unique<Scratch>(tag);
  return d->dir;
}

}  // namespace hyplan::test
