#include "hyplan/scene/scene.hpp"

#include <cmath>

#include "hyplan/core/check.hpp"

namespace hyplan::scene {

SE3 patient_pose(double bed_height) {
  SE3 X = SE3::Identity();
  X.translation() = Vec3(0.0, 0.0, bed_height);
  return X;
}

void apply_joint_limit_overrides(const RobotSpec& robot, VecX& lower, VecX& upper) {
  HYPLAN_DEMAND(lower.size() == upper.size());
  for (const auto& [override_v, limits] :
       {std::pair<const VecX*, VecX*>{&robot.joint_lower, &lower}, {&robot.joint_upper, &upper}}) {
    if (override_v->size() == 0) continue;
    HYPLAN_DEMAND(override_v->size() == limits->size());
    for (Eigen::Index i = 0; i < limits->size(); ++i)
      if (!std::isnan((*override_v)(i))) (*limits)(i) = (*override_v)(i);
  }
}

int rectum_index(const PatientSpec& patient) {
  for (std::size_t i = 0; i < patient.organs.size(); ++i)
    if (patient.organs[i].role == "rectum") return static_cast<int>(i);
  return -1;
}

}  // namespace hyplan::scene
