#include "internal/common/mutex.h"

#include <gtest/gtest.h>

#include <thread>
#include <vector>

namespace vrc {
namespace {

class Counter {
 public:
  void Add() ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++n_;
    cv_.NotifyAll();
  }
  int WaitFor(int n) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    while (n_ < n) cv_.Wait(&mu_);
    return n_;
  }
  bool WaitBriefly(int n) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return n_ >= n || cv_.WaitFor(&mu_, std::chrono::milliseconds(20)) || n_ >= n;
  }
  bool TryAdd() ABSL_LOCKS_EXCLUDED(mu_) {
    if (!mu_.TryLock()) return false;
    ++n_;
    mu_.Unlock();
    return true;
  }
  Mutex& mu() ABSL_LOCK_RETURNED(mu_) { return mu_; }

 private:
  Mutex mu_;
  CondVar cv_;
  int n_ ABSL_GUARDED_BY(mu_) = 0;
};

TEST(MutexTest, IncrementsFromManyThreadsAreNotLost) {
  Counter c;
  std::vector<std::thread> threads;
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&c] {
      for (int i = 0; i < 10000; ++i) c.Add();
    });
  }
  EXPECT_EQ(c.WaitFor(40000), 40000);  // waits on the condition variable for every thread's adds
  for (std::thread& t : threads) t.join();
}

TEST(MutexTest, TryLockFailsWhileAnotherThreadHoldsTheLock) {
  Counter c;
  {
    MutexLock lock(&c.mu());
    std::thread other([&c] { EXPECT_FALSE(c.TryAdd()); });
    other.join();
  }
  EXPECT_TRUE(c.TryAdd());
}

TEST(MutexTest, WaitForTimesOutWithoutANotification) {
  Counter c;
  const auto start = std::chrono::steady_clock::now();
  EXPECT_FALSE(c.WaitBriefly(1));
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(20));
  c.Add();
  EXPECT_TRUE(c.WaitBriefly(1));
}

}  // namespace
}  // namespace vrc
