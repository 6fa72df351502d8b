#include "internal/machine/setpoint_stream.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/time/time.h"

namespace vrc::machine {
namespace {

std::vector<std::string> JointNames(const MachineConfig& config) {
  std::vector<std::string> names;
  for (const JointConfig& joint : config.joints) names.push_back(joint.name);
  return names;
}

}  // namespace

SetpointStream::SetpointStream(const MachineConfig& config, std::vector<model::JointLimits> limits)
    : limits_(std::move(limits)),
      joint_names_(JointNames(config)),
      step_options_{absl::ToDoubleSeconds(config.cycle_period), config.safety_tolerance},
      start_tolerance_(config.start_tolerance),
      max_queue_(config.max_stream_queue),
      stall_cycles_(config.stall_cycles) {}

void SetpointStream::Open() {
  End();
  open_ = true;
  ++generation_;
}

void SetpointStream::Close() { closing_ = true; }

void SetpointStream::End() {
  open_ = false;
  closing_ = false;
  started_ = false;
  next_slot_ = 0;
  any_received_ = false;
  last_received_ = 0;
  queue_.clear();
  stalled_ = 0;
  settled_ = false;
  settled_slot_ = 0;
}

absl::StatusOr<PushOutcome> SetpointStream::Push(int64_t sequence,
                                                 absl::Span<const double> positions,
                                                 MonoTime client_send_time, MonoTime now,
                                                 const CommandHistory& commanded,
                                                 const Eigen::VectorXd& measured) {
  if (closing_) {
    return absl::FailedPreconditionError(
        absl::StrCat("setpoint ", sequence, ": the stream is closed"));
  }
  if (positions.size() != joint_names_.size()) {
    return absl::InvalidArgumentError(absl::StrCat("setpoint ", sequence, " has ", positions.size(),
                                                   " joints, expected ", joint_names_.size()));
  }
  if (any_received_) {
    if (sequence == last_received_) {
      return absl::InvalidArgumentError(
          absl::StrCat("setpoint sequence ", sequence, " is a duplicate"));
    }
    if (sequence < last_received_) {
      return absl::InvalidArgumentError(
          absl::StrCat("setpoint sequence ", sequence, " is not after ", last_received_));
    }
  }
  Eigen::VectorXd q(static_cast<Eigen::Index>(positions.size()));
  for (size_t j = 0; j < positions.size(); ++j) q[static_cast<Eigen::Index>(j)] = positions[j];
  if (absl::Status s = CheckStep(q, nullptr, limits_, joint_names_, step_options_); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("setpoint ", sequence, ": ", s.message()));
  }
  if (started_ && sequence < next_slot_) {
    // Its cycle is over; playing it now would put it in the wrong cycle.
    any_received_ = true;
    last_received_ = sequence;
    return PushOutcome::kLate;
  }
  if (!started_ && queue_.empty()) {
    if (absl::Status s = CheckStartPosition(q, measured, joint_names_, start_tolerance_, "stream");
        !s.ok()) {
      return s;
    }
  }
  if (static_cast<int>(queue_.size()) >= max_queue_) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "setpoint ", sequence, ": the stream queue is full (", max_queue_, " setpoints)"));
  }
  // The step from the setpoint of the previous slot, when that is known: the same check the
  // cycle makes, so that a bad setpoint is refused to the client instead of faulting the box.
  const double cycle_s = step_options_.cycle_s;
  std::optional<CommandHistory> before;
  if (!queue_.empty() && queue_.back().sequence == sequence - 1) {
    const size_t k = queue_.size();
    if (k >= 2 && queue_[k - 2].sequence == sequence - 2) {
      before = CommandHistory{queue_[k - 1].positions,
                              (queue_[k - 1].positions - queue_[k - 2].positions) / cycle_s};
    } else if (k == 1 && !started_) {
      // The stream's first setpoint: it is commanded from rest.
      before = CommandHistory{queue_[0].positions, Eigen::VectorXd::Zero(q.size())};
    } else if (k == 1 && settled_ && settled_slot_ == sequence - 2) {
      before = CommandHistory{queue_[0].positions, (queue_[0].positions - commanded.q) / cycle_s};
    }
  } else if (queue_.empty() && settled_ && settled_slot_ == sequence - 1) {
    // Also after a gap: the arm was braked through the missing slots, and this setpoint is
    // checked against that braked state, exactly as its cycle will check it.
    before = commanded;
  }
  if (before) {
    if (absl::Status s = CheckStep(q, &*before, limits_, joint_names_, step_options_); !s.ok()) {
      if (queue_.empty() && stalled_ > 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            "setpoint ", sequence, ": ", s.message(), " (after ", stalled_,
            " missing setpoints the arm was braked: re-plan from the braked state, the original "
            "path would need more than the acceleration limit)"));
      }
      return absl::InvalidArgumentError(absl::StrCat("setpoint ", sequence, ": ", s.message()));
    }
  }
  queue_.push_back(QueuedSetpoint{sequence, std::move(q), client_send_time, now});
  any_received_ = true;
  last_received_ = sequence;
  return PushOutcome::kQueued;
}

StreamCycle SetpointStream::PlanCycle(const CommandHistory& commanded) {
  StreamCycle cycle;
  const double cycle_s = step_options_.cycle_s;
  if (!started_) {
    if (queue_.empty()) {
      if (closing_) {
        End();
        cycle.transition = StreamCycle::Transition::kIdle;
        cycle.reason = "stream closed";
      }
      return cycle;
    }
    started_ = true;
    next_slot_ = queue_.front().sequence;
    cycle.first = true;
  }
  if (!queue_.empty() && queue_.front().sequence == next_slot_) {
    cycle.played = std::move(queue_.front());
    queue_.pop_front();
    cycle.setpoint = cycle.played->positions;
    cycle.what = absl::StrCat("stream setpoint ", cycle.played->sequence);
    if (stalled_ > 0) {
      // The usual cause of a refusal here: the client kept to its original path across the gap,
      // which from the braked state needs about twice the acceleration limit.
      absl::StrAppend(&cycle.what, " (after ", stalled_,
                      " missing setpoints the arm was braked: the client must re-plan from the "
                      "braked state, its original path needs more than the limits)");
    }
    stalled_ = 0;
  } else if (closing_ && queue_.empty()) {
    // Finished. A client that ended while still moving is braked to rest along its direction.
    End();
    if (AtRest(commanded)) {
      cycle.transition = StreamCycle::Transition::kIdle;
      cycle.reason = "stream finished";
    } else {
      cycle.transition = StreamCycle::Transition::kStopping;
      cycle.reason = "stream finished while moving: braking";
      cycle.setpoint = BrakeStep(commanded, limits_, cycle_s);
      cycle.what = "stream braking";
    }
    return cycle;
  } else {
    ++stalled_;
    cycle.stall = true;
    if (!closing_ && stalled_ > stall_cycles_) {
      cycle.transition = StreamCycle::Transition::kFault;
      cycle.reason = absl::StrCat("setpoint stream stalled for ", stalled_,
                                  " cycles: no setpoint for more than the stall limit of ",
                                  stall_cycles_, " cycles, the watchdog halted the arm");
      End();
      return cycle;
    }
    // Bridging the missing slot. Standing still while moving would be an instantaneous stop,
    // itself over the acceleration limits, and would leave the next setpoint to be checked from
    // rest; braking along the current direction keeps the commanded motion within the limits
    // and gives the next setpoint a well-defined state to be checked against. At rest nothing
    // needs sending (the drives hold the last setpoint).
    if (!AtRest(commanded)) {
      cycle.setpoint = BrakeStep(commanded, limits_, cycle_s);
      cycle.what = absl::StrCat("braking through the missing stream setpoint ", next_slot_);
    }
  }
  cycle.slot = next_slot_;
  cycle.generation = generation_;
  ++next_slot_;
  return cycle;
}

void SetpointStream::SlotDone(int64_t slot, int64_t generation) {
  if (!open_ || generation != generation_) return;
  settled_ = true;
  settled_slot_ = slot;
}

}  // namespace vrc::machine
