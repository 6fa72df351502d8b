#include "internal/machine/cycle_thread.h"

#include <pthread.h>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <string>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"

namespace vrc::machine {
namespace {

// The first slot index whose time is at or after `t`.
int64_t SlotAtOrAfter(MonoTime start, Nanos period, MonoTime t) {
  const Nanos since = t - start;
  if (since <= Nanos(0)) return 0;
  return (since.count() + period.count() - 1) / period.count();
}

// CAP_IPC_LOCK (bit 14) in the process's effective capabilities (/proc/self/status CapEff): root
// in a container usually lacks it, and then RLIMIT_MEMLOCK applies to root too.
bool HasIpcLockCapability() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("CapEff:", 0) != 0) continue;
    const unsigned long long caps = std::strtoull(line.c_str() + 7, nullptr, 16);
    return (caps >> 14) & 1ULL;
  }
  return false;
}

}  // namespace

MemoryLock LockProcessMemory() {
  rlimit limit{};
  if (getrlimit(RLIMIT_MEMLOCK, &limit) != 0) {
    return {false, absl::StrCat("memory not locked (getrlimit: ", std::strerror(errno), ")")};
  }
  if (limit.rlim_cur != RLIM_INFINITY && !HasIpcLockCapability()) {
    return {false, absl::StrCat("memory not locked (RLIMIT_MEMLOCK is ", limit.rlim_cur,
                                " bytes, not unlimited, and no CAP_IPC_LOCK)")};
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE | MCL_ONFAULT) != 0) {
    return {false, absl::StrCat("memory not locked (mlockall: ", std::strerror(errno), ")")};
  }
  return {true, "memory locked"};
}

CycleThread::CycleThread(Clock& clock, absl::Duration period, Body body)
    : clock_(clock), period_(absl::ToChronoNanoseconds(period)), body_(std::move(body)) {
  VRC_CHECK(period_ > Nanos(0)) << "cycle period must be > 0";
  VRC_CHECK(body_ != nullptr) << "cycle body is empty";
}

CycleThread::~CycleThread() {
  RequestStop();
  Join();
}

void CycleThread::Start(int realtime_priority) {
  VRC_CHECK(!thread_.joinable()) << "CycleThread started twice";
  VRC_CHECK(realtime_priority >= 0 && realtime_priority <= 99)
      << "realtime priority " << realtime_priority << " outside 0..99";
  thread_ = std::thread([this] { Loop(-1); });
  bool realtime = false;
  std::string scheduling = "normal";
  if (realtime_priority > 0) {
    sched_param param{};
    param.sched_priority = realtime_priority;
    const int rc = pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &param);
    realtime = rc == 0;
    scheduling = realtime ? absl::StrCat("SCHED_FIFO priority ", realtime_priority)
                          : absl::StrCat("normal (SCHED_FIFO priority ", realtime_priority,
                                         " refused: ", std::strerror(rc), ")");
  }
  MutexLock lock(&mu_);
  stats_.realtime = realtime;
  stats_.scheduling = scheduling;
}

void CycleThread::RequestStop() { stop_.store(true); }

void CycleThread::Join() {
  if (thread_.joinable()) thread_.join();
}

int64_t CycleThread::RunInCallingThread(int64_t max_cycles) {
  VRC_CHECK(!thread_.joinable()) << "RunInCallingThread while the cycle thread runs";
  return Loop(max_cycles);
}

CycleThreadStats CycleThread::stats() const {
  MutexLock lock(&mu_);
  return stats_;
}

void CycleThread::CountMissed(int64_t slots) {
  if (slots == 0) return;
  MutexLock lock(&mu_);
  stats_.missed += slots;
}

int64_t CycleThread::Loop(int64_t max_cycles) {
  const MonoTime start = clock_.Now();
  int64_t slot = 0;
  int64_t missed = 0;  // skipped since the last body
  int64_t ran = 0;
  MonoTime previous_start{};
  while (!stop_.load() && (max_cycles < 0 || ran < max_cycles)) {
    const MonoTime scheduled = start + slot * period_;
    clock_.SleepUntil(scheduled);
    const MonoTime now = clock_.Now();
    if (now - scheduled >= period_) {
      // Woke up a whole period late (the thread was not scheduled): this slot is gone too.
      const int64_t next = std::max(slot + 1, SlotAtOrAfter(start, period_, now));
      CountMissed(next - slot);
      missed += next - slot;
      slot = next;
      continue;
    }
    CycleTiming timing;
    timing.slot = slot;
    timing.scheduled = scheduled;
    timing.started = now;
    timing.jitter = now - scheduled;
    timing.period = ran == 0 ? Nanos(0) : now - previous_start;
    timing.missed = missed;
    {
      MutexLock lock(&mu_);
      ++stats_.cycles;
      stats_.max_jitter = std::max(stats_.max_jitter, timing.jitter);
    }
    missed = 0;
    previous_start = now;
    ++ran;
    if (!body_(timing)) break;
    // An overrun (the body ended after the next slot's time) skips to the first slot boundary
    // after it rather than starting late: cycles stay aligned with the schedule.
    const int64_t next = std::max(slot + 1, SlotAtOrAfter(start, period_, clock_.Now()));
    CountMissed(next - (slot + 1));
    missed += next - (slot + 1);
    slot = next;
  }
  return ran;
}

}  // namespace vrc::machine
