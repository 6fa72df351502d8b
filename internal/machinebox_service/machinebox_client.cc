#include "internal/machinebox_service/machinebox_client.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "internal/common/mutex.h"
#include "internal/rpc/channel.h"
#include "internal/rpc/status.h"

namespace vrc::rpc {
namespace {

// Names the client in the call's metadata (kClientIdMetadata) when the name can travel there
// (printable ASCII, as gRPC requires of metadata values); otherwise the request alone names it.
void NameClient(const std::string& client_id, grpc::ClientContext* context) {
  if (client_id.empty()) return;
  for (char c : client_id) {
    if (c < 0x20 || c > 0x7e) return;
  }
  context->AddMetadata(kClientIdMetadata, client_id);
}

// A long trajectory at a 1 ms cycle is a few MiB.

double MaxAbs(const v1::JointVector& v) {
  double m = 0;
  for (double x : v.values()) m = std::max(m, std::abs(x));
  return m;
}

}  // namespace

absl::Status CheckStartMatches(absl::Span<const double> requested,
                               absl::Span<const double> measured,
                               const std::vector<std::string>& joint_names, double tolerance) {
  if (requested.size() != measured.size()) {
    return absl::InvalidArgumentError(absl::StrCat("start has ", requested.size(),
                                                   " joint values, the machine box reports ",
                                                   measured.size()));
  }
  for (size_t j = 0; j < requested.size(); ++j) {
    // Written so that a NaN fails too.
    if (!(std::abs(requested[j] - measured[j]) <= tolerance)) {
      const std::string name =
          j < joint_names.size() ? absl::StrCat("'", joint_names[j], "'") : absl::StrCat(j);
      return absl::FailedPreconditionError(absl::StrCat(
          "start joint ", name, " = ", requested[j], " but the arm is at ", measured[j],
          " (machine box start tolerance ", tolerance, "): plan from the measured position"));
    }
  }
  return absl::OkStatus();
}

MachineBoxClient::MachineBoxClient(std::string address, Clock* clock)
    : address_(std::move(address)),
      own_clock_(clock == nullptr ? std::make_unique<SteadyClock>() : nullptr),
      clock_(clock == nullptr ? own_clock_.get() : clock) {
  stub_ = v1::MachineBoxService::NewStub(MakeChannel(address_));
}

absl::Status MachineBoxClient::BoxError(const grpc::Status& status) const {
  return FromGrpcStatus(status, absl::StrCat("machine box ", address_));
}

absl::StatusOr<v1::MachineBoxState> MachineBoxClient::GetState(absl::Duration timeout) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + absl::ToChronoNanoseconds(timeout));
  v1::MachineBoxState state;
  const grpc::Status s = stub_->GetState(&context, v1::GetStateRequest(), &state);
  if (!s.ok()) return BoxError(s);
  return state;
}

absl::StatusOr<v1::MachineBoxState> MachineBoxClient::WaitForRest(absl::Duration timeout,
                                                                  double tolerance,
                                                                  absl::Duration poll) {
  const MonoTime start = clock_->Now();
  const MonoTime deadline =
      start + std::chrono::duration_cast<Nanos>(absl::ToChronoNanoseconds(timeout));
  while (true) {
    absl::StatusOr<v1::MachineBoxState> state = GetState();
    if (!state.ok()) return state.status();
    if (state->state() != v1::MACHINE_STATE_IDLE ||
        state->measured().values_size() != state->setpoint().values_size()) {
      return state;
    }
    int unsettled = -1;
    for (int j = 0; j < state->measured().values_size(); ++j) {
      if (!(std::abs(state->measured().values(j) - state->setpoint().values(j)) <= tolerance)) {
        unsettled = j;
        break;
      }
    }
    if (unsettled < 0) return state;
    const MonoTime now = clock_->Now();
    if (now >= deadline) {
      const std::string name = unsettled < state->joint_names_size()
                                   ? absl::StrCat("'", state->joint_names(unsettled), "'")
                                   : absl::StrCat(unsettled);
      return absl::FailedPreconditionError(
          absl::StrCat("machine box ", address_, ": the arm is not at rest after ",
                       absl::FormatDuration(timeout), ": joint ", name, " measured ",
                       state->measured().values(unsettled), ", setpoint ",
                       state->setpoint().values(unsettled), " (rest tolerance ", tolerance, ")"));
    }
    clock_->SleepUntil(std::min(
        deadline, now + std::chrono::duration_cast<Nanos>(absl::ToChronoNanoseconds(poll))));
  }
}

absl::StatusOr<ExecutionSummary> MachineBoxClient::Execute(const v1::Trajectory& trajectory,
                                                           const std::string& client_id,
                                                           const ExecutionObserver& observer,
                                                           absl::Duration timeout) {
  grpc::ClientContext context;
  if (timeout != absl::InfiniteDuration()) {
    context.set_deadline(std::chrono::system_clock::now() + absl::ToChronoNanoseconds(timeout));
  }
  NameClient(client_id, &context);
  v1::ExecuteTrajectoryRequest request;
  request.set_client_id(client_id);
  *request.mutable_trajectory() = trajectory;
  std::unique_ptr<grpc::ClientReader<v1::ExecutionFeedback>> reader =
      stub_->ExecuteTrajectory(&context, request);
  ExecutionSummary summary;
  bool stopped = false;
  v1::ExecutionFeedback f;
  while (reader->Read(&f)) {
    ++summary.cycles;
    summary.max_following_error =
        std::max(summary.max_following_error, MaxAbs(f.following_error()));
    if (!observer || stopped) continue;
    v1::ExecutionProgress p;
    p.set_cycle(f.cycle());
    p.set_state(f.state());
    *p.mutable_setpoint() = f.setpoint();
    *p.mutable_measured() = f.measured();
    *p.mutable_following_error() = f.following_error();
    p.set_trajectory_time_s(f.trajectory_time_s());
    p.set_trajectory_end_s(f.trajectory_end_s());
    if (!observer(p)) {
      // Cancelling the call makes the box stop the motion (a controlled halt).
      stopped = true;
      context.TryCancel();
    }
  }
  const grpc::Status s = reader->Finish();
  if (stopped) {
    return absl::CancelledError(
        absl::StrCat("machine box ", address_, ": execution cancelled by the caller"));
  }
  if (!s.ok()) return BoxError(s);
  return summary;
}

absl::StatusOr<ExecutionSummary> MachineBoxClient::Stream(const v1::Trajectory& trajectory,
                                                          const std::string& client_id,
                                                          int lead_cycles,
                                                          const ExecutionObserver& observer) {
  if (lead_cycles < 1) {
    return absl::InvalidArgumentError(absl::StrCat("lead_cycles ", lead_cycles, " must be >= 1"));
  }
  if (trajectory.points_size() == 0) {
    return absl::InvalidArgumentError("the trajectory to stream has no points");
  }
  const int64_t n = trajectory.points_size();
  const double end_s = trajectory.points(static_cast<int>(n - 1)).time_from_start_s();
  grpc::ClientContext context;
  NameClient(client_id, &context);
  std::unique_ptr<grpc::ClientReaderWriter<v1::SetpointMessage, v1::StreamFeedback>> stream =
      stub_->StreamSetpoints(&context);

  // The reader thread follows the box's cycles; the writer (this thread) keeps lead_cycles
  // setpoints ahead of the one played, so that pacing comes from the box's clock, not ours.
  struct Shared {
    Mutex mu;
    CondVar cv;
    int64_t played ABSL_GUARDED_BY(mu) = -1;  // the highest sequence the box reported played
    bool reader_done ABSL_GUARDED_BY(mu) = false;
    bool stopped ABSL_GUARDED_BY(mu) = false;
    // The box reported that it ended the stream (FAULT: a stall, a refused setpoint, a module
    // fault; or SHUTDOWN), and the fault it named.
    bool box_ended ABSL_GUARDED_BY(mu) = false;
    std::string box_reason ABSL_GUARDED_BY(mu);
  } shared;
  ExecutionSummary summary;  // written by the reader only, read after join
  std::thread reader([&] {
    v1::StreamFeedback f;
    while (stream->Read(&f)) {
      ++summary.cycles;
      summary.max_following_error =
          std::max(summary.max_following_error, MaxAbs(f.following_error()));
      {
        MutexLock lock(&shared.mu);
        shared.played = std::max(shared.played, f.stream_sequence());
        if (f.state() == v1::MACHINE_STATE_FAULT || f.state() == v1::MACHINE_STATE_SHUTDOWN) {
          // The box ended the stream. The writer stops and half-closes at once: the box waits
          // for that (MachineBoxServiceOptions::stream_close_wait) to end the call with its
          // status (ABORTED naming the fault); a client that never closes is cancelled instead.
          if (!shared.box_ended) {
            shared.box_reason =
                f.state() == v1::MACHINE_STATE_SHUTDOWN
                    ? "machine box shut down"
                    : absl::StrCat(f.fault_reason(), "; the box is in FAULT: Reset first");
          }
          shared.box_ended = true;
        }
      }
      shared.cv.NotifyAll();
      bool stop_now = false;
      {
        MutexLock lock(&shared.mu);
        stop_now = shared.stopped;
      }
      if (!observer || stop_now) continue;
      v1::ExecutionProgress p;
      p.set_cycle(f.cycle());
      p.set_state(f.state());
      *p.mutable_setpoint() = f.setpoint();
      *p.mutable_measured() = f.measured();
      *p.mutable_following_error() = f.following_error();
      const int64_t k = std::clamp<int64_t>(f.stream_sequence(), 0, n - 1);
      p.set_trajectory_time_s(
          f.stream_sequence() < 0 ? 0 : trajectory.points(static_cast<int>(k)).time_from_start_s());
      p.set_trajectory_end_s(end_s);
      if (!observer(p)) {
        MutexLock lock(&shared.mu);
        shared.stopped = true;
        context.TryCancel();
      }
    }
    MutexLock lock(&shared.mu);
    shared.reader_done = true;
    shared.cv.NotifyAll();
  });

  bool write_ok = true;
  for (int64_t k = 0; k < n && write_ok; ++k) {
    {
      MutexLock lock(&shared.mu);
      while (!shared.reader_done && !shared.stopped && !shared.box_ended &&
             k > shared.played + lead_cycles) {
        shared.cv.Wait(&shared.mu);
      }
      if (shared.reader_done || shared.stopped || shared.box_ended) break;
    }
    v1::SetpointMessage m;
    if (k == 0) m.set_client_id(client_id);
    m.set_sequence(k);
    *m.mutable_positions()->mutable_values() = trajectory.points(static_cast<int>(k)).positions();
    m.set_client_send_time_unix_ns(absl::ToUnixNanos(absl::Now()));
    write_ok = stream->Write(m);
  }
  // Half-close: the queued setpoints play, then the box ends the call OK. When the call already
  // ended (a refusal or fault), this fails and Finish reports why.
  (void)stream->WritesDone();
  reader.join();
  const grpc::Status s = stream->Finish();
  // The reader has ended; the lock is for the analysis.
  bool stopped, box_ended;
  std::string box_reason;
  {
    MutexLock lock(&shared.mu);
    stopped = shared.stopped;
    box_ended = shared.box_ended;
    box_reason = shared.box_reason;
  }
  if (stopped) {
    return absl::CancelledError(
        absl::StrCat("machine box ", address_, ": setpoint stream cancelled by the caller"));
  }
  if (s.error_code() == grpc::StatusCode::CANCELLED && box_ended) {
    // We did not cancel: the box did, after it ended the stream and our half-close came later
    // than it waited. What ended the stream is the fault it reported, not a cancellation.
    return absl::AbortedError(
        absl::StrCat("machine box ", address_, ": setpoint stream aborted: ", box_reason));
  }
  if (!s.ok()) return BoxError(s);
  return summary;
}

}  // namespace vrc::rpc
