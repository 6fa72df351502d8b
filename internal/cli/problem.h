// Turns command-line flags into a planning problem: robot, workspace, start, goal, constraint.
// Shared by `hmi plan --local` and `vrcbench`, so both read a problem the same way.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/cli/flags.h"
#include "internal/model/robot_model.h"
#include "internal/planning/constraint.h"
#include "internal/scene/scene.h"

namespace vrc::cli {

struct ProblemFlags {
  std::string scenario;      // a bundled name ("pick-place") or a scenario YAML path
  std::string robot;         // URDF path (instead of a scenario)
  std::string scene;         // scene YAML path (optional with --robot)
  std::string start_joints;  // "q1,q2,..." (rad / m); overrides the scenario's start
  std::string goal_joints;
  std::string goal_pose;  // "x,y,z,rx,ry,rz" (m, rad; URDF roll-pitch-yaw) of E in the world
  std::string via_pose;   // CIRC: "x,y,z[,rx,ry,rz]"; the position is the arc's via point
  std::string constraint = "none";      // none | horizontal
  double constraint_tolerance_deg = 0;  // 0: the scenario's, else 10
  std::string tip_link;
  std::string
      tool_axis;  // "x,y,z" in E for the horizontal constraint; default the scenario's or 0,0,1
  std::vector<std::string> package_paths;
  bool no_attached = false;  // drop the scenario's carried objects

  // Registers --scenario, --robot, --scene, --start-joints, --goal-joints, --goal-pose,
  // --via-pose, --constraint, --constraint-tolerance-deg, --tip-link, --tool-axis,
  // --package-path.
  void Register(FlagSet* flags);
};

struct Problem {
  std::string name;  // scenario name, or the URDF's file name
  std::shared_ptr<const model::RobotModel> robot;
  std::string robot_urdf;  // the URDF file it was loaded from (for services that load it too)
  std::string tip_link;    // the tip link it was loaded with ("" = detected)
  scene::Scene scene;
  Eigen::VectorXd q_start;
  std::optional<Eigen::VectorXd> q_goal;
  std::optional<Eigen::Isometry3d> X_WE_goal;
  std::optional<Eigen::Vector3d> p_W_via;
  std::optional<planning::HorizontalConstraint> constraint;
};

// The directory of bundled data (robots/, scenes/, scenarios/): $VRC_DATA_DIR when set, else
// ../share/vrc beside the running executable.
std::string DataDir();
// The directory of the running executable (where the other vrc binaries are).
std::string ExecutableDir();

// The bundled robot as the services load it: *urdf is the URDF of the bundled pick-place
// scenario's robot, and load->tip_link (when empty) its tip link, so that a service's model hash
// equals that of `hmi`/`planner --scenario pick-place` (the TCP is not part of the collision model
// hash: it moves no link). Errors: those of loading the scenario file.
absl::Status BundledRobot(std::string* urdf, model::LoadOptions* load);

// Errors as the loaders report them (naming the file and element), plus INVALID_ARGUMENT for
// conflicting or missing flags ("--robot needs --start-joints"), a wrong joint count, and
// malformed number lists.
absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags);

}  // namespace vrc::cli
