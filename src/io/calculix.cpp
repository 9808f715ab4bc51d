#include "hyplan/io/calculix.hpp"

#include <charconv>
#include <fstream>
#include <map>
#include <sstream>

#include "hyplan/core/check.hpp"

namespace hyplan {

namespace {
std::string num(double v) {
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  return std::string(buf, r.ptr);
}
}  // namespace

void write_calculix_deck(const std::string& path, const StaticProblem& p, int increments) {
  validate_static_problem(p);
  HYPLAN_THROW_UNLESS(increments >= 1, "CalculiX deck: increments must be >= 1");
  std::ofstream o(path);
  HYPLAN_THROW_UNLESS(o.good(), path << ": cannot write the CalculiX deck");
  o << "*HEADING\nhyplan generated deck\n*NODE, NSET=NALL\n";
  for (int i = 0; i < p.mesh.num_nodes(); ++i)
    o << i + 1 << ", " << num(p.mesh.nodes(i, 0)) << ", " << num(p.mesh.nodes(i, 1)) << ", "
      << num(p.mesh.nodes(i, 2)) << "\n";
  o << "*ELEMENT, TYPE=C3D8, ELSET=EALL\n";
  for (int e = 0; e < p.mesh.num_hexes(); ++e) {
    o << e + 1;
    for (int a = 0; a < 8; ++a) o << ", " << p.mesh.hexes(e, a) + 1;
    o << "\n";
  }
  o << "*MATERIAL, NAME=MAT\n*ELASTIC\n" << num(p.material.young_modulus) << ", "
    << num(p.material.poisson_ratio) << "\n*SOLID SECTION, ELSET=EALL, MATERIAL=MAT\n";
  o << "*BOUNDARY\n";
  for (const DofValue& d : p.dirichlet)
    o << d.node + 1 << ", " << d.dof + 1 << ", " << d.dof + 1 << ", " << num(d.value) << "\n";
  if (p.nlgeom) {
    // fixed equal increments with tight convergence controls, as the shipped reference decks
    o << "*STEP, NLGEOM, INC=1000\n*STATIC, DIRECT\n" << num(1.0 / increments) << ", 1.0\n";
    o << "*CONTROLS, PARAMETERS=FIELD\n1.e-9, 1.e-9, 0.01, , 0.02, 1.e-5, 1.e-3, 1.e-8\n";
  } else {
    o << "*STEP\n*STATIC\n";
  }
  std::map<int, double> loads;
  for (const DofValue& l : p.loads) loads[3 * l.node + l.dof] += l.value;
  if (!loads.empty()) {
    o << "*CLOAD\n";
    for (const auto& [g, v] : loads) o << g / 3 + 1 << ", " << g % 3 + 1 << ", " << num(v) << "\n";
  }
  o << "*NODE PRINT, NSET=NALL\nU\n*END STEP\n";
  HYPLAN_THROW_UNLESS(o.good(), path << ": write failed");
}

MatX3 read_calculix_displacements(const std::string& dat_path, int num_nodes) {
  std::ifstream in(dat_path);
  HYPLAN_THROW_UNLESS(in.good(), dat_path << ": cannot open the CalculiX result file");
  MatX3 U = MatX3::Zero(num_nodes, 3);
  std::string line;
  bool found = false;
  while (std::getline(in, line)) {
    if (line.find("displacements (vx,vy,vz) for set NALL") == std::string::npos) continue;
    found = true;
    U.setZero();
    int read = 0;
    while (read < num_nodes && std::getline(in, line)) {
      std::istringstream ss(line);
      int id;
      double ux, uy, uz;
      if (!(ss >> id >> ux >> uy >> uz)) {
        if (read > 0) break;  // end of block
        continue;             // blank line after the header
      }
      HYPLAN_THROW_UNLESS(id >= 1 && id <= num_nodes, dat_path << ": node id " << id
                                                               << " out of range");
      U.row(id - 1) << ux, uy, uz;
      ++read;
    }
    HYPLAN_THROW_UNLESS(read == num_nodes, dat_path << ": expected " << num_nodes
                                                    << " displacement lines, read " << read);
  }
  HYPLAN_THROW_UNLESS(found, dat_path << ": no 'displacements ... for set NALL' block");
  return U;
}

}  // namespace hyplan
