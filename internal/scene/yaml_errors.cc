#include "internal/scene/yaml_errors.h"

#include "absl/strings/str_cat.h"

namespace vrc::scene::internal {

std::string LineOf(const YAML::Node& node) {
  const YAML::Mark mark = node.Mark();
  if (mark.line < 0) return "";
  return absl::StrCat(" (line ", mark.line + 1, ")");
}

absl::Status MalformedYaml(const YAML::Exception& e) {
  return absl::InvalidArgumentError(absl::StrCat("malformed YAML at line ", e.mark.line + 1,
                                                 ", column ", e.mark.column + 1, ": ", e.msg));
}

}  // namespace vrc::scene::internal
