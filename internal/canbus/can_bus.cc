#include "internal/canbus/can_bus.h"

#include <algorithm>
#include <memory>
#include <string>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/canbus/socketcan_bus.h"
#include "internal/canbus/virtual_bus.h"
#include "internal/common/check.h"

namespace vrc::canbus {

absl::Status ValidateFrame(const CanFrame& frame) {
  const uint32_t max_id = frame.extended ? kMaxExtendedId : kMaxStandardId;
  if (frame.id > max_id) {
    return absl::InvalidArgumentError(
        absl::StrFormat("CAN frame id 0x%X is too large for a %s frame (at most 0x%X)", frame.id,
                        frame.extended ? "29-bit extended" : "11-bit standard", max_id));
  }
  if (frame.dlc > 8) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "CAN frame dlc %d (id 0x%X) is more than 8 data bytes", frame.dlc, frame.id));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<CanBus>> OpenBus(absl::string_view spec, VirtualBus* virtual_bus) {
  constexpr absl::string_view kSocketCanPrefix = "socketcan:";
  if (spec == "virtual") {
    if (virtual_bus == nullptr) {
      return absl::InvalidArgumentError(
          "CAN bus spec 'virtual' needs a VirtualBus to attach to, and none was given");
    }
    return virtual_bus->Attach();
  }
  if (absl::StartsWith(spec, kSocketCanPrefix)) {
    const absl::string_view ifname = spec.substr(kSocketCanPrefix.size());
    auto bus = SocketCanBus::Open(ifname);
    if (!bus.ok()) return bus.status();
    return std::unique_ptr<CanBus>(std::move(bus).value());
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown CAN bus spec '", spec, "' (expected 'virtual' or 'socketcan:IFNAME')"));
}

// The classic CAN data frame, field by field (ISO 11898-1):
//   SOF 1 | identifier 11 | RTR 1 | IDE 1 | r0 1 | DLC 4 | data 8*n | CRC 15   -> 34 + 8n bits
//   extended: SOF 1 | base id 11 | SRR 1 | IDE 1 | id ext 18 | RTR 1 | r1 1 | r0 1 | DLC 4 |
//             data 8*n | CRC 15                                                 -> 54 + 8n bits
// followed by CRC delimiter 1, ACK slot 1, ACK delimiter 1, EOF 7 and the interframe space 3
// (13 bits, never stuffed). So 47 + 8n bits (standard) and 67 + 8n (extended) before stuffing.
// A stuff bit follows every 5 equal bits from SOF to the end of the CRC; in the worst case the
// first stuff bit comes after 5 bits and then one after every 4 more (the stuff bit starts the
// next run), i.e. floor((g - 1) / 4) stuff bits for a stuffed region of g bits (the bound used
// in CAN schedulability analysis, Davis et al. 2007). Standard, 8 bytes: g = 98, 24 stuff bits,
// 111 + 24 = 135 bits.
absl::Duration FrameTime(const CanFrame& frame, double bitrate_bps) {
  VRC_CHECK(bitrate_bps > 0) << "CAN bitrate " << bitrate_bps << " bit/s is not positive";
  // Classic CAN sends 8 bytes for every DLC of 8..15, so a longer dlc costs what 8 does.
  const int data_bits = 8 * std::min<int>(frame.dlc, 8);
  const int stuffed_region_bits = (frame.extended ? 54 : 34) + data_bits;
  const int stuff_bits = (stuffed_region_bits - 1) / 4;
  const int bits = stuffed_region_bits + 13 + stuff_bits;
  return absl::Seconds(bits / bitrate_bps);
}

}  // namespace vrc::canbus
