// Monotonic time, injected: the machine box's cycle and the simulated drives read time through a
// Clock, so tests run them on a FakeClock (instantly and exactly) and the daemon on SteadyClock.
//
// Thread-safety: SteadyClock is safe from any thread. FakeClock is safe from any thread too (a
// mutex guards its time); SleepUntil on it returns at once after advancing the time, so the code
// under test runs as fast as it can while seeing the times it asked for.
#pragma once

#include <chrono>

#include "internal/common/mutex.h"

namespace vrc {

using MonoTime = std::chrono::steady_clock::time_point;
using Nanos = std::chrono::nanoseconds;

class Clock {
 public:
  virtual ~Clock() = default;
  virtual MonoTime Now() const = 0;
  // Blocks until Now() >= t (absolute time, so a loop that adds its period to t does not drift).
  virtual void SleepUntil(MonoTime t) = 0;
};

// std::chrono::steady_clock, sleeping with clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME).
class SteadyClock final : public Clock {
 public:
  MonoTime Now() const override;
  void SleepUntil(MonoTime t) override;
};

// A clock that only moves when told to: Advance(), or SleepUntil() (which jumps to t if t is
// later than now).
class FakeClock final : public Clock {
 public:
  explicit FakeClock(MonoTime start = MonoTime{} + std::chrono::hours(1)) : now_(start) {}
  MonoTime Now() const override;
  void SleepUntil(MonoTime t) override;
  void Advance(Nanos d);

 private:
  mutable Mutex mu_;
  MonoTime now_ ABSL_GUARDED_BY(mu_);
};

}  // namespace vrc
