#include "internal/canbus/counting_bus.h"

#include <gtest/gtest.h>

#include "internal/canbus/virtual_bus.h"

namespace vrc::canbus {
namespace {

CanFrame Frame(uint32_t id) {
  CanFrame f;
  f.id = id;
  f.dlc = 1;
  f.data[0] = 0x2a;
  return f;
}

TEST(CountingBusTest, CountsSentFramesAndFailedSendsAndPassesFramesThrough) {
  VirtualBus bus("vcan9");
  CountingBus counting(bus.Attach());
  std::unique_ptr<CanBus> peer = bus.Attach();
  EXPECT_EQ(counting.name(), "vcan9");
  ASSERT_TRUE(counting.Send(Frame(0x601)).ok());
  ASSERT_TRUE(counting.Send(Frame(0x602)).ok());
  CanFrame bad = Frame(0x603);
  bad.dlc = 9;
  EXPECT_EQ(counting.Send(bad).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(counting.sent(), 2u);
  EXPECT_EQ(counting.errors(), 1u);
  absl::StatusOr<TimedFrame> got = peer->Receive(absl::ZeroDuration());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->frame.id, 0x601u);

  ASSERT_TRUE(peer->Send(Frame(0x581)).ok());
  got = counting.Receive(absl::ZeroDuration());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->frame.id, 0x581u);
  EXPECT_EQ(counting.sent(), 2u);  // receiving counts nothing

  counting.Close();
  EXPECT_EQ(counting.Send(Frame(0x601)).code(), absl::StatusCode::kCancelled);
  EXPECT_EQ(counting.errors(), 2u);
}

}  // namespace
}  // namespace vrc::canbus
