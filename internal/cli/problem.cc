#include "internal/cli/problem.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <iterator>
#include <optional>
#include <set>
#include <string_view>
#include <tuple>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/common/check.h"
#include "internal/common/status_macros.h"
#include "internal/scene/moveit_scene.h"
#include "internal/scene/scenario.h"

namespace vrc::cli {
namespace {

// A group_state name rather than numbers: an identifier, for a robot with an SRDF.
bool IsStateName(const std::string& text, const model::RobotModel& robot) {
  if (!robot.has_srdf() || text.empty()) return false;
  if (!absl::ascii_isalpha(text[0]) && text[0] != '_') return false;
  return std::all_of(text.begin(), text.end(), [](char c) {
    return absl::ascii_isalnum(c) || c == '_' || c == '-' || c == '.';
  });
}

// Numbers "q1,q2,..." or, with an SRDF, the name of a group_state of the robot's group.
absl::StatusOr<Eigen::VectorXd> ParseJoints(const std::string& text, absl::string_view what,
                                            const model::RobotModel& robot) {
  if (IsStateName(text, robot)) {
    absl::StatusOr<Eigen::VectorXd> q = robot.NamedConfiguration(text);
    if (!q.ok()) return absl::InvalidArgumentError(absl::StrCat(what, ": ", q.status().message()));
    return *q;
  }
  const int dof = robot.num_positions();
  VRC_ASSIGN_OR_RETURN(std::vector<double> v, ParseNumberList(text, what));
  if (static_cast<int>(v.size()) != dof) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " has ", v.size(), " values, the robot has ", dof, " joints"));
  }
  return Eigen::Map<Eigen::VectorXd>(v.data(), dof);
}

absl::StatusOr<Eigen::Isometry3d> ParsePose(const std::string& text, absl::string_view what) {
  VRC_ASSIGN_OR_RETURN(std::vector<double> v, ParseNumberList(text, what));
  if (v.size() != 6) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " needs 6 values x,y,z,rx,ry,rz (m, rad), got ", v.size()));
  }
  return geometry::PoseFromXyzRpy({v[0], v[1], v[2]}, {v[3], v[4], v[5]});
}

// A MoveIt problem's files, read before the robot is loaded (their start state holds the joints
// off the group).
struct MoveItInput {
  scene::MoveItScene scene;
  scene::MoveItRequest request;
  scene::JointValues start;  // scene::StartJointValues
};

std::string SceneWhat(const scene::MoveItScene& s) {
  return absl::StrCat("moveit scene file '", s.source, "'");
}
std::string RequestWhat(const scene::MoveItRequest& r) {
  return absl::StrCat("moveit request file '", r.source, "'");
}

// Refuses a multi-DOF joint (MoveIt's virtual_joint) away from the identity: vrc's W is the
// robot's root.
absl::Status CheckMultiDofIdentity(const std::map<std::string, Eigen::Isometry3d>& poses,
                                   const std::string& what, absl::string_view key) {
  for (const auto& [name, X] : poses) {
    if (!X.isApprox(Eigen::Isometry3d::Identity(), 1e-12)) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": ", key, " joint '", name,
                       "' is not at the identity: vrc plans in the robot's root frame and cannot "
                       "move its base"));
    }
  }
  return absl::OkStatus();
}

// Reads both files and fills the robot flags they imply: the group (default --group, or refuse a
// mismatch) and the held positions (the start state).
absl::StatusOr<MoveItInput> ReadMoveItProblem(const ProblemFlags& flags, RobotFlags* robot) {
  if (flags.moveit_scene.empty() || flags.moveit_request.empty()) {
    return absl::InvalidArgumentError("--moveit-scene and --moveit-request go together");
  }
  if (flags.robot.empty()) {
    return absl::InvalidArgumentError(
        "--moveit-scene and --moveit-request need --robot (the URDF), not --scenario");
  }
  for (const auto& [name, value] :
       {std::pair<const char*, const std::string*>{"--scene", &flags.scene},
        {"--start-joints", &flags.start_joints},
        {"--goal-joints", &flags.goal_joints},
        {"--goal-pose", &flags.goal_pose}}) {
    if (!value->empty()) {
      return absl::InvalidArgumentError(
          absl::StrCat("give ", name,
                       " or --moveit-scene/--moveit-request, not both (the MoveIt files give "
                       "the workspace, the start and the goal)"));
    }
  }
  MoveItInput in;
  VRC_ASSIGN_OR_RETURN(in.scene, scene::LoadMoveItSceneFile(flags.moveit_scene));
  VRC_ASSIGN_OR_RETURN(in.request, scene::LoadMoveItRequestFile(flags.moveit_request));
  VRC_RETURN_IF_ERROR(CheckMultiDofIdentity(in.scene.multi_dof_joint_poses, SceneWhat(in.scene),
                                            "robot_state.multi_dof_joint_state"));
  VRC_RETURN_IF_ERROR(CheckMultiDofIdentity(in.request.start_multi_dof_joint_poses,
                                            RequestWhat(in.request),
                                            "start_state.multi_dof_joint_state"));
  const std::string& group = in.request.group_name;
  if (flags.srdf.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(RequestWhat(in.request), ": group_name '", group,
                     "' needs --srdf (the SRDF that defines the group)"));
  }
  if (robot->group.empty()) {
    robot->group = group;
  } else if (robot->group != group) {
    return absl::InvalidArgumentError(absl::StrCat(RequestWhat(in.request), ": group_name '", group,
                                                   "' is not the --group '", robot->group,
                                                   "' the robot is loaded with"));
  }
  in.start = scene::StartJointValues(in.scene, in.request);
  // The whole state: the model ignores the planned joints' entries and holds the others there.
  robot->held_positions = in.start;
  return in;
}

// Whether MoveIt's frame_id names vrc's planning frame W: empty, the robot's root link or "world".
bool IsPlanningFrame(const std::string& frame_id, const model::RobotModel& robot) {
  return frame_id.empty() || frame_id == robot.link(0).name || frame_id == "world";
}

// Where the model holds joint `name` (a movable joint off the chain), if it is one.
std::optional<double> HeldPosition(const model::RobotModel& robot, const std::string& name) {
  for (const model::Link& link : robot.links()) {
    if (link.joint_name == name && link.joint_type != model::JointType::kFixed &&
        link.q_index < 0) {
      return link.frozen_position;
    }
  }
  return std::nullopt;
}

// The scene's allowed-collision matrix against the robot's own (see LoadProblem).
absl::Status CheckAllowedCollisions(const scene::MoveItScene& moveit, const scene::Scene& scene,
                                    const model::RobotModel& robot) {
  const scene::MoveItAllowedCollisions& acm = moveit.allowed_collisions;
  if (acm.entry_names.empty() && acm.default_entries.empty()) return absl::OkStatus();
  const std::string what = absl::StrCat(SceneWhat(moveit), ": allowed_collision_matrix");
  std::set<std::string> objects;
  for (const scene::MoveItObject& o : moveit.objects) objects.insert(o.id);
  for (const scene::AttachedObject& a : scene.attached) objects.insert(a.name);
  for (const auto& [a, b] : acm.allowed) {
    for (const std::string* name : {&a, &b}) {
      if (objects.count(*name) > 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            what, " allows '", a, "' vs '", b, "': vrc checks every object against every link"));
      }
    }
  }
  for (const auto& [name, allowed] : acm.default_entries) {
    if (allowed && objects.count(name) > 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " default_entry_values allows every collision of object '", name,
                       "': vrc checks every object against every link"));
    }
  }
  const collision::AllowedCollisionMatrix ours = collision::ComputeAllowedCollisionMatrix(robot);
  for (int i = 0; i < robot.num_links(); ++i) {
    if (robot.link(i).collision.empty()) continue;
    for (int j = i + 1; j < robot.num_links(); ++j) {
      if (robot.link(j).collision.empty()) continue;
      const bool theirs = scene::IsCollisionAllowed(acm, robot.link(i).name, robot.link(j).name);
      if (theirs != ours.IsAllowed(i, j)) {
        return absl::InvalidArgumentError(absl::StrCat(
            what, ": ", theirs ? "allows" : "checks", " '", robot.link(i).name, "' vs '",
            robot.link(j).name, "', which the robot's matrix (",
            robot.has_srdf() ? "its SRDF's disable_collisions" : "computed from the robot", ") ",
            theirs ? "checks" : "allows",
            ": vrc plans with the robot's matrix on every service, so it refuses a scene that "
            "changes it"));
      }
    }
  }
  return absl::OkStatus();
}

// Start, goal, workspace and attached objects of a MoveIt problem into `problem`, whose robot is
// loaded (see LoadProblem).
absl::Status ApplyMoveItProblem(const MoveItInput& in, Problem* problem) {
  const model::RobotModel& robot = *problem->robot;
  const std::string request_what = RequestWhat(in.request);
  // ReadMoveItProblem gave the robot the request's group (or refused another --group).
  VRC_CHECK(robot.group() == in.request.group_name)
      << "robot loaded with group '" << robot.group() << "' for a request of group '"
      << in.request.group_name << "'";
  VRC_ASSIGN_OR_RETURN(const scene::SplitJoints start,
                       scene::SplitJointValues(robot, in.start,
                                               absl::StrCat(request_what,
                                                            " start_state (over the scene's "
                                                            "robot_state)")));
  problem->q_start = start.q;
  // Only the joints off the group: the planned ones' entries were ignored by the model.
  for (auto it = problem->held_positions.begin(); it != problem->held_positions.end();) {
    const bool planned = std::find(robot.joint_names().begin(), robot.joint_names().end(),
                                   it->first) != robot.joint_names().end();
    it = planned ? problem->held_positions.erase(it) : std::next(it);
  }

  const scene::MoveItGoal& goal = in.request.goals.front();
  const bool has_pose = !goal.position.empty() || !goal.orientation.empty();
  if (!goal.joint_positions.empty()) {
    if (has_pose) {
      return absl::InvalidArgumentError(absl::StrCat(
          request_what,
          ": goal_constraints[0] has joint and position/orientation constraints; vrc plans to "
          "one kind"));
    }
    VRC_ASSIGN_OR_RETURN(
        const scene::SplitJoints q_goal,
        scene::SplitJointValues(robot, goal.joint_positions,
                                absl::StrCat(request_what, " goal_constraints[0]")));
    for (const auto& [name, value] : q_goal.held) {
      const std::optional<double> held = HeldPosition(robot, name);
      const scene::MoveItJointTolerance& tol = goal.joint_tolerances.at(name);
      if (!held.has_value() || !(*held <= value + tol.above && *held >= value - tol.below)) {
        return absl::InvalidArgumentError(
            absl::StrCat(request_what, ": goal_constraints[0].joint_constraints: joint '", name,
                         "' = ", value, " (tolerance -", tol.below, "/+", tol.above,
                         "), but it is held at ", held.has_value() ? absl::StrCat(*held) : "?",
                         " (not in group '", robot.group(), "'; the start state holds it)"));
      }
    }
    problem->q_goal = q_goal.q;
  } else {
    if (goal.position.size() != 1 || goal.orientation.size() != 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(request_what,
                       ": goal_constraints[0] needs joint_constraints, or exactly one "
                       "position_constraints and one orientation_constraints entry (got ",
                       goal.position.size(), " and ", goal.orientation.size(), ")"));
    }
    const std::string& tip = robot.link(robot.tip_link()).name;
    const std::string& root = robot.link(0).name;
    const scene::MoveItPositionGoal& p = goal.position.front();
    const scene::MoveItOrientationGoal& o = goal.orientation.front();
    for (const auto& [key, link, frame] :
         {std::tuple<const char*, const std::string*, const std::string*>{
              "position_constraints[0]", &p.link_name, &p.frame_id},
          {"orientation_constraints[0]", &o.link_name, &o.frame_id}}) {
      if (*link != tip) {
        return absl::InvalidArgumentError(
            absl::StrCat(request_what, ": goal_constraints[0].", key, ".link_name '", *link,
                         "' is not the tip link '", tip, "' that vrc plans the pose of"));
      }
      if (!IsPlanningFrame(*frame, robot)) {
        return absl::InvalidArgumentError(
            absl::StrCat(request_what, ": goal_constraints[0].", key, ".header.frame_id '", *frame,
                         "' is neither the robot's root '", root, "' nor world"));
      }
    }
    // The tip's point p_LT must reach the target: the tip frame's origin is target - R p_LT.
    Eigen::Isometry3d X_WE = Eigen::Isometry3d::Identity();
    X_WE.linear() = o.R_FL.toRotationMatrix();
    X_WE.translation() = p.target_F() - X_WE.linear() * p.p_LT;
    problem->X_WE_goal = X_WE * robot.X_TipE();
  }

  scene::Scene workspace = in.scene.scene;
  const std::string& root = robot.link(0).name;
  size_t world_index = 0;
  for (const scene::MoveItObject& o : in.scene.objects) {
    if (o.attached) continue;
    if (!IsPlanningFrame(o.frame_id, robot)) {
      return absl::InvalidArgumentError(
          absl::StrCat(SceneWhat(in.scene), ": world.collision_objects[", world_index, "] '", o.id,
                       "': header.frame_id '", o.frame_id, "' is neither the robot's root '", root,
                       "' nor world (vrc takes world objects in the planning frame)"));
    }
    ++world_index;
  }
  if (!in.request.start_is_diff) workspace.attached.clear();
  workspace.attached.insert(workspace.attached.end(), in.request.start_attached.begin(),
                            in.request.start_attached.end());
  VRC_RETURN_IF_ERROR(CheckAllowedCollisions(in.scene, workspace, robot));
  problem->scene = std::move(workspace);
  return absl::OkStatus();
}

}  // namespace

void ProblemFlags::Register(FlagSet* flags) {
  flags->Add("scenario", &scenario, "bundled scenario name (pick-place) or scenario YAML file");
  flags->Add("robot", &robot, "URDF file of the robot (instead of --scenario)");
  flags->Add("scene", &scene, "workspace YAML file (with --robot; none: no obstacles)");
  flags->Add("start-joints", &start_joints, "start configuration q1,q2,... (rad, m)");
  flags->Add("goal-joints", &goal_joints, "goal configuration q1,q2,... (rad, m)");
  flags->Add("goal-pose", &goal_pose, "goal pose of the TCP x,y,z,rx,ry,rz (m, rad, URDF rpy)");
  flags->Add("via-pose", &via_pose, "CIRC via point x,y,z[,rx,ry,rz] (orientation ignored)");
  flags->Add("constraint", &constraint, "none | horizontal (the carried box stays level)");
  flags->Add("constraint-tolerance-deg", &constraint_tolerance_deg,
             "tolerance of the horizontal constraint (0: the scenario's, else 10)");
  flags->Add("tip-link", &tip_link, "end-effector link (default: end of the chain)");
  flags->Add("tool-axis", &tool_axis, "tool axis x,y,z in E that must point up (horizontal)");
  flags->Add("package-path", &package_paths, "directory searched for package:// URIs");
  flags->Add("no-attached", &no_attached, "ignore the scenario's carried objects");
  flags->Add("moveit-scene", &moveit_scene,
             "MoveIt PlanningScene YAML (with --robot and --moveit-request): the workspace, "
             "the robot state, attached objects");
  flags->Add("moveit-request", &moveit_request,
             "MoveIt MotionPlanRequest YAML: the group, the start state (which also holds the "
             "joints off the group) and goal_constraints[0]");
  RegisterMoveItFlags(flags, &srdf, &group, &held_joints);
}

void RegisterMoveItFlags(FlagSet* flags, std::string* srdf, std::string* group,
                         std::string* held_joints) {
  flags->Add("srdf", srdf,
             "MoveIt SRDF of the robot: its planning group picks the planned joints, its "
             "disable_collisions pairs are the allowed-collision matrix (alone, as in MoveIt), its "
             "group_states name configurations (--start-joints ready)");
  flags->Add("group", group, "SRDF planning group to plan (needs --srdf; default: its only group)");
  flags->Add("held-joints", held_joints,
             "name=value,... positions (rad, m) of joints off the planned chain, taken as given "
             "(default: 0 clamped to the joint's limits)");
}

void RobotFlags::RegisterMoveIt(FlagSet* flags) {
  RegisterMoveItFlags(flags, &srdf, &group, &held_joints);
}

absl::StatusOr<std::map<std::string, double>> ParseHeldJoints(absl::string_view text,
                                                              absl::string_view what) {
  std::map<std::string, double> held;
  if (text.empty()) return held;
  for (absl::string_view item : absl::StrSplit(text, ',')) {
    const absl::string_view trimmed = absl::StripAsciiWhitespace(item);
    const size_t eq = trimmed.find('=');
    if (eq == absl::string_view::npos || eq == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": '", trimmed, "' is not name=value (in '", text, "')"));
    }
    const std::string name(absl::StripAsciiWhitespace(trimmed.substr(0, eq)));
    VRC_ASSIGN_OR_RETURN(const std::vector<double> value,
                         ParseNumberList(trimmed.substr(eq + 1), absl::StrCat(what, " ", name)));
    if (value.size() != 1) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": joint '", name, "' needs one value, got ", value.size()));
    }
    if (!held.emplace(name, value[0]).second) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": joint '", name, "' given twice"));
    }
  }
  return held;
}

std::string FormatHeldJoints(const std::map<std::string, double>& held) {
  std::vector<std::string> items;
  for (const auto& [name, value] : held) {
    char buffer[64];
    const auto result = std::to_chars(buffer, buffer + sizeof(buffer), value);
    items.push_back(absl::StrCat(name, "=", absl::string_view(buffer, result.ptr - buffer)));
  }
  return absl::StrJoin(items, ",");
}

std::vector<std::string> RobotArgs(const Problem& problem) {
  std::vector<std::string> args = {"--robot", problem.robot_urdf, "--tip-link", problem.tip_link};
  for (const std::string& dir : problem.package_paths) {
    args.insert(args.end(), {"--package-path", dir});
  }
  if (!problem.robot_srdf.empty()) {
    args.insert(args.end(), {"--srdf", problem.robot_srdf, "--group", problem.group});
  }
  if (!problem.held_positions.empty()) {
    args.insert(args.end(), {"--held-joints", FormatHeldJoints(problem.held_positions)});
  }
  return args;
}

std::string ExecutableDir() {
  std::error_code ec;
  const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
  if (ec) return ".";
  return exe.parent_path().string();
}

std::string DataDir() {
  if (const char* env = std::getenv("VRC_DATA_DIR"); env != nullptr && *env != '\0') return env;
  return (std::filesystem::path(ExecutableDir()).parent_path() / "share" / "vrc").string();
}

std::string ScenarioPath(const std::string& name_or_path) {
  if (name_or_path.find('/') == std::string::npos &&
      name_or_path.find(".yaml") == std::string::npos) {
    return absl::StrCat(DataDir(), "/scenarios/", name_or_path, ".yaml");
  }
  return name_or_path;
}

absl::StatusOr<LoadedRobot> LoadRobot(const RobotFlags& flags) {
  if (!flags.scenario.empty() && !flags.urdf.empty()) {
    return absl::InvalidArgumentError("give at most one of --scenario and --robot");
  }
  LoadedRobot out;
  model::LoadOptions load;
  load.package_paths = flags.package_paths;
  out.urdf = flags.urdf;
  if (flags.urdf.empty()) {
    VRC_ASSIGN_OR_RETURN(out.scenario,
                         scene::LoadScenarioFile(
                             ScenarioPath(flags.scenario.empty() ? "pick-place" : flags.scenario)));
    out.urdf = out.scenario->robot_urdf;
    load.tip_link = out.scenario->tip_link;
    load.X_TipE = out.scenario->X_TipE;
  }
  if (!flags.tip_link.empty()) load.tip_link = flags.tip_link;
  if (!flags.tcp.empty() && flags.X_TipE.has_value()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--tcp ", flags.tcp, " and a TCP pose both given: give one"));
  }
  if (!flags.tcp.empty()) {
    VRC_ASSIGN_OR_RETURN(load.X_TipE, ParsePose(flags.tcp, "--tcp"));
  }
  if (flags.X_TipE.has_value()) load.X_TipE = *flags.X_TipE;
  if (!flags.group.empty() && flags.srdf.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("--group ", flags.group, " needs --srdf (the SRDF that defines it)"));
  }
  load.srdf_path = flags.srdf;
  load.group = flags.group;
  VRC_ASSIGN_OR_RETURN(load.held_positions, ParseHeldJoints(flags.held_joints, "--held-joints"));
  for (const auto& [name, value] : flags.held_positions) {
    const auto [it, inserted] = load.held_positions.emplace(name, value);
    if (!inserted && it->second != value) {
      return absl::InvalidArgumentError(absl::StrCat("--held-joints: joint '", name,
                                                     "' = ", it->second,
                                                     ", but the caller holds it at ", value));
    }
  }
  VRC_ASSIGN_OR_RETURN(model::RobotModel robot, model::RobotModel::LoadUrdfFile(out.urdf, load));
  out.tip_link = load.tip_link;
  out.package_paths = flags.package_paths;
  out.srdf = flags.srdf;
  out.group = robot.group();
  out.held_positions = load.held_positions;
  out.robot = std::make_shared<const model::RobotModel>(std::move(robot));
  return out;
}

namespace {
absl::StatusOr<model::RobotPackage> ReadPackage(const std::string& urdf,
                                                const std::vector<std::string>& package_paths,
                                                const std::string& tip_link,
                                                const std::string& srdf, const std::string& group,
                                                const std::map<std::string, double>& held) {
  model::LoadOptions load;
  load.package_paths = package_paths;
  load.tip_link = tip_link;
  load.srdf_path = srdf;
  if (!srdf.empty()) load.group = group;
  load.held_positions = held;
  return model::ReadRobotPackage(urdf, load);
}
}  // namespace

absl::StatusOr<model::RobotPackage> ReadRobotPackage(const LoadedRobot& robot) {
  return ReadPackage(robot.urdf, robot.package_paths, robot.tip_link, robot.srdf, robot.group,
                     robot.held_positions);
}

absl::StatusOr<model::RobotPackage> ReadRobotPackage(const Problem& problem) {
  return ReadPackage(problem.robot_urdf, problem.package_paths, problem.tip_link,
                     problem.robot_srdf, problem.group, problem.held_positions);
}

absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags) {
  if (flags.scenario.empty() == flags.robot.empty()) {
    return absl::InvalidArgumentError("give exactly one of --scenario and --robot");
  }
  RobotFlags robot_flags{.scenario = flags.scenario,
                         .urdf = flags.robot,
                         .tip_link = flags.tip_link,
                         .tcp = "",
                         .X_TipE = std::nullopt,
                         .package_paths = flags.package_paths,
                         .srdf = flags.srdf,
                         .group = flags.group,
                         .held_joints = flags.held_joints,
                         .held_positions = {}};
  // A MoveIt problem's files come first: their start state holds the joints off the group.
  std::optional<MoveItInput> moveit;
  if (!flags.moveit_scene.empty() || !flags.moveit_request.empty()) {
    VRC_ASSIGN_OR_RETURN(moveit, ReadMoveItProblem(flags, &robot_flags));
  }
  VRC_ASSIGN_OR_RETURN(LoadedRobot loaded, LoadRobot(robot_flags));
  Problem problem;
  const std::optional<scene::Scenario>& scenario = loaded.scenario;
  if (scenario.has_value()) {
    problem.name = scenario->name;
    problem.scene = scenario->scene;
  } else {
    problem.name = std::filesystem::path(loaded.urdf).stem().string();
  }
  if (!flags.scene.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.scene, scene::LoadSceneFile(flags.scene));
  }
  problem.robot_urdf = loaded.urdf;
  problem.tip_link = loaded.tip_link;
  problem.package_paths = loaded.package_paths;
  problem.robot_srdf = loaded.srdf;
  problem.group = loaded.group;
  problem.held_positions = loaded.held_positions;
  problem.robot = loaded.robot;
  const model::RobotModel& robot = *problem.robot;
  const int dof = robot.num_positions();

  if (moveit.has_value()) {
    // "box/request0001": MotionBenchMaker's family folder and the request.
    const std::filesystem::path request_path(flags.moveit_request);
    problem.name = (request_path.parent_path().filename() / request_path.stem()).string();
    VRC_RETURN_IF_ERROR(ApplyMoveItProblem(*moveit, &problem));
  } else if (!flags.start_joints.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.q_start, ParseJoints(flags.start_joints, "--start-joints", robot));
  } else if (scenario.has_value()) {
    problem.q_start = scenario->q_start;
  } else {
    return absl::InvalidArgumentError("--robot needs --start-joints");
  }
  if (flags.no_attached) problem.scene.attached.clear();
  if (problem.q_start.size() != dof) {
    return absl::InvalidArgumentError(absl::StrCat("scenario start has ", problem.q_start.size(),
                                                   " joints, the robot has ", dof));
  }
  if (!flags.goal_joints.empty() && !flags.goal_pose.empty()) {
    return absl::InvalidArgumentError("give only one of --goal-joints and --goal-pose");
  }
  if (moveit.has_value()) {
    // The goal is the request's (ApplyMoveItProblem).
  } else if (!flags.goal_joints.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.q_goal, ParseJoints(flags.goal_joints, "--goal-joints", robot));
  } else if (!flags.goal_pose.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.X_WE_goal, ParsePose(flags.goal_pose, "--goal-pose"));
  } else if (scenario.has_value()) {
    problem.q_goal = scenario->q_goal;
  } else {
    return absl::InvalidArgumentError("--robot needs --goal-joints or --goal-pose");
  }
  if (!flags.via_pose.empty()) {
    VRC_ASSIGN_OR_RETURN(std::vector<double> v, ParseNumberList(flags.via_pose, "--via-pose"));
    if (v.size() != 3 && v.size() != 6) {
      return absl::InvalidArgumentError(
          absl::StrCat("--via-pose needs x,y,z or x,y,z,rx,ry,rz, got ", v.size(), " values"));
    }
    problem.p_W_via = Eigen::Vector3d(v[0], v[1], v[2]);
  }

  if (flags.constraint == "horizontal") {
    planning::HorizontalConstraint c;
    if (scenario.has_value() && scenario->horizontal.enabled) {
      c.tool_axis_E = scenario->horizontal.tool_axis_E;
      c.tolerance_rad = scenario->horizontal.tolerance_rad;
    }
    if (flags.constraint_tolerance_deg > 0) {
      c.tolerance_rad = flags.constraint_tolerance_deg * M_PI / 180.0;
    }
    if (!flags.tool_axis.empty()) {
      VRC_ASSIGN_OR_RETURN(std::vector<double> a, ParseNumberList(flags.tool_axis, "--tool-axis"));
      if (a.size() != 3 || Eigen::Vector3d(a[0], a[1], a[2]).norm() < 1e-9) {
        return absl::InvalidArgumentError("--tool-axis needs a non-zero x,y,z");
      }
      c.tool_axis_E = Eigen::Vector3d(a[0], a[1], a[2]).normalized();
    }
    problem.constraint = c;
  } else if (flags.constraint != "none") {
    return absl::InvalidArgumentError(
        absl::StrCat("--constraint: unknown '", flags.constraint, "' (none or horizontal)"));
  }
  return problem;
}

}  // namespace vrc::cli
