#include "internal/machine/annotated_mutex.h"

#include <gtest/gtest.h>

#include <thread>

namespace vrc::machine {
namespace {

bool TryLockFromAnotherThread(AnnotatedMutex& mu) {
  bool locked = false;
  std::thread other([&] {
    if (mu.TryLock()) {
      mu.Unlock();
      locked = true;
    }
  });
  other.join();
  return locked;
}

TEST(AnnotatedMutexTest, TheLockExcludesOtherThreadsForItsScope) {
  AnnotatedMutex mu;
  {
    AnnotatedMutexLock lock(mu);
    EXPECT_FALSE(TryLockFromAnotherThread(mu));
  }
  EXPECT_TRUE(TryLockFromAnotherThread(mu));
}

TEST(AnnotatedMutexTest, CountsStayExactUnderContention) {
  AnnotatedMutex mu;
  int count = 0;
  auto bump = [&] {
    for (int i = 0; i < 100000; ++i) {
      AnnotatedMutexLock lock(mu);
      ++count;
    }
  };
  std::thread a(bump), b(bump);
  a.join();
  b.join();
  EXPECT_EQ(count, 200000);
}

}  // namespace
}  // namespace vrc::machine
