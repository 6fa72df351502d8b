#include "internal/canbus/counting_bus.h"

#include <utility>

namespace vrc::canbus {

CountingBus::CountingBus(std::unique_ptr<CanBus> inner) : inner_(std::move(inner)) {}

absl::Status CountingBus::Send(const CanFrame& frame) {
  absl::Status s = inner_->Send(frame);
  (s.ok() ? sent_ : errors_).fetch_add(1, std::memory_order_relaxed);
  return s;
}

absl::StatusOr<TimedFrame> CountingBus::Receive(absl::Duration timeout) {
  return inner_->Receive(timeout);
}

}  // namespace vrc::canbus
