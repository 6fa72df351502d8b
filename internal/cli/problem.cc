#include "internal/cli/problem.h"

#include <unistd.h>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string_view>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "internal/common/status_macros.h"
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
  if (!flags.tcp.empty()) {
    VRC_ASSIGN_OR_RETURN(load.X_TipE, ParsePose(flags.tcp, "--tcp"));
  }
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

absl::StatusOr<Problem> LoadProblem(const ProblemFlags& flags) {
  if (flags.scenario.empty() == flags.robot.empty()) {
    return absl::InvalidArgumentError("give exactly one of --scenario and --robot");
  }
  VRC_ASSIGN_OR_RETURN(LoadedRobot loaded, LoadRobot({.scenario = flags.scenario,
                                                      .urdf = flags.robot,
                                                      .tip_link = flags.tip_link,
                                                      .tcp = "",
                                                      .package_paths = flags.package_paths,
                                                      .srdf = flags.srdf,
                                                      .group = flags.group,
                                                      .held_joints = flags.held_joints,
                                                      .held_positions = {}}));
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
  if (flags.no_attached) problem.scene.attached.clear();
  problem.robot_urdf = loaded.urdf;
  problem.tip_link = loaded.tip_link;
  problem.package_paths = loaded.package_paths;
  problem.robot_srdf = loaded.srdf;
  problem.group = loaded.group;
  problem.held_positions = loaded.held_positions;
  problem.robot = loaded.robot;
  const model::RobotModel& robot = *problem.robot;
  const int dof = robot.num_positions();

  if (!flags.start_joints.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.q_start, ParseJoints(flags.start_joints, "--start-joints", robot));
  } else if (scenario.has_value()) {
    problem.q_start = scenario->q_start;
  } else {
    return absl::InvalidArgumentError("--robot needs --start-joints");
  }
  if (problem.q_start.size() != dof) {
    return absl::InvalidArgumentError(absl::StrCat("scenario start has ", problem.q_start.size(),
                                                   " joints, the robot has ", dof));
  }
  if (!flags.goal_joints.empty() && !flags.goal_pose.empty()) {
    return absl::InvalidArgumentError("give only one of --goal-joints and --goal-pose");
  }
  if (!flags.goal_joints.empty()) {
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
