// hyplan verify fk: forward kinematics (and optionally the geometric Jacobian) of a URDF chain,
// printed as JSON, for comparison with KDL or other tools. See docs/cli-verify-fk.md.
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <memory>
#include <string>

#include "cli_json.hpp"
#include "commands.hpp"
#include "hyplan/core/check.hpp"
#include "hyplan/core/se3.hpp"
#include "hyplan/kinematics/serial_chain.hpp"

namespace hyplan::cli {

namespace {

struct VerifyFkArgs {
  std::string urdf;
  std::string base;
  std::string tip;
  std::string joints;
  bool jacobian = false;
};

/// "a,b,c" -> values; every entry must be a whole finite number.
VecX parse_joint_list(const std::string& text) {
  std::vector<double> values;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(item.c_str(), &end);
    HYPLAN_THROW_UNLESS(
        !item.empty() && end != item.c_str() && *end == '\0' && errno == 0 && std::isfinite(v),
        "--joints: expected comma-separated finite numbers, got '" << item << "' in '" << text
                                                                   << "'");
    values.push_back(v);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return Eigen::Map<const VecX>(values.data(), static_cast<Eigen::Index>(values.size()));
}

void run_verify_fk(const VerifyFkArgs& a) {
  using namespace hyplan::kinematics;
  const SerialChain chain = load_serial_chain(a.urdf, a.base, a.tip);
  const VecX q = a.joints.empty() ? VecX::Zero(chain.num_joints()) : parse_joint_list(a.joints);
  HYPLAN_THROW_UNLESS(q.size() == chain.num_joints(),
                      "--joints: the chain '" << a.base << "' -> '" << a.tip << "' has "
                                              << chain.num_joints() << " moving joints, got "
                                              << q.size() << " values");
  ChainData data(chain);
  forward_kinematics(chain, q, data);
  const Quat qt = quat_canonical(Quat(data.X_BT.linear()));

  nlohmann::json out;
  out["urdf"] = a.urdf;
  out["base_link"] = a.base;
  out["tip_link"] = a.tip;
  out["joint_names"] = chain.joint_names();
  out["q"] = vector_list(q);
  out["position"] = vector_list(data.X_BT.translation());
  out["rotation"] = matrix_rows(data.X_BT.linear());
  out["quaternion"] = {qt.w(), qt.x(), qt.y(), qt.z()};
  if (a.jacobian) {
    MatX J;
    tip_jacobian(chain, data, J);
    out["jacobian"] = matrix_rows(J);
  }
  print_json(out);
  exit_code = kExitOk;
}

}  // namespace

void add_verify_fk(CLI::App& verify) {
  auto args = std::make_shared<VerifyFkArgs>();
  CLI::App* cmd = verify.add_subcommand(
      "fk",
      "Forward kinematics of the chain BASE -> TIP of a URDF: pose of the tip link in the base "
      "link frame (position [m], rotation rows, quaternion [w,x,y,z] with w >= 0) and, with "
      "--jacobian, the 6xn geometric Jacobian (rows vx,vy,vz,wx,wy,wz in the base frame, "
      "reference point the tip origin: KDL's convention)");
  cmd->add_option("urdf", args->urdf, "URDF file")->required();
  cmd->add_option("--base", args->base, "base link name")->required();
  cmd->add_option("--tip", args->tip, "tip link name")->required();
  cmd->add_option("--joints", args->joints,
                  "joint values in chain order, comma-separated [rad; m for prismatic joints]; "
                  "default all zero. Write --joints=-0.5,1 when the first value is negative");
  cmd->add_flag("--jacobian", args->jacobian, "also print the 6xn geometric Jacobian");
  cmd->callback([args] { run_verify_fk(*args); });
}

}  // namespace hyplan::cli
