// The virtual CAN medium: endpoints (CanBus) attach to it, and devices simulated in-process
// (the PowerCube modules of internal/drives) listen to it and answer on it.
//
// Delivery: a frame sent by an endpoint is queued at every other endpoint and handed to every
// listener, synchronously in the sender's thread, before Send returns; a listener answers with
// Inject(), which queues the answer at every endpoint. So on the virtual bus an answer is there
// as soon as the command has been sent, and a test needs no sleeps. Listeners are called without
// the bus's lock held, one frame at a time in send order (a mutex serialises senders), so a
// listener may Inject but must not Send through an endpoint of the same bus (such a Send returns
// FAILED_PRECONDITION instead of deadlocking). A listener may call AddListener/RemoveListener.
//
// Timestamps: absl::Now() when the frame was sent or injected.
//
// Endpoints (CanBus): Send queues at every other open endpoint; errors INVALID_ARGUMENT
// (ValidateFrame), CANCELLED after Close, FAILED_PRECONDITION from inside a listener. Receive
// as in CanBus (DEADLINE_EXCEEDED, CANCELLED). Close leaves the bus (frames queued there are
// discarded, later frames are not queued) and wakes a blocked Receive. Destroying an endpoint
// closes it.
//
// Allocation: a steady flow of frames allocates nothing (the receive queues are rings that keep
// their storage, the listener list of a send is reused), so the machine box's cycle on the
// virtual bus makes no heap call (cycle_alloc_test).
//
// Thread-safety: every method is safe from any thread. The bus should outlive its endpoints (an
// endpoint destroyed after it is still safe: the medium is shared, and such an endpoint only
// sees what was queued before).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "internal/canbus/can_bus.h"

namespace vrc::canbus {

class VirtualBus {
 public:
  // `name` is the interface name endpoints report (and a candump log writes).
  explicit VirtualBus(std::string name = "virtual");
  ~VirtualBus();
  VirtualBus(const VirtualBus&) = delete;
  VirtualBus& operator=(const VirtualBus&) = delete;

  // A new endpoint. Its receive queue holds at most `queue_frames` frames; when full, the oldest
  // frame is dropped and counted in frames_dropped() (a real controller's overrun). With 0, every
  // frame is dropped (and counted).
  std::unique_ptr<CanBus> Attach(size_t queue_frames = 4096);

  using Listener = std::function<void(const TimedFrame&)>;
  // Returns an id for RemoveListener. A removed listener is not called again once
  // RemoveListener has returned (called from another thread, it waits for a running delivery to
  // end). Unknown or already removed ids are ignored.
  int AddListener(Listener listener);
  void RemoveListener(int id);

  // Puts a frame on the bus from a simulated device: every endpoint receives it (listeners do
  // not). INVALID_ARGUMENT for an invalid frame.
  absl::Status Inject(const CanFrame& frame);

  const std::string& name() const;
  uint64_t frames_sent() const;     // by endpoints and Inject
  uint64_t frames_dropped() const;  // receive-queue overruns, all endpoints

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vrc::canbus
