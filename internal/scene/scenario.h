// A planning scenario: which robot, in which workspace, from where to where, under which
// end-effector constraint. One file names everything a benchmark run or a demo needs.
//
// YAML format (paths are relative to the scenario file):
//   name: pick-place
//   robot: ../robots/powercube6/powercube6.urdf   # required
//   scene: ../scenes/pick-place.yaml              # optional; no scene: an empty workspace
//   tip_link: tool                                # optional; empty: the model's default tip
//   tcp: {xyz: [0, 0, 0.095], rpy: [3.14159, 0, 0]}  # optional; X_TipE, identity by default
//   start_joints: [1.5708, 0.6, 1.4, 0, 1.1416, 0]   # required, radians (A)
//   goal_joints: [-1.5708, 0.3, 1.7, 0, 1.1416, 0]   # required, same length (B)
//   horizontal_constraint:                        # optional; absent: no constraint (Con=0)
//     tool_axis: [0, 0, 1]                        # in E; must stay within tolerance of world +z
//     tolerance_deg: 10                           # in (0, 180]
//     enabled: true                               # optional; false keeps it written but off
//
// The horizontal constraint (the paper's Con=1, the carried box stays level): with R_WE the
// end-effector orientation, the angle between R_WE * tool_axis_E and the world +z axis must not
// exceed tolerance_rad.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>

#include "absl/status/statusor.h"
#include "internal/scene/scene.h"

namespace vrc::scene {

struct Scenario {
  std::string name;
  std::string robot_urdf;  // absolute path
  std::string scene_file;  // absolute path; empty when the scenario has no workspace
  scene::Scene scene;      // the loaded workspace (empty without scene_file)
  Eigen::VectorXd q_start;
  Eigen::VectorXd q_goal;
  struct Horizontal {
    bool enabled = false;
    Eigen::Vector3d tool_axis_E = Eigen::Vector3d::UnitZ();  // unit length
    double tolerance_rad = 0;
  } horizontal;
  std::string tip_link;                                      // empty: the model's default tip
  Eigen::Isometry3d X_TipE = Eigen::Isometry3d::Identity();  // the TCP in the tip frame
};

// Reads a scenario file and the scene it names. Errors: NOT_FOUND when the scenario, robot or
// scene file is missing (the robot file is only checked for existence, not loaded);
// INVALID_ARGUMENT, naming the file and field, for malformed YAML (with line), a missing required
// field, an unknown field, NaN or infinite numbers, start and goal of different or zero length, a
// zero tool axis or a tolerance outside (0, 180] degrees; scene errors as LoadSceneFile reports.
absl::StatusOr<Scenario> LoadScenarioFile(const std::string& path);

// Angle (radians, in [0, pi]) between the tool axis rotated into the world, R_WE * tool_axis_E,
// and the world +z axis.
double HorizontalDeviation(const Scenario::Horizontal& horizontal, const Eigen::Matrix3d& R_WE);

// True when the constraint is disabled or HorizontalDeviation <= tolerance_rad.
bool SatisfiesHorizontal(const Scenario::Horizontal& horizontal, const Eigen::Matrix3d& R_WE);

}  // namespace vrc::scene
