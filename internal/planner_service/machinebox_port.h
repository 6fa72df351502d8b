// MachineBoxPort: what the planning session needs of a machine box, in the core's types, so that
// the session runs without gRPC (the planner service adapts rpc::MachineBoxClient to it, see
// machinebox_adapter.h; tests use a fake).
//
// Units: joint values in the robot's joint frame (rad or m), in the box's joint order; times in s.
//
// Errors: an implementation passes the box's status through with its code (a refusal stays
// FAILED_PRECONDITION or INVALID_ARGUMENT, an aborted motion ABORTED, a stopped one CANCELLED)
// and a message naming the box; a box that cannot be reached is UNAVAILABLE or DEADLINE_EXCEEDED.
//
// Thread-safety: an implementation must allow calls from several threads at once (one per plan).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/interpolation/trajectory.h"

namespace vrc::planner {

// The box's state machine as it reports it (machinebox.proto's MachineState); kUnspecified for
// a state the box did not name.
enum class BoxMode { kUnspecified, kIdle, kTrajectory, kStream, kStopping, kFault, kShutdown };

// The box's state once its arm is at rest, as far as a plan needs it.
struct BoxState {
  std::vector<std::string> joint_names;  // the box's joint order
  std::vector<double> measured;          // measured positions
  double cycle_s = 0;                    // the box's interpolation cycle
};

// One box cycle of an execution.
struct ExecutionProgress {
  int64_t cycle = 0;                     // the box's cycle index
  BoxMode mode = BoxMode::kUnspecified;  // after the cycle
  std::vector<double> setpoint;          // sent this cycle
  std::vector<double> measured;
  std::vector<double> following_error;  // previous cycle's setpoint - measured
  // Execute: trajectory time of the setpoint; Stream: time of the sample played.
  double trajectory_time_s = 0;
  double trajectory_end_s = 0;  // duration of the trajectory
};

// Called once per box cycle of an execution, on a thread of the implementation (not necessarily
// the caller's). Returns false to stop the execution (the box halts the arm; the call ends
// CANCELLED).
using ExecutionObserver = std::function<bool(const ExecutionProgress&)>;

// What the box reported during an execution that ended OK.
struct ExecutionSummary {
  int64_t cycles = 0;              // box cycles reported
  double max_following_error = 0;  // largest |following error| of any joint in them
};

class MachineBoxPort {
 public:
  virtual ~MachineBoxPort() = default;

  // Names the box in messages and reports (HOST:PORT).
  virtual const std::string& address() const = 0;

  // The box's state once the arm is at rest (every measured joint within `tolerance` of the
  // setpoint it holds), waiting at most `timeout`; a box that is busy or in FAULT is returned as
  // it is (its commands then refuse). FAILED_PRECONDITION when the arm does not come to rest.
  virtual absl::StatusOr<BoxState> WaitForRest(absl::Duration timeout, double tolerance) = 0;

  // OK when the box accepts a motion whose first point is `requested`, the arm being at
  // `state.measured` (its start tolerance). FAILED_PRECONDITION naming the joint and both values
  // otherwise; INVALID_ARGUMENT for a different joint count.
  virtual absl::Status CheckStart(absl::Span<const double> requested,
                                  const BoxState& state) const = 0;

  // Plays `trajectory` (joint names set, sampled every `cycle_s`, first point at the measured
  // position) under `client_id` and returns when it ended. `observer` (may be empty) sees every
  // cycle.
  virtual absl::StatusOr<ExecutionSummary> Execute(const interpolation::Trajectory& trajectory,
                                                   double cycle_s, const std::string& client_id,
                                                   const ExecutionObserver& observer) = 0;

  // Sends the trajectory's points as setpoints, one per box cycle (`cycle_s` must be the box's),
  // at most `lead_cycles` (>= 1, else INVALID_ARGUMENT) ahead of the one the box plays, and
  // returns once the box played them all. `observer` as for Execute.
  virtual absl::StatusOr<ExecutionSummary> Stream(const interpolation::Trajectory& trajectory,
                                                  double cycle_s, const std::string& client_id,
                                                  int lead_cycles,
                                                  const ExecutionObserver& observer) = 0;
};

}  // namespace vrc::planner
