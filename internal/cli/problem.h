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
#include "internal/model/robot_package.h"
#include "internal/planning/constraint.h"
#include "internal/scene/scenario.h"
#include "internal/scene/scene.h"

namespace vrc::cli {

struct ProblemFlags {
  std::string scenario;  // a bundled name ("pick-place") or a scenario YAML path
  std::string robot;     // URDF path (instead of a scenario)
  std::string scene;     // scene YAML path (optional with --robot)
  // "q1,q2,..." (rad / m), or the name of a group_state of the SRDF's group ("ready"); overrides
  // the scenario's start
  std::string start_joints;
  std::string goal_joints;  // as start_joints
  std::string goal_pose;    // "x,y,z,rx,ry,rz" (m, rad; URDF roll-pitch-yaw) of E in the world
  std::string via_pose;     // CIRC: "x,y,z[,rx,ry,rz]"; the position is the arc's via point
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
  // A MoveIt problem (with --robot, instead of --scene, --start-joints and the goal flags): a
  // moveit_msgs/PlanningScene YAML and a moveit_msgs/MotionPlanRequest YAML (see LoadProblem).
  std::string moveit_scene;
  std::string moveit_request;

  // Registers --scenario, --robot, --scene, --start-joints, --goal-joints, --goal-pose,
  // --via-pose, --constraint, --constraint-tolerance-deg, --tip-link, --tool-axis,
  // --package-path, --no-attached, --moveit-scene, --moveit-request and (RegisterMoveItFlags)
  // --srdf, --group, --held-joints.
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
  // The TCP as a pose (X_TipE, for callers that read one from a file, e.g. the robot list); set
  // together with a non-empty `tcp` it is INVALID_ARGUMENT.
  std::optional<Eigen::Isometry3d> X_TipE;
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
// The package of the files `robot` (a problem's robot) was loaded from (model::ReadRobotPackage
// with its tip link, package paths, SRDF, group and held positions): what a collision pod started
// with no robot needs to check for it. Its model's collision hash is robot.robot's. Errors:
// ReadRobotPackage's.
absl::StatusOr<model::RobotPackage> ReadRobotPackage(const LoadedRobot& robot);
absl::StatusOr<model::RobotPackage> ReadRobotPackage(const Problem& problem);

// The flags that make collisiond (or any program registering them) load the same robot as
// `problem`: --robot, --tip-link, then --package-path, --srdf, --group and --held-joints when set.
std::vector<std::string> RobotArgs(const Problem& problem);

// Errors as the loaders report them (naming the file and element), plus INVALID_ARGUMENT for
// conflicting or missing flags ("--robot needs --start-joints"), a wrong joint count, and
// malformed number lists.
//
// A MoveIt problem (flags.moveit_scene and flags.moveit_request, both needed, with --robot; not
// with --scenario, --scene, --start-joints, --goal-joints or --goal-pose), as MoveIt would plan it:
//  - the group: the request's group_name; --group defaults to it when --srdf is given, and a
//    --group naming another group is refused (naming both). A request needs --srdf.
//  - the start: the scene's robot state overridden by the request's start state
//    (scene::StartJointValues). Its values for the planned joints are q_start; its values for the
//    other joints are where the robot is loaded holding them (RobotFlags::held_positions, so a
//    --held-joints value that differs is refused by LoadRobot) and become Problem::held_positions
//    (only those joints). Multi-DOF joints (MoveIt's virtual_joint) must be at the identity.
//  - the goal: goal_constraints[0] (MoveIt plans to any one of them; vrc to the first). Joint
//    constraints: the planned joints' values are q_goal, and every held joint they name must be
//    held within that constraint's tolerances (else refused, naming the joint). Without joint
//    constraints: exactly one position and one orientation constraint, both of the tip link
//    (another link is refused, naming it) in W, become X_WE_goal (the region's centre, less the
//    target point offset; the tolerances are not used: the pose is reached exactly). Both kinds
//    in one goal are refused.
//  - the workspace: the world objects become Problem::scene's objects, posed in W; an object whose
//    header.frame_id is neither empty, nor the robot's root link, nor "world" is refused (naming
//    the object and the frame). Attached objects (the scene's robot state, and the request's start
//    state: replacing the scene's, or added to them when its is_diff is set, as MoveIt does)
//    become Problem::scene's attached objects.
//  - the allowed-collision matrix: vrc's checkers use the robot's own (the SRDF's
//    disable_collisions pairs, see collision::ComputeAllowedCollisionMatrix), which every service
//    derives from the robot alone. A scene's non-empty allowed_collision_matrix, which MoveIt would
//    use instead, must therefore agree with it for every pair of robot links with collision
//    geometry (MotionBenchMaker's scenes list exactly the SRDF's pairs); a pair where they differ,
//    and any entry that allows a collision with a world or attached object, are refused (naming
//    the pair), rather than planned under a different matrix.
// Every error names the file and the key ("moveit request file 'r.yaml': group_name ...").
absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags);

}  // namespace vrc::cli
