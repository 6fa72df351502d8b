// CountingBus: a CanBus that passes everything to the bus it wraps and counts the frames sent
// and the sends that failed, for the machine box's metrics.
//
// Thread-safety: as the wrapped bus; the counters may be read from any thread at any time.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>

#include "internal/canbus/can_bus.h"

namespace vrc::canbus {

class CountingBus final : public CanBus {
 public:
  explicit CountingBus(std::unique_ptr<CanBus> inner);

  const std::string& name() const override { return inner_->name(); }
  absl::Status Send(const CanFrame& frame) override;
  absl::StatusOr<TimedFrame> Receive(absl::Duration timeout) override;
  void Close() override { inner_->Close(); }

  uint64_t sent() const { return sent_.load(std::memory_order_relaxed); }      // successful sends
  uint64_t errors() const { return errors_.load(std::memory_order_relaxed); }  // failed sends

 private:
  std::unique_ptr<CanBus> inner_;
  std::atomic<uint64_t> sent_{0}, errors_{0};
};

}  // namespace vrc::canbus
