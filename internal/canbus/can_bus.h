// The CAN layer of the machine box: a classic CAN 2.0 frame (11-bit standard or 29-bit extended
// id, 0..8 data bytes), a bus interface, and its backends:
//  - "virtual": an in-process medium (VirtualBus) that endpoints attach to; a frame sent by one
//    endpoint reaches every other endpoint (not the sender, as SocketCAN without
//    CAN_RAW_RECV_OWN_MSGS). Tests and the demo attach the simulated drives to it.
//  - "socketcan:IFNAME": a Linux raw CAN socket (PF_CAN/SOCK_RAW/CAN_RAW), non-blocking, with the
//    kernel's receive timestamps (SO_TIMESTAMP).
// Every frame of either backend can be recorded in candump's log format (candump.h).
//
// Times: frame timestamps are wall-clock times (what candump -l writes), as absl::Time.
//
// Thread-safety: a CanBus endpoint may be used by one sending thread and one receiving thread at
// the same time (the machine box's cycle sends while its reader receives); VirtualBus is safe
// from any thread.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"

namespace vrc::canbus {

inline constexpr uint32_t kMaxStandardId = 0x7FF;
inline constexpr uint32_t kMaxExtendedId = 0x1FFFFFFF;

struct CanFrame {
  uint32_t id = 0;        // <= kMaxStandardId, or <= kMaxExtendedId when extended
  bool extended = false;  // 29-bit identifier
  uint8_t dlc = 0;        // data length, 0..8
  std::array<uint8_t, 8> data{};

  friend bool operator==(const CanFrame& a, const CanFrame& b) {
    if (a.id != b.id || a.extended != b.extended || a.dlc != b.dlc) return false;
    for (int i = 0; i < a.dlc && i < 8; ++i) {
      if (a.data[i] != b.data[i]) return false;
    }
    return true;
  }
};

// OK, or INVALID_ARGUMENT naming the bad field and value (id too large for its format, dlc > 8).
absl::Status ValidateFrame(const CanFrame& frame);

// A frame as it was received (or, for a log, as it was seen on the bus).
struct TimedFrame {
  CanFrame frame;
  absl::Time timestamp;
};

class CanBus {
 public:
  virtual ~CanBus() = default;

  // The interface name candump writes in its log ("vcan0", "can0"; "virtual" for the virtual bus).
  virtual const std::string& name() const = 0;

  // Queues one frame for the bus without blocking. Errors: INVALID_ARGUMENT (ValidateFrame);
  // RESOURCE_EXHAUSTED when the transmit queue is full (ENOBUFS); UNAVAILABLE when the interface
  // is down or the socket failed, with the errno text.
  virtual absl::Status Send(const CanFrame& frame) = 0;

  // The next frame received, waiting at most `timeout` (0: only what is already there). Errors:
  // DEADLINE_EXCEEDED when none arrived in time; UNAVAILABLE when the bus failed; CANCELLED after
  // Close().
  virtual absl::StatusOr<TimedFrame> Receive(absl::Duration timeout) = 0;

  // Wakes a blocked Receive (it returns CANCELLED) and makes later calls fail (Send and Receive
  // return CANCELLED). Idempotent.
  virtual void Close() = 0;
};

// Opens "virtual" (a new endpoint on `virtual_bus`, which must then be non-null) or
// "socketcan:IFNAME". Errors: INVALID_ARGUMENT for another spec (naming it); UNAVAILABLE when the
// socket cannot be opened or bound (naming the interface and errno text; where the kernel lacks
// AF_CAN this says so).
class VirtualBus;
absl::StatusOr<std::unique_ptr<CanBus>> OpenBus(absl::string_view spec, VirtualBus* virtual_bus);

// Whether this kernel offers PF_CAN raw sockets (false in most containers). Tests of the
// SocketCAN backend skip with this reason when it is false.
bool SocketCanAvailable(std::string* why_not = nullptr);

// Bus budget. The time one classic data frame occupies a bus of `bitrate_bps`, worst case bit
// stuffing included (for an 11-bit id, 8 data bytes: 135 bits, 0.135 ms at 1 Mbit/s):
//   bits = 47 + 8*dlc (11-bit id) or 67 + 8*dlc (29-bit id), SOF through EOF plus the 3-bit
//          interframe space, + floor((g - 1) / 4) stuff bits over the g = 34 + 8*dlc (or
//          54 + 8*dlc) bits from SOF to the end of the CRC that bit stuffing applies to.
// 8-byte frames: 135 bits standard, 160 extended; empty: 55 and 80. A dlc above 8 counts as 8
// (classic CAN sends 8 bytes for DLC 9..15). `bitrate_bps` must be positive (a programming
// error otherwise: VRC_CHECK).
absl::Duration FrameTime(const CanFrame& frame, double bitrate_bps);

}  // namespace vrc::canbus
