#include "internal/drives/powercube_protocol.h"

#include <bit>
#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"

namespace vrc::drives::powercube {
namespace {

using canbus::CanFrame;

void PutU16(CanFrame& f, int offset, uint16_t v) {
  f.data[offset] = static_cast<uint8_t>(v & 0xFF);
  f.data[offset + 1] = static_cast<uint8_t>(v >> 8);
}

void PutU32(CanFrame& f, int offset, uint32_t v) {
  for (int i = 0; i < 4; ++i) f.data[offset + i] = static_cast<uint8_t>((v >> (8 * i)) & 0xFF);
}

// The protocol's floats are IEEE 754 single precision, little-endian on the wire whatever the
// host's byte order; bit_cast keeps the bit pattern and the shifts fix the order.
void PutF32(CanFrame& f, int offset, float v) { PutU32(f, offset, std::bit_cast<uint32_t>(v)); }

uint32_t GetU32(const std::array<uint8_t, 8>& d, int offset) {
  uint32_t v = 0;
  for (int i = 0; i < 4; ++i) v |= static_cast<uint32_t>(d[offset + i]) << (8 * i);
  return v;
}

uint16_t GetU16(const std::array<uint8_t, 8>& d, int offset) {
  return static_cast<uint16_t>(d[offset] | (d[offset + 1] << 8));
}

CanFrame Frame(uint32_t id, std::initializer_list<uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<uint8_t>(bytes.size());
  int i = 0;
  for (uint8_t b : bytes) f.data[i++] = b;
  return f;
}

uint8_t Byte(Command c) { return static_cast<uint8_t>(c); }
uint8_t Byte(Param p) { return static_cast<uint8_t>(p); }

std::string Hex2(unsigned v) { return absl::StrFormat("0x%02X", v); }

absl::StatusOr<CanFrame> ToModule(uint32_t base, int module_id,
                                  std::initializer_list<uint8_t> bytes) {
  if (absl::Status s = ValidateModuleId(module_id); !s.ok()) return s;
  return Frame(base + static_cast<uint32_t>(module_id), bytes);
}

absl::Status CheckFinite(float value, absl::string_view what) {
  if (!std::isfinite(value)) {
    return absl::InvalidArgumentError(absl::StrCat(what, " must be finite, got ", value));
  }
  return absl::OkStatus();
}

absl::Status CheckParamAnswer(const Answer& a, Param param, int value_bytes) {
  if (a.command != Command::kGetParam) {
    return absl::InvalidArgumentError(absl::StrCat("answer of module ", a.module_id, " is command ",
                                                   Hex2(static_cast<unsigned>(a.command)),
                                                   ", not GETPARAM 0x0A"));
  }
  if (a.sub != Byte(param)) {
    return absl::InvalidArgumentError(absl::StrCat("answer of module ", a.module_id,
                                                   " is for param ", Hex2(a.sub), ", not ",
                                                   Hex2(Byte(param))));
  }
  if (a.dlc < 2 + value_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("answer of module ", a.module_id, " for param ",
                                                   Hex2(Byte(param)), " has ", a.dlc,
                                                   " bytes, needs ", 2 + value_bytes));
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ValidateModuleId(int module_id) {
  if (module_id < kMinModuleId || module_id > kMaxModuleId) {
    return absl::InvalidArgumentError(absl::StrCat(
        "PowerCube module id ", module_id, " is outside ", kMinModuleId, "..", kMaxModuleId));
  }
  return absl::OkStatus();
}

absl::StatusOr<CanFrame> EncodeReset(int module_id) {
  return ToModule(kSetBase, module_id, {Byte(Command::kReset)});
}
absl::StatusOr<CanFrame> EncodeHome(int module_id) {
  return ToModule(kSetBase, module_id, {Byte(Command::kHome)});
}
absl::StatusOr<CanFrame> EncodeHalt(int module_id) {
  return ToModule(kSetBase, module_id, {Byte(Command::kHalt)});
}

absl::StatusOr<CanFrame> EncodeGetParam(int module_id, Param param) {
  return ToModule(kGetBase, module_id, {Byte(Command::kGetParam), Byte(param)});
}

absl::StatusOr<CanFrame> EncodeSetParamFloat(int module_id, Param param, float value) {
  if (absl::Status s = CheckFinite(value, "parameter value"); !s.ok()) return s;
  absl::StatusOr<CanFrame> f =
      ToModule(kSetBase, module_id, {Byte(Command::kSetParam), Byte(param), 0, 0, 0, 0});
  if (f.ok()) PutF32(*f, 2, value);
  return f;
}

absl::StatusOr<CanFrame> EncodeSetParamU32(int module_id, Param param, uint32_t value) {
  absl::StatusOr<CanFrame> f =
      ToModule(kSetBase, module_id, {Byte(Command::kSetParam), Byte(param), 0, 0, 0, 0});
  if (f.ok()) PutU32(*f, 2, value);
  return f;
}

absl::StatusOr<CanFrame> EncodeStep(int module_id, float position, uint16_t time_ms,
                                    bool extended) {
  if (absl::Status s = CheckFinite(position, "step position"); !s.ok()) return s;
  const auto motion = static_cast<uint8_t>(extended ? MotionType::kFStepExt : MotionType::kFStep);
  absl::StatusOr<CanFrame> f =
      ToModule(kSetBase, module_id, {Byte(Command::kSetMove), motion, 0, 0, 0, 0, 0, 0});
  if (f.ok()) {
    PutF32(*f, 2, position);
    PutU16(*f, 6, time_ms);
  }
  return f;
}

absl::StatusOr<uint16_t> StepTimeMs(absl::Duration step) {
  const double ms = std::round(absl::ToDoubleMilliseconds(step));
  if (!(ms >= 1 && ms <= 65535)) {
    return absl::InvalidArgumentError(
        absl::StrCat("step time ", absl::FormatDuration(step),
                     " is outside the PowerCube's 1..65535 ms (a u16 of whole ms)"));
  }
  return static_cast<uint16_t>(ms);
}

CanFrame BroadcastReset() { return Frame(kBroadcastId, {Byte(Command::kReset), 0}); }
CanFrame BroadcastHome() { return Frame(kBroadcastId, {Byte(Command::kHome), 0}); }
CanFrame BroadcastHalt() { return Frame(kBroadcastId, {Byte(Command::kHalt), 0}); }
CanFrame BroadcastWatchdog() { return Frame(kBroadcastId, {Byte(Command::kWatchdog), 0}); }
CanFrame BroadcastStartMove() { return Frame(kBroadcastId, {Byte(Command::kStartMove), 0}); }

absl::StatusOr<CanFrame> EncodeCommandAck(int module_id, Command command) {
  return ToModule(kAckBase, module_id, {Byte(command)});
}

absl::StatusOr<CanFrame> EncodeAck2(int module_id, Command command, uint8_t sub) {
  return ToModule(kAckBase, module_id, {Byte(command), sub});
}

absl::StatusOr<CanFrame> EncodeParamAnswerFloat(int module_id, Param param, float value) {
  absl::StatusOr<CanFrame> f =
      ToModule(kAckBase, module_id, {Byte(Command::kGetParam), Byte(param), 0, 0, 0, 0});
  if (f.ok()) PutF32(*f, 2, value);
  return f;
}

absl::StatusOr<CanFrame> EncodeParamAnswerU32(int module_id, Param param, uint32_t value) {
  absl::StatusOr<CanFrame> f =
      ToModule(kAckBase, module_id, {Byte(Command::kGetParam), Byte(param), 0, 0, 0, 0});
  if (f.ok()) PutU32(*f, 2, value);
  return f;
}

absl::StatusOr<CanFrame> EncodeParamAnswerU16(int module_id, Param param, uint16_t value) {
  absl::StatusOr<CanFrame> f =
      ToModule(kAckBase, module_id, {Byte(Command::kGetParam), Byte(param), 0, 0});
  if (f.ok()) PutU16(*f, 2, value);
  return f;
}

absl::StatusOr<CanFrame> EncodeExtendedAnswer(int module_id, Command command, uint8_t sub,
                                              float position, uint8_t short_state, uint8_t dio) {
  absl::StatusOr<CanFrame> f =
      ToModule(kAckBase, module_id, {Byte(command), sub, 0, 0, 0, 0, short_state, dio});
  if (f.ok()) PutF32(*f, 2, position);
  return f;
}

float Request::F32At(int offset) const { return std::bit_cast<float>(U32At(offset)); }

uint32_t Request::U32At(int offset) const {
  if (offset < 0 || offset + 4 > dlc) return 0;
  return GetU32(data, offset);
}

uint16_t Request::U16At(int offset) const {
  if (offset < 0 || offset + 2 > dlc) return 0;
  return GetU16(data, offset);
}

absl::StatusOr<Request> DecodeRequest(const CanFrame& frame) {
  if (frame.extended) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame 0x%X has a 29-bit id; PowerCube frames have 11-bit ids", frame.id));
  }
  if (frame.dlc == 0 || frame.dlc > 8) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "frame 0x%03X has dlc %d; a PowerCube request has 1..8 bytes", frame.id, frame.dlc));
  }
  Request r;
  if (frame.id == kBroadcastId) {
    r.broadcast = true;
  } else if (frame.id > kGetBase && frame.id <= kGetBase + kMaxModuleId) {
    r.query = true;
    r.module_id = static_cast<int>(frame.id - kGetBase);
  } else if (frame.id > kSetBase && frame.id <= kSetBase + kMaxModuleId) {
    r.module_id = static_cast<int>(frame.id - kSetBase);
  } else {
    return absl::InvalidArgumentError(absl::StrFormat(
        "frame id 0x%03X is not a PowerCube request (GET 0x0C1..0x0DF, SET 0x0E1..0x0FF, "
        "broadcast 0x100)",
        frame.id));
  }
  r.command = static_cast<Command>(frame.data[0]);
  r.sub = frame.dlc >= 2 ? frame.data[1] : 0;
  r.dlc = frame.dlc;
  r.data = frame.data;
  for (int i = r.dlc; i < 8; ++i) r.data[i] = 0;
  return r;
}

absl::StatusOr<Answer> DecodeAnswer(const CanFrame& frame) {
  if (frame.extended) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame 0x%X has a 29-bit id; PowerCube frames have 11-bit ids", frame.id));
  }
  if (frame.id <= kAckBase || frame.id > kAckBase + kMaxModuleId) {
    return absl::InvalidArgumentError(
        absl::StrFormat("frame id 0x%03X is not a PowerCube answer (0x0A1..0x0BF)", frame.id));
  }
  if (frame.dlc == 0 || frame.dlc > 8) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "answer 0x%03X has dlc %d; a PowerCube answer has 1..8 bytes", frame.id, frame.dlc));
  }
  Answer a;
  a.module_id = static_cast<int>(frame.id - kAckBase);
  a.command = static_cast<Command>(frame.data[0]);
  a.sub = frame.dlc >= 2 ? frame.data[1] : 0;
  a.dlc = frame.dlc;
  a.data = frame.data;
  for (int i = a.dlc; i < 8; ++i) a.data[i] = 0;
  return a;
}

absl::StatusOr<float> ParamFloat(const Answer& answer, Param param) {
  if (absl::Status s = CheckParamAnswer(answer, param, 4); !s.ok()) return s;
  return std::bit_cast<float>(GetU32(answer.data, 2));
}

absl::StatusOr<uint32_t> ParamU32(const Answer& answer, Param param) {
  if (absl::Status s = CheckParamAnswer(answer, param, 4); !s.ok()) return s;
  return GetU32(answer.data, 2);
}

absl::StatusOr<uint16_t> ParamU16(const Answer& answer, Param param) {
  if (absl::Status s = CheckParamAnswer(answer, param, 2); !s.ok()) return s;
  return GetU16(answer.data, 2);
}

absl::StatusOr<ExtendedAnswer> DecodeExtended(const Answer& answer) {
  const bool pos_state_dio =
      answer.command == Command::kGetParam && answer.sub == Byte(Param::kActFPosStateDio);
  const bool ext_move = answer.command == Command::kSetMove &&
                        (answer.sub == static_cast<uint8_t>(MotionType::kFRampExt) ||
                         answer.sub == static_cast<uint8_t>(MotionType::kFStepExt) ||
                         answer.sub == static_cast<uint8_t>(MotionType::kFVelExt));
  if (!pos_state_dio && !ext_move) {
    return absl::InvalidArgumentError(absl::StrCat(
        "answer of module ", answer.module_id, " [", Hex2(static_cast<unsigned>(answer.command)),
        ", ", Hex2(answer.sub), "] is neither GETPARAM FPOSSTATEDIO nor an extended SETMOVE"));
  }
  if (answer.dlc < 8) {
    return absl::InvalidArgumentError(absl::StrCat("extended answer of module ", answer.module_id,
                                                   " has ", answer.dlc, " bytes, needs 8"));
  }
  ExtendedAnswer e;
  e.position = std::bit_cast<float>(GetU32(answer.data, 2));
  e.short_state = answer.data[6];
  e.dio = answer.data[7];
  return e;
}

bool IsAckOf(const Answer& answer, Command command, uint8_t sub) {
  if (answer.command != command) return false;
  if (command == Command::kSetParam || command == Command::kSetMove ||
      command == Command::kGetParam) {
    return answer.dlc >= 2 && answer.sub == sub;
  }
  return true;
}

ModuleStatus DecodeState(uint32_t state) {
  ModuleStatus s;
  s.error = (state & state_bits::kError) != 0;
  s.homed = (state & state_bits::kHome) != 0;
  s.halted = (state & state_bits::kHalt) != 0;
  s.moving = (state & state_bits::kMotion) != 0;
  s.ramp_end = (state & state_bits::kRampEnd) != 0;
  s.fault_reason = FaultReason(state);
  return s;
}

std::string FaultReason(uint32_t state) {
  if ((state & state_bits::kError) == 0) return "";
  struct Named {
    uint32_t bit;
    const char* name;
  };
  static constexpr Named kNames[] = {
      {state_bits::kCommError, "watchdog timeout"},
      {state_bits::kBeyondSoft, "position limit"},
      {state_bits::kBeyondHard, "hard limit"},
      {state_bits::kTowError, "following error"},
      {state_bits::kPowerFault, "power fault"},
      {state_bits::kPowVoltErr, "voltage error"},
      {state_bits::kPowFetTemp, "FET temperature"},
      {state_bits::kPowWdgTemp, "winding temperature"},
      {state_bits::kPowShortCur, "short circuit"},
      {state_bits::kPowHallErr, "hall sensor error"},
      {state_bits::kPowIntegralErr, "integral error"},
      {state_bits::kCpuOverload, "CPU overload"},
  };
  std::vector<std::string> names;
  for (const Named& n : kNames) {
    if (state & n.bit) names.emplace_back(n.name);
  }
  if (names.empty()) return "error";
  return absl::StrJoin(names, ", ");
}

uint32_t ShortStateToLong(uint8_t s) {
  uint32_t state = 0;
  if (s & short_state_bits::kError) state |= state_bits::kError;
  if (s & short_state_bits::kSwR) state |= state_bits::kSwR;
  if (s & short_state_bits::kSw1) state |= state_bits::kSw1;
  if (s & short_state_bits::kSw2) state |= state_bits::kSw2;
  if (s & short_state_bits::kMotion) state |= state_bits::kMotion;
  if (s & short_state_bits::kRampEnd) state |= state_bits::kRampEnd;
  if (s & short_state_bits::kInProgress) state |= state_bits::kInProgress;
  if (s & short_state_bits::kFullBuffer) state |= state_bits::kFullBuffer;
  return state;
}

uint8_t LongStateToShort(uint32_t state) {
  uint8_t s = 0;
  if (state & state_bits::kError) s |= short_state_bits::kError;
  if (state & state_bits::kSwR) s |= short_state_bits::kSwR;
  if (state & state_bits::kSw1) s |= short_state_bits::kSw1;
  if (state & state_bits::kSw2) s |= short_state_bits::kSw2;
  if (state & state_bits::kMotion) s |= short_state_bits::kMotion;
  if (state & state_bits::kRampEnd) s |= short_state_bits::kRampEnd;
  if (state & state_bits::kInProgress) s |= short_state_bits::kInProgress;
  if (state & state_bits::kFullBuffer) s |= short_state_bits::kFullBuffer;
  return s;
}

}  // namespace vrc::drives::powercube
