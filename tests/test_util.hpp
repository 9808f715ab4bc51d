#pragma once
/// @file test_util.hpp
/// Helpers shared by the test executables (one definition, so unity builds and readers see one).

#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "hyplan/core/types.hpp"

namespace hyplan::test {

/// A random SPD matrix on a random pattern: a sparse random graph (each row linked to `degree`
/// random others) plus `cliques` dense clusters of `clique` rows (wide supernodes), diagonally
/// dominant with a random margin.
inline SpMat random_spd(int n, int degree, int cliques, int clique, std::mt19937& g) {
  std::uniform_int_distribution<int> row(0, n - 1);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Triplet> t;
  VecX diag = VecX::Zero(n);
  auto link = [&](int a, int b) {
    if (a == b) return;
    const double v = u(g);
    t.emplace_back(a, b, v);
    t.emplace_back(b, a, v);
    diag[a] += std::abs(v);
    diag[b] += std::abs(v);
  };
  for (int a = 0; a < n; ++a)
    for (int e = 0; e < degree; ++e) link(a, row(g));
  for (int c = 0; c < cliques; ++c) {
    std::vector<int> members(clique);
    for (int& m : members) m = row(g);
    for (int a = 0; a < clique; ++a)
      for (int b = a + 1; b < clique; ++b) link(members[a], members[b]);
  }
  for (int a = 0; a < n; ++a) t.emplace_back(a, a, diag[a] + 0.1 + std::abs(u(g)));
  SpMat A(n, n);
  A.setFromTriplets(t.begin(), t.end());
  A.makeCompressed();
  return A;
}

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

/// Validates a plan report against docs/report.schema.json with scripts/validate_report.py under
/// Debian's /usr/bin/python3 (python3-jsonschema, installed by scripts/setup.sh): "" when valid,
/// else what the validator printed (with its exit code).
inline std::string report_schema_violations(const std::filesystem::path& report) {
  const std::string cmd = std::string("/usr/bin/python3 ") + HYPLAN_SOURCE_DIR + "/scripts/validate_report.py '" +
                          report.string() + "' 2>&1";
  std::string out;
  const int rc = run(cmd, out);
  return rc == 0 ? std::string() : "exit " + std::to_string(rc) + ": " + out;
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
