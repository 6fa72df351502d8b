#include "internal/canbus/virtual_bus.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "internal/common/mutex.h"

namespace vrc::canbus {

namespace {

// An endpoint's receive queue: a ring that grows (doubling) up to its capacity and then keeps
// its storage, so that a steady flow of frames allocates nothing (a std::deque allocates and
// frees a block every few hundred frames; the box's cycle sends and receives through here).
class FrameRing {
 public:
  size_t size() const { return count_; }
  bool empty() const { return count_ == 0; }
  const TimedFrame& front() const { return slots_[head_]; }
  void pop_front() {
    head_ = (head_ + 1) % slots_.size();
    --count_;
  }
  void clear() {
    head_ = 0;
    count_ = 0;
  }
  // Requires size() < capacity (the caller drops the oldest first).
  void push_back(const TimedFrame& frame, size_t capacity) {
    if (count_ == slots_.size()) Grow(capacity);
    slots_[(head_ + count_) % slots_.size()] = frame;
    ++count_;
  }

 private:
  void Grow(size_t capacity) {
    std::vector<TimedFrame> bigger(std::min(capacity, std::max<size_t>(64, 2 * slots_.size())));
    for (size_t i = 0; i < count_; ++i) bigger[i] = slots_[(head_ + i) % slots_.size()];
    slots_.swap(bigger);
    head_ = 0;
  }

  std::vector<TimedFrame> slots_;
  size_t head_ = 0;
  size_t count_ = 0;
};

// An endpoint's and a listener's state are guarded by their bus's BusState::mu; `mu` points at
// it, so that the analysis can name that lock from here. Where a function holds it as the bus's
// `mu`, `x->mu->AssertHeld()` tells the analysis that it is the same lock.
struct EndpointState {
  EndpointState(Mutex* bus_mu, size_t capacity) : mu(bus_mu), capacity_frames(capacity) {}
  Mutex* const mu;  // the bus's
  const size_t capacity_frames;
  FrameRing queue ABSL_GUARDED_BY(mu);
  bool closed ABSL_GUARDED_BY(mu) = false;
  CondVar cv;  // notified (with mu held) on a new frame or Close
};

struct ListenerEntry {
  ListenerEntry(Mutex* bus_mu, int listener_id, VirtualBus::Listener listener)
      : mu(bus_mu), id(listener_id), fn(std::move(listener)) {}
  Mutex* const mu;  // the bus's
  const int id;
  const VirtualBus::Listener fn;
  bool removed ABSL_GUARDED_BY(mu) = false;
};

// The medium itself, shared by the VirtualBus and its endpoints (so an endpoint destroyed after
// its bus stays safe).
struct BusState {
  explicit BusState(std::string n) : name(std::move(n)) {}

  const std::string name;

  // Serialises senders, so every endpoint queues frames and every listener sees them in one
  // order. Held while listeners run; never taken while `mu` is held.
  Mutex send_mu;
  // The thread delivering a frame to the listeners (holding send_mu), so that a listener's
  // RemoveListener does not wait for itself and a listener's Send fails instead of deadlocking.
  std::atomic<std::thread::id> delivering{};
  // The listeners one Send calls, kept between sends so that a send allocates nothing.
  std::vector<std::shared_ptr<ListenerEntry>> to_call ABSL_GUARDED_BY(send_mu);

  // Guards everything below, and the endpoints' and listeners' state.
  mutable Mutex mu;
  std::vector<std::shared_ptr<EndpointState>> endpoints ABSL_GUARDED_BY(mu);
  std::map<int, std::shared_ptr<ListenerEntry>> listeners ABSL_GUARDED_BY(mu);
  int next_listener_id ABSL_GUARDED_BY(mu) = 1;
  uint64_t frames_sent ABSL_GUARDED_BY(mu) = 0;
  uint64_t frames_dropped ABSL_GUARDED_BY(mu) = 0;

  // Queues `frame` at every open endpoint but `except` (nullptr: all of them).
  void QueueAt(const TimedFrame& frame, const EndpointState* except)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    ++frames_sent;
    for (const auto& ep : endpoints) {
      if (ep.get() == except) continue;
      ep->mu->AssertHeld();  // this bus's mu
      if (ep->capacity_frames == 0) {
        ++frames_dropped;
        continue;
      }
      if (ep->queue.size() >= ep->capacity_frames) {
        // A real controller overwrites its oldest unread frame on overrun; keeping the newest
        // also keeps the freshest drive state.
        ep->queue.pop_front();
        ++frames_dropped;
      }
      ep->queue.push_back(frame, ep->capacity_frames);
      ep->cv.NotifyOne();  // one receiving thread per endpoint
    }
  }

  absl::Status Send(const CanFrame& frame, const EndpointState* from)
      ABSL_LOCKS_EXCLUDED(send_mu, mu) {
    if (delivering.load() == std::this_thread::get_id()) {
      return absl::FailedPreconditionError(absl::StrCat(
          "a listener of virtual CAN bus '", name,
          "' sent through an endpoint of the same bus; a listener answers with Inject()"));
    }
    MutexLock send_lock(&send_mu);
    TimedFrame timed{frame, absl::Now()};
    to_call.clear();
    {
      MutexLock lock(&mu);
      from->mu->AssertHeld();  // this bus's mu
      if (from->closed) {
        return absl::CancelledError(
            absl::StrCat("endpoint of virtual CAN bus '", name, "' is closed"));
      }
      QueueAt(timed, from);
      to_call.reserve(listeners.size());
      for (const auto& [id, entry] : listeners) to_call.push_back(entry);
    }
    delivering.store(std::this_thread::get_id());
    for (const auto& entry : to_call) {
      {
        MutexLock lock(&mu);
        entry->mu->AssertHeld();       // this bus's mu
        if (entry->removed) continue;  // removed by an earlier listener of this frame
      }
      entry->fn(timed);
    }
    delivering.store(std::thread::id());
    to_call.clear();
    return absl::OkStatus();
  }
};

class VirtualEndpoint final : public CanBus {
 public:
  VirtualEndpoint(std::shared_ptr<BusState> bus, std::shared_ptr<EndpointState> state)
      : bus_(std::move(bus)), state_(std::move(state)) {}
  ~VirtualEndpoint() override { Close(); }

  const std::string& name() const override { return bus_->name; }

  absl::Status Send(const CanFrame& frame) override {
    if (absl::Status s = ValidateFrame(frame); !s.ok()) return s;
    return bus_->Send(frame, state_.get());
  }

  absl::StatusOr<TimedFrame> Receive(absl::Duration timeout) override {
    MutexLock lock(&bus_->mu);
    state_->mu->AssertHeld();  // bus_->mu
    // Beyond ~100 years a steady_clock deadline would overflow: wait without one.
    if (timeout >= absl::Hours(24 * 365 * 100)) {
      while (state_->queue.empty() && !state_->closed) state_->cv.Wait(state_->mu);
    } else if (timeout > absl::ZeroDuration()) {
      const auto deadline = std::chrono::steady_clock::now() + absl::ToChronoNanoseconds(timeout);
      while (state_->queue.empty() && !state_->closed) {
        if (!state_->cv.WaitUntil(state_->mu, deadline)) break;
      }
    }
    if (state_->closed) {
      return absl::CancelledError(
          absl::StrCat("endpoint of virtual CAN bus '", bus_->name, "' is closed"));
    }
    if (state_->queue.empty()) {
      return absl::DeadlineExceededError(absl::StrCat("no CAN frame on virtual bus '", bus_->name,
                                                      "' within ", absl::FormatDuration(timeout)));
    }
    TimedFrame frame = state_->queue.front();
    state_->queue.pop_front();
    return frame;
  }

  void Close() override {
    MutexLock lock(&bus_->mu);
    state_->mu->AssertHeld();  // bus_->mu
    if (state_->closed) return;
    state_->closed = true;
    state_->queue.clear();
    auto& eps = bus_->endpoints;
    for (auto it = eps.begin(); it != eps.end(); ++it) {
      if (it->get() == state_.get()) {
        eps.erase(it);
        break;
      }
    }
    state_->cv.NotifyAll();
  }

 private:
  const std::shared_ptr<BusState> bus_;
  const std::shared_ptr<EndpointState> state_;
};

}  // namespace

struct VirtualBus::Impl {
  std::shared_ptr<BusState> bus;
};

VirtualBus::VirtualBus(std::string name)
    : impl_(std::make_unique<Impl>(Impl{std::make_shared<BusState>(std::move(name))})) {}

VirtualBus::~VirtualBus() = default;

std::unique_ptr<CanBus> VirtualBus::Attach(size_t queue_frames) {
  auto state = std::make_shared<EndpointState>(&impl_->bus->mu, queue_frames);
  {
    MutexLock lock(&impl_->bus->mu);
    impl_->bus->endpoints.push_back(state);
  }
  return std::make_unique<VirtualEndpoint>(impl_->bus, std::move(state));
}

int VirtualBus::AddListener(Listener listener) {
  MutexLock lock(&impl_->bus->mu);
  const int id = impl_->bus->next_listener_id++;
  impl_->bus->listeners.emplace(
      id, std::make_shared<ListenerEntry>(&impl_->bus->mu, id, std::move(listener)));
  return id;
}

void VirtualBus::RemoveListener(int id) {
  {
    MutexLock lock(&impl_->bus->mu);
    auto it = impl_->bus->listeners.find(id);
    if (it == impl_->bus->listeners.end()) return;
    it->second->mu->AssertHeld();  // impl_->bus->mu
    it->second->removed = true;
    impl_->bus->listeners.erase(it);
  }
  // A delivery in another thread may be calling this listener right now; waiting for the send
  // lock waits for that delivery to end, so the listener is not running once we return. From a
  // listener itself (the delivering thread), `removed` already stops later calls.
  if (impl_->bus->delivering.load() != std::this_thread::get_id()) {
    MutexLock send_lock(&impl_->bus->send_mu);
  }
}

absl::Status VirtualBus::Inject(const CanFrame& frame) {
  if (absl::Status s = ValidateFrame(frame); !s.ok()) return s;
  TimedFrame timed{frame, absl::Now()};
  MutexLock lock(&impl_->bus->mu);
  impl_->bus->QueueAt(timed, nullptr);
  return absl::OkStatus();
}

const std::string& VirtualBus::name() const { return impl_->bus->name; }

uint64_t VirtualBus::frames_sent() const {
  MutexLock lock(&impl_->bus->mu);
  return impl_->bus->frames_sent;
}

uint64_t VirtualBus::frames_dropped() const {
  MutexLock lock(&impl_->bus->mu);
  return impl_->bus->frames_dropped;
}

}  // namespace vrc::canbus
