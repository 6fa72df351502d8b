#include "internal/canbus/can_bus.h"

#include <memory>
#include <string>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "internal/canbus/virtual_bus.h"

namespace vrc::canbus {
namespace {

using ::testing::HasSubstr;

CanFrame Frame(uint32_t id, uint8_t dlc, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.dlc = dlc;
  f.extended = extended;
  for (int i = 0; i < 8; ++i) f.data[i] = static_cast<uint8_t>(0x10 + i);
  return f;
}

TEST(ValidateFrameTest, AcceptsLimitsOfBothFormats) {
  EXPECT_TRUE(ValidateFrame(Frame(0, 0)).ok());
  EXPECT_TRUE(ValidateFrame(Frame(kMaxStandardId, 8)).ok());
  EXPECT_TRUE(ValidateFrame(Frame(kMaxExtendedId, 8, true)).ok());
}

TEST(ValidateFrameTest, StandardIdAbove11BitsNamesIdAndLimit) {
  const absl::Status s = ValidateFrame(Frame(0x800, 1));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("id 0x800"));
  EXPECT_THAT(s.message(), HasSubstr("11-bit standard"));
  EXPECT_THAT(s.message(), HasSubstr("0x7FF"));
}

TEST(ValidateFrameTest, ExtendedIdAbove29BitsNamesIdAndLimit) {
  const absl::Status s = ValidateFrame(Frame(0x20000000, 1, true));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("id 0x20000000"));
  EXPECT_THAT(s.message(), HasSubstr("29-bit extended"));
  EXPECT_THAT(s.message(), HasSubstr("0x1FFFFFFF"));
}

TEST(ValidateFrameTest, DlcAbove8NamesDlc) {
  const absl::Status s = ValidateFrame(Frame(0x123, 9));
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("dlc 9"));
  EXPECT_THAT(s.message(), HasSubstr("0x123"));
}

TEST(CanFrameTest, EqualityIgnoresBytesBeyondDlc) {
  CanFrame a = Frame(0x10, 2);
  CanFrame b = a;
  b.data[5] = 0xFF;
  EXPECT_EQ(a, b);
  b.data[1] = 0xFF;
  EXPECT_FALSE(a == b);
}

double Bits(const CanFrame& f) { return absl::ToDoubleSeconds(FrameTime(f, 1.0)); }

TEST(FrameTimeTest, WorstCaseStuffedBitCounts) {
  // 47 + 8n bits (standard) / 67 + 8n (extended), plus floor((g - 1) / 4) stuff bits for the
  // g = 34 + 8n / 54 + 8n stuffed bits.
  EXPECT_DOUBLE_EQ(Bits(Frame(0x123, 8)), 135);        // 111 + 24
  EXPECT_DOUBLE_EQ(Bits(Frame(0x123, 0)), 55);         // 47 + 8
  EXPECT_DOUBLE_EQ(Bits(Frame(0x123, 1)), 65);         // 55 + 10
  EXPECT_DOUBLE_EQ(Bits(Frame(0x123, 8, true)), 160);  // 131 + 29
  EXPECT_DOUBLE_EQ(Bits(Frame(0x123, 0, true)), 80);   // 67 + 13
}

TEST(FrameTimeTest, EightByteStandardFrameAt1Mbit) {
  EXPECT_NEAR(absl::ToDoubleMicroseconds(FrameTime(Frame(0x601, 8), 1e6)), 135.0, 1e-6);
  EXPECT_NEAR(absl::ToDoubleMicroseconds(FrameTime(Frame(0x601, 8), 500e3)), 270.0, 1e-6);
}

TEST(FrameTimeTest, ClassicDlcAbove8CostsEightBytes) {
  EXPECT_EQ(FrameTime(Frame(0x1, 15), 1e6), FrameTime(Frame(0x1, 8), 1e6));
}

TEST(FrameTimeDeathTest, NonPositiveBitrateIsAProgrammingError) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_DEATH(FrameTime(Frame(0x1, 8), 0.0), "CAN bitrate 0 bit/s is not positive");
}

TEST(OpenBusTest, VirtualAttachesAnEndpoint) {
  VirtualBus medium("vbus");
  auto a = OpenBus("virtual", &medium);
  auto b = OpenBus("virtual", &medium);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ((*a)->name(), "vbus");
  ASSERT_TRUE((*a)->Send(Frame(0x42, 3)).ok());
  auto got = (*b)->Receive(absl::ZeroDuration());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->frame, Frame(0x42, 3));
}

TEST(OpenBusTest, VirtualWithoutABusIsInvalid) {
  auto bus = OpenBus("virtual", nullptr);
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bus.status().message(), HasSubstr("'virtual' needs a VirtualBus"));
}

TEST(OpenBusTest, UnknownSpecIsNamed) {
  auto bus = OpenBus("can0", nullptr);
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bus.status().message(), HasSubstr("unknown CAN bus spec 'can0'"));
}

TEST(OpenBusTest, SocketCanNeedsAnInterfaceName) {
  auto bus = OpenBus("socketcan:", nullptr);
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bus.status().message(), HasSubstr("CAN interface name ''"));
}

}  // namespace
}  // namespace vrc::canbus
