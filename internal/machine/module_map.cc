#include "internal/machine/module_map.h"

#include <string>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "internal/common/check.h"

namespace vrc::machine {

absl::StatusOr<std::vector<ModuleMapEntry>> ParseModuleMap(absl::string_view spec, int num_joints) {
  std::vector<ModuleMapEntry> out;
  if (spec.empty()) {
    for (int j = 0; j < num_joints; ++j) out.push_back({j + 1, 0, 1});
    return out;
  }
  for (absl::string_view entry : absl::StrSplit(spec, ',')) {
    std::vector<absl::string_view> parts = absl::StrSplit(entry, ':');
    ModuleMapEntry m;
    if (parts.size() != 3 || !absl::SimpleAtoi(parts[0], &m.id) ||
        !absl::SimpleAtod(parts[1], &m.offset) || !absl::SimpleAtod(parts[2], &m.sign)) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "' is not ID:OFFSET:SIGN"));
    }
    if (m.id < 1 || m.id > 31) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "': id ", m.id, " outside 1..31"));
    }
    if (m.sign != 1 && m.sign != -1) {
      return absl::InvalidArgumentError(
          absl::StrCat("--modules entry '", entry, "': sign ", m.sign, " must be 1 or -1"));
    }
    for (const ModuleMapEntry& other : out) {
      if (other.id == m.id) {
        return absl::InvalidArgumentError(
            absl::StrCat("--modules: module id ", m.id, " is used twice"));
      }
    }
    out.push_back(m);
  }
  if (static_cast<int>(out.size()) != num_joints) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--modules has ", out.size(), " entries but the robot has ", num_joints, " joints"));
  }
  return out;
}

void ApplyModuleMap(absl::Span<const ModuleMapEntry> map, std::vector<JointConfig>* joints) {
  VRC_CHECK(map.size() == joints->size())
      << map.size() << " module map entries for " << joints->size() << " joints";
  for (size_t j = 0; j < map.size(); ++j) {
    JointConfig& joint = (*joints)[j];
    joint.module_index = static_cast<int>(j);
    joint.module_id = map[j].id;
    joint.offset = map[j].offset;
    joint.sign = map[j].sign;
  }
}

}  // namespace vrc::machine
