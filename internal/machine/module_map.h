// The module map: which bus module each robot joint drives and how (module position = sign *
// joint position + offset, machine_config.h), in the text form of the machine box's --modules
// flag: one ID:OFFSET:SIGN per joint, in joint order, comma separated, e.g.
// "1:0:1,2:0:-1,3:0.1:1"; ids 1..31, each used once; SIGN 1 or -1.
//
// Thread-safety: pure functions.
#pragma once

#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "internal/machine/machine_config.h"

namespace vrc::machine {

struct ModuleMapEntry {
  int id = 0;         // bus id, 1..31
  double offset = 0;  // module units (rad or m)
  double sign = 1;    // 1 or -1
};

// The map for `num_joints` joints; an empty `spec`: ids 1..num_joints, offset 0, sign 1.
// INVALID_ARGUMENT naming the entry (the texts name the flag): "--modules entry '2:x:1' is not
// ID:OFFSET:SIGN", "--modules entry '40:0:1': id 40 outside 1..31", "--modules entry '2:0:2':
// sign 2 must be 1 or -1", "--modules: module id 2 is used twice", "--modules has 5 entries but
// the robot has 6 joints".
absl::StatusOr<std::vector<ModuleMapEntry>> ParseModuleMap(absl::string_view spec, int num_joints);

// Wires joints[j] to module index j with entry j's id, offset and sign. VRC_CHECK that there is
// one entry per joint.
void ApplyModuleMap(absl::Span<const ModuleMapEntry> map, std::vector<JointConfig>* joints);

}  // namespace vrc::machine
