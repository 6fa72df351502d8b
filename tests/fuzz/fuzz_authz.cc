// The authorization policy YAML (rpc::AuthzPolicy::Parse). A policy that parses is asked about a
// few identities and methods, among them ones taken from the input's last line (identity, a
// space, method), as the servers ask it for every call.
#include <cstddef>
#include <cstdint>

#include "internal/rpc/authz.h"
#include "tests/fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = vrc::fuzz::AsText(data, size);
  absl::StatusOr<vrc::rpc::AuthzPolicy> policy = vrc::rpc::AuthzPolicy::Parse(text, "fuzz");
  if (!policy.ok()) return 0;
  (void)policy->Allows("spiffe://vrc/planner", "/vrc.v1.MachineBoxService/ExecuteTrajectory");
  (void)policy->Allows("", "/vrc.v1.CollisionService/CheckBatch");
  (void)policy->Allows("spiffe://vrc/viewer", "");
  const size_t line = text.rfind('\n');
  const std::string last = line == std::string::npos ? text : text.substr(line + 1);
  const size_t space = last.find(' ');
  if (space != std::string::npos) {
    (void)policy->Allows(last.substr(0, space), last.substr(space + 1));
  }
  return 0;
}
