// MachineEventQueue: what the motion controller's cycle thread hands to one RPC handler of the
// machine box (an ExecuteTrajectory or StreamSetpoints call, a Reset waiting for its outcome):
// the cycles' feedback and the state changes, in the order they happened.
//
// The cycle never blocks on a client and, in steady state, never allocates: the events live in a
// ring whose slots keep their storage, a cycle's feedback is copied into a slot (vectors of the
// same size: no allocation), and Pop swaps a slot with the caller's event, so the same buffers
// circulate between the queue and its reader. The ring grows (on the cycle thread) only when the
// backlog is longer than it ever was, up to max_events + 1 slots; beyond max_events the oldest
// cycle feedback is dropped, never a state change (the handler ends its call on them). A state
// change copies its reason (an allocation when it does not fit the slot's string).
//
// Thread-safety: the observer callbacks run on the cycle thread, Pop on the handler's; both are
// safe together. One reader.
#pragma once

#include <chrono>
#include <cstddef>
#include <string>
#include <vector>

#include "internal/common/mutex.h"
#include "internal/machine/motion_controller.h"

namespace vrc::rpc {

class MachineEventQueue final : public machine::MachineObserver {
 public:
  struct Event {
    bool is_cycle = false;
    machine::CycleFeedback cycle;                               // when is_cycle
    machine::MachineState from = machine::MachineState::kIdle;  // a state change: from, to
    machine::MachineState to = machine::MachineState::kIdle;
    std::string reason;
  };

  // Registers with `controller` (which must outlive the queue) until destroyed. max_events >= 1.
  MachineEventQueue(machine::MotionController& controller, int max_events);
  ~MachineEventQueue() override;
  MachineEventQueue(const MachineEventQueue&) = delete;
  MachineEventQueue& operator=(const MachineEventQueue&) = delete;

  void OnCycle(const machine::CycleFeedback& feedback) override ABSL_LOCKS_EXCLUDED(mu_);
  void OnStateChange(machine::MachineState from, machine::MachineState to,
                     const std::string& reason) override ABSL_LOCKS_EXCLUDED(mu_);

  // The next event into `out` (its storage is swapped with the queue's), waiting at most
  // `timeout` of real time (the handler waits for the cycle thread, whatever clock that runs
  // on). False when none came.
  bool Pop(std::chrono::milliseconds timeout, Event* out) ABSL_LOCKS_EXCLUDED(mu_);

  int queued() const ABSL_LOCKS_EXCLUDED(mu_);

 private:
  // The slot for a new event at the back (growing the ring when it is full).
  Event& PushSlotLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  // Over the bound, drops the oldest cycle feedback (moving it to the back, out of the queue, so
  // that its storage stays in the ring).
  void TrimLocked() ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);
  Event& At(size_t k) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_) {
    return ring_[(head_ + k) % ring_.size()];
  }

  machine::MotionController& controller_;
  const size_t max_events_;
  mutable Mutex mu_;
  CondVar cv_;
  std::vector<Event> ring_ ABSL_GUARDED_BY(mu_);
  size_t head_ ABSL_GUARDED_BY(mu_) = 0;
  size_t count_ ABSL_GUARDED_BY(mu_) = 0;
};

}  // namespace vrc::rpc
