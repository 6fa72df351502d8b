// Task constraints a planner keeps on every node and every motion it accepts.
#pragma once

#include <Eigen/Geometry>
#include <cmath>

namespace vrc::planning {

// The paper's Con=1: the carried object stays level. Satisfied when the tool axis (a unit vector
// in the end-effector frame E) points within `tolerance_rad` of the world's +z axis; rotation
// about the vertical stays free.
struct HorizontalConstraint {
  Eigen::Vector3d tool_axis_E = Eigen::Vector3d::UnitZ();
  double tolerance_rad = 10.0 * M_PI / 180.0;

  // For a tool axis already in world coordinates (unit length).
  bool IsSatisfiedByAxis(const Eigen::Vector3d& axis_W) const {
    return axis_W.z() >= std::cos(tolerance_rad);
  }
  bool IsSatisfied(const Eigen::Isometry3d& X_WE) const {
    return IsSatisfiedByAxis(X_WE.linear() * tool_axis_E.normalized());
  }
  // Angle between the tool axis and +z (rad), for messages.
  double TiltRad(const Eigen::Isometry3d& X_WE) const {
    const double c = (X_WE.linear() * tool_axis_E.normalized()).z();
    return std::acos(std::clamp(c, -1.0, 1.0));
  }
};

}  // namespace vrc::planning
