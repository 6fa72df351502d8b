// The setpoint-stream protocol of the motion controller (motion_controller.h, "Streams"): the
// queue of setpoints a client sends ahead, their cycle slots, the stalls (a slot whose setpoint
// has not arrived) and the stall watchdog, and the state a setpoint is checked against when it
// arrives.
//
// Sequence numbers are cycle slots: the first setpoint queued is played in the first PlanCycle
// after it arrived, setpoint first + n in the n-th PlanCycle after that. A slot whose setpoint is
// missing is a stall: while the commanded motion moves, the slot is bridged by one BrakeStep; at
// rest nothing is sent. More than stall_cycles consecutive stalls while the stream is not closed
// trip the watchdog. A setpoint for a slot already over is late (counted by the caller, not
// played).
//
// Units: joint frame (rad or m), seconds.
// Thread-safety: none; a pure state machine (no threads, no clock: times are passed in). The
// controller calls it with its lock held.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "internal/common/clock.h"
#include "internal/machine/machine_config.h"
#include "internal/machine/setpoint_check.h"
#include "internal/model/robot_model.h"

namespace vrc::machine {

enum class PushOutcome {
  kQueued,  // will be played in its cycle
  kLate,    // its cycle is over: counted, not played
};

// A stream setpoint waiting for its slot.
struct QueuedSetpoint {
  int64_t sequence = 0;
  Eigen::VectorXd positions;  // joint frame
  MonoTime client_send_time{};
  MonoTime received{};  // when Push took it
};

// The queued setpoint a cycle plays (its positions are StreamCycle::setpoint).
struct PlayedSetpoint {
  int64_t sequence = 0;
  MonoTime client_send_time{};
  MonoTime received{};
};

// What one cycle does for the stream (SetpointStream::PlanCycle). The cycle's form fills one
// kept across cycles: setpoint keeps its storage, so a cycle allocates nothing (only a
// transition's reason is a new string).
struct StreamCycle {
  enum class Transition {
    kNone,      // the stream goes on
    kIdle,      // it ended at rest
    kStopping,  // it ended while moving: `setpoint` is the first brake step of the stop
    kFault,     // the watchdog tripped: halt, nothing sent
  };
  // What produced `setpoint`.
  enum class Source {
    kNone,
    kPlayed,    // the queued setpoint `played`
    kBraking,   // the first brake step of a stream that finished while moving
    kBridging,  // braking through the missing setpoint of slot `slot`
  };
  // To send this cycle (joint frame), when has_setpoint: the played setpoint or a brake step.
  bool has_setpoint = false;
  Eigen::VectorXd setpoint;
  bool first = false;  // the stream's first setpoint: checked for its position only
  Source source = Source::kNone;
  int stalled_before = 0;                // kPlayed: the missing setpoints bridged before it
  std::optional<PlayedSetpoint> played;  // the queued setpoint `setpoint` plays
  std::optional<int64_t> slot;           // the slot this cycle serves (played or bridged)
  int64_t generation = 0;                // of the stream that slot belongs to
  bool stall = false;                    // the slot's setpoint was missing
  Transition transition = Transition::kNone;
  std::string reason;  // of the transition ("stream closed", the watchdog's fault, ...)

  // What `setpoint` is, for the safety check's message: "stream setpoint 7", "stream braking",
  // "braking through the missing stream setpoint 8", ... Built on demand (it allocates).
  std::string what() const;
  // Back to "nothing this cycle", keeping the setpoint's storage.
  void Clear();
};

class SetpointStream {
 public:
  // `limits` are the enforced ones (joint order of config.joints); the config gives the joint
  // names, cycle, safety and start tolerances, max_stream_queue and stall_cycles.
  SetpointStream(const MachineConfig& config, std::vector<model::JointLimits> limits);

  // A new stream (the previous one, if any, is dropped), numbered by generation().
  void Open();
  // No more setpoints will come: the queued ones play, then the stream ends.
  void Close();
  // Drops the stream (stop, fault, cancel): nothing is open after it.
  void End();

  bool open() const { return open_; }
  bool closing() const { return closing_; }
  // Its first setpoint was played (PlanCycle).
  bool started() const { return started_; }
  int queued() const { return static_cast<int>(queued_); }
  // The number of the open (or last) stream: 1 for the first Open.
  int64_t generation() const { return generation_; }

  // Queues the setpoint for slot `sequence`, received at `now`. `commanded` is the controller's
  // commanded motion after the last cycle, `measured` the measured position (the first setpoint
  // must start within start_tolerance of it). Requires open(). Errors, each leaving the stream as
  // it was: FAILED_PRECONDITION "setpoint 7: the stream is closed" and the start check's
  // ("joint 'a1': stream starts at ..."); INVALID_ARGUMENT for a wrong joint count, a sequence not
  // after the last one received ("setpoint sequence 7 is a duplicate", "... is not after 7"), a
  // position outside the limits or not finite, or a velocity or acceleration over the limits when
  // the state before its slot is known ("setpoint 8: joint 'a1' velocity ..."; after a stall it
  // says the arm was braked); RESOURCE_EXHAUSTED when max_stream_queue setpoints wait. kLate for
  // a slot already over (its sequence still counts as received).
  absl::StatusOr<PushOutcome> Push(int64_t sequence, absl::Span<const double> positions,
                                   MonoTime client_send_time, MonoTime now,
                                   const CommandHistory& commanded,
                                   const Eigen::VectorXd& measured);

  // The stream's part of one cycle, from the commanded motion after the last cycle. Requires
  // open(). Not started and nothing queued: nothing (or, when closing, kIdle "stream closed").
  // Otherwise the cycle serves the next slot: its setpoint plays, or it is a stall (bridged by a
  // brake step while `commanded` moves; kFault naming the stall count when the watchdog trips);
  // a closing stream with nothing left ends (kIdle "stream finished" at rest, else kStopping with
  // a brake step). The stream is dropped (End) with every transition.
  StreamCycle PlanCycle(const CommandHistory& commanded);
  // The same into `cycle` (cleared first), for the controller's cycle: no allocation in steady
  // state (a played or bridged slot; a transition allocates its reason).
  void PlanCycle(const CommandHistory& commanded, StreamCycle* cycle);

  // The cycle serving `slot` of stream `generation` finished: the controller's commanded motion
  // is now the state at the end of that slot, which Push checks the next slot's setpoint
  // against. Ignored when that stream is no longer open.
  void SlotDone(int64_t slot, int64_t generation);

 private:
  const std::vector<model::JointLimits> limits_;
  std::vector<std::string> joint_names_;
  const StepCheckOptions step_options_;
  const double start_tolerance_;
  const int max_queue_;
  const int stall_cycles_;

  bool open_ = false;
  bool closing_ = false;
  bool started_ = false;
  int64_t next_slot_ = 0;  // sequence of the next cycle's setpoint, once started
  bool any_received_ = false;
  int64_t last_received_ = 0;  // highest sequence received
  // The queue: a ring of slots with their positions' storage, grown by Push (up to max_queue_
  // slots, on the caller's thread) and never by PlanCycle, which only copies out of it. Queued(k)
  // is the k-th oldest, k < queued_.
  QueuedSetpoint& Queued(size_t k) { return ring_[(head_ + k) % ring_.size()]; }
  const QueuedSetpoint& Queued(size_t k) const { return ring_[(head_ + k) % ring_.size()]; }
  void PopFront();
  std::vector<QueuedSetpoint> ring_;
  size_t head_ = 0;
  size_t queued_ = 0;
  Eigen::VectorXd push_q_;  // Push's copy of the positions, checked before it is queued
  int stalled_ = 0;         // consecutive stall cycles
  int64_t generation_ = 0;
  // The commanded motion is the state at the end of slot settled_slot_ (SlotDone).
  bool settled_ = false;
  int64_t settled_slot_ = 0;
};

}  // namespace vrc::machine
