// Turns command-line flags into a robot (LoadRobot: every program that loads one) and a planning
// problem: robot, workspace, start, goal, constraint (LoadProblem: `hmi plan --local` and
// `vrcbench`, so both read a problem the same way).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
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
  // "q1,q2,..." (rad / m), or the name of a group_state of the SRDF's group ("ready"); overrides
  // the scenario's start
  std::string start_joints;
  std::string goal_joints;  // as start_joints
  std::string goal_pose;  // "x,y,z,rx,ry,rz" (m, rad; URDF roll-pitch-yaw) of E in the world
  std::string via_pose;   // CIRC: "x,y,z[,rx,ry,rz]"; the position is the arc's via point
  std::string constraint = "none";      // none | horizontal
  double constraint_tolerance_deg = 0;  // 0: the scenario's, else 10
  std::string tip_link;
  std::string
      tool_axis;  // "x,y,z" in E for the horizontal constraint; default the scenario's or 0,0,1
  std::vector<std::string> package_paths;
  bool no_attached = false;  // drop the scenario's carried objects
  std::string srdf;          // MoveIt SRDF (see RobotFlags)
  std::string group;         // its planning group
  std::string held_joints;   // "name=value,..." for joints off the planned chain

  // Registers --scenario, --robot, --scene, --start-joints, --goal-joints, --goal-pose,
  // --via-pose, --constraint, --constraint-tolerance-deg, --tip-link, --tool-axis,
  // --package-path, --no-attached and (RegisterMoveItFlags) --srdf, --group, --held-joints.
  void Register(FlagSet* flags);
};

// Registers --srdf, --group and --held-joints with one help text for every program.
void RegisterMoveItFlags(FlagSet* flags, std::string* srdf, std::string* group,
                         std::string* held_joints);
// "panda_finger_joint1=0.065,panda_finger_joint2=0.065" -> {name: value} (rad / m).
// INVALID_ARGUMENT naming `what` and the item for an item without '=', an empty name, a value that
// is not a finite number, or a joint given twice. "" -> {}.
absl::StatusOr<std::map<std::string, double>> ParseHeldJoints(absl::string_view text,
                                                              absl::string_view what);
// The inverse of ParseHeldJoints (exact: shortest round-trip digits), for child processes.
std::string FormatHeldJoints(const std::map<std::string, double>& held);

struct Problem {
  std::string name;  // scenario name, or the URDF's file name
  std::shared_ptr<const model::RobotModel> robot;
  std::string robot_urdf;  // the URDF file it was loaded from (for services that load it too)
  std::string tip_link;    // the tip link it was loaded with ("" = detected)
  // The rest of how it was loaded, for services that load it too (see RobotArgs).
  std::vector<std::string> package_paths;
  std::string robot_srdf;  // "" = none
  std::string group;       // the group it plans (resolved: the SRDF's only one when not named)
  std::map<std::string, double> held_positions;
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

// Where a program's robot comes from (its --scenario, --robot, --tip-link, --tcp,
// --package-path, --srdf, --group and --held-joints flags; each program registers those it has,
// the last three with RegisterMoveItFlags so that every program spells and explains them alike).
struct RobotFlags {
  std::string scenario;  // a bundled name ("pick-place") or a scenario YAML path
  std::string urdf;      // URDF path (instead of a scenario)
  std::string tip_link;  // "": the scenario's, the SRDF group's, else the end of the chain
  std::string tcp;       // "x,y,z,rx,ry,rz" in the tip link (m, rad, URDF rpy); "": the scenario's
  std::vector<std::string> package_paths;
  // MoveIt robots (see model::LoadOptions): the SRDF, its planning group ("" with an SRDF: its
  // only group), and where the joints off the planned chain are held: `held_joints` as
  // "name=value,..." (ParseHeldJoints) merged with `held_positions` (for callers that have a
  // map, e.g. a MoveIt request's start state; a joint in both with different values is
  // INVALID_ARGUMENT).
  std::string srdf;
  std::string group;
  std::string held_joints;
  std::map<std::string, double> held_positions;

  // Registers --srdf, --group and --held-joints into this (RegisterMoveItFlags).
  void RegisterMoveIt(FlagSet* flags);
};

struct LoadedRobot {
  std::shared_ptr<const model::RobotModel> robot;
  std::string urdf;      // the URDF file it was loaded from (for services that load it too)
  std::string tip_link;  // the tip link it was loaded with ("" = detected)
  std::vector<std::string> package_paths;
  std::string srdf;                              // "" = none
  std::string group;                             // robot->group()
  std::map<std::string, double> held_positions;  // as merged from the flags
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
// With --srdf the group gives the planned joints (and the tip link unless --tip-link names one).
// Errors: INVALID_ARGUMENT "give at most one of --scenario and --robot", a malformed --tcp or
// --held-joints (named), --group without --srdf; those of the scenario and URDF loaders (naming
// the file and element: model::RobotModel::LoadUrdfFile lists the SRDF's).
absl::StatusOr<LoadedRobot> LoadRobot(const RobotFlags& flags);

// The flags that make collisiond (or any program registering them) load the same robot as
// `problem`: --robot, --tip-link, then --package-path, --srdf, --group and --held-joints when set.
std::vector<std::string> RobotArgs(const Problem& problem);

// Errors as the loaders report them (naming the file and element), plus INVALID_ARGUMENT for
// conflicting or missing flags ("--robot needs --start-joints"), a wrong joint count, and
// malformed number lists.
absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags);

}  // namespace vrc::cli
