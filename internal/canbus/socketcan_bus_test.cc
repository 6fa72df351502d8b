#include "internal/canbus/socketcan_bus.h"

#include <net/if.h>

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
