// The machine box's configuration as the daemon builds it from its command line: the --modules
// map (machine::ParseModuleMap) applied to the bundled robot's joints (JointsFromModel), the
// cycle flags (ValidateCycleFlags), the scalar settings, ValidateMachineConfig, the check against
// the drives (CheckConfigMatchesDrives), the limits the modules report (EffectiveLimits) and
// --initial-joints (CheckJointPositions). Input: the --modules text up to the first newline, then
// the numbers, taken by FuzzedDataProvider.
#include <fuzzer/FuzzedDataProvider.h>

#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <vector>

#include "internal/machine/machine_config.h"
#include "internal/machine/module_map.h"
#include "internal/testing/test_robots.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

double TakeDouble(FuzzedDataProvider& in) {
  // Mostly small values near the ranges that matter, sometimes any double (NaN, inf, huge).
  if (in.ConsumeBool()) return in.ConsumeFloatingPoint<double>();
  return in.ConsumeFloatingPointInRange<double>(-10, 10);
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const vrc::model::RobotModel* robot =
      vrc::testing::PickPlaceRobot(vrc::testing::PickPlaceScenario()).release();
  const std::string text = vrc::fuzz::AsText(data, size);
  const size_t newline = text.find('\n');
  const std::string spec = text.substr(0, newline);
  const std::string rest = newline == std::string::npos ? "" : text.substr(newline + 1);
  FuzzedDataProvider in(reinterpret_cast<const uint8_t*>(rest.data()), rest.size());

  vrc::machine::MachineConfig config;
  config.joints = vrc::machine::JointsFromModel(*robot);
  absl::StatusOr<std::vector<vrc::machine::ModuleMapEntry>> map =
      vrc::machine::ParseModuleMap(spec, static_cast<int>(config.joints.size()));
  if (!map.ok()) return 0;
  vrc::machine::ApplyModuleMap(*map, &config.joints);

  const int cycle_ms = in.ConsumeIntegral<int>();
  const int stall_cycles = in.ConsumeIntegral<int>();
  const int rt_priority = in.ConsumeIntegral<int>();
  if (vrc::machine::ValidateCycleFlags(cycle_ms, stall_cycles, rt_priority).ok()) {
    config.cycle_period = absl::Milliseconds(cycle_ms);
    config.stall_cycles = stall_cycles;
    config.realtime_priority = rt_priority;
  }
  if (in.ConsumeBool()) {
    config.start_tolerance = TakeDouble(in);
    config.safety_tolerance = TakeDouble(in);
    config.max_following_error = TakeDouble(in);
    config.state_timeout_fraction = TakeDouble(in);
    config.silent_cycles = in.ConsumeIntegral<int>();
    config.bus_error_cycles = in.ConsumeIntegral<int>();
    config.max_stream_queue = in.ConsumeIntegral<int>();
    config.lease_timeout = absl::Milliseconds(in.ConsumeIntegral<int32_t>());
  }
  if (!vrc::machine::ValidateMachineConfig(config).ok()) return 0;

  std::vector<int> ids;
  for (const vrc::machine::ModuleMapEntry& entry : *map) ids.push_back(entry.id);
  if (!vrc::machine::CheckConfigMatchesDrives(config, static_cast<int>(ids.size()), ids).ok()) {
    std::abort();  // the map the daemon applied must match the drives it names
  }
  std::vector<vrc::drives::ModuleLimits> module_limits(ids.size());
  for (vrc::drives::ModuleLimits& limits : module_limits) {
    limits = {TakeDouble(in), TakeDouble(in), TakeDouble(in), TakeDouble(in)};
  }
  (void)vrc::machine::EffectiveLimits(config, module_limits);
  std::vector<double> q;
  while (in.remaining_bytes() > 0 && q.size() < config.joints.size() + 1) {
    q.push_back(TakeDouble(in));
  }
  (void)vrc::machine::CheckJointPositions(q, config.joints, "--initial-joints");
  for (const vrc::machine::JointConfig& joint : config.joints) {
    (void)vrc::machine::JointFromModule(joint, vrc::machine::ModuleFromJoint(joint, 0.5));
  }
  return 0;
}
