#include "internal/machine/setpoint_stream.h"

#include <algorithm>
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
      stall_cycles_(config.stall_cycles),
      push_q_(Eigen::VectorXd::Zero(static_cast<Eigen::Index>(joint_names_.size()))) {}

std::string StreamCycle::what() const {
  switch (source) {
    case Source::kNone:
      return "";
    case Source::kPlayed: {
      std::string what = absl::StrCat("stream setpoint ", played ? played->sequence : -1);
      if (stalled_before > 0) {
        // The usual cause of a refusal here: the client kept to its original path across the
        // gap, which from the braked state needs about twice the acceleration limit.
        absl::StrAppend(&what, " (after ", stalled_before,
                        " missing setpoints the arm was braked: the client must re-plan from the "
                        "braked state, its original path needs more than the limits)");
      }
      return what;
    }
    case Source::kBraking:
      return "stream braking";
    case Source::kBridging:
      return absl::StrCat("braking through the missing stream setpoint ", slot.value_or(-1));
  }
  return "";
}

void StreamCycle::Clear() {
  has_setpoint = false;
  first = false;
  source = Source::kNone;
  stalled_before = 0;
  played.reset();
  slot.reset();
  generation = 0;
  stall = false;
  transition = Transition::kNone;
  reason.clear();
}

void SetpointStream::PopFront() {
  head_ = (head_ + 1) % ring_.size();
  --queued_;
}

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
  head_ = 0;
  queued_ = 0;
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
  Eigen::VectorXd& q = push_q_;  // of the joints' size: no allocation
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
  if (!started_ && queued_ == 0) {
    if (absl::Status s = CheckStartPosition(q, measured, joint_names_, start_tolerance_, "stream");
        !s.ok()) {
      return s;
    }
  }
  if (static_cast<int>(queued_) >= max_queue_) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "setpoint ", sequence, ": the stream queue is full (", max_queue_, " setpoints)"));
  }
  // The step from the setpoint of the previous slot, when that is known: the same check the
  // cycle makes, so that a bad setpoint is refused to the client instead of faulting the box.
  const double cycle_s = step_options_.cycle_s;
  std::optional<CommandHistory> before;
  if (queued_ > 0 && Queued(queued_ - 1).sequence == sequence - 1) {
    const size_t k = queued_;
    if (k >= 2 && Queued(k - 2).sequence == sequence - 2) {
      before = CommandHistory{Queued(k - 1).positions,
                              (Queued(k - 1).positions - Queued(k - 2).positions) / cycle_s};
    } else if (k == 1 && !started_) {
      // The stream's first setpoint: it is commanded from rest.
      before = CommandHistory{Queued(0).positions, Eigen::VectorXd::Zero(q.size())};
    } else if (k == 1 && settled_ && settled_slot_ == sequence - 2) {
      before = CommandHistory{Queued(0).positions, (Queued(0).positions - commanded.q) / cycle_s};
    }
  } else if (queued_ == 0 && settled_ && settled_slot_ == sequence - 1) {
    // Also after a gap: the arm was braked through the missing slots, and this setpoint is
    // checked against that braked state, exactly as its cycle will check it.
    before = commanded;
  }
  if (before) {
    if (absl::Status s = CheckStep(q, &*before, limits_, joint_names_, step_options_); !s.ok()) {
      if (queued_ == 0 && stalled_ > 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            "setpoint ", sequence, ": ", s.message(), " (after ", stalled_,
            " missing setpoints the arm was braked: re-plan from the braked state, the original "
            "path would need more than the acceleration limit)"));
      }
      return absl::InvalidArgumentError(absl::StrCat("setpoint ", sequence, ": ", s.message()));
    }
  }
  if (queued_ == ring_.size()) {
    // Grows here, on the caller's thread, never in the cycle (up to max_queue_ slots).
    std::vector<QueuedSetpoint> bigger(
        std::min<size_t>(static_cast<size_t>(max_queue_), std::max<size_t>(16, 2 * ring_.size())));
    for (size_t k = 0; k < queued_; ++k) bigger[k] = std::move(Queued(k));
    for (size_t k = queued_; k < bigger.size(); ++k) bigger[k].positions.setZero(q.size());
    ring_.swap(bigger);
    head_ = 0;
  }
  QueuedSetpoint& slot = Queued(queued_);
  slot.sequence = sequence;
  slot.positions = q;
  slot.client_send_time = client_send_time;
  slot.received = now;
  ++queued_;
  any_received_ = true;
  last_received_ = sequence;
  return PushOutcome::kQueued;
}

StreamCycle SetpointStream::PlanCycle(const CommandHistory& commanded) {
  StreamCycle cycle;
  PlanCycle(commanded, &cycle);
  return cycle;
}

void SetpointStream::PlanCycle(const CommandHistory& commanded, StreamCycle* cycle) {
  cycle->Clear();
  const double cycle_s = step_options_.cycle_s;
  if (!started_) {
    if (queued_ == 0) {
      if (closing_) {
        End();
        cycle->transition = StreamCycle::Transition::kIdle;
        cycle->reason = "stream closed";
      }
      return;
    }
    started_ = true;
    next_slot_ = Queued(0).sequence;
    cycle->first = true;
  }
  if (queued_ > 0 && Queued(0).sequence == next_slot_) {
    const QueuedSetpoint& front = Queued(0);
    cycle->played = PlayedSetpoint{front.sequence, front.client_send_time, front.received};
    cycle->has_setpoint = true;
    cycle->setpoint = front.positions;
    cycle->source = StreamCycle::Source::kPlayed;
    cycle->stalled_before = stalled_;
    PopFront();
    stalled_ = 0;
  } else if (closing_ && queued_ == 0) {
    // Finished. A client that ended while still moving is braked to rest along its direction.
    End();
    if (AtRest(commanded)) {
      cycle->transition = StreamCycle::Transition::kIdle;
      cycle->reason = "stream finished";
    } else {
      cycle->transition = StreamCycle::Transition::kStopping;
      cycle->reason = "stream finished while moving: braking";
      cycle->has_setpoint = true;
      BrakeStepInto(commanded, limits_, cycle_s, &cycle->setpoint);
      cycle->source = StreamCycle::Source::kBraking;
    }
    return;
  } else {
    ++stalled_;
    cycle->stall = true;
    if (!closing_ && stalled_ > stall_cycles_) {
      cycle->transition = StreamCycle::Transition::kFault;
      cycle->reason = absl::StrCat("setpoint stream stalled for ", stalled_,
                                   " cycles: no setpoint for more than the stall limit of ",
                                   stall_cycles_, " cycles, the watchdog halted the arm");
      End();
      return;
    }
    // Bridging the missing slot. Standing still while moving would be an instantaneous stop,
    // itself over the acceleration limits, and would leave the next setpoint to be checked from
    // rest; braking along the current direction keeps the commanded motion within the limits
    // and gives the next setpoint a well-defined state to be checked against. At rest nothing
    // needs sending (the drives hold the last setpoint).
    if (!AtRest(commanded)) {
      cycle->has_setpoint = true;
      BrakeStepInto(commanded, limits_, cycle_s, &cycle->setpoint);
      cycle->source = StreamCycle::Source::kBridging;
    }
  }
  cycle->slot = next_slot_;
  cycle->generation = generation_;
  ++next_slot_;
}

void SetpointStream::SlotDone(int64_t slot, int64_t generation) {
  if (!open_ || generation != generation_) return;
  settled_ = true;
  settled_slot_ = slot;
}

}  // namespace vrc::machine
