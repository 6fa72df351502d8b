#include "internal/canbus/virtual_bus.h"

#include <atomic>
#include <latch>
#include <memory>
#include <thread>
#include <vector>

#include "absl/time/clock.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace vrc::canbus {
namespace {

using ::testing::HasSubstr;

CanFrame Frame(uint32_t id, std::initializer_list<uint8_t> bytes, bool extended = false) {
  CanFrame f;
  f.id = id;
  f.extended = extended;
  for (uint8_t b : bytes) f.data[f.dlc++] = b;
  return f;
}

TEST(VirtualBusTest, FrameReachesEveryOtherEndpointButNotTheSender) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  auto c = bus.Attach();
  const absl::Time before = absl::Now();
  ASSERT_TRUE(a->Send(Frame(0x601, {0x40, 0x00, 0x10})).ok());
  const absl::Time after = absl::Now();
  for (CanBus* other : {b.get(), c.get()}) {
    auto got = other->Receive(absl::ZeroDuration());
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame, Frame(0x601, {0x40, 0x00, 0x10}));
    EXPECT_GE(got->timestamp, before);
    EXPECT_LE(got->timestamp, after);
  }
  auto own = a->Receive(absl::ZeroDuration());
  EXPECT_EQ(own.status().code(), absl::StatusCode::kDeadlineExceeded);
  EXPECT_EQ(bus.frames_sent(), 1u);
  EXPECT_EQ(bus.frames_dropped(), 0u);
}

TEST(VirtualBusTest, EndpointsReportTheBusName) {
  VirtualBus bus("vcan7");
  EXPECT_EQ(bus.name(), "vcan7");
  EXPECT_EQ(bus.Attach()->name(), "vcan7");
  EXPECT_EQ(VirtualBus().Attach()->name(), "virtual");
}

TEST(VirtualBusTest, FramesArriveInSendOrder) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  for (uint8_t i = 0; i < 10; ++i) ASSERT_TRUE(a->Send(Frame(0x100 + i, {i})).ok());
  for (uint8_t i = 0; i < 10; ++i) {
    auto got = b->Receive(absl::ZeroDuration());
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame.id, 0x100u + i);
  }
}

TEST(VirtualBusTest, ListenerAnswerIsQueuedBeforeSendReturns) {
  VirtualBus bus;
  auto master = bus.Attach();
  auto monitor = bus.Attach();
  std::vector<uint32_t> heard;  // only touched in the sender's thread
  bus.AddListener([&](const TimedFrame& f) {
    heard.push_back(f.frame.id);
    if (f.frame.id == 0x601) {
      ASSERT_TRUE(bus.Inject(Frame(0x581, {0x60, f.frame.data[0]})).ok());
    }
  });
  ASSERT_TRUE(master->Send(Frame(0x601, {0x2B})).ok());
  // No waiting: the answer is already there.
  auto answer = master->Receive(absl::ZeroDuration());
  ASSERT_TRUE(answer.ok()) << answer.status();
  EXPECT_EQ(answer->frame, Frame(0x581, {0x60, 0x2B}));
  // Another endpoint sees the command, then the answer.
  auto first = monitor->Receive(absl::ZeroDuration());
  auto second = monitor->Receive(absl::ZeroDuration());
  ASSERT_TRUE(first.ok() && second.ok());
  EXPECT_EQ(first->frame.id, 0x601u);
  EXPECT_EQ(second->frame.id, 0x581u);
  // Listeners hear endpoints' frames only, not injected ones.
  EXPECT_EQ(heard, std::vector<uint32_t>{0x601});
  EXPECT_EQ(bus.frames_sent(), 2u);
}

TEST(VirtualBusTest, RemovedListenerIsNotCalled) {
  VirtualBus bus;
  auto a = bus.Attach();
  int calls_1 = 0, calls_2 = 0;
  const int id1 = bus.AddListener([&](const TimedFrame&) { ++calls_1; });
  const int id2 = bus.AddListener([&](const TimedFrame&) { ++calls_2; });
  EXPECT_NE(id1, id2);
  ASSERT_TRUE(a->Send(Frame(1, {})).ok());
  bus.RemoveListener(id1);
  bus.RemoveListener(id1);   // a second time: no effect
  bus.RemoveListener(9999);  // unknown: no effect
  ASSERT_TRUE(a->Send(Frame(2, {})).ok());
  EXPECT_EQ(calls_1, 1);
  EXPECT_EQ(calls_2, 2);
}

TEST(VirtualBusTest, ListenerMayRemoveItselfAndLaterListeners) {
  VirtualBus bus;
  auto a = bus.Attach();
  int calls_1 = 0, calls_2 = 0;
  int id1 = 0, id2 = 0;
  id1 = bus.AddListener([&](const TimedFrame&) {
    ++calls_1;
    bus.RemoveListener(id1);
    bus.RemoveListener(id2);
  });
  id2 = bus.AddListener([&](const TimedFrame&) { ++calls_2; });
  ASSERT_TRUE(a->Send(Frame(1, {})).ok());
  ASSERT_TRUE(a->Send(Frame(2, {})).ok());
  EXPECT_EQ(calls_1, 1);
  EXPECT_EQ(calls_2, 0);  // removed before its turn for the first frame
}

TEST(VirtualBusTest, ListenerSendingThroughAnEndpointFailsInsteadOfDeadlocking) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  absl::Status inner;
  bus.AddListener([&](const TimedFrame&) { inner = b->Send(Frame(0x581, {})); });
  ASSERT_TRUE(a->Send(Frame(0x601, {})).ok());
  EXPECT_EQ(inner.code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(inner.message(), HasSubstr("Inject()"));
}

TEST(VirtualBusTest, InjectReachesEveryEndpoint) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  ASSERT_TRUE(bus.Inject(Frame(0x18FF0001, {1, 2}, true)).ok());
  for (CanBus* ep : {a.get(), b.get()}) {
    auto got = ep->Receive(absl::ZeroDuration());
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame, Frame(0x18FF0001, {1, 2}, true));
  }
}

TEST(VirtualBusTest, InvalidFramesAreRejected) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  const absl::Status sent = a->Send(Frame(0x800, {}));
  EXPECT_EQ(sent.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(sent.message(), HasSubstr("0x800"));
  CanFrame long_frame = Frame(0x10, {});
  long_frame.dlc = 12;
  const absl::Status injected = bus.Inject(long_frame);
  EXPECT_EQ(injected.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(injected.message(), HasSubstr("dlc 12"));
  EXPECT_EQ(bus.frames_sent(), 0u);
  EXPECT_EQ(b->Receive(absl::ZeroDuration()).status().code(), absl::StatusCode::kDeadlineExceeded);
}

TEST(VirtualBusTest, OverrunDropsOldestFramesAndCountsThem) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto small = bus.Attach(2);
  auto big = bus.Attach();
  for (uint8_t i = 0; i < 5; ++i) ASSERT_TRUE(a->Send(Frame(0x200 + i, {i})).ok());
  EXPECT_EQ(bus.frames_dropped(), 3u);
  for (uint32_t id : {0x203u, 0x204u}) {
    auto got = small->Receive(absl::ZeroDuration());
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame.id, id);
  }
  EXPECT_EQ(small->Receive(absl::ZeroDuration()).status().code(),
            absl::StatusCode::kDeadlineExceeded);
  for (uint32_t id = 0x200; id < 0x205; ++id) {
    auto got = big->Receive(absl::ZeroDuration());
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(got->frame.id, id);
  }
}

TEST(VirtualBusTest, ZeroFrameQueueDropsEverything) {
  VirtualBus bus;
  auto none = bus.Attach(0);
  ASSERT_TRUE(bus.Inject(Frame(1, {})).ok());
  EXPECT_EQ(bus.frames_dropped(), 1u);
  EXPECT_EQ(none->Receive(absl::ZeroDuration()).status().code(),
            absl::StatusCode::kDeadlineExceeded);
}

TEST(VirtualBusTest, ReceiveTimesOutWithDeadlineExceeded) {
  VirtualBus bus("vbus");
  auto a = bus.Attach();
  for (absl::Duration timeout : {absl::ZeroDuration(), absl::Milliseconds(5)}) {
    auto got = a->Receive(timeout);
    EXPECT_EQ(got.status().code(), absl::StatusCode::kDeadlineExceeded);
    EXPECT_THAT(got.status().message(), HasSubstr("no CAN frame on virtual bus 'vbus'"));
  }
}

TEST(VirtualBusTest, BlockedReceiveGetsAFrameSentFromAnotherThread) {
  VirtualBus bus;
  auto a = bus.Attach();
  auto b = bus.Attach();
  absl::StatusOr<TimedFrame> got;
  std::latch waiting(1);
  std::thread reader([&] {
    waiting.count_down();
    got = b->Receive(absl::InfiniteDuration());
  });
  waiting.wait();
  absl::SleepFor(absl::Milliseconds(10));  // let the reader block (it also passes if it did not)
  ASSERT_TRUE(a->Send(Frame(0x77, {7})).ok());
  reader.join();
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->frame, Frame(0x77, {7}));
}

TEST(VirtualBusTest, CloseMakesLaterCallsCancelled) {
  VirtualBus bus("vbus");
  auto a = bus.Attach();
  auto b = bus.Attach(1);
  ASSERT_TRUE(a->Send(Frame(1, {})).ok());
  b->Close();
  b->Close();  // idempotent
  auto got = b->Receive(absl::ZeroDuration());
  EXPECT_EQ(got.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(got.status().message(), HasSubstr("'vbus' is closed"));
  const absl::Status sent = b->Send(Frame(2, {}));
  EXPECT_EQ(sent.code(), absl::StatusCode::kCancelled);
  // A closed endpoint left the bus: its full queue drops nothing any more.
  ASSERT_TRUE(a->Send(Frame(3, {})).ok());
  ASSERT_TRUE(a->Send(Frame(4, {})).ok());
  EXPECT_EQ(bus.frames_dropped(), 0u);
}

TEST(VirtualBusTest, CloseWakesABlockedReceiver) {
  VirtualBus bus;
  auto a = bus.Attach();
  absl::StatusOr<TimedFrame> got;
  std::latch waiting(1);
  std::thread reader([&] {
    waiting.count_down();
    got = a->Receive(absl::InfiniteDuration());
  });
  waiting.wait();
  absl::SleepFor(absl::Milliseconds(10));  // let the reader block (it also passes if it did not)
  a->Close();
  reader.join();
  EXPECT_EQ(got.status().code(), absl::StatusCode::kCancelled);
}

TEST(VirtualBusTest, ConcurrentSendersKeepEachSendersOrder) {
  VirtualBus bus;
  auto reader = bus.Attach(1 << 16);
  constexpr int kPerSender = 2000;
  std::atomic<int> heard{0};
  bus.AddListener([&](const TimedFrame&) { heard.fetch_add(1); });
  std::vector<std::thread> senders;
  for (uint32_t s = 0; s < 3; ++s) {
    senders.emplace_back([&, s] {
      auto ep = bus.Attach();
      for (int i = 0; i < kPerSender; ++i) {
        CanFrame f = Frame(0x100 + s, {});
        f.dlc = 2;
        f.data[0] = static_cast<uint8_t>(i >> 8);
        f.data[1] = static_cast<uint8_t>(i);
        ASSERT_TRUE(ep->Send(f).ok());
      }
    });
  }
  // Receive concurrently with the senders.
  int next[3] = {0, 0, 0};
  for (int n = 0; n < 3 * kPerSender; ++n) {
    auto got = reader->Receive(absl::Seconds(30));
    ASSERT_TRUE(got.ok()) << got.status();
    const uint32_t s = got->frame.id - 0x100;
    ASSERT_LT(s, 3u);
    EXPECT_EQ((got->frame.data[0] << 8) | got->frame.data[1], next[s] & 0xFFFF);
    ++next[s];
  }
  for (auto& t : senders) t.join();
  EXPECT_EQ(heard.load(), 3 * kPerSender);
  EXPECT_EQ(bus.frames_sent(), 3u * kPerSender);
  EXPECT_EQ(bus.frames_dropped(), 0u);
}

TEST(VirtualBusTest, RemoveListenerWaitsForADeliveryInAnotherThread) {
  VirtualBus bus;
  auto a = bus.Attach();
  std::latch in_listener(1), release(1);
  std::atomic<bool> listener_running{false};
  const int id = bus.AddListener([&](const TimedFrame&) {
    listener_running = true;
    in_listener.count_down();
    release.wait();
    listener_running = false;
  });
  std::thread sender([&] { ASSERT_TRUE(a->Send(Frame(1, {})).ok()); });
  in_listener.wait();
  std::atomic<bool> removed{false};
  std::thread remover([&] {
    bus.RemoveListener(id);
    removed = true;
    EXPECT_FALSE(listener_running.load());
  });
  absl::SleepFor(absl::Milliseconds(10));
  EXPECT_FALSE(removed.load());  // still waiting for the listener to return
  release.count_down();
  sender.join();
  remover.join();
  EXPECT_TRUE(removed.load());
}

TEST(VirtualBusTest, EndpointMayOutliveTheBus) {
  std::unique_ptr<CanBus> ep;
  {
    VirtualBus bus("gone");
    ep = bus.Attach();
    ASSERT_TRUE(bus.Inject(Frame(5, {})).ok());
  }
  EXPECT_EQ(ep->name(), "gone");
  auto got = ep->Receive(absl::ZeroDuration());
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(got->frame.id, 5u);
  EXPECT_TRUE(ep->Send(Frame(6, {})).ok());
}

}  // namespace
}  // namespace vrc::canbus
