// Readers of the fields of vrc's own YAML files (the scenario format, and files in its style such
// as the planner's robot list, cli/robot_list.h): every error is INVALID_ARGUMENT
// "field 'F' (line N): <problem>", F the field's dotted path ("tcp.xyz[2]"), so that a caller
// only prefixes the file (and the entry) it read.
//
// Thread-safe (pure functions of their arguments).
#pragma once

#include <yaml-cpp/yaml.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/scene/yaml_errors.h"

namespace vrc::scene::yaml {

// " (line N)" of a node, and INVALID_ARGUMENT for yaml-cpp's exceptions (yaml_errors.h).
using ::vrc::scene::internal::LineOf;
using ::vrc::scene::internal::MalformedYaml;

// INVALID_ARGUMENT "field 'F' (line N): <problem>" (no line when `node` has no position).
absl::Status FieldError(absl::string_view field, const YAML::Node& node, absl::string_view problem);

// A finite number (NaN and infinities refused).
absl::StatusOr<double> ReadNumber(absl::string_view field, const YAML::Node& node);
// A list of finite numbers ("F[i]" names a bad item).
absl::StatusOr<std::vector<double>> ReadNumbers(absl::string_view field, const YAML::Node& node);
// A list of exactly 3 finite numbers.
absl::StatusOr<Eigen::Vector3d> ReadVector3(absl::string_view field, const YAML::Node& node);
// A non-empty scalar.
absl::StatusOr<std::string> ReadString(absl::string_view field, const YAML::Node& node);
// A pose {xyz: [x, y, z], rpy: [r, p, y]} (m; rad, URDF roll-pitch-yaw), both keys optional
// (zero); other keys refused ("F.key": unknown field).
absl::StatusOr<Eigen::Isometry3d> ReadXyzRpyPose(absl::string_view field, const YAML::Node& node);

// OK, or "field '<where><key>': unknown field" for the first key of `map` not in `allowed`.
absl::Status CheckKeys(absl::string_view where, const YAML::Node& map,
                       const std::set<std::string>& allowed);

// `relative` against `base_dir` unless it is absolute, lexically normalised.
std::string Resolve(const std::filesystem::path& base_dir, const std::string& relative);

}  // namespace vrc::scene::yaml
