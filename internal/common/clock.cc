#include "internal/common/clock.h"

#include <time.h>

#include <cerrno>

namespace vrc {

MonoTime SteadyClock::Now() const { return std::chrono::steady_clock::now(); }

void SteadyClock::SleepUntil(MonoTime t) {
  // steady_clock is CLOCK_MONOTONIC on Linux with glibc, so its epoch is the kernel's.
  const auto ns = std::chrono::duration_cast<Nanos>(t.time_since_epoch()).count();
  timespec ts;
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

MonoTime FakeClock::Now() const {
  MutexLock lock(&mu_);
  return now_;
}

void FakeClock::SleepUntil(MonoTime t) {
  MutexLock lock(&mu_);
  if (t > now_) now_ = t;
}

void FakeClock::Advance(Nanos d) {
  MutexLock lock(&mu_);
  now_ += d;
}

}  // namespace vrc
