#include "internal/cli/problem.h"

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "internal/common/status_macros.h"
#include "internal/scene/scenario.h"

namespace vrc::cli {
namespace {

absl::StatusOr<Eigen::VectorXd> ParseJoints(const std::string& text, absl::string_view what,
                                            int dof) {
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
  VRC_ASSIGN_OR_RETURN(model::RobotModel robot, model::RobotModel::LoadUrdfFile(out.urdf, load));
  out.tip_link = load.tip_link;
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
                                                      .package_paths = flags.package_paths}));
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
  problem.robot = loaded.robot;
  const int dof = problem.robot->num_positions();

  if (!flags.start_joints.empty()) {
    VRC_ASSIGN_OR_RETURN(problem.q_start, ParseJoints(flags.start_joints, "--start-joints", dof));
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
    VRC_ASSIGN_OR_RETURN(problem.q_goal, ParseJoints(flags.goal_joints, "--goal-joints", dof));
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
