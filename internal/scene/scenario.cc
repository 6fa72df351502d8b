#include "internal/scene/scenario.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "internal/common/file.h"
#include "internal/common/status_macros.h"
#include "internal/geometry/geometry.h"
#include "internal/scene/yaml_errors.h"
#include "internal/scene/yaml_fields.h"

namespace vrc::scene {
namespace {

using internal::LineOf;
using yaml::CheckKeys;
using yaml::FieldError;
using yaml::ReadNumber;
using yaml::ReadNumbers;
using yaml::ReadString;
using yaml::ReadVector3;
using yaml::Resolve;

absl::StatusOr<Eigen::VectorXd> ReadJoints(absl::string_view field, const YAML::Node& root) {
  const YAML::Node node = root[std::string(field)];
  if (!node) return FieldError(field, root, "missing");
  VRC_ASSIGN_OR_RETURN(const std::vector<double> values, ReadNumbers(field, node));
  if (values.empty()) return FieldError(field, node, "must not be empty");
  return Eigen::Map<const Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

absl::StatusOr<Scenario> ParseScenario(const YAML::Node& root, const std::filesystem::path& base) {
  if (!root.IsMap()) return absl::InvalidArgumentError("expected a map of scenario fields");
  VRC_RETURN_IF_ERROR(CheckKeys("", root,
                                {"name", "robot", "scene", "tip_link", "tcp", "start_joints",
                                 "goal_joints", "horizontal_constraint"}));
  Scenario scenario;
  if (!root["name"]) return FieldError("name", root, "missing");
  VRC_ASSIGN_OR_RETURN(scenario.name, ReadString("name", root["name"]));

  if (!root["robot"]) return FieldError("robot", root, "missing");
  VRC_ASSIGN_OR_RETURN(const std::string robot, ReadString("robot", root["robot"]));
  scenario.robot_urdf = Resolve(base, robot);
  std::error_code ec;
  if (!std::filesystem::is_regular_file(scenario.robot_urdf, ec)) {
    return absl::NotFoundError(absl::StrCat("field 'robot'", LineOf(root["robot"]),
                                            ": robot file '", scenario.robot_urdf, "' not found"));
  }

  if (const YAML::Node node = root["scene"]) {
    VRC_ASSIGN_OR_RETURN(const std::string scene, ReadString("scene", node));
    scenario.scene_file = Resolve(base, scene);
  }

  if (const YAML::Node node = root["tip_link"]) {
    VRC_ASSIGN_OR_RETURN(scenario.tip_link, ReadString("tip_link", node));
  }

  if (const YAML::Node tcp = root["tcp"]) {
    VRC_ASSIGN_OR_RETURN(scenario.X_TipE, yaml::ReadXyzRpyPose("tcp", tcp));
  }

  VRC_ASSIGN_OR_RETURN(scenario.q_start, ReadJoints("start_joints", root));
  VRC_ASSIGN_OR_RETURN(scenario.q_goal, ReadJoints("goal_joints", root));
  if (scenario.q_start.size() != scenario.q_goal.size()) {
    return FieldError("goal_joints", root["goal_joints"],
                      absl::StrCat("has ", scenario.q_goal.size(), " entries but start_joints has ",
                                   scenario.q_start.size()));
  }

  if (const YAML::Node node = root["horizontal_constraint"]) {
    if (!node.IsMap()) {
      return FieldError("horizontal_constraint", node, "expected {tool_axis: [..], tolerance_deg}");
    }
    VRC_RETURN_IF_ERROR(
        CheckKeys("horizontal_constraint.", node, {"enabled", "tool_axis", "tolerance_deg"}));
    Scenario::Horizontal& horizontal = scenario.horizontal;
    horizontal.enabled = true;
    if (const YAML::Node enabled = node["enabled"]) {
      if (!enabled.IsScalar() || !YAML::convert<bool>::decode(enabled, horizontal.enabled)) {
        return FieldError("horizontal_constraint.enabled", enabled, "expected true or false");
      }
    }
    const YAML::Node axis = node["tool_axis"];
    if (!axis) return FieldError("horizontal_constraint.tool_axis", node, "missing");
    VRC_ASSIGN_OR_RETURN(const Eigen::Vector3d axis_E,
                         ReadVector3("horizontal_constraint.tool_axis", axis));
    if (axis_E.norm() < 1e-9) {
      return FieldError("horizontal_constraint.tool_axis", axis, "must not be the zero vector");
    }
    horizontal.tool_axis_E = axis_E.normalized();
    const YAML::Node tolerance = node["tolerance_deg"];
    if (!tolerance) return FieldError("horizontal_constraint.tolerance_deg", node, "missing");
    VRC_ASSIGN_OR_RETURN(const double degrees,
                         ReadNumber("horizontal_constraint.tolerance_deg", tolerance));
    if (degrees <= 0 || degrees > 180) {
      return FieldError("horizontal_constraint.tolerance_deg", tolerance,
                        absl::StrCat("must be in (0, 180], got ", degrees));
    }
    horizontal.tolerance_rad = degrees * M_PI / 180.0;
  }
  return scenario;
}

}  // namespace

absl::StatusOr<Scenario> LoadScenarioFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path, "scenario"));
  std::error_code ec;
  const std::filesystem::path base =
      std::filesystem::absolute(std::filesystem::path(path), ec).parent_path();
  absl::StatusOr<Scenario> scenario;
  try {
    scenario = ParseScenario(YAML::Load(text), base);
  } catch (const YAML::Exception& e) {
    scenario = internal::MalformedYaml(e);
  }
  if (!scenario.ok()) {
    return absl::Status(scenario.status().code(),
                        absl::StrCat("scenario file '", path, "': ", scenario.status().message()));
  }
  if (!scenario->scene_file.empty()) {
    // LoadSceneFile names the scene file in its messages.
    VRC_ASSIGN_OR_RETURN(scenario->scene, LoadSceneFile(scenario->scene_file));
  }
  return scenario;
}

double HorizontalDeviation(const Scenario::Horizontal& horizontal, const Eigen::Matrix3d& R_WE) {
  const Eigen::Vector3d axis_W = (R_WE * horizontal.tool_axis_E).normalized();
  return std::acos(std::clamp(axis_W.z(), -1.0, 1.0));
}

bool SatisfiesHorizontal(const Scenario::Horizontal& horizontal, const Eigen::Matrix3d& R_WE) {
  return !horizontal.enabled || HorizontalDeviation(horizontal, R_WE) <= horizontal.tolerance_rad;
}

}  // namespace vrc::scene
