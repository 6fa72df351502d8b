// MachineBoxClient: the planner's client of a machine box (vrc.v1.MachineBoxService, see
// proto/vrc/v1/machinebox.proto): the measured state, a whole trajectory played with
// ExecuteTrajectory, or the same trajectory's samples sent as a setpoint stream (StreamSetpoints)
// paced by the box's own cycle feedback.
//
// Errors: the box's status passes through with its code (a refusal stays FAILED_PRECONDITION or
// INVALID_ARGUMENT, an aborted motion ABORTED, a stopped one CANCELLED) and its message prefixed
// "machine box ADDRESS: ", so that a client of the planner sees what the box said and which box
// said it. A box that cannot be reached is UNAVAILABLE (or DEADLINE_EXCEEDED), named the same way.
//
// Units: joint values in the robot's joint frame (rad or m), in the box's joint order.
//
// Thread-safety: a MachineBoxClient may be used by several threads at once (each call has its own
// gRPC context); the box itself lets one client control it at a time.
#pragma once

#include <grpcpp/grpcpp.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/common/clock.h"
#include "vrc/v1/machinebox.grpc.pb.h"
#include "vrc/v1/planner.pb.h"

namespace vrc::rpc {

// The metadata entry in which a client names itself (its client_id) on ExecuteTrajectory and
// StreamSetpoints, so that a plaintext box can refuse a call from a client without control
// before it reads the request (which may be megabytes). MachineBoxClient sends it; a client that
// does not is judged by its request, as before (under TLS the certificate's identity counts).
inline constexpr char kClientIdMetadata[] = "vrc-client-id";

// The box's start tolerance (machinebox.proto: the first point of a trajectory or stream must be
// within this of the measured position in every joint), rad or m.
inline constexpr double kMachineBoxStartTolerance = 0.005;

// OK when `requested` is within `tolerance` of `measured` in every joint. FAILED_PRECONDITION
// naming the first joint that is not, both values and the tolerance ("start joint 'a1' = 0.3 but
// the arm is at 0.1 (machine box start tolerance 0.005)"); INVALID_ARGUMENT when the sizes differ.
// `joint_names` names the joints (may be shorter: then the index is used).
absl::Status CheckStartMatches(absl::Span<const double> requested,
                               absl::Span<const double> measured,
                               const std::vector<std::string>& joint_names,
                               double tolerance = kMachineBoxStartTolerance);

// Called once per box cycle of an execution, on a thread of the client (not necessarily the
// caller's). Returns false to stop the execution (the box halts the arm: the call cancelled).
using ExecutionObserver = std::function<bool(const v1::ExecutionProgress&)>;

// What the box reported during an execution that ended OK.
struct ExecutionSummary {
  int64_t cycles = 0;              // feedback messages (box cycles) received
  double max_following_error = 0;  // largest |following error| of any joint in them (rad or m)
};

class MachineBoxClient {
 public:
  // `address`: the box's gRPC target (HOST:PORT), used to connect and in error messages.
  // `clock` paces WaitForRest's polls (null: a SteadyClock of the client's own; else borrowed,
  // must outlive the client).
  explicit MachineBoxClient(std::string address, Clock* clock = nullptr);

  const std::string& address() const { return address_; }

  // GetState with a deadline of `timeout`.
  absl::StatusOr<v1::MachineBoxState> GetState(absl::Duration timeout = absl::Seconds(10));

  // The box's state once the arm is at rest: polls GetState every `poll` while the box is IDLE
  // and a measured joint is further than `tolerance` from the setpoint it holds (the drives still
  // settling after a motion). A box that is not IDLE (busy, FAULT) is returned as it is: its
  // commands then refuse with the box's own message. FAILED_PRECONDITION naming the joint, both
  // values and the wait when the arm is not at rest after `timeout`; GetState's errors.
  absl::StatusOr<v1::MachineBoxState> WaitForRest(absl::Duration timeout, double tolerance,
                                                  absl::Duration poll = absl::Milliseconds(25));

  // Plays `trajectory` (joint_names set, first point at the measured position) under
  // `client_id` and waits for its end, at most `timeout` (then DEADLINE_EXCEEDED, and the box
  // halts the arm). `observer` (may be empty) sees every cycle.
  absl::StatusOr<ExecutionSummary> Execute(const v1::Trajectory& trajectory,
                                           const std::string& client_id,
                                           const ExecutionObserver& observer,
                                           absl::Duration timeout = absl::InfiniteDuration());

  // Sends the trajectory's points as setpoints 0, 1, 2, ... (one per box cycle: the points must
  // be sampled at the box's cycle), at most `lead_cycles` (>= 1) ahead of the one the box plays,
  // then closes the stream and waits until the box played them all. `observer` as for Execute
  // (trajectory_time_s is the played point's time_from_start_s).
  absl::StatusOr<ExecutionSummary> Stream(const v1::Trajectory& trajectory,
                                          const std::string& client_id, int lead_cycles,
                                          const ExecutionObserver& observer);

 private:
  absl::Status BoxError(const grpc::Status& status) const;

  const std::string address_;
  std::unique_ptr<SteadyClock> own_clock_;
  Clock* clock_;
  std::unique_ptr<v1::MachineBoxService::Stub> stub_;
};

}  // namespace vrc::rpc
