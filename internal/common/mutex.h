// vrc::Mutex, MutexLock and CondVar: std::mutex and std::condition_variable with clang's
// thread-safety annotations (absl/base/thread_annotations.h), so that a member marked
// ABSL_GUARDED_BY(mu_) is checked at compile time by the clang build's -Wthread-safety.
//
// Why not absl::Mutex: Debian's Abseil is built without ThreadSanitizer annotations, so TSan sees
// no ordering through an absl::Mutex and reports races that are not there; and it is built with
// deadlock detection on, which costs every lock a global graph update. std::mutex is a pthread
// mutex, which TSan understands, and costs nothing extra. libstdc++'s std::mutex carries no
// annotations itself, hence these wrappers (they add no state and inline away).
//
//   class Counter {
//    public:
//     void Add() ABSL_LOCKS_EXCLUDED(mu_) { MutexLock lock(&mu_); ++n_; cv_.NotifyAll(); }
//     void WaitFor(int n) ABSL_LOCKS_EXCLUDED(mu_) {
//       MutexLock lock(&mu_);
//       while (n_ < n) cv_.Wait(&mu_);
//     }
//    private:
//     Mutex mu_;
//     CondVar cv_;
//     int n_ ABSL_GUARDED_BY(mu_) = 0;
//   };
//
// Thread-safety: as std::mutex and std::condition_variable.
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

#include "absl/base/thread_annotations.h"

namespace vrc {

class ABSL_LOCKABLE Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void Lock() ABSL_EXCLUSIVE_LOCK_FUNCTION() { mu_.lock(); }
  void Unlock() ABSL_UNLOCK_FUNCTION() { mu_.unlock(); }
  bool TryLock() ABSL_EXCLUSIVE_TRYLOCK_FUNCTION(true) { return mu_.try_lock(); }
  // Tells the analysis that the caller holds the lock where it cannot see that (a callback run
  // by code that took it). No run-time check.
  void AssertHeld() const ABSL_ASSERT_EXCLUSIVE_LOCK() {}

 private:
  friend class CondVar;
  std::mutex mu_;
};

// Holds `mu` for its scope.
class ABSL_SCOPED_LOCKABLE MutexLock {
 public:
  explicit MutexLock(Mutex* mu) ABSL_EXCLUSIVE_LOCK_FUNCTION(mu) : mu_(mu) { mu_->Lock(); }
  ~MutexLock() ABSL_UNLOCK_FUNCTION() { mu_->Unlock(); }
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

 private:
  Mutex* const mu_;
};

class CondVar {
 public:
  // Releases *mu while waiting and holds it again on return; may wake spuriously (loop on the
  // condition).
  void Wait(Mutex* mu) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    std::unique_lock<std::mutex> lock(mu->mu_, std::adopt_lock);
    cv_.wait(lock);
    lock.release();
  }
  // As Wait, until `deadline` at the latest; true when it woke before the deadline.
  template <typename Clock, typename Duration>
  bool WaitUntil(Mutex* mu, std::chrono::time_point<Clock, Duration> deadline)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    std::unique_lock<std::mutex> lock(mu->mu_, std::adopt_lock);
    const bool woke = cv_.wait_until(lock, deadline) == std::cv_status::no_timeout;
    lock.release();
    return woke;
  }
  template <typename Rep, typename Period>
  bool WaitFor(Mutex* mu, std::chrono::duration<Rep, Period> timeout)
      ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    return WaitUntil(mu, std::chrono::steady_clock::now() + timeout);
  }
  void NotifyOne() { cv_.notify_one(); }
  void NotifyAll() { cv_.notify_all(); }

 private:
  std::condition_variable cv_;
};

}  // namespace vrc
