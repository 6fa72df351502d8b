#include "internal/canbus/socketcan_bus.h"

#include <linux/can.h>
#include <linux/can/error.h>
#include <net/if.h>

#include <cstring>
#include <iostream>
#include <latch>
#include <memory>
#include <string>
#include <thread>

#include "absl/time/clock.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace vrc::canbus {
namespace {

using ::testing::HasSubstr;

constexpr char kVcan[] = "vcan0";

// Skips the calling test (with the reason printed) unless raw CAN sockets and vcan0 exist.
#define SKIP_WITHOUT_VCAN()                                                                   \
  do {                                                                                        \
    std::string why;                                                                          \
    if (!SocketCanAvailable(&why)) {                                                          \
      std::cout << "skipping: " << why << std::endl;                                          \
      GTEST_SKIP() << why;                                                                    \
    }                                                                                         \
    if (if_nametoindex(kVcan) == 0) {                                                         \
      std::cout << "skipping: no interface " << kVcan                                         \
                << " (ip link add dev vcan0 type vcan && ip link set up vcan0)" << std::endl; \
      GTEST_SKIP() << "no interface " << kVcan;                                               \
    }                                                                                         \
  } while (0)

TEST(SocketCanFrameTest, EncodesStandardAndExtendedIds) {
  CanFrame f;
  f.id = 0x123;
  f.dlc = 2;
  f.data = {0xAB, 0xCD, 0xEE};  // the byte beyond dlc is not copied
  can_frame raw;
  socketcan_internal::EncodeFrame(f, &raw);
  EXPECT_EQ(raw.can_id, 0x123u);
  EXPECT_EQ(raw.can_dlc, 2);
  EXPECT_EQ(raw.data[0], 0xAB);
  EXPECT_EQ(raw.data[1], 0xCD);
  EXPECT_EQ(raw.data[2], 0);
  f.id = 0x123;
  f.extended = true;
  socketcan_internal::EncodeFrame(f, &raw);
  EXPECT_EQ(raw.can_id, 0x123u | CAN_EFF_FLAG);
}

TEST(SocketCanFrameTest, DecodeIsTheInverseOfEncode) {
  for (bool extended : {false, true}) {
    CanFrame f;
    f.id = extended ? kMaxExtendedId : kMaxStandardId;
    f.extended = extended;
    f.dlc = 8;
    f.data = {1, 2, 3, 4, 5, 6, 7, 8};
    can_frame raw;
    socketcan_internal::EncodeFrame(f, &raw);
    auto back = socketcan_internal::DecodeFrame(raw, "can0");
    ASSERT_TRUE(back.ok()) << back.status();
    ASSERT_TRUE(back->has_value());
    EXPECT_EQ(**back, f);
  }
}

TEST(SocketCanFrameTest, DecodeReadsLongDlcAsEightAndSkipsRemoteFrames) {
  can_frame raw;
  std::memset(&raw, 0, sizeof(raw));
  raw.can_id = 0x7FF;
  raw.can_dlc = 15;
  auto got = socketcan_internal::DecodeFrame(raw, "can0");
  ASSERT_TRUE(got.ok() && got->has_value());
  EXPECT_EQ((*got)->dlc, 8);
  raw.can_id = 0x100 | CAN_RTR_FLAG;
  auto remote = socketcan_internal::DecodeFrame(raw, "can0");
  ASSERT_TRUE(remote.ok()) << remote.status();
  EXPECT_FALSE(remote->has_value());
}

TEST(SocketCanFrameTest, ErrorFrameIsUnavailableWithItsClasses) {
  can_frame raw;
  std::memset(&raw, 0, sizeof(raw));
  raw.can_id = CAN_ERR_FLAG | CAN_ERR_BUSOFF | CAN_ERR_ACK;
  raw.can_dlc = CAN_ERR_DLC;
  auto got = socketcan_internal::DecodeFrame(raw, "can1");
  EXPECT_EQ(got.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(got.status().message(),
              HasSubstr("CAN error frame on 'can1': class 0x60 (no ack on transmission, bus off)"));
  raw.can_id = CAN_ERR_FLAG;
  EXPECT_THAT(socketcan_internal::DecodeFrame(raw, "can1").status().message(),
              HasSubstr("class 0x0 (unspecified)"));
}

TEST(SocketCanTest, AvailabilityGivesAReasonWhenFalse) {
  std::string why = "stale";
  if (SocketCanAvailable(&why)) {
    EXPECT_EQ(why, "");
  } else {
    std::cout << "SocketCAN unavailable: " << why << std::endl;
    EXPECT_THAT(why, HasSubstr("socket(PF_CAN, SOCK_RAW, CAN_RAW) failed: "));
    EXPECT_THAT(why, HasSubstr("errno"));
  }
  EXPECT_EQ(SocketCanAvailable(), SocketCanAvailable(&why));
}

TEST(SocketCanTest, OpenWithoutAfCanSaysSo) {
  std::string why;
  if (SocketCanAvailable(&why)) GTEST_SKIP() << "this kernel has AF_CAN";
  auto bus = OpenBus("socketcan:vcan0", nullptr);
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(bus.status().message(), HasSubstr("'vcan0'"));
  EXPECT_THAT(bus.status().message(), HasSubstr("AF_CAN"));
}

TEST(SocketCanTest, InterfaceNameTooLongIsInvalid) {
  auto bus = SocketCanBus::Open("a_name_longer_than_ifnamsiz");
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bus.status().message(), HasSubstr("'a_name_longer_than_ifnamsiz'"));
}

TEST(SocketCanTest, MissingInterfaceIsUnavailableAndNamed) {
  std::string why;
  if (!SocketCanAvailable(&why)) {
    std::cout << "skipping: " << why << std::endl;
    GTEST_SKIP() << why;
  }
  auto bus = OpenBus("socketcan:vrcnosuch0", nullptr);
  EXPECT_EQ(bus.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(bus.status().message(), HasSubstr("CAN interface 'vrcnosuch0' does not exist"));
}

TEST(SocketCanTest, FramesTravelBetweenTwoSocketsOnVcan) {
  SKIP_WITHOUT_VCAN();
  auto a = SocketCanBus::Open(kVcan);
  auto b = SocketCanBus::Open(kVcan);
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  EXPECT_EQ((*a)->name(), kVcan);
  CanFrame std_frame;
  std_frame.id = 0x123;
  std_frame.dlc = 4;
  std_frame.data = {0xDE, 0xAD, 0xBE, 0xEF};
  CanFrame ext_frame;
  ext_frame.id = 0x1ABCDE01;
  ext_frame.extended = true;
  ext_frame.dlc = 0;
  const absl::Time before = absl::Now();
  ASSERT_TRUE((*a)->Send(std_frame).ok());
  ASSERT_TRUE((*a)->Send(ext_frame).ok());
  for (const CanFrame& want : {std_frame, ext_frame}) {
    auto got = (*b)->Receive(absl::Seconds(5));
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame, want);
    // The kernel's SO_TIMESTAMP has microseconds; it is taken after `before`.
    EXPECT_GE(got->timestamp, before - absl::Microseconds(1));
  }
  // Not to the sender.
  EXPECT_EQ((*a)->Receive(absl::ZeroDuration()).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(SocketCanTest, InvalidFrameIsRejectedBeforeTheSocket) {
  SKIP_WITHOUT_VCAN();
  auto a = SocketCanBus::Open(kVcan);
  ASSERT_TRUE(a.ok()) << a.status();
  CanFrame bad;
  bad.id = 0x800;
  EXPECT_EQ((*a)->Send(bad).code(), absl::StatusCode::kInvalidArgument);
}

TEST(SocketCanTest, ReceiveTimesOut) {
  SKIP_WITHOUT_VCAN();
  auto a = SocketCanBus::Open(kVcan);
  ASSERT_TRUE(a.ok()) << a.status();
  auto got = (*a)->Receive(absl::Milliseconds(5));
  EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_THAT(got.status().message(), HasSubstr("'vcan0'"));
}

TEST(SocketCanTest, CloseWakesABlockedReceiver) {
  SKIP_WITHOUT_VCAN();
  auto a = SocketCanBus::Open(kVcan);
  ASSERT_TRUE(a.ok()) << a.status();
  absl::StatusOr<TimedFrame> got;
  std::latch waiting(1);
  std::thread reader([&] {
    waiting.count_down();
    got = (*a)->Receive(absl::InfiniteDuration());
  });
  waiting.wait();
  absl::SleepFor(absl::Milliseconds(10));  // let the reader block (it also passes if it did not)
  (*a)->Close();
  reader.join();
  EXPECT_EQ(got.status().code(), absl::StatusCode::kCancelled);
  CanFrame f;
  EXPECT_EQ((*a)->Send(f).code(), absl::StatusCode::kCancelled);
}

}  // namespace
}  // namespace vrc::canbus
