#include "internal/machinebox_service/event_queue.h"

#include <algorithm>
#include <utility>

#include "internal/common/check.h"

namespace vrc::rpc {

MachineEventQueue::MachineEventQueue(machine::MotionController& controller, int max_events)
    : controller_(controller), max_events_(static_cast<size_t>(std::max(max_events, 1))) {
  VRC_CHECK(max_events >= 1) << "max_events " << max_events;
  controller_.AddObserver(this);
}

MachineEventQueue::~MachineEventQueue() { controller_.RemoveObserver(this); }

MachineEventQueue::Event& MachineEventQueue::PushSlotLocked() {
  if (count_ == ring_.size()) {
    // Longer than ever before: a slow reader, or the first cycles. Moved, not copied: the events'
    // buffers come along.
    // Past max_events + 1 only with state changes alone, which are all kept.
    std::vector<Event> bigger(
        std::max(count_ + 1, std::min(max_events_ + 1, std::max<size_t>(8, 2 * ring_.size()))));
    for (size_t k = 0; k < count_; ++k) bigger[k] = std::move(At(k));
    ring_.swap(bigger);
    head_ = 0;
  }
  ++count_;
  return At(count_ - 1);
}

void MachineEventQueue::TrimLocked() {
  while (count_ > max_events_) {
    size_t oldest = 0;
    while (oldest < count_ && !At(oldest).is_cycle) ++oldest;
    if (oldest == count_) return;  // only state changes: they are all kept
    for (size_t k = oldest; k + 1 < count_; ++k) std::swap(At(k), At(k + 1));
    --count_;
  }
}

void MachineEventQueue::OnCycle(const machine::CycleFeedback& feedback) {
  {
    MutexLock lock(&mu_);
    Event& e = PushSlotLocked();
    e.is_cycle = true;
    e.cycle = feedback;  // vectors of the same size: no allocation once the slot was used
    TrimLocked();
  }
  cv_.NotifyOne();
}

void MachineEventQueue::OnStateChange(machine::MachineState from, machine::MachineState to,
                                      const std::string& reason) {
  {
    MutexLock lock(&mu_);
    Event& e = PushSlotLocked();
    e.is_cycle = false;
    e.from = from;
    e.to = to;
    e.reason = reason;
    TrimLocked();
  }
  cv_.NotifyOne();
}

bool MachineEventQueue::Pop(std::chrono::milliseconds timeout, Event* out) {
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  MutexLock lock(&mu_);
  while (count_ == 0) {
    if (!cv_.WaitUntil(&mu_, deadline) && count_ == 0) return false;
  }
  std::swap(*out, At(0));
  head_ = (head_ + 1) % ring_.size();
  --count_;
  return true;
}

int MachineEventQueue::queued() const {
  MutexLock lock(&mu_);
  return static_cast<int>(count_);
}

}  // namespace vrc::rpc
