#include "internal/scene/yaml_fields.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "internal/common/status_macros.h"
#include "internal/geometry/geometry.h"
#include "internal/scene/yaml_errors.h"

namespace vrc::scene::yaml {

absl::Status FieldError(absl::string_view field, const YAML::Node& node,
                        absl::string_view problem) {
  return absl::InvalidArgumentError(
      absl::StrCat("field '", field, "'", internal::LineOf(node), ": ", problem));
}

absl::StatusOr<double> ReadNumber(absl::string_view field, const YAML::Node& node) {
  if (!node.IsScalar()) return FieldError(field, node, "expected a number");
  double value = 0;
  if (!YAML::convert<double>::decode(node, value)) {
    return FieldError(field, node, absl::StrCat("'", node.Scalar(), "' is not a number"));
  }
  if (std::isnan(value)) return FieldError(field, node, "is NaN");
  if (!std::isfinite(value)) return FieldError(field, node, "is infinite");
  return value;
}

absl::StatusOr<std::vector<double>> ReadNumbers(absl::string_view field, const YAML::Node& node) {
  if (!node.IsSequence()) return FieldError(field, node, "expected a list of numbers");
  std::vector<double> values(node.size());
  for (size_t i = 0; i < node.size(); ++i) {
    VRC_ASSIGN_OR_RETURN(values[i], ReadNumber(absl::StrCat(field, "[", i, "]"), node[i]));
  }
  return values;
}

absl::StatusOr<Eigen::Vector3d> ReadVector3(absl::string_view field, const YAML::Node& node) {
  VRC_ASSIGN_OR_RETURN(const std::vector<double> v, ReadNumbers(field, node));
  if (v.size() != 3) return FieldError(field, node, "expected a list of 3 numbers");
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

absl::StatusOr<std::string> ReadString(absl::string_view field, const YAML::Node& node) {
  if (!node.IsScalar() || node.Scalar().empty()) {
    return FieldError(field, node, "expected a non-empty string");
  }
  return node.Scalar();
}

absl::StatusOr<Eigen::Isometry3d> ReadXyzRpyPose(absl::string_view field, const YAML::Node& node) {
  if (!node.IsMap()) return FieldError(field, node, "expected {xyz: [..], rpy: [..]}");
  VRC_RETURN_IF_ERROR(CheckKeys(absl::StrCat(field, "."), node, {"xyz", "rpy"}));
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  if (node["xyz"]) {
    VRC_ASSIGN_OR_RETURN(xyz, ReadVector3(absl::StrCat(field, ".xyz"), node["xyz"]));
  }
  if (node["rpy"]) {
    VRC_ASSIGN_OR_RETURN(rpy, ReadVector3(absl::StrCat(field, ".rpy"), node["rpy"]));
  }
  return geometry::PoseFromXyzRpy(xyz, rpy);
}

absl::Status CheckKeys(absl::string_view where, const YAML::Node& map,
                       const std::set<std::string>& allowed) {
  for (const auto& entry : map) {
    const std::string key = entry.first.as<std::string>();
    if (!allowed.contains(key)) {
      return FieldError(absl::StrCat(where, key), entry.first, "unknown field");
    }
  }
  return absl::OkStatus();
}

std::string Resolve(const std::filesystem::path& base_dir, const std::string& relative) {
  std::filesystem::path path(relative);
  if (path.is_relative()) path = base_dir / path;
  return path.lexically_normal().string();
}

}  // namespace vrc::scene::yaml
