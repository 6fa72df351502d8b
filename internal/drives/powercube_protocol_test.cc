// Exact bytes of the PowerCube frames. The expected frames are written out by hand from the
// protocol (libm5api's ids and layouts, IEEE 754 floats little-endian): e.g. 1.0f is 0x3F800000,
// on the wire 00 00 80 3F; 10 ms is 0x000A, on the wire 0A 00.
#include "internal/drives/powercube_protocol.h"

#include <cmath>
#include <limits>
#include <vector>

#include "absl/strings/str_cat.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace vrc::drives::powercube {
namespace {

using canbus::CanFrame;
using ::testing::HasSubstr;

CanFrame F(uint32_t id, std::vector<uint8_t> bytes) {
  CanFrame f;
  f.id = id;
  f.dlc = static_cast<uint8_t>(bytes.size());
  for (size_t i = 0; i < bytes.size(); ++i) f.data[i] = bytes[i];
  return f;
}

std::vector<uint8_t> Bytes(const CanFrame& f) {
  return std::vector<uint8_t>(f.data.begin(), f.data.begin() + f.dlc);
}

void ExpectFrame(const absl::StatusOr<CanFrame>& got, uint32_t id, std::vector<uint8_t> bytes) {
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->id, id);
  EXPECT_FALSE(got->extended);
  EXPECT_EQ(Bytes(*got), bytes);
}

TEST(PowerCubeProtocolTest, CommandsToOneModule) {
  ExpectFrame(EncodeReset(1), 0x0E1, {0x00});
  ExpectFrame(EncodeHome(2), 0x0E2, {0x01});
  ExpectFrame(EncodeHalt(31), 0x0FF, {0x02});
}

TEST(PowerCubeProtocolTest, QueriesGoToTheGetBase) {
  ExpectFrame(EncodeGetParam(5, Param::kActFPos), 0x0C5, {0x0A, 0x3C});
  ExpectFrame(EncodeGetParam(5, Param::kActState), 0x0C5, {0x0A, 0x27});
  ExpectFrame(EncodeGetParam(1, Param::kActFMinPos), 0x0C1, {0x0A, 0x45});
  ExpectFrame(EncodeGetParam(1, Param::kActFMaxPos), 0x0C1, {0x0A, 0x46});
  ExpectFrame(EncodeGetParam(1, Param::kActFMaxVel), 0x0C1, {0x0A, 0x48});
  ExpectFrame(EncodeGetParam(1, Param::kActFMaxAcc), 0x0C1, {0x0A, 0x4A});
  ExpectFrame(EncodeGetParam(1, Param::kActConfig), 0x0C1, {0x0A, 0x39});
}

TEST(PowerCubeProtocolTest, SetParam) {
  // 0x08000000 (SYNC_MOTION) little-endian: 00 00 00 08.
  ExpectFrame(EncodeSetParamU32(4, Param::kActConfig, 0x08000000), 0x0E4,
              {0x08, 0x39, 0x00, 0x00, 0x00, 0x08});
  // 0.5f = 0x3F000000.
  ExpectFrame(EncodeSetParamFloat(4, Param::kActFMaxVel, 0.5f), 0x0E4,
              {0x08, 0x48, 0x00, 0x00, 0x00, 0x3F});
  const absl::StatusOr<CanFrame> nan =
      EncodeSetParamFloat(4, Param::kActFMaxVel, std::numeric_limits<float>::quiet_NaN());
  EXPECT_EQ(nan.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(nan.status().message(), HasSubstr("nan"));
}

TEST(PowerCubeProtocolTest, StepFrames) {
  // [0x0B, FSTEP 0x06, 1.0f = 00 00 80 3F, 10 ms = 0A 00].
  ExpectFrame(EncodeStep(3, 1.0f, 10), 0x0E3, {0x0B, 0x06, 0x00, 0x00, 0x80, 0x3F, 0x0A, 0x00});
  // -1.5f = 0xBFC00000, 1000 ms = 0x03E8; extended FSTEP_EXT 0x10.
  ExpectFrame(EncodeStep(31, -1.5f, 1000, /*extended=*/true), 0x0FF,
              {0x0B, 0x10, 0x00, 0x00, 0xC0, 0xBF, 0xE8, 0x03});
  // pi as a float = 0x40490FDB.
  ExpectFrame(EncodeStep(7, 3.14159265f, 65535), 0x0E7,
              {0x0B, 0x06, 0xDB, 0x0F, 0x49, 0x40, 0xFF, 0xFF});
}

TEST(PowerCubeProtocolTest, StepRejectsNonFinitePosition) {
  const absl::StatusOr<CanFrame> f = EncodeStep(3, std::numeric_limits<float>::infinity(), 10);
  EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(f.status().message(), HasSubstr("step position must be finite, got inf"));
}

TEST(PowerCubeProtocolTest, ModuleIdIsValidated) {
  for (int bad : {0, 32, -1, 100}) {
    const absl::StatusOr<CanFrame> f = EncodeStep(bad, 0.0f, 10);
    EXPECT_EQ(f.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(f.status().message(),
                HasSubstr(absl::StrCat("module id ", bad, " is outside 1..31")));
  }
  EXPECT_EQ(EncodeGetParam(0, Param::kActFPos).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodeReset(32).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(EncodeParamAnswerFloat(32, Param::kActFPos, 0).status().code(),
            absl::StatusCode::kInvalidArgument);
  EXPECT_TRUE(ValidateModuleId(1).ok());
  EXPECT_TRUE(ValidateModuleId(31).ok());
}

TEST(PowerCubeProtocolTest, Broadcasts) {
  EXPECT_EQ(BroadcastReset(), F(0x100, {0x00, 0x00}));
  EXPECT_EQ(BroadcastHome(), F(0x100, {0x01, 0x00}));
  EXPECT_EQ(BroadcastHalt(), F(0x100, {0x02, 0x00}));
  EXPECT_EQ(BroadcastWatchdog(), F(0x100, {0x07, 0x00}));
  EXPECT_EQ(BroadcastStartMove(), F(0x100, {0x0F, 0x00}));
}

TEST(PowerCubeProtocolTest, StepTimeMs) {
  EXPECT_EQ(*StepTimeMs(absl::Milliseconds(10)), 10);
  EXPECT_EQ(*StepTimeMs(absl::Microseconds(4600)), 5);  // rounded to nearest
  EXPECT_EQ(*StepTimeMs(absl::Milliseconds(65535)), 65535);
  for (absl::Duration bad :
       {absl::Microseconds(400), absl::ZeroDuration(), absl::Milliseconds(-5), absl::Seconds(70)}) {
    const absl::StatusOr<uint16_t> ms = StepTimeMs(bad);
    EXPECT_EQ(ms.status().code(), absl::StatusCode::kInvalidArgument) << bad;
    EXPECT_THAT(ms.status().message(),
                HasSubstr(absl::StrCat("step time ", absl::FormatDuration(bad))));
  }
}

TEST(PowerCubeProtocolTest, AnswerEncoders) {
  ExpectFrame(EncodeCommandAck(3, Command::kReset), 0x0A3, {0x00});
  ExpectFrame(EncodeAck2(3, Command::kSetMove, 0x06), 0x0A3, {0x0B, 0x06});
  ExpectFrame(EncodeParamAnswerFloat(3, Param::kActFPos, 3.14159265f), 0x0A3,
              {0x0A, 0x3C, 0xDB, 0x0F, 0x49, 0x40});
  ExpectFrame(EncodeParamAnswerU32(3, Param::kActState, 0x00008803), 0x0A3,
              {0x0A, 0x27, 0x03, 0x88, 0x00, 0x00});
  ExpectFrame(EncodeParamAnswerU16(3, Param::kDefVersion, 0x3518), 0x0A3, {0x0A, 0x1D, 0x18, 0x35});
  ExpectFrame(EncodeExtendedAnswer(2, Command::kSetMove, 0x10, 1.0f, 0x31, 0x00), 0x0A2,
              {0x0B, 0x10, 0x00, 0x00, 0x80, 0x3F, 0x31, 0x00});
}

TEST(PowerCubeProtocolTest, DecodeParamAnswers) {
  absl::StatusOr<Answer> a = DecodeAnswer(F(0x0A3, {0x0A, 0x3C, 0xDB, 0x0F, 0x49, 0x40}));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->module_id, 3);
  EXPECT_EQ(a->command, Command::kGetParam);
  EXPECT_EQ(a->sub, 0x3C);
  EXPECT_EQ(*ParamFloat(*a, Param::kActFPos), 3.14159265f);

  // 2.0f = 0x40000000: max velocity of module 31.
  a = DecodeAnswer(F(0x0BF, {0x0A, 0x48, 0x00, 0x00, 0x00, 0x40}));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(a->module_id, 31);
  EXPECT_EQ(*ParamFloat(*a, Param::kActFMaxVel), 2.0f);

  a = DecodeAnswer(F(0x0A1, {0x0A, 0x27, 0x27, 0x00, 0x00, 0x00}));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(*ParamU32(*a, Param::kActState), 0x27u);

  a = DecodeAnswer(F(0x0A1, {0x0A, 0x1D, 0x18, 0x35}));
  ASSERT_TRUE(a.ok()) << a.status();
  EXPECT_EQ(*ParamU16(*a, Param::kDefVersion), 0x3518);
}

TEST(PowerCubeProtocolTest, ParamAnswerMismatchesAreNamed) {
  const Answer state = *DecodeAnswer(F(0x0A3, {0x0A, 0x27, 0x03, 0x00, 0x00, 0x00}));
  absl::StatusOr<float> pos = ParamFloat(state, Param::kActFPos);
  EXPECT_EQ(pos.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(pos.status().message(), HasSubstr("module 3 is for param 0x27, not 0x3C"));

  const Answer ack = *DecodeAnswer(F(0x0A3, {0x0B, 0x06}));
  pos = ParamFloat(ack, Param::kActFPos);
  EXPECT_EQ(pos.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(pos.status().message(), HasSubstr("command 0x0B, not GETPARAM 0x0A"));

  const Answer shortened = *DecodeAnswer(F(0x0A3, {0x0A, 0x3C, 0xDB, 0x0F}));
  pos = ParamFloat(shortened, Param::kActFPos);
  EXPECT_EQ(pos.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(pos.status().message(), HasSubstr("has 4 bytes, needs 6"));
}

TEST(PowerCubeProtocolTest, DecodeAnswerRejectsOtherFrames) {
  absl::StatusOr<Answer> a = DecodeAnswer(F(0x0E3, {0x0B, 0x06}));
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(a.status().message(), HasSubstr("0x0E3 is not a PowerCube answer"));
  a = DecodeAnswer(F(0x0A0, {0x00}));  // the base itself is no module
  EXPECT_THAT(a.status().message(), HasSubstr("0x0A0 is not a PowerCube answer"));
  a = DecodeAnswer(F(0x0A3, {}));
  EXPECT_THAT(a.status().message(), HasSubstr("dlc 0"));
  CanFrame ext = F(0x0A3, {0x00});
  ext.extended = true;
  a = DecodeAnswer(ext);
  EXPECT_EQ(a.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(a.status().message(), HasSubstr("29-bit"));
}

TEST(PowerCubeProtocolTest, DecodeExtendedAnswers) {
  // Short state 0x31 = ERROR | MOTION | RAMP_END.
  const Answer a = *DecodeAnswer(F(0x0A2, {0x0B, 0x10, 0x00, 0x00, 0x80, 0x3F, 0x31, 0x05}));
  const absl::StatusOr<ExtendedAnswer> e = DecodeExtended(a);
  ASSERT_TRUE(e.ok()) << e.status();
  EXPECT_EQ(e->position, 1.0f);
  EXPECT_EQ(e->short_state, 0x31);
  EXPECT_EQ(e->dio, 0x05);
  EXPECT_EQ(ShortStateToLong(e->short_state),
            state_bits::kError | state_bits::kMotion | state_bits::kRampEnd);

  // GETPARAM FPOSSTATEDIO 0x62 answers alike; -1.5f = 0xBFC00000.
  const Answer b = *DecodeAnswer(F(0x0A4, {0x0A, 0x62, 0x00, 0x00, 0xC0, 0xBF, 0x20, 0x00}));
  EXPECT_EQ(DecodeExtended(b)->position, -1.5f);

  const Answer plain = *DecodeAnswer(F(0x0A2, {0x0B, 0x06}));
  const absl::StatusOr<ExtendedAnswer> bad = DecodeExtended(plain);
  EXPECT_EQ(bad.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad.status().message(), HasSubstr("[0x0B, 0x06] is neither"));
}

TEST(PowerCubeProtocolTest, DecodeRequests) {
  absl::StatusOr<Request> r =
      DecodeRequest(F(0x0E3, {0x0B, 0x06, 0x00, 0x00, 0x80, 0x3F, 0x0A, 0x00}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_FALSE(r->broadcast);
  EXPECT_FALSE(r->query);
  EXPECT_EQ(r->module_id, 3);
  EXPECT_EQ(r->command, Command::kSetMove);
  EXPECT_EQ(r->sub, 0x06);
  EXPECT_EQ(r->F32At(2), 1.0f);
  EXPECT_EQ(r->U16At(6), 10);
  EXPECT_EQ(r->U16At(7), 0);  // beyond the frame: 0

  r = DecodeRequest(F(0x0C5, {0x0A, 0x3C}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->query);
  EXPECT_EQ(r->module_id, 5);
  EXPECT_EQ(r->sub, 0x3C);
  EXPECT_EQ(r->U32At(2), 0u);  // a 2-byte frame has no value

  r = DecodeRequest(F(0x100, {0x07, 0x00}));
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_TRUE(r->broadcast);
  EXPECT_EQ(r->module_id, 0);
  EXPECT_EQ(r->command, Command::kWatchdog);

  r = DecodeRequest(F(0x0A3, {0x00}));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("0x0A3 is not a PowerCube request"));
  r = DecodeRequest(F(0x0E3, {}));
  EXPECT_THAT(r.status().message(), HasSubstr("dlc 0"));
}

TEST(PowerCubeProtocolTest, AcksAreMatchedByCommandAndSub) {
  EXPECT_TRUE(IsAckOf(*DecodeAnswer(F(0x0A3, {0x00})), Command::kReset));
  EXPECT_FALSE(IsAckOf(*DecodeAnswer(F(0x0A3, {0x01})), Command::kReset));
  EXPECT_TRUE(IsAckOf(*DecodeAnswer(F(0x0A3, {0x08, 0x39})), Command::kSetParam, 0x39));
  EXPECT_FALSE(IsAckOf(*DecodeAnswer(F(0x0A3, {0x08, 0x48})), Command::kSetParam, 0x39));
  EXPECT_FALSE(IsAckOf(*DecodeAnswer(F(0x0A3, {0x08})), Command::kSetParam, 0x00));
}

TEST(PowerCubeProtocolTest, StateWord) {
  // ERROR | HOME | HALT | COMM_ERROR: a homed module stopped by its watchdog.
  ModuleStatus s = DecodeState(0x27);
  EXPECT_TRUE(s.error);
  EXPECT_TRUE(s.homed);
  EXPECT_TRUE(s.halted);
  EXPECT_FALSE(s.moving);
  EXPECT_EQ(s.fault_reason, "watchdog timeout");

  // HOME | MOTION: moving, no fault.
  s = DecodeState(0x0802);
  EXPECT_FALSE(s.error);
  EXPECT_TRUE(s.moving);
  EXPECT_FALSE(s.ramp_end);
  EXPECT_EQ(s.fault_reason, "");

  EXPECT_EQ(FaultReason(0x04000001), "position limit");
  EXPECT_EQ(FaultReason(0x04000011), "position limit, following error");
  EXPECT_EQ(FaultReason(0x00000001), "error");
  EXPECT_EQ(FaultReason(0x04000000), "");  // a limit bit without ERROR is no fault
  EXPECT_EQ(LongStateToShort(0x00008803), 0x31);
  EXPECT_EQ(LongStateToShort(0x06), 0x00);  // HOME and HALT have no short form
}

}  // namespace
}  // namespace vrc::drives::powercube
