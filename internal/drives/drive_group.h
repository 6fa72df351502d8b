// The drives of one arm on one CAN bus, as the machine box commands them. The box speaks only
// this interface; the PowerCube protocol (powercube_group.h) implements it, and a CANopen CiA 402
// drive profile can implement it beside it without the box changing.
//
// Units: module positions in the module's own units (rad for rotary modules, m for linear ones),
// velocities per second, accelerations per second squared. Module index i (0-based) is the i-th
// configured module id; the mapping from robot joints (offset, sign) is the box's business.
//
// The cycle's calls (SendSetpoints, RefreshWatchdog, RequestState, CollectState into a vector of
// the right size) run on the box's cycle thread every cycle: an implementation should not
// allocate in them (PowerCubeGroup does not, with a bus that does not; machine_alloc_test).
//
// Thread-safety: one thread at a time (the box's cycle thread owns the group while it runs).
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"

namespace vrc::drives {

// What a module reports about its own limits (read back at start).
struct ModuleLimits {
  double min_position = 0;
  double max_position = 0;
  double max_velocity = 0;
  double max_acceleration = 0;
};

struct ModuleState {
  int id = 0;             // bus id of the module
  double position = 0;    // measured
  bool answered = false;  // a state answer arrived in this collection
  bool homed = false;
  bool moving = false;
  bool halted = false;       // stopped by HALT, or by its own fault reaction
  bool fault = false;        // needs RESET before it moves again
  std::string fault_reason;  // "watchdog timeout", "position limit", ... when fault
};

class DriveGroup {
 public:
  virtual ~DriveGroup() = default;

  virtual int num_modules() const = 0;
  virtual const std::vector<int>& module_ids() const = 0;

  // Asks every configured module for its limits. Errors: UNAVAILABLE naming every id that did
  // not answer within `timeout` (and the bus), or the bus error.
  virtual absl::StatusOr<std::vector<ModuleLimits>> Discover(absl::Duration timeout) = 0;

  // Clears faults (RESET to every module). Errors: bus errors; UNAVAILABLE naming modules that
  // still report a fault after `timeout`.
  virtual absl::Status Reset(absl::Duration timeout) = 0;

  // Homes every module and waits until all report homed. DEADLINE_EXCEEDED naming the modules
  // not homed within `timeout`; an implementation may fail sooner (PowerCube:
  // FAILED_PRECONDITION naming modules in fault or HALT, which ignore HOME until Reset).
  virtual absl::Status Home(absl::Duration timeout) = 0;

  // HALT to every module at once (a broadcast where the protocol has one). Bus errors only.
  virtual absl::Status Halt() = 0;

  // One cycle's setpoints: module i moves to positions[i], arriving after `step` (the cycle).
  // With synchronised motion the modules start together (PowerCube: STARTMOVE broadcast after
  // the steps). INVALID_ARGUMENT for a wrong count or a non-finite value (nothing is sent then);
  // bus errors otherwise.
  virtual absl::Status SendSetpoints(absl::Span<const double> positions, absl::Duration step) = 0;

  // Keeps the modules' watchdogs from tripping; the box calls it every cycle, idle included.
  virtual absl::Status RefreshWatchdog() = 0;

  // Asks every module for its state (position and status); the answers are read by
  // CollectState.
  virtual absl::Status RequestState() = 0;

  // Reads the answers that arrive within `timeout` (returning early once every module has
  // answered) and writes the latest state of every module to `states` (resized to
  // num_modules()); `answered` says which answered in this call. Bus errors only: a silent module
  // is not an error here (the box decides). The cycle's form: with `states` already of that size
  // (and fault reasons that fit the strings' capacity) it allocates nothing.
  virtual absl::Status CollectState(absl::Duration timeout, std::vector<ModuleState>* states) = 0;
  // The same, into a new vector (start-up, Reset and Home polls, tests). An implementation that
  // overrides the form above brings this one into scope with `using DriveGroup::CollectState;`.
  absl::StatusOr<std::vector<ModuleState>> CollectState(absl::Duration timeout) {
    std::vector<ModuleState> states;
    if (absl::Status s = CollectState(timeout, &states); !s.ok()) return s;
    return states;
  }

  // Whether SendSetpoints starts motion with a synchronising broadcast (documented per protocol).
  virtual bool synchronised_motion() const = 0;
};

}  // namespace vrc::drives
