#include "internal/machine/machine_config.h"

#include <algorithm>
#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"
#include "internal/interpolation/trajectory.h"

namespace vrc::machine {
namespace {

std::string Field(size_t i, absl::string_view field) {
  return absl::StrCat("joints[", i, "].", field);
}

absl::Status OutOfRange(absl::string_view field, double value, absl::string_view range) {
  return absl::InvalidArgumentError(absl::StrCat(field, " = ", value, " must be ", range));
}

}  // namespace

absl::Status ValidateMachineConfig(const MachineConfig& config) {
  if (config.joints.empty()) return absl::InvalidArgumentError("joints: no joint configured");
  std::set<std::string> names;
  std::set<int> indices;
  std::vector<model::JointLimits> limits;
  std::vector<std::string> joint_names;
  for (size_t i = 0; i < config.joints.size(); ++i) {
    const JointConfig& j = config.joints[i];
    if (j.name.empty())
      return absl::InvalidArgumentError(absl::StrCat(Field(i, "name"), " is empty"));
    if (!names.insert(j.name).second) {
      return absl::InvalidArgumentError(
          absl::StrCat(Field(i, "name"), " = '", j.name, "' is used by another joint"));
    }
    if (j.module_index < 0) {
      return OutOfRange(Field(i, "module_index"), j.module_index, ">= 0");
    }
    if (!indices.insert(j.module_index).second) {
      return absl::InvalidArgumentError(absl::StrCat(Field(i, "module_index"), " = ",
                                                     j.module_index, " is used by another joint"));
    }
    if (j.module_id < 0) return OutOfRange(Field(i, "module_id"), j.module_id, ">= 0 (0: any)");
    if (!std::isfinite(j.offset)) return OutOfRange(Field(i, "offset"), j.offset, "finite");
    if (j.sign != 1 && j.sign != -1) return OutOfRange(Field(i, "sign"), j.sign, "+1 or -1");
    limits.push_back(j.limits);
    joint_names.push_back(j.name);
  }
  if (absl::Status s = interpolation::ValidateJointLimits(limits, joint_names); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("joint limits: ", s.message()));
  }
  if (config.cycle_period < absl::Milliseconds(kMinCycleMs) ||
      config.cycle_period > absl::Milliseconds(kMaxCycleMs)) {
    return absl::InvalidArgumentError(
        absl::StrCat("cycle_period = ", absl::FormatDuration(config.cycle_period), " outside [",
                     kMinCycleMs, "ms, ", kMaxCycleMs, "ms]"));
  }
  if (config.realtime_priority < 0 || config.realtime_priority > kMaxRealtimePriority) {
    return OutOfRange("realtime_priority", config.realtime_priority,
                      absl::StrCat("0..", kMaxRealtimePriority));
  }
  if (!(std::isfinite(config.start_tolerance) && config.start_tolerance > 0)) {
    return OutOfRange("start_tolerance", config.start_tolerance, "finite and > 0");
  }
  if (config.stall_cycles < 1) return OutOfRange("stall_cycles", config.stall_cycles, ">= 1");
  if (config.silent_cycles < 1) return OutOfRange("silent_cycles", config.silent_cycles, ">= 1");
  if (config.bus_error_cycles < 1) {
    return OutOfRange("bus_error_cycles", config.bus_error_cycles, ">= 1");
  }
  if (!(config.state_timeout_fraction > 0 && config.state_timeout_fraction <= 0.9)) {
    return OutOfRange("state_timeout_fraction", config.state_timeout_fraction, "in (0, 0.9]");
  }
  if (!(config.safety_tolerance >= 0 && config.safety_tolerance <= 0.5)) {
    return OutOfRange("safety_tolerance", config.safety_tolerance, "in [0, 0.5]");
  }
  if (!(std::isfinite(config.max_following_error) && config.max_following_error >= 0)) {
    return OutOfRange("max_following_error", config.max_following_error,
                      "finite and >= 0 (0: not checked)");
  }
  if (config.max_stream_queue < 1) {
    return OutOfRange("max_stream_queue", config.max_stream_queue, ">= 1");
  }
  const std::pair<absl::string_view, absl::Duration> positive[] = {
      {"max_stop_duration", config.max_stop_duration},
      {"discover_timeout", config.discover_timeout},
      {"reset_timeout", config.reset_timeout}};
  for (const auto& [field, d] : positive) {
    if (d <= absl::ZeroDuration() || d == absl::InfiniteDuration()) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, " = ", absl::FormatDuration(d), " must be finite and > 0"));
    }
  }
  if (config.lease_timeout < absl::ZeroDuration() ||
      config.lease_timeout == absl::InfiniteDuration()) {
    return absl::InvalidArgumentError(
        absl::StrCat("lease_timeout = ", absl::FormatDuration(config.lease_timeout),
                     " must be finite and >= 0 (0: never expires)"));
  }
  return absl::OkStatus();
}

absl::Status CheckConfigMatchesDrives(const MachineConfig& config, int num_modules,
                                      absl::Span<const int> module_ids) {
  if (static_cast<int>(config.joints.size()) != num_modules) {
    return absl::InvalidArgumentError(absl::StrCat("joints: ", config.joints.size(),
                                                   " configured, the drive group has ", num_modules,
                                                   " modules"));
  }
  for (size_t i = 0; i < config.joints.size(); ++i) {
    const JointConfig& j = config.joints[i];
    if (j.module_index < 0 || j.module_index >= num_modules) {
      return absl::InvalidArgumentError(absl::StrCat(Field(i, "module_index"), " = ",
                                                     j.module_index, " outside [0, ", num_modules,
                                                     ") (joint '", j.name, "')"));
    }
    if (j.module_id != 0 && static_cast<size_t>(j.module_index) < module_ids.size() &&
        module_ids[static_cast<size_t>(j.module_index)] != j.module_id) {
      return absl::InvalidArgumentError(
          absl::StrCat(Field(i, "module_id"), " = ", j.module_id, " but the drive group's module ",
                       j.module_index, " has id ", module_ids[static_cast<size_t>(j.module_index)],
                       " (joint '", j.name, "')"));
    }
  }
  return absl::OkStatus();
}

double ModuleFromJoint(const JointConfig& joint, double joint_position) {
  return joint.sign * joint_position + joint.offset;
}

double JointFromModule(const JointConfig& joint, double module_position) {
  // sign is +-1, so dividing by it is multiplying by it.
  return joint.sign * (module_position - joint.offset);
}

absl::StatusOr<std::vector<model::JointLimits>> EffectiveLimits(
    const MachineConfig& config, absl::Span<const drives::ModuleLimits> module_limits) {
  if (module_limits.size() != config.joints.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(module_limits.size(), " module limits for ", config.joints.size(), " joints"));
  }
  std::vector<model::JointLimits> out;
  out.reserve(config.joints.size());
  for (const JointConfig& j : config.joints) {
    if (j.module_index < 0 || static_cast<size_t>(j.module_index) >= module_limits.size()) {
      return absl::InvalidArgumentError(absl::StrCat("joint '", j.name, "': module_index ",
                                                     j.module_index, " outside [0, ",
                                                     module_limits.size(), ")"));
    }
    const drives::ModuleLimits& m = module_limits[static_cast<size_t>(j.module_index)];
    const std::string who = absl::StrCat("joint '", j.name, "': module ", j.module_index);
    if (std::isnan(m.min_position) || std::isnan(m.max_position) ||
        m.min_position > m.max_position) {
      return absl::FailedPreconditionError(absl::StrCat(who, " reports position limits [",
                                                        m.min_position, ", ", m.max_position,
                                                        "], not an interval"));
    }
    if (!(std::isfinite(m.max_velocity) && m.max_velocity > 0)) {
      return absl::FailedPreconditionError(
          absl::StrCat(who, " reports max_velocity ", m.max_velocity, ", not finite and > 0"));
    }
    if (!(std::isfinite(m.max_acceleration) && m.max_acceleration > 0)) {
      return absl::FailedPreconditionError(absl::StrCat(
          who, " reports max_acceleration ", m.max_acceleration, ", not finite and > 0"));
    }
    // Both module bounds map to joint positions; a negative sign swaps which is the lower one.
    const double a = JointFromModule(j, m.min_position);
    const double b = JointFromModule(j, m.max_position);
    model::JointLimits l;
    l.lower = std::max(j.limits.lower, std::min(a, b));
    l.upper = std::min(j.limits.upper, std::max(a, b));
    l.max_velocity = std::min(j.limits.max_velocity, m.max_velocity);
    l.max_acceleration = std::min(j.limits.max_acceleration, m.max_acceleration);
    if (l.lower > l.upper) {
      return absl::FailedPreconditionError(
          absl::StrCat("joint '", j.name, "': configured [", j.limits.lower, ", ", j.limits.upper,
                       "] and module ", j.module_index, "'s [", std::min(a, b), ", ",
                       std::max(a, b), "] (joint frame) do not overlap"));
    }
    out.push_back(l);
  }
  return out;
}

std::vector<JointConfig> JointsFromModel(const model::RobotModel& model) {
  std::vector<JointConfig> joints;
  for (int i = 0; i < model.num_positions(); ++i) {
    JointConfig j;
    j.name = model.joint_names()[static_cast<size_t>(i)];
    j.module_index = i;
    j.limits = model.limits()[static_cast<size_t>(i)];
    joints.push_back(j);
  }
  return joints;
}

absl::StatusOr<MemoryLockMode> ParseMemoryLockMode(absl::string_view flag) {
  if (flag == "off") return MemoryLockMode::kOff;
  if (flag == "auto") return MemoryLockMode::kAuto;
  if (flag == "required") return MemoryLockMode::kRequired;
  return absl::InvalidArgumentError(
      absl::StrCat("--mlock '", flag, "' is none of auto, required, off"));
}

absl::Status ValidateCycleFlags(int cycle_ms, int stall_cycles, int rt_priority) {
  if (cycle_ms < kMinCycleMs || cycle_ms > kMaxCycleMs) {
    return absl::InvalidArgumentError(
        absl::StrCat("--cycle-ms ", cycle_ms, " outside ", kMinCycleMs, "..", kMaxCycleMs));
  }
  if (stall_cycles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--stall-cycles ", stall_cycles, " must be >= 1"));
  }
  if (rt_priority < 0 || rt_priority > kMaxRealtimePriority) {
    return absl::InvalidArgumentError(
        absl::StrCat("--rt-priority ", rt_priority, " outside 0..", kMaxRealtimePriority));
  }
  return absl::OkStatus();
}

absl::Status CheckJointPositions(absl::Span<const double> q, absl::Span<const JointConfig> joints,
                                 absl::string_view what) {
  if (q.size() != joints.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " has ", q.size(), " values, the robot has ", joints.size(), " joints"));
  }
  for (size_t j = 0; j < joints.size(); ++j) {
    const model::JointLimits& l = joints[j].limits;
    if (!(l.lower <= q[j] && q[j] <= l.upper)) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": joint '", joints[j].name,
                                                     "' = ", q[j], " outside [", l.lower, ", ",
                                                     l.upper, "]"));
    }
  }
  return absl::OkStatus();
}

}  // namespace vrc::machine
