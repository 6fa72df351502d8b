// The machine box's configuration: how robot joints map onto drive modules, the limits the box
// enforces, and the timing of its interpolation cycle.
//
// Frames and units: a joint position is in the robot model's joint frame (rad for revolute joints,
// m for prismatic ones); a module position is in the module's own units and frame:
//   module_position = sign * joint_position + offset      (sign is +1 or -1)
// Velocities and accelerations map with |sign| = 1, so their limits are the same in both frames.
//
// Thread-safety: plain values and pure functions; safe from many threads at once.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/drives/drive_group.h"
#include "internal/model/robot_model.h"

namespace vrc::machine {

// The range of MachineConfig::cycle_period, in ms.
inline constexpr int kMinCycleMs = 1;
inline constexpr int kMaxCycleMs = 50;
// The range of MachineConfig::realtime_priority (SCHED_FIFO's; 0: normal scheduling).
inline constexpr int kMaxRealtimePriority = 99;

struct JointConfig {
  std::string name;      // the robot model's joint name; unique, non-empty
  int module_index = 0;  // index of the module in the DriveGroup (0-based); each used once
  int module_id = 0;     // bus id expected at module_index; 0: not checked
  double offset = 0;     // module units (rad or m), finite
  double sign = 1;       // +1 or -1
  // Joint-frame limits from the robot model / joint_limits.yaml. The box enforces these
  // intersected with what the module reports at start (EffectiveLimits).
  model::JointLimits limits;
};

struct MachineConfig {
  std::vector<JointConfig> joints;  // one per module of the DriveGroup, in any module order

  // Interpolation cycle: one setpoint per joint per cycle. kMinCycleMs .. kMaxCycleMs.
  absl::Duration cycle_period = absl::Milliseconds(25);
  // SCHED_FIFO priority of the cycle thread, 1..99, used when the process may (see
  // CycleThread::Start); 0: normal scheduling. 0..99.
  int realtime_priority = 0;
  // A trajectory or stream whose first point is further than this (per joint, rad or m) from the
  // measured position is refused with FAILED_PRECONDITION. > 0 and finite. The step from the
  // measured position to the first point is left to the drives (it is no larger than this).
  double start_tolerance = 0.005;
  // Stream watchdog: a stream with no setpoint for more than this many consecutive cycles (while
  // not finished) halts the drives and enters FAULT. >= 1.
  int stall_cycles = 4;
  // A module that gives no state answer for this many consecutive cycles halts all and enters
  // FAULT. >= 1.
  int silent_cycles = 3;
  // Bus errors (failed SendSetpoints, RefreshWatchdog, RequestState or CollectState) in this many
  // consecutive cycles halt all and enter FAULT. >= 1.
  int bus_error_cycles = 3;
  // CollectState waits at most this fraction of the cycle for the modules' answers. (0, 0.9].
  double state_timeout_fraction = 0.4;
  // Relative slack of the per-cycle safety check of velocity and acceleration (finite differences
  // of the setpoints sent): a value passes when |value| <= limit * (1 + safety_tolerance). Covers
  // the interpolation error of resampling a trajectory between its samples. [0, 0.5].
  double safety_tolerance = 0.01;
  // |setpoint of the previous cycle - measured position| above this (rad or m) halts all and
  // enters FAULT, naming the joint. 0 disables the check; otherwise finite and > 0.
  double max_following_error = 0;
  // Setpoints a stream may queue ahead of the cycle that plays them. >= 1.
  int max_stream_queue = 256;
  // A Stop (or the stop at Shutdown) that has not brought the arm to rest after this long halts
  // the drives and enters FAULT. > 0.
  absl::Duration max_stop_duration = absl::Seconds(10);
  absl::Duration discover_timeout = absl::Milliseconds(200);  // DriveGroup::Discover, > 0
  absl::Duration reset_timeout = absl::Milliseconds(200);     // DriveGroup::Reset, > 0
  // A control lease not used (by any command of its holder) for this long expires, so another
  // client may take control. Zero: leases never expire (released explicitly). >= 0.
  absl::Duration lease_timeout = absl::ZeroDuration();
};

// OK, or INVALID_ARGUMENT naming the field and its value ("joints[2].sign = 0.5 must be +1 or
// -1", "cycle_period = 60ms outside [1ms, 50ms]"): no joints, an empty or duplicate name, a
// negative or duplicate module_index, a negative module_id, non-finite offset, a sign other than
// +-1, invalid limits (interpolation::ValidateJointLimits), and every scalar field outside the
// range documented above.
absl::Status ValidateMachineConfig(const MachineConfig& config);

// Checks `config` against the drive group it will command: one joint per module (module_index <
// num_modules, every module used) and module_id equal to module_ids[module_index] where given.
// INVALID_ARGUMENT naming the joint and the field.
absl::Status CheckConfigMatchesDrives(const MachineConfig& config, int num_modules,
                                      absl::Span<const int> module_ids);

// Module-frame <-> joint-frame conversions for one joint (see the top of this file).
double ModuleFromJoint(const JointConfig& joint, double joint_position);
double JointFromModule(const JointConfig& joint, double module_position);

// The joint-frame limits the box enforces: per joint the intersection of the configured limits
// and the limits reported by its module (module_limits is indexed by module index), converted to
// the joint frame. Errors: INVALID_ARGUMENT when module_limits has the wrong size or a joint's
// module_index is out of range; FAILED_PRECONDITION naming the joint and module when a module
// reports a NaN position range or a max velocity/acceleration that is not finite and > 0, or the
// intersection is empty ("joint 'a1': configured [-3, 3] and module 1's [3.5, 4] do not overlap").
absl::StatusOr<std::vector<model::JointLimits>> EffectiveLimits(
    const MachineConfig& config, absl::Span<const drives::ModuleLimits> module_limits);

// One JointConfig per movable joint of the model's chain (names and limits from the model, which
// reads joint_limits.yaml), mapped to module i with offset 0 and sign +1: the usual wiring, edited
// by the caller where the arm differs.
std::vector<JointConfig> JointsFromModel(const model::RobotModel& model);

// --mlock: whether the box locks its memory (LockProcessMemory, cycle_thread.h) before the cycle
// starts. kAuto (the default) tries and, where the container does not allow it, runs on unlocked
// (said at start and in the vrc_machinebox_memory_locked metric); kRequired refuses to start
// unlocked; kOff does not try.
enum class MemoryLockMode { kOff, kAuto, kRequired };
// "off", "auto", "required"; INVALID_ARGUMENT naming the value otherwise.
absl::StatusOr<MemoryLockMode> ParseMemoryLockMode(absl::string_view flag);

// The machine box daemon's command-line settings of the cycle (cmd/machinebox), checked against
// the ranges of MachineConfig before anything is built: --cycle-ms (cycle_period in ms),
// --stall-cycles, --rt-priority (realtime_priority). INVALID_ARGUMENT naming the flag and its
// value: "--cycle-ms 60 outside 1..50", "--stall-cycles 0 must be >= 1", "--rt-priority 100
// outside 0..99".
absl::Status ValidateCycleFlags(int cycle_ms, int stall_cycles, int rt_priority);

// OK when `q` has one position per joint, each within its joint's position limits (joint
// frame). INVALID_ARGUMENT starting with `what` (the flag or field that gave q): "--initial-joints
// has 5 values, the robot has 6 joints", "--initial-joints: joint 'a2' = 3 outside [-2, 2]".
absl::Status CheckJointPositions(absl::Span<const double> q, absl::Span<const JointConfig> joints,
                                 absl::string_view what);

}  // namespace vrc::machine
