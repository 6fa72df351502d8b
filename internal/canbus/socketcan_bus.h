// The SocketCAN backend: a Linux raw CAN socket (PF_CAN, SOCK_RAW, CAN_RAW) bound to one
// interface ("can0", "vcan0").
//  - Non-blocking: Send never waits (a full transmit queue is RESOURCE_EXHAUSTED); Receive waits
//    with ppoll() at most its timeout.
//  - Receive timestamps are the kernel's (SO_TIMESTAMP), wall-clock, as candump -l logs them.
//  - Own frames are not received (the CAN_RAW_RECV_OWN_MSGS default), as on the virtual bus.
//  - Error frames (CAN_ERR_FLAG) are received and returned as UNAVAILABLE naming their classes;
//    the socket keeps working, so the next Receive goes on with the next frame.
//  - Remote (RTR) frames are skipped: the machine box neither sends nor expects any.
//  - Close() wakes a blocked Receive through an eventfd that Receive polls beside the socket.
//
// Thread-safety: one thread may Send while another Receives; Close() is safe from any thread.
// The descriptors are closed only by the destructor, so no call ever uses a closed descriptor.
#pragma once

#include <atomic>
#include <memory>
#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/canbus/can_bus.h"

struct can_frame;  // linux/can.h

namespace vrc::canbus {

class SocketCanBus final : public CanBus {
 public:
  // Opens a raw CAN socket on `ifname`. Errors: INVALID_ARGUMENT for an empty name or one longer
  // than IFNAMSIZ - 1; UNAVAILABLE when the kernel has no AF_CAN (saying so), when the interface
  // does not exist (naming it), or when bind fails (naming the interface and the errno text).
  static absl::StatusOr<std::unique_ptr<SocketCanBus>> Open(absl::string_view ifname);

  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  // The interface name, e.g. "vcan0".
  const std::string& name() const override { return ifname_; }
  // See CanBus. Also CANCELLED after Close().
  absl::Status Send(const CanFrame& frame) override;
  absl::StatusOr<TimedFrame> Receive(absl::Duration timeout) override;
  void Close() override;

 private:
  SocketCanBus(std::string ifname, int socket_fd, int wake_fd);

  const std::string ifname_;
  const int socket_fd_;
  const int wake_fd_;  // an eventfd, readable once Close() ran
  std::atomic<bool> closed_{false};
};

// The translation between CanFrame and the kernel's struct can_frame, apart from the socket so
// that it is tested where the kernel has no AF_CAN.
namespace socketcan_internal {

// `frame` must be valid (ValidateFrame). Sets CAN_EFF_FLAG for an extended id.
void EncodeFrame(const CanFrame& frame, can_frame* raw);

// The data frame in `raw`; std::nullopt for a remote (RTR) frame, which is skipped; UNAVAILABLE
// for an error frame (CAN_ERR_FLAG), naming `ifname` and the error classes set, e.g.
// "CAN error frame on 'can0': class 0x40 (bus off)". A DLC of 9..15 reads as 8 bytes.
absl::StatusOr<std::optional<CanFrame>> DecodeFrame(const can_frame& raw, absl::string_view ifname);

}  // namespace socketcan_internal

}  // namespace vrc::canbus
