// Turns command-line flags into a robot (LoadRobot: every program that loads one) and a planning
// problem: robot, workspace, start, goal, constraint (LoadProblem: `hmi plan --local` and
// `vrcbench`, so both read a problem the same way).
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
#include "internal/scene/scenario.h"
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

// Where a program's robot comes from (its --scenario, --robot, --tip-link, --tcp and
// --package-path flags; each program registers those it has, with its own help).
struct RobotFlags {
  std::string scenario;  // a bundled name ("pick-place") or a scenario YAML path
  std::string urdf;      // URDF path (instead of a scenario)
  std::string tip_link;  // "": the scenario's, else the end of the chain
  std::string tcp;       // "x,y,z,rx,ry,rz" in the tip link (m, rad, URDF rpy); "": the scenario's
  std::vector<std::string> package_paths;
};

struct LoadedRobot {
  std::shared_ptr<const model::RobotModel> robot;
  std::string urdf;      // the URDF file it was loaded from (for services that load it too)
  std::string tip_link;  // the tip link it was loaded with ("" = detected)
  // The scenario it came from: flags.scenario's, or the bundled pick-place scenario when neither
  // a scenario nor a URDF was given; unset for a URDF.
  std::optional<scene::Scenario> scenario;
};

// The scenario file a --scenario value names: a bare name ("pick-place") is DataDir()'s
// scenarios/NAME.yaml, anything with a '/' or ".yaml" a path.
std::string ScenarioPath(const std::string& name_or_path);

// The one way every program loads its robot. A URDF is loaded with the flags' tip link and TCP;
// otherwise the scenario (flags.scenario, or the bundled pick-place scenario when empty) gives the
// URDF, the tip link and the TCP, which the flags override when set. With no flags at all, every
// program loads the same bundled robot, so that the services' model hashes agree.
// Errors: INVALID_ARGUMENT "give at most one of --scenario and --robot", a malformed --tcp
// (named); those of the scenario and URDF loaders (naming the file and element).
absl::StatusOr<LoadedRobot> LoadRobot(const RobotFlags& flags);

// Errors as the loaders report them (naming the file and element), plus INVALID_ARGUMENT for
// conflicting or missing flags ("--robot needs --start-joints"), a wrong joint count, and
// malformed number lists.
absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags);

}  // namespace vrc::cli
