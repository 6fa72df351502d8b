// Runs a cycle body on an absolute-time schedule: cycle k is due at start + k * period (Clock::
// SleepUntil on the absolute slot, so sleeping late once does not shift every later cycle). A body
// that overruns its slot makes the next cycle skip to the first slot boundary after the body
// ended; the skipped slots are counted as missed. Each cycle reports its timing: the start-to-
// start period and the jitter (wake-up time - slot time).
//
// On a FakeClock SleepUntil returns at once after setting the time to the slot, so a test runs
// the schedule instantly and exactly; a body that advances the fake clock past its slot simulates
// an overrun.
//
// Thread-safety: Start/RequestStop/Join/stats may be called from any thread; the body runs on the
// cycle thread (or the thread calling RunInCallingThread), one cycle at a time.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <string>
#include <thread>

#include "absl/time/time.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"

namespace vrc::machine {

struct CycleTiming {
  int64_t slot = 0;  // this cycle's slot: scheduled = start + slot * period
  MonoTime scheduled{};
  MonoTime started{};  // Clock::Now() on waking
  Nanos jitter{0};     // started - scheduled
  Nanos period{0};     // started - the previous cycle's start; 0 for the first cycle
  int64_t missed = 0;  // slots skipped right before this one
};

struct CycleThreadStats {
  int64_t cycles = 0;  // bodies run
  int64_t missed = 0;  // slots skipped in total
  Nanos max_jitter{0};
  // How Start() scheduled the thread: "SCHED_FIFO priority 50", or "normal" with the reason a
  // requested real-time priority was refused (no CAP_SYS_NICE, RLIMIT_RTPRIO 0). Empty before.
  bool realtime = false;
  std::string scheduling;
};

// Locks the process's pages in memory as they are touched (mlockall with MCL_CURRENT |
// MCL_FUTURE | MCL_ONFAULT), so that the cycle thread never waits for a page to come back from
// swap or a dropped file page; MCL_ONFAULT keeps untouched memory (thread stacks) out of RAM.
// Only where locking cannot starve the process later: with CAP_IPC_LOCK or an unlimited
// RLIMIT_MEMLOCK; with a bounded one an allocation past the bound would fail, so nothing is
// locked. Returns whether it is locked and what was done, for the start line: "memory locked" or
// "memory not locked (REASON)".
struct MemoryLock {
  bool locked = false;
  std::string description;
};
MemoryLock LockProcessMemory();

class CycleThread {
 public:
  // Returns false to end the schedule (no further cycle runs).
  using Body = std::function<bool(const CycleTiming&)>;

  // period > 0 (VRC_CHECK). `clock` must outlive this object.
  CycleThread(Clock& clock, absl::Duration period, Body body);
  // RequestStop() and Join().
  ~CycleThread();
  CycleThread(const CycleThread&) = delete;
  CycleThread& operator=(const CycleThread&) = delete;

  // Starts the cycle thread; the first slot is Clock::Now(). At most once (VRC_CHECK), and not
  // together with RunInCallingThread. With realtime_priority in 1..99 the thread runs SCHED_FIFO at
  // that priority when the process may (as a controller beside a robot should: a cycle stalled by
  // other work starves the drives' watchdog); when refused it runs with normal scheduling and
  // stats() says why. 0: normal scheduling. Other values: VRC_CHECK.
  void Start(int realtime_priority = 0) ABSL_LOCKS_EXCLUDED(mu_);
  // The schedule ends before the next cycle (the current one completes). Any thread.
  void RequestStop();
  // Waits for the cycle thread to end (after RequestStop or the body returning false). No-op when
  // it was never started. Not from the body itself.
  void Join();

  // Runs the same schedule in the calling thread until the body returns false, RequestStop is
  // called, or max_cycles bodies ran; returns the number of bodies run. For tests and tools.
  int64_t RunInCallingThread(int64_t max_cycles) ABSL_LOCKS_EXCLUDED(mu_);

  CycleThreadStats stats() const ABSL_LOCKS_EXCLUDED(mu_);

 private:
  int64_t Loop(int64_t max_cycles) ABSL_LOCKS_EXCLUDED(mu_);
  void CountMissed(int64_t slots) ABSL_LOCKS_EXCLUDED(mu_);

  Clock& clock_;
  const Nanos period_;
  Body body_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
  mutable Mutex mu_;
  CycleThreadStats stats_ ABSL_GUARDED_BY(mu_);
};

}  // namespace vrc::machine
