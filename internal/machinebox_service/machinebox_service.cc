#include "internal/machinebox_service/machinebox_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <deque>
#include <optional>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/machinebox_service/event_queue.h"
#include "internal/machinebox_service/machinebox_client.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/status.h"
#include "internal/rpc/tls.h"

namespace vrc::rpc {
namespace {

using machine::MachineState;

using EventQueue = MachineEventQueue;

void ToJoints(const std::vector<double>& v, v1::JointVector* out) {
  out->mutable_values()->Assign(v.begin(), v.end());
}

bool Moving(MachineState s) {
  return s == MachineState::kTrajectory || s == MachineState::kStream ||
         s == MachineState::kStopping;
}

grpc::Status RequireClient(const std::string& client) {
  if (client.empty()) {
    return ToGrpcStatus(absl::InvalidArgumentError("client_id is empty: name the client"));
  }
  return grpc::Status::OK;
}

// Whether the request's client_id agrees with the name the call gave before it (plaintext
// metadata); under TLS both are the certificate's identity.
grpc::Status RequireSameClient(const std::string& before, const std::string& client) {
  if (before.empty() || before == client) return grpc::Status::OK;
  return ToGrpcStatus(absl::InvalidArgumentError(
      absl::StrCat("client_id '", client, "' is not the '", before, "' named in the call's ",
                   kClientIdMetadata, " metadata")));
}

constexpr std::chrono::milliseconds kPoll(50);

}  // namespace

v1::MachineState MachineStateToProto(MachineState state) {
  switch (state) {
    case MachineState::kIdle:
      return v1::MACHINE_STATE_IDLE;
    case MachineState::kTrajectory:
      return v1::MACHINE_STATE_TRAJECTORY;
    case MachineState::kStream:
      return v1::MACHINE_STATE_STREAM;
    case MachineState::kStopping:
      return v1::MACHINE_STATE_STOPPING;
    case MachineState::kFault:
      return v1::MACHINE_STATE_FAULT;
    case MachineState::kShutdown:
      return v1::MACHINE_STATE_SHUTDOWN;
  }
  return v1::MACHINE_STATE_UNSPECIFIED;
}

MachineBoxServiceImpl::MachineBoxServiceImpl(machine::MotionController& controller, Clock& clock,
                                             MachineBoxServiceOptions options)
    : controller_(controller), clock_(clock), options_(options) {}

// A handler's entry: refused once the box is shutting down (rpc::Server counts the calls that
// its SIGTERM drain waits for).
class MachineBoxServiceImpl::CallScope {
 public:
  explicit CallScope(MachineBoxServiceImpl* service) : status_(service->Enter()) {}
  const grpc::Status& status() const { return status_; }

 private:
  grpc::Status status_;
};

grpc::Status MachineBoxServiceImpl::Enter() {
  MutexLock lock(&calls_mu_);
  if (shutting_down_) {
    return ToGrpcStatus(absl::UnavailableError("machine box is shutting down"));
  }
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::RegisterWaiting(grpc::ServerContext* context) {
  MutexLock lock(&calls_mu_);
  if (shutting_down_) {
    return ToGrpcStatus(absl::UnavailableError("machine box is shutting down"));
  }
  waiting_.insert(context);
  return grpc::Status::OK;
}

void MachineBoxServiceImpl::UnregisterWaiting(grpc::ServerContext* context) {
  MutexLock lock(&calls_mu_);
  waiting_.erase(context);
}

bool MachineBoxServiceImpl::shutting_down() const {
  MutexLock lock(&calls_mu_);
  return shutting_down_;
}

void MachineBoxServiceImpl::Shutdown() {
  MutexLock lock(&calls_mu_);
  shutting_down_ = true;
  // A stream blocked in its first Read would hold the server's drain for the whole grace period:
  // nothing of it reached the controller, so cancelling it loses nothing. (Under calls_mu_: the
  // handler unregisters before it returns, so the context is alive here.)
  for (grpc::ServerContext* context : waiting_) context->TryCancel();
}

absl::StatusOr<machine::LeaseToken> MachineBoxServiceImpl::TakeControl(const std::string& client) {
  MutexLock lock(&mu_);
  auto it = leases_.find(client);
  if (it != leases_.end()) {
    ++it->second.users;
    return it->second.token;
  }
  absl::StatusOr<machine::LeaseToken> token = controller_.AcquireControl(client);
  if (!token.ok()) return token.status();
  leases_[client] = Held{*token, 1};
  return token;
}

void MachineBoxServiceImpl::GiveBack(const std::string& client) {
  MutexLock lock(&mu_);
  auto it = leases_.find(client);
  if (it == leases_.end()) return;
  if (--it->second.users > 0) return;
  // An error here means the lease already ended (expired): nothing left to release.
  (void)controller_.ReleaseControl(it->second.token);
  leases_.erase(it);
}

void MachineBoxServiceImpl::FillState(v1::MachineBoxState* out) const {
  const machine::MachineStatus s = controller_.status();
  out->set_state(MachineStateToProto(s.state));
  out->set_fault_reason(s.fault_reason);
  out->set_controlled_by(s.controlled_by.value_or(""));
  out->set_cycle(s.cycle);
  for (const std::string& name : controller_.joint_names()) out->add_joint_names(name);
  ToJoints(s.measured, out->mutable_measured());
  ToJoints(s.setpoint, out->mutable_setpoint());
  out->set_paused(s.paused);
  out->set_speed_override_percent(s.speed_override_percent);
  out->set_cycle_s(absl::ToDoubleSeconds(controller_.config().cycle_period));
  const auto& limits = controller_.limits();
  for (size_t j = 0; j < limits.size(); ++j) {
    v1::JointLimits* l = out->add_limits();
    l->set_name(controller_.joint_names()[j]);
    l->set_lower(limits[j].lower);
    l->set_upper(limits[j].upper);
    l->set_max_velocity(limits[j].max_velocity);
    l->set_max_acceleration(limits[j].max_acceleration);
  }
}

grpc::Status MachineBoxServiceImpl::GetState(grpc::ServerContext*, const v1::GetStateRequest*,
                                             v1::MachineBoxState* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  FillState(response);
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::PrecheckBeforeRequest(const grpc::ServerContext& context,
                                                          std::string* client) {
  *client = ClientOf(context, "");
  if (client->empty()) {
    const auto& metadata = context.client_metadata();
    if (auto it = metadata.find(kClientIdMetadata); it != metadata.end()) {
      *client = std::string(it->second.data(), it->second.size());
    }
  }
  return ToGrpcStatus(controller_.PrecheckMotion(*client));
}

grpc::Status MachineBoxServiceImpl::StreamedExecuteTrajectory(
    grpc::ServerContext* context,
    grpc::ServerSplitStreamer<v1::ExecuteTrajectoryRequest, v1::ExecutionFeedback>* streamer) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  std::string client_before;
  if (grpc::Status s = PrecheckBeforeRequest(*context, &client_before); !s.ok()) return s;
  v1::ExecuteTrajectoryRequest request;
  if (!streamer->Read(&request)) {
    return ToGrpcStatus(absl::InvalidArgumentError("ExecuteTrajectory call without a request"));
  }
  return PlayTrajectory(context, request, client_before, streamer);
}

grpc::Status MachineBoxServiceImpl::PlayTrajectory(
    grpc::ServerContext* context, const v1::ExecuteTrajectoryRequest& request,
    const std::string& client_before,
    grpc::internal::WriterInterface<v1::ExecutionFeedback>* writer) {
  const std::string client = ClientOf(*context, request.client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  if (grpc::Status s = RequireSameClient(client_before, client); !s.ok()) return s;
  absl::StatusOr<interpolation::Trajectory> trajectory = TrajectoryFromProto(request.trajectory());
  if (!trajectory.ok()) return ToGrpcStatus(trajectory.status());
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  // Registered before the command so that no cycle of this motion is missed.
  EventQueue events(controller_, options_.max_queued_feedback);
  EventQueue::Event event;  // Pop swaps its storage with the queue's: reused every cycle
  EventQueue::Event* const e = &event;
  if (absl::Status s = controller_.ExecuteTrajectory(*token, *std::move(trajectory)); !s.ok()) {
    GiveBack(client);
    return ToGrpcStatus(s);
  }
  // The motion's end is a state change away from TRAJECTORY/STOPPING, after the one into
  // TRAJECTORY (events of earlier motions may still be queued ahead of it).
  bool started = false, stopping = false;
  std::optional<absl::Status> result;
  while (true) {
    if (context->IsCancelled()) {
      // The client went away: a motion nobody watches is stopped (controlled halt).
      (void)controller_.Stop();
      GiveBack(client);
      return ToGrpcStatus(absl::CancelledError("client cancelled the trajectory: stopped"));
    }
    if (!events.Pop(kPoll, e)) {
      if (result.has_value()) break;  // no feedback after the end: done
      continue;
    }
    if (e->is_cycle) {
      const machine::CycleFeedback& f = e->cycle;
      v1::ExecutionFeedback out;
      out.set_cycle(f.cycle);
      out.set_state(MachineStateToProto(f.state));
      ToJoints(f.setpoint, out.mutable_setpoint());
      ToJoints(f.measured, out.mutable_measured());
      ToJoints(f.following_error, out.mutable_following_error());
      out.set_trajectory_time_s(f.trajectory_time_s);
      out.set_trajectory_end_s(f.trajectory_end_s);
      out.set_time_scale(f.time_scale);
      out.set_fault_reason(f.fault_reason);
      if (!writer->Write(out)) {
        (void)controller_.Stop();
        GiveBack(client);
        return ToGrpcStatus(absl::CancelledError("client stream broke: trajectory stopped"));
      }
      // The cycle that ended the motion was written: the call can end.
      if (result.has_value() && !Moving(f.state)) break;
      continue;
    }
    if (e->to == MachineState::kTrajectory) {
      started = true;
      continue;
    }
    if (!started) continue;
    if (e->to == MachineState::kStopping) {
      stopping = true;
      continue;
    }
    if (result.has_value()) continue;
    switch (e->to) {
      case MachineState::kIdle:
        result = stopping ? absl::CancelledError(
                                absl::StrCat("trajectory stopped before its end (", e->reason, ")"))
                          : absl::OkStatus();
        break;
      case MachineState::kFault:
        result = absl::AbortedError(absl::StrCat("trajectory aborted: ", e->reason));
        break;
      case MachineState::kShutdown:
        result = absl::AbortedError("trajectory aborted: machine box shut down");
        break;
      default:
        result = absl::AbortedError(
            absl::StrCat("trajectory ended in state ", machine::MachineStateName(e->to)));
        break;
    }
  }
  GiveBack(client);
  return ToGrpcStatus(*result);
}

grpc::Status MachineBoxServiceImpl::StreamSetpoints(
    grpc::ServerContext* context,
    grpc::ServerReaderWriter<v1::StreamFeedback, v1::SetpointMessage>* stream) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  std::string client_before;
  if (grpc::Status s = PrecheckBeforeRequest(*context, &client_before); !s.ok()) return s;
  v1::SetpointMessage first;
  if (grpc::Status s = RegisterWaiting(context); !s.ok()) return s;
  const bool got_first = stream->Read(&first);
  UnregisterWaiting(context);
  if (!got_first) {
    if (shutting_down()) {
      return ToGrpcStatus(
          absl::UnavailableError("machine box shut down before the first setpoint"));
    }
    return grpc::Status::OK;  // nothing sent: nothing to do
  }
  const std::string client = ClientOf(*context, first.client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  if (grpc::Status s = RequireSameClient(client_before, client); !s.ok()) return s;
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  EventQueue events(controller_, options_.max_queued_feedback);
  EventQueue::Event event;  // Pop swaps its storage with the queue's: reused every cycle
  EventQueue::Event* const e = &event;
  if (absl::Status s = controller_.OpenStream(*token); !s.ok()) {
    GiveBack(client);
    return ToGrpcStatus(s);
  }

  // The reader runs on its own thread (gRPC allows one Read beside one Write), so that the
  // handler keeps writing feedback, and ends the call on a fault, while the client is silent.
  struct Shared {
    Mutex mu;
    absl::Status push_error ABSL_GUARDED_BY(mu);
    std::deque<int64_t> late ABSL_GUARDED_BY(mu);
  } shared;
  std::atomic<bool> reader_done{false};
  std::atomic<bool> client_closed{false};
  auto push = [&](const v1::SetpointMessage& m) -> bool {
    MonoTime sent = clock_.Now();
    if (m.client_send_time_unix_ns() != 0) {
      // The client's wall-clock send time, mapped onto the controller's clock through this
      // host's wall clock (clocks that disagree give a negative transport latency, not an error).
      const absl::Duration age = absl::Now() - absl::FromUnixNanos(m.client_send_time_unix_ns());
      sent -= std::chrono::duration_cast<Nanos>(absl::ToChronoNanoseconds(age));
    }
    absl::StatusOr<Eigen::VectorXd> q = JointsFromProto(
        m.positions().values(), -1, absl::StrCat("setpoint ", m.sequence(), " positions"));
    absl::StatusOr<machine::PushOutcome> outcome =
        q.ok() ? controller_.PushSetpoint(
                     *token, m.sequence(),
                     absl::Span<const double>(q->data(), static_cast<size_t>(q->size())), sent)
               : absl::StatusOr<machine::PushOutcome>(q.status());
    MutexLock lock(&shared.mu);
    if (!outcome.ok()) {
      shared.push_error = outcome.status();
      return false;
    }
    if (*outcome == machine::PushOutcome::kLate) shared.late.push_back(m.sequence());
    return true;
  };
  std::thread reader([&] {
    bool ok = push(first);
    v1::SetpointMessage m;
    while (ok && stream->Read(&m)) ok = push(m);
    if (ok) {
      client_closed = true;
      // The client half-closed: the queued setpoints play, then the stream ends. An error here
      // means the stream already ended (a fault): the handler reports that.
      (void)controller_.CloseStream(*token);
    }
    reader_done = true;
  });

  bool started = false;
  std::optional<absl::Status> result;
  while (true) {
    if (context->IsCancelled()) {
      (void)controller_.CancelStream(*token);
      result = absl::CancelledError("client cancelled the setpoint stream");
      break;
    }
    {
      MutexLock lock(&shared.mu);
      if (!shared.push_error.ok() && !result.has_value()) {
        // A refused setpoint ends the stream (halting when it was moving: the client's plan
        // broke) and the call reports why.
        (void)controller_.CancelStream(*token);
        result = shared.push_error;
        break;
      }
    }
    if (!events.Pop(kPoll, e)) {
      if (result.has_value()) break;
      continue;
    }
    if (e->is_cycle) {
      const machine::CycleFeedback& f = e->cycle;
      v1::StreamFeedback out;
      out.set_cycle(f.cycle);
      out.set_state(MachineStateToProto(f.state));
      ToJoints(f.setpoint, out.mutable_setpoint());
      ToJoints(f.measured, out.mutable_measured());
      ToJoints(f.following_error, out.mutable_following_error());
      out.set_stream_sequence(f.stream_sequence);
      out.set_stream_queue(f.stream_queue);
      out.set_fault_reason(f.fault_reason);
      {
        MutexLock lock(&shared.mu);
        if (!shared.late.empty()) {
          out.set_late(true);
          out.set_late_sequence(shared.late.front());
          shared.late.pop_front();
        }
      }
      if (!stream->Write(out)) {
        (void)controller_.CancelStream(*token);
        result = absl::CancelledError("client stream broke");
        break;
      }
      if (result.has_value() && !Moving(f.state)) break;
      continue;
    }
    if (e->to == MachineState::kStream) {
      started = true;
      continue;
    }
    if (!started || result.has_value() || e->to == MachineState::kStopping) continue;
    if (e->to == MachineState::kIdle) {
      result = absl::OkStatus();
    } else if (e->to == MachineState::kFault) {
      result = absl::AbortedError(absl::StrCat("setpoint stream aborted: ", e->reason,
                                               "; the box is in FAULT: Reset first"));
    } else if (e->to == MachineState::kShutdown) {
      result = absl::AbortedError("setpoint stream aborted: machine box shut down");
    } else {
      result = absl::AbortedError(
          absl::StrCat("setpoint stream ended: ", machine::MachineStateName(e->to)));
    }
  }
  // The box ended the stream (or the client broke it): give a client that still sends the
  // chance to see the last feedback and close its side, then cancel the call so the blocked
  // Read returns.
  const auto start = std::chrono::steady_clock::now();
  while (!reader_done) {
    const absl::Duration wait =
        shutting_down() ? options_.shutdown_close_wait : options_.stream_close_wait;
    if (std::chrono::steady_clock::now() - start >= absl::ToChronoNanoseconds(wait)) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  if (!reader_done) context->TryCancel();
  reader.join();
  GiveBack(client);
  return ToGrpcStatus(*result);
}

grpc::Status MachineBoxServiceImpl::Stop(grpc::ServerContext*, const v1::StopRequest*,
                                         v1::CommandResponse* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  if (absl::Status s = controller_.Stop(); !s.ok()) return ToGrpcStatus(s);
  FillState(response->mutable_state());
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::Pause(grpc::ServerContext* context,
                                          const v1::ControlRequest* request,
                                          v1::CommandResponse* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  const std::string client = ClientOf(*context, request->client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  const absl::Status s = controller_.Pause(*token);
  GiveBack(client);
  if (!s.ok()) return ToGrpcStatus(s);
  FillState(response->mutable_state());
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::Resume(grpc::ServerContext* context,
                                           const v1::ControlRequest* request,
                                           v1::CommandResponse* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  const std::string client = ClientOf(*context, request->client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  const absl::Status s = controller_.Resume(*token);
  GiveBack(client);
  if (!s.ok()) return ToGrpcStatus(s);
  FillState(response->mutable_state());
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::SetSpeedOverride(grpc::ServerContext* context,
                                                     const v1::SetSpeedOverrideRequest* request,
                                                     v1::CommandResponse* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  const std::string client = ClientOf(*context, request->client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  const absl::Status s = controller_.SetSpeedOverride(*token, request->percent());
  GiveBack(client);
  if (!s.ok()) return ToGrpcStatus(s);
  FillState(response->mutable_state());
  return grpc::Status::OK;
}

grpc::Status MachineBoxServiceImpl::Reset(grpc::ServerContext* context,
                                          const v1::ControlRequest* request,
                                          v1::CommandResponse* response) {
  CallScope scope(this);
  if (!scope.status().ok()) return scope.status();
  const std::string client = ClientOf(*context, request->client_id());
  if (grpc::Status s = RequireClient(client); !s.ok()) return s;
  absl::StatusOr<machine::LeaseToken> token = TakeControl(client);
  if (!token.ok()) return ToGrpcStatus(token.status());
  EventQueue events(controller_, options_.max_queued_feedback);
  EventQueue::Event event;  // Pop swaps its storage with the queue's: reused every cycle
  EventQueue::Event* const e = &event;
  const int64_t cycle_at_command = controller_.status().cycle;
  const absl::Status s = controller_.Reset(*token);
  GiveBack(client);
  if (!s.ok()) return ToGrpcStatus(s);
  // The reset runs in the next cycle; its outcome shows in the cycle after the command's.
  const auto deadline =
      std::chrono::steady_clock::now() + absl::ToChronoNanoseconds(options_.reset_wait);
  bool done = false;
  while (!done && std::chrono::steady_clock::now() < deadline) {
    if (!events.Pop(kPoll, e)) continue;
    if (!e->is_cycle && e->to == MachineState::kIdle) done = true;
    if (e->is_cycle && e->cycle.cycle >= cycle_at_command + 2) done = true;
  }
  FillState(response->mutable_state());
  if (response->state().state() == v1::MACHINE_STATE_FAULT) {
    return ToGrpcStatus(absl::FailedPreconditionError(
        absl::StrCat("reset did not clear the fault: ", response->state().fault_reason())));
  }
  return grpc::Status::OK;
}

}  // namespace vrc::rpc
