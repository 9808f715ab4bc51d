#pragma once
// Random URDF chains for finite-difference tests (shared by tests/kinematics and tests/mapping).

#include <random>
#include <sstream>
#include <string>
#include <vector>

namespace hyplan::test {

/// A URDF with links l0..lN in a line, joints of the given types ("revolute", "continuous",
/// "prismatic", "fixed") with random origins (xyz in ±0.3 m, rpy in ±pi) and random unit axes,
/// plus an off-path branch on l1 so the chain is not the whole tree. Link li has a random inertia.
inline std::string random_chain_urdf(const std::vector<std::string>& types, unsigned seed) {
  std::mt19937 g(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> pos(0.1, 2.0);
  std::ostringstream os;
  os.precision(17);
  os << "<?xml version=\"1.0\"?>\n<robot name=\"random\">\n";
  for (std::size_t i = 0; i <= types.size(); ++i) {
    const double m = pos(g);
    os << "  <link name=\"l" << i << "\"><inertial><origin xyz=\"" << 0.1 * u(g) << " "
       << 0.1 * u(g) << " " << 0.1 * u(g) << "\" rpy=\"" << u(g) << " " << u(g) << " " << u(g)
       << "\"/><mass value=\"" << m << "\"/><inertia ixx=\"" << 0.02 * m << "\" ixy=\""
       << 0.001 * u(g) << "\" ixz=\"" << 0.001 * u(g) << "\" iyy=\"" << 0.03 * m << "\" iyz=\""
       << 0.001 * u(g) << "\" izz=\"" << 0.025 * m << "\"/></inertial></link>\n";
  }
  os << "  <link name=\"branch\"/>\n";
  for (std::size_t i = 0; i < types.size(); ++i) {
    os << "  <joint name=\"j" << i << "\" type=\"" << types[i] << "\"><parent link=\"l" << i
       << "\"/><child link=\"l" << i + 1 << "\"/><origin xyz=\"" << 0.3 * u(g) << " " << 0.3 * u(g)
       << " " << 0.3 * u(g) << "\" rpy=\"" << 3.1 * u(g) << " " << 1.5 * u(g) << " " << 3.1 * u(g)
       << "\"/>";
    if (types[i] != "fixed") os << "<axis xyz=\"" << u(g) << " " << u(g) << " " << u(g) << "\"/>";
    if (types[i] == "revolute" || types[i] == "prismatic")
      os << "<limit lower=\"-2\" upper=\"2\" effort=\"10\" velocity=\"1\"/>";
    os << "</joint>\n";
  }
  os << "  <joint name=\"jb\" type=\"revolute\"><parent link=\"l1\"/><child link=\"branch\"/>"
        "<axis xyz=\"0 0 1\"/><limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>"
        "</joint>\n";
  os << "</robot>\n";
  return os.str();
}

/// The 7-moving-joint mix used by the FD tests (prismatic, fixed and continuous joints inside).
inline std::vector<std::string> mixed_joint_types() {
  return {"revolute", "prismatic", "fixed",    "continuous", "revolute",
          "fixed",    "prismatic", "revolute", "continuous", "fixed"};
}

}  // namespace hyplan::test
