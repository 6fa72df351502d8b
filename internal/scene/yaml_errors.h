// Error text shared by the scene and scenario parsers (private to vrc::scene).
#pragma once

#include <yaml-cpp/yaml.h>

#include <string>

#include "absl/status/status.h"

namespace vrc::scene::internal {

// " (line N)" for a node that has a position in the text, else "". yaml-cpp marks are 0-based;
// people count lines from 1.
std::string LineOf(const YAML::Node& node);

// INVALID_ARGUMENT "malformed YAML at line L, column C: <what yaml-cpp said>".
absl::Status MalformedYaml(const YAML::Exception& e);

}  // namespace vrc::scene::internal
