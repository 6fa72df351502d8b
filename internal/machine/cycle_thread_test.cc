#include "internal/machine/cycle_thread.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <pthread.h>
#include <sched.h>

#include <atomic>
#include <iostream>
#include <thread>
#include <vector>

namespace vrc::machine {
namespace {

using std::chrono::milliseconds;

TEST(CycleThreadTest, AbsoluteScheduleOnAFakeClock) {
  FakeClock clock;
  const MonoTime start = clock.Now();
  std::vector<CycleTiming> timings;
  CycleThread thread(clock, absl::Milliseconds(25), [&](const CycleTiming& t) {
    timings.push_back(t);
    clock.Advance(milliseconds(3));  // the body's own work
    return true;
  });
  EXPECT_EQ(thread.RunInCallingThread(4), 4);
  ASSERT_EQ(timings.size(), 4u);
  for (size_t k = 0; k < timings.size(); ++k) {
    EXPECT_EQ(timings[k].slot, static_cast<int64_t>(k));
    EXPECT_EQ(timings[k].scheduled, start + milliseconds(25) * static_cast<int>(k));
    EXPECT_EQ(timings[k].jitter, Nanos(0));
    EXPECT_EQ(timings[k].missed, 0);
    EXPECT_EQ(timings[k].period, k == 0 ? Nanos(0) : Nanos(milliseconds(25)));
  }
  EXPECT_EQ(thread.stats().cycles, 4);
  EXPECT_EQ(thread.stats().missed, 0);
}

TEST(CycleThreadTest, AnOverrunSkipsToTheNextSlotAndIsCounted) {
  FakeClock clock;
  const MonoTime start = clock.Now();
  std::vector<CycleTiming> timings;
  CycleThread thread(clock, absl::Milliseconds(25), [&](const CycleTiming& t) {
    timings.push_back(t);
    // Cycle 2 takes 1.5 periods: slot 3 is gone, the next cycle runs at slot 4.
    clock.Advance(t.slot == 2 ? milliseconds(37) + std::chrono::microseconds(500)
                              : milliseconds(1));
    return true;
  });
  thread.RunInCallingThread(5);
  ASSERT_EQ(timings.size(), 5u);
  const std::vector<int64_t> slots = {timings[0].slot, timings[1].slot, timings[2].slot,
                                      timings[3].slot, timings[4].slot};
  EXPECT_EQ(slots, (std::vector<int64_t>{0, 1, 2, 4, 5}));
  EXPECT_EQ(timings[3].missed, 1);
  EXPECT_EQ(timings[3].scheduled, start + milliseconds(100));
  EXPECT_EQ(timings[3].period, Nanos(milliseconds(50)));
  EXPECT_EQ(timings[3].jitter, Nanos(0));
  EXPECT_EQ(timings[4].missed, 0);
  EXPECT_EQ(thread.stats().missed, 1);
}

TEST(CycleThreadTest, EndingExactlyOnTheNextSlotIsNotAMiss) {
  FakeClock clock;
  std::vector<CycleTiming> timings;
  CycleThread thread(clock, absl::Milliseconds(10), [&](const CycleTiming& t) {
    timings.push_back(t);
    clock.Advance(milliseconds(10));
    return true;
  });
  thread.RunInCallingThread(3);
  ASSERT_EQ(timings.size(), 3u);
  EXPECT_EQ(timings[2].slot, 2);
  EXPECT_EQ(thread.stats().missed, 0);
}

TEST(CycleThreadTest, ALongOverrunCountsEverySlotItCovers) {
  FakeClock clock;
  std::vector<CycleTiming> timings;
  CycleThread thread(clock, absl::Milliseconds(10), [&](const CycleTiming& t) {
    timings.push_back(t);
    if (t.slot == 0) clock.Advance(milliseconds(35));  // over slots 1, 2, 3
    return true;
  });
  thread.RunInCallingThread(2);
  ASSERT_EQ(timings.size(), 2u);
  EXPECT_EQ(timings[1].slot, 4);
  EXPECT_EQ(timings[1].missed, 3);
  EXPECT_EQ(thread.stats().missed, 3);
}

// A clock whose sleeps end `late` after the time asked for (a loaded machine), and one sleep
// `extra` later still.
class OversleepingClock final : public Clock {
 public:
  explicit OversleepingClock(Nanos late) : late_(late) {}
  MonoTime Now() const override { return fake_.Now(); }
  void SleepUntil(MonoTime t) override {
    fake_.SleepUntil(t + late_ + extra_once_);
    extra_once_ = Nanos(0);
  }
  void OversleepOnce(Nanos extra) { extra_once_ = extra; }

 private:
  FakeClock fake_;
  Nanos late_;
  Nanos extra_once_{0};
};

TEST(CycleThreadTest, LateWakeUpsAreJitterAndAWholePeriodLateIsAMiss) {
  OversleepingClock clock(milliseconds(2));
  std::vector<CycleTiming> timings;
  CycleThread thread(clock, absl::Milliseconds(10), [&](const CycleTiming& t) {
    timings.push_back(t);
    // After the third cycle the thread oversleeps by 12 ms.
    if (timings.size() == 3) clock.OversleepOnce(milliseconds(10));
    return true;
  });
  thread.RunInCallingThread(4);
  ASSERT_EQ(timings.size(), 4u);
  EXPECT_EQ(timings[0].jitter, Nanos(milliseconds(2)));
  EXPECT_EQ(timings[1].period, Nanos(milliseconds(10)));
  EXPECT_EQ(timings[2].slot, 2);
  // Slot 3 (30 ms) woke at 42 ms, a whole period late: slots 3 and 4 are gone; slot 5 woke at
  // 52 ms.
  EXPECT_EQ(timings[3].slot, 5);
  EXPECT_EQ(timings[3].missed, 2);
  EXPECT_EQ(timings[3].jitter, Nanos(milliseconds(2)));
  EXPECT_EQ(thread.stats().missed, 2);
  EXPECT_EQ(thread.stats().max_jitter, Nanos(milliseconds(2)));
}

TEST(CycleThreadTest, ThreadRunsUntilTheBodyEnds) {
  FakeClock clock;
  std::atomic<int> count{0};
  CycleThread thread(clock, absl::Milliseconds(25),
                     [&](const CycleTiming&) { return ++count < 100; });
  thread.Start();
  thread.Join();
  EXPECT_EQ(count.load(), 100);
  EXPECT_EQ(thread.stats().cycles, 100);
}

TEST(CycleThreadTest, RequestStopFromAnotherThread) {
  FakeClock clock;
  std::atomic<int> count{0};
  CycleThread thread(clock, absl::Milliseconds(1), [&](const CycleTiming&) {
    ++count;
    return true;
  });
  thread.Start();
  while (count.load() < 50) std::this_thread::yield();
  thread.RequestStop();
  thread.Join();
  const int after = count.load();
  EXPECT_GE(after, 50);
  EXPECT_EQ(thread.stats().cycles, after);
}

// Whether this process may run a thread SCHED_FIFO (root or CAP_SYS_NICE, and RLIMIT_RTPRIO),
// found out on a thread of the test's own.
bool RealtimePermitted() {
  int rc = -1;
  std::thread probe([&] {
    sched_param param{};
    param.sched_priority = 10;
    rc = pthread_setschedparam(pthread_self(), SCHED_FIFO, &param);
  });
  probe.join();
  return rc == 0;
}

TEST(CycleThreadTest, RealtimePriorityIsAppliedOrRefusedWithTheReason) {
  FakeClock clock;
  CycleThread normal(clock, absl::Milliseconds(25), [](const CycleTiming&) { return false; });
  normal.Start();
  normal.Join();
  EXPECT_FALSE(normal.stats().realtime);
  EXPECT_EQ(normal.stats().scheduling, "normal");

  std::atomic<int> count{0};
  CycleThread fifo(clock, absl::Milliseconds(25), [&](const CycleTiming&) { return ++count < 10; });
  fifo.Start(10);
  fifo.Join();
  EXPECT_EQ(count.load(), 10);  // it runs either way
  const CycleThreadStats stats = fifo.stats();
  if (RealtimePermitted()) {
    EXPECT_TRUE(stats.realtime);
    EXPECT_EQ(stats.scheduling, "SCHED_FIFO priority 10");
  } else {
    EXPECT_FALSE(stats.realtime);
    EXPECT_THAT(stats.scheduling,
                ::testing::StartsWith("normal (SCHED_FIFO priority 10 refused: "));
    std::cout << "SCHED_FIFO is not permitted here: " << stats.scheduling << "\n";
  }
}

}  // namespace
}  // namespace vrc::machine
