// The Schunk/AMTEC PowerCube ("M5") CAN protocol: pure encoding and decoding of frames, no I/O.
//
// What is here is the protocol as the public libm5api sources (Schunk's "Drivers for Amtec M5
// Protocol Electronics V4": ProtocolCommands.h, ModuleErrors.h, ProtocolDevice.cpp, Device.cpp)
// define it. All frames are classic CAN with 11-bit identifiers:
//
//   host -> module  GET  0x0C0 + id   queries:   [GETPARAM 0x0A, param id]
//   host -> module  SET  0x0E0 + id   commands:  [cmd] (RESET, HOME, HALT),
//                                                [SETPARAM 0x08, param id, value LE],
//                                                [SETMOVE 0x0B, motion type, value LE, ...]
//   module -> host  ACK  0x0A0 + id   answers:   the command byte and (for GET/SET/SETMOVE) the
//                                                param/motion byte echoed, then the value
//   host -> all     ALL  0x100        broadcast: [cmd, 0x00] (RESET, HOME, HALT, WATCHDOG 0x07,
//                                                SAVEPOS 0x0E, STARTMOVE 0x0F)
//
// Values are little-endian: float32 (IEEE 754) for the F* parameters and motions, uint32 for
// state and config words, uint16 for the step time in ms. Positions are in the module's units
// (rad for rotary modules, m for linear ones).
//
// A step (the machine box's setpoint) is [0x0B, 0x06 FSTEP, float32 position, uint16 time_ms]
// (8 bytes); its "extended" form FSTEP_EXT 0x10 is answered with the position and a short state.
// With the module's SYNC_MOTION config bit set, a step is buffered until the STARTMOVE broadcast.
//
// Module ids: libm5api addresses 0..31 and scans 1..31 for modules; ids here are 1..31 (id 0
// would put a module's GET/SET/ACK ids on the group bases themselves).
//
// Not confirmed from the public sources, chosen as the libm5api structure implies (the library
// only checks the first two answer bytes of these):
//  - the acknowledge of SETPARAM and of a plain (non-extended) SETMOVE is [cmd, param/motion]
//    (2 bytes); of RESET/HOME/HALT sent to one module it is [cmd] (1 byte);
//  - broadcasts are not acknowledged (libm5api's writeAll reads no answer);
//  - the module reports a watchdog timeout with the COMM_ERROR state bit (besides ERROR).
//
// Thread-safety: every function is pure (safe from any thread).
#pragma once

#include <array>
#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "internal/canbus/can_bus.h"

namespace vrc::drives::powercube {

// CAN identifier bases (the module id is added) and the broadcast identifier.
inline constexpr uint32_t kAckBase = 0x0A0;    // answers, module -> host
inline constexpr uint32_t kStateBase = 0x060;  // unsolicited state messages (not used here)
inline constexpr uint32_t kGetBase = 0x0C0;    // queries, host -> module
inline constexpr uint32_t kSetBase = 0x0E0;    // commands, host -> module
inline constexpr uint32_t kBroadcastId = 0x100;

inline constexpr int kMinModuleId = 1;
inline constexpr int kMaxModuleId = 31;

// Byte 0 of every frame.
enum class Command : uint8_t {
  kReset = 0x00,  // clear the error state (and HALT)
  kHome = 0x01,   // start homing
  kHalt = 0x02,   // stop at once; motion commands are ignored until RESET
  kWatchdog = 0x07,
  kSetParam = 0x08,
  kGetParam = 0x0A,
  kSetMove = 0x0B,
  kSavePos = 0x0E,
  kStartMove = 0x0F,  // starts the buffered motion of every module in sync-motion mode
};

// Byte 1 of a SETMOVE frame.
enum class MotionType : uint8_t {
  kFRamp = 0x04,     // [pos f32]: ramp to the position with the ramp velocity/acceleration
  kFStep = 0x06,     // [pos f32, time_ms u16]: reach the position in the time
  kFVel = 0x07,      // [vel f32]
  kFRampExt = 0x0E,  // as kFRamp, answered with position, short state and DIO
  kFStepExt = 0x10,  // as kFStep, answered with position, short state and DIO
  kFVelExt = 0x11,   // as kFVel, answered with position, short state and DIO
};

// Byte 1 of a GETPARAM/SETPARAM frame (the subset the drives use; libm5api's PARID_*).
enum class Param : uint8_t {
  kDefVersion = 0x1D,       // u16, read: firmware version
  kActState = 0x27,         // u32, read: the state word (state_bits)
  kActConfig = 0x39,        // u32, read/write: the config word (config_bits)
  kActFPos = 0x3C,          // f32, read: actual position
  kActFVel = 0x41,          // f32, read: actual velocity
  kActFMinPos = 0x45,       // f32, read/write: minimum position
  kActFMaxPos = 0x46,       // f32, read/write: maximum position
  kActFMaxVel = 0x48,       // f32, read/write: maximum velocity
  kActFMaxAcc = 0x4A,       // f32, read/write: maximum acceleration
  kActFPosStateDio = 0x62,  // read: [pos f32, short state u8, DIO u8]
};

// The 32-bit state word (PARID_ACT_STATE), libm5api's STATEID_MOD_*.
namespace state_bits {
inline constexpr uint32_t kError = 0x00000001;  // generic error flag: RESET needed
inline constexpr uint32_t kHome = 0x00000002;   // homed
inline constexpr uint32_t kHalt = 0x00000004;   // halted: motion commands not processed
inline constexpr uint32_t kPowerFault = 0x00000008;
inline constexpr uint32_t kTowError = 0x00000010;   // following (tow) error
inline constexpr uint32_t kCommError = 0x00000020;  // communication error (watchdog)
inline constexpr uint32_t kSwR = 0x00000040;
inline constexpr uint32_t kSw1 = 0x00000080;
inline constexpr uint32_t kSw2 = 0x00000100;
inline constexpr uint32_t kBrakeActive = 0x00000200;
inline constexpr uint32_t kCurLimit = 0x00000400;
inline constexpr uint32_t kMotion = 0x00000800;
inline constexpr uint32_t kRampAcc = 0x00001000;
inline constexpr uint32_t kRampSteady = 0x00002000;
inline constexpr uint32_t kRampDec = 0x00004000;
inline constexpr uint32_t kRampEnd = 0x00008000;
inline constexpr uint32_t kInProgress = 0x00010000;
inline constexpr uint32_t kFullBuffer = 0x00020000;
inline constexpr uint32_t kPowVoltErr = 0x00040000;
inline constexpr uint32_t kPowFetTemp = 0x00080000;
inline constexpr uint32_t kPowWdgTemp = 0x00100000;
inline constexpr uint32_t kPowShortCur = 0x00200000;
inline constexpr uint32_t kPowHallErr = 0x00400000;
inline constexpr uint32_t kPowIntegralErr = 0x00800000;
inline constexpr uint32_t kCpuOverload = 0x01000000;
inline constexpr uint32_t kBeyondHard = 0x02000000;  // beyond a hard (switch) limit
inline constexpr uint32_t kBeyondSoft = 0x04000000;  // beyond the min/max position
}  // namespace state_bits

// The 8-bit short state of extended answers (libm5api's charStateToLongState).
namespace short_state_bits {
inline constexpr uint8_t kError = 0x01;
inline constexpr uint8_t kSwR = 0x02;
inline constexpr uint8_t kSw1 = 0x04;
inline constexpr uint8_t kSw2 = 0x08;
inline constexpr uint8_t kMotion = 0x10;
inline constexpr uint8_t kRampEnd = 0x20;
inline constexpr uint8_t kInProgress = 0x40;
inline constexpr uint8_t kFullBuffer = 0x80;
}  // namespace short_state_bits

// The 32-bit config word (PARID_ACT_CONFIG), the bits the drives use (CONFIGID_MOD_*).
namespace config_bits {
inline constexpr uint32_t kWatchdogEnable = 0x01000000;
inline constexpr uint32_t kSyncMotion = 0x08000000;  // steps wait for STARTMOVE
}  // namespace config_bits

// ---- Host -> module frames. Every module-addressed encoder returns INVALID_ARGUMENT naming the
// id when it is outside [kMinModuleId, kMaxModuleId].

absl::Status ValidateModuleId(int module_id);

// RESET / HOME / HALT to one module: SET 0x0E0+id, [cmd] (1 byte).
absl::StatusOr<canbus::CanFrame> EncodeReset(int module_id);
absl::StatusOr<canbus::CanFrame> EncodeHome(int module_id);
absl::StatusOr<canbus::CanFrame> EncodeHalt(int module_id);

// GET 0x0C0+id, [0x0A, param] (2 bytes).
absl::StatusOr<canbus::CanFrame> EncodeGetParam(int module_id, Param param);

// SET 0x0E0+id, [0x08, param, value LE] (6 bytes). The float form also rejects a non-finite
// value (INVALID_ARGUMENT naming it).
absl::StatusOr<canbus::CanFrame> EncodeSetParamFloat(int module_id, Param param, float value);
absl::StatusOr<canbus::CanFrame> EncodeSetParamU32(int module_id, Param param, uint32_t value);

// SET 0x0E0+id, [0x0B, 0x06 (or 0x10 when `extended`), position f32, time_ms u16] (8 bytes).
// INVALID_ARGUMENT for a bad id or a non-finite position.
absl::StatusOr<canbus::CanFrame> EncodeStep(int module_id, float position, uint16_t time_ms,
                                            bool extended = false);

// The step time of a cycle in whole ms, rounded to nearest: INVALID_ARGUMENT naming the duration
// when it rounds to 0 ms or to more than 65535 ms (the u16 field).
absl::StatusOr<uint16_t> StepTimeMs(absl::Duration step);

// Broadcasts on 0x100, [cmd, 0x00] (2 bytes).
canbus::CanFrame BroadcastReset();
canbus::CanFrame BroadcastHome();
canbus::CanFrame BroadcastHalt();
canbus::CanFrame BroadcastWatchdog();
canbus::CanFrame BroadcastStartMove();

// ---- Module -> host frames (answers), as a module sends them (the simulated modules use these).

// ACK 0x0A0+id, [cmd] (RESET/HOME/HALT).
absl::StatusOr<canbus::CanFrame> EncodeCommandAck(int module_id, Command command);
// ACK 0x0A0+id, [cmd, sub] (SETPARAM's param, plain SETMOVE's motion type).
absl::StatusOr<canbus::CanFrame> EncodeAck2(int module_id, Command command, uint8_t sub);
// ACK 0x0A0+id, [0x0A, param, value LE] (6 bytes for f32/u32, 4 for u16).
absl::StatusOr<canbus::CanFrame> EncodeParamAnswerFloat(int module_id, Param param, float value);
absl::StatusOr<canbus::CanFrame> EncodeParamAnswerU32(int module_id, Param param, uint32_t value);
absl::StatusOr<canbus::CanFrame> EncodeParamAnswerU16(int module_id, Param param, uint16_t value);
// ACK 0x0A0+id, [cmd, sub, position f32, short state, DIO] (8 bytes): the answer to
// GETPARAM FPOSSTATEDIO and to the *_EXT motions.
absl::StatusOr<canbus::CanFrame> EncodeExtendedAnswer(int module_id, Command command, uint8_t sub,
                                                      float position, uint8_t short_state,
                                                      uint8_t dio);

// ---- Decoding.

// A frame sent to modules (GET, SET or broadcast), as a module sees it.
struct Request {
  bool broadcast = false;  // on kBroadcastId; module_id is 0 then
  bool query = false;      // on the GET base (else SET or broadcast)
  int module_id = 0;
  Command command = Command::kReset;  // byte 0 (may be a value this enum does not name)
  uint8_t sub = 0;                    // byte 1 (param id or motion type), 0 when absent
  uint8_t dlc = 0;
  std::array<uint8_t, 8> data{};

  // Little-endian values at a byte offset; 0 when the frame is too short (check dlc first).
  float F32At(int offset) const;
  uint32_t U32At(int offset) const;
  uint16_t U16At(int offset) const;
};

// INVALID_ARGUMENT (naming the id or dlc) for an extended-id frame, an id that is not GET/SET of
// a module 1..31 nor the broadcast, or an empty frame.
absl::StatusOr<Request> DecodeRequest(const canbus::CanFrame& frame);

// A frame from a module (ACK base).
struct Answer {
  int module_id = 0;
  Command command = Command::kReset;  // byte 0
  uint8_t sub = 0;                    // byte 1, 0 when absent
  uint8_t dlc = 0;
  std::array<uint8_t, 8> data{};
};

// INVALID_ARGUMENT (naming the id or dlc) for an extended-id frame, an id outside
// 0x0A1..0x0BF, or an empty frame.
absl::StatusOr<Answer> DecodeAnswer(const canbus::CanFrame& frame);

// The value of a GETPARAM answer for `param`. INVALID_ARGUMENT naming what differs when the
// answer is not GETPARAM, is for another param, or is too short for the value.
absl::StatusOr<float> ParamFloat(const Answer& answer, Param param);
absl::StatusOr<uint32_t> ParamU32(const Answer& answer, Param param);
absl::StatusOr<uint16_t> ParamU16(const Answer& answer, Param param);

struct ExtendedAnswer {
  float position = 0;
  uint8_t short_state = 0;
  uint8_t dio = 0;
};
// The 8-byte form of a GETPARAM FPOSSTATEDIO answer or a SETMOVE *_EXT acknowledge.
// INVALID_ARGUMENT when `answer` is neither, or shorter than 8 bytes.
absl::StatusOr<ExtendedAnswer> DecodeExtended(const Answer& answer);

// Whether `answer` acknowledges `command` (and, for SETPARAM/SETMOVE, `sub`).
bool IsAckOf(const Answer& answer, Command command, uint8_t sub = 0);

// The state word, decoded.
struct ModuleStatus {
  bool error = false;  // ERROR bit: RESET needed
  bool homed = false;
  bool halted = false;
  bool moving = false;       // MOTION bit
  bool ramp_end = false;     // RAMP_END bit: the last motion has ended
  std::string fault_reason;  // FaultReason(state)
};
ModuleStatus DecodeState(uint32_t state);

// The set error bits by name, comma-separated: "watchdog timeout" (COMM_ERROR), "position
// limit" (BEYOND_SOFT), "hard limit" (BEYOND_HARD), "following error" (TOW_ERROR), "power
// fault", "voltage error", "FET temperature", "winding temperature", "short circuit", "hall
// sensor error", "integral error", "CPU overload"; "error" when only the ERROR bit is set; ""
// when ERROR is clear.
std::string FaultReason(uint32_t state);

// The short state <-> state word (the short form has ERROR, SWR, SW1, SW2, MOTION, RAMP_END,
// INPROGRESS, FULLBUFFER; other bits are lost).
uint32_t ShortStateToLong(uint8_t short_state);
uint8_t LongStateToShort(uint32_t state);

}  // namespace vrc::drives::powercube
