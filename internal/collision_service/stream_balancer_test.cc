#include "internal/collision_service/stream_balancer.h"

#include <gtest/gtest.h>

namespace vrc::rpc {
namespace {

TEST(StreamBalancerTest, AStreamStaysOnlyOnAPodWithTheFewestOpenStreamsThenMessages) {
  StreamBalancer b({"ipv4:a", "ipv4:b"});
  EXPECT_EQ(b.known_pods(), 2);
  EXPECT_TRUE(b.ShouldStay("ipv4:a"));  // all level
  b.Opened("ipv4:a");
  EXPECT_FALSE(b.ShouldStay("ipv4:a"));  // b has fewer open streams
  EXPECT_TRUE(b.ShouldStay("ipv4:b"));
  b.Opened("ipv4:b");
  b.Sent("ipv4:b");
  EXPECT_TRUE(b.ShouldStay("ipv4:a"));  // same streams, a has sent fewer messages
  EXPECT_FALSE(b.ShouldStay("ipv4:b"));
  b.Closed("ipv4:a");
  b.Closed("ipv4:a");  // below zero is ignored
  const std::vector<StreamBalancer::Load> loads = b.loads();
  ASSERT_EQ(loads.size(), 2u);
  EXPECT_EQ(loads[0].peer, "ipv4:a");
  EXPECT_EQ(loads[0].open_streams, 0);
  EXPECT_EQ(loads[1].open_streams, 1);
  EXPECT_EQ(loads[1].messages, 1u);
}

TEST(StreamBalancerTest, APodFirstSeenStartsLevelWithTheLeastUsedAndAFailedOneIsForgotten) {
  StreamBalancer b({"a"});
  for (int i = 0; i < 5; ++i) b.Sent("a");
  b.Opened("c");  // first seen now: starts at a's 5 messages, not at 0
  std::vector<StreamBalancer::Load> loads = b.loads();
  ASSERT_EQ(loads.size(), 2u);
  EXPECT_EQ(loads[1].peer, "c");
  EXPECT_EQ(loads[1].messages, 5u);
  b.Forget("a");
  EXPECT_EQ(b.known_pods(), 1);
  b.Sent("a");  // a forgotten pod is not counted until a stream reaches it again
  EXPECT_EQ(b.known_pods(), 1);
}

}  // namespace
}  // namespace vrc::rpc
