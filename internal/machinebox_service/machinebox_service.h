// MachineBoxServiceImpl: vrc.v1.MachineBoxService (proto/vrc/v1/machinebox.proto) over a
// machine::MotionController. The controller does the work and the checks; this layer converts
// protos, maps the statuses (rpc/status.h), holds the control leases per client_id, and turns the
// controller's per-cycle observer callbacks into the RPC streams.
//
// Control: a command that needs control takes a lease for its client_id from the controller
// (MotionController::AcquireControl) unless that client already holds one (a Pause during the
// same client's ExecuteTrajectory shares its lease), and gives it back when the command ends:
// ExecuteTrajectory and StreamSetpoints hold it until their call ends, the others for the call.
// Another client meanwhile gets the controller's FAILED_PRECONDITION "machine box is controlled
// by '<client>'".
//
// Streams: ExecuteTrajectory and StreamSetpoints write one feedback message per controller cycle
// (written from the handler's thread; a slow client makes the queue drop its oldest feedback
// messages beyond `max_queued_feedback`, never the state changes, and never blocks the cycle). A
// call cancelled by its client stops the motion (ExecuteTrajectory: Stop; StreamSetpoints:
// CancelStream, which halts mid-stream).
//
// Shutdown: see Shutdown() below; a client that keeps a stream open after the box ended it (a
// fault, SHUTDOWN) is cancelled after stream_close_wait (its status then CANCELLED; the fault is
// in the last feedback message). rpc::MachineBoxClient half-closes as soon as it sees that
// feedback, so its callers get the box's ABORTED status and message.
//
// Thread-safety: gRPC calls the handlers from its thread pool, concurrently; everything here is
// safe for that. The controller must outlive the service.
#pragma once

#include <map>
#include <set>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"
#include "internal/machine/motion_controller.h"
#include "vrc/v1/machinebox.grpc.pb.h"

namespace vrc::rpc {

// The largest message the machine box takes (8 MiB, not the other services' 64 MiB): a point of a
// 6-joint trajectory (time, positions, velocities, accelerations) is about 170 bytes on the wire,
// so 8 MiB carries about 49,000 points, 20 minutes at the 25 ms cycle, far more than a cell's
// motion; and a box in a 256 MiB container survives several such messages parsed at once.
inline constexpr int kMaxMachineBoxMessageBytes = 8 << 20;

// The methods that move the arm or change its state (every one but GetState): under TLS the
// server refuses them to everyone until an --authz-policy names who may (rpc::ServerOptions::
// guarded_methods, authz.h).
inline const std::vector<std::string>& MachineBoxCommandMethods() {
  static const auto* methods =
      new std::vector<std::string>{"/vrc.v1.MachineBoxService/ExecuteTrajectory",
                                   "/vrc.v1.MachineBoxService/StreamSetpoints",
                                   "/vrc.v1.MachineBoxService/Stop",
                                   "/vrc.v1.MachineBoxService/Pause",
                                   "/vrc.v1.MachineBoxService/Resume",
                                   "/vrc.v1.MachineBoxService/SetSpeedOverride",
                                   "/vrc.v1.MachineBoxService/Reset"};
  return *methods;
}

// Who a command comes from (the control lease's holder, controlled_by, the log): under TLS the
// caller's certificate identity (rpc::ClientOf, tls.h), and the request's client_id is ignored;
// in plaintext (no identities) the request's client_id, free text as before.

struct MachineBoxServiceOptions {
  // Reset: how long the call waits for the cycles that run the reset.
  absl::Duration reset_wait = absl::Seconds(5);
  // StreamSetpoints: after the box ended a stream (a fault), how long it waits for the client to
  // close its side before cancelling the call.
  absl::Duration stream_close_wait = absl::Seconds(2);
  // The same wait while the box shuts down (SIGTERM): short, so that the box exits promptly.
  absl::Duration shutdown_close_wait = absl::Milliseconds(200);
  // Feedback messages buffered per call for a slow client (oldest dropped beyond).
  int max_queued_feedback = 1024;
};

v1::MachineState MachineStateToProto(machine::MachineState state);

// ExecuteTrajectory is served split-streamed (the handler reads its one request itself), so that
// the refusals that do not depend on the trajectory (MotionController::PrecheckMotion: another
// client controls the box, it is busy or in FAULT) come before the request is read: a refused
// client costs the box the HTTP/2 stream window (64 KiB), not the request's megabytes (up to
// kMaxMachineBoxMessageBytes). The caller is known before its request from its certificate
// (TLS) or the kClientIdMetadata entry (machinebox_client.h); a plaintext client that sends
// neither is judged on control only when the box is not idle (then nobody's trajectory is
// accepted). StreamSetpoints makes the same check before it reads its first message.
class MachineBoxServiceImpl final
    : public v1::MachineBoxService::WithSplitStreamingMethod_ExecuteTrajectory<
          v1::MachineBoxService::Service> {
 public:
  // `controller` is borrowed and must outlive the service; its Clock maps the clients' send
  // times (wall clock) onto the controller's: `clock` must be the controller's.
  MachineBoxServiceImpl(machine::MotionController& controller, Clock& clock,
                        MachineBoxServiceOptions options = {});

  grpc::Status GetState(grpc::ServerContext* context, const v1::GetStateRequest* request,
                        v1::MachineBoxState* response) override;
  grpc::Status StreamedExecuteTrajectory(
      grpc::ServerContext* context,
      grpc::ServerSplitStreamer<v1::ExecuteTrajectoryRequest, v1::ExecutionFeedback>* streamer)
      override;
  grpc::Status StreamSetpoints(
      grpc::ServerContext* context,
      grpc::ServerReaderWriter<v1::StreamFeedback, v1::SetpointMessage>* stream) override;
  grpc::Status Stop(grpc::ServerContext* context, const v1::StopRequest* request,
                    v1::CommandResponse* response) override;
  grpc::Status Pause(grpc::ServerContext* context, const v1::ControlRequest* request,
                     v1::CommandResponse* response) override;
  grpc::Status Resume(grpc::ServerContext* context, const v1::ControlRequest* request,
                      v1::CommandResponse* response) override;
  grpc::Status SetSpeedOverride(grpc::ServerContext* context,
                                const v1::SetSpeedOverrideRequest* request,
                                v1::CommandResponse* response) override;
  grpc::Status Reset(grpc::ServerContext* context, const v1::ControlRequest* request,
                     v1::CommandResponse* response) override;

  // The box's state as GetState answers it.
  void FillState(v1::MachineBoxState* out) const;

  // For the box's SIGTERM, after MotionController::Shutdown (the arm is halted, the motions'
  // calls see SHUTDOWN and end): new calls are refused (UNAVAILABLE "machine box is shutting
  // down"), a setpoint stream still waiting for its first message is cancelled, and a stream
  // the box ended waits `shutdown_close_wait` (not stream_close_wait) for its client to close.
  // Thread-safe, idempotent.
  void Shutdown();

 private:
  class CallScope;
  // A handler's entry: UNAVAILABLE once shutting down.
  grpc::Status Enter();
  // StreamSetpoints while it waits for the client's first message: `context` is cancelled by
  // Shutdown meanwhile. Registering fails (UNAVAILABLE) when the shutdown already began.
  grpc::Status RegisterWaiting(grpc::ServerContext* context);
  void UnregisterWaiting(grpc::ServerContext* context);
  bool shutting_down() const;
  // The refusals before a request is read (see the class comment); `client` is set to the caller
  // as known then (empty: unknown).
  grpc::Status PrecheckBeforeRequest(const grpc::ServerContext& context, std::string* client);
  // ExecuteTrajectory once its request is read.
  grpc::Status PlayTrajectory(grpc::ServerContext* context,
                              const v1::ExecuteTrajectoryRequest& request,
                              const std::string& client_before,
                              grpc::internal::WriterInterface<v1::ExecutionFeedback>* writer);

  // A lease for `client` (shared with a command of the same client that holds one).
  absl::StatusOr<machine::LeaseToken> TakeControl(const std::string& client);
  // Ends this command's share of the lease; the last share releases it.
  void GiveBack(const std::string& client);

  machine::MotionController& controller_;
  Clock& clock_;
  const MachineBoxServiceOptions options_;
  struct Held {
    machine::LeaseToken token;
    int users = 0;
  };
  Mutex mu_;
  std::map<std::string, Held> leases_ ABSL_GUARDED_BY(mu_);
  mutable Mutex calls_mu_;
  bool shutting_down_ ABSL_GUARDED_BY(calls_mu_) = false;
  std::set<grpc::ServerContext*> waiting_ ABSL_GUARDED_BY(calls_mu_);
};

}  // namespace vrc::rpc
