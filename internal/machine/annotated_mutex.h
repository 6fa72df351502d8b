// A std::mutex that clang's -Wthread-safety analysis understands, so that members can be
// ABSL_GUARDED_BY it and functions ABSL_EXCLUSIVE_LOCKS_REQUIRED / ABSL_LOCKS_EXCLUDED it
// (absl/base/thread_annotations.h). absl::Mutex carries those annotations itself but is not an
// option here: Debian's Abseil is built without ThreadSanitizer annotations, so TSan would see no
// ordering through an absl::Mutex; it sees std::mutex's.
//
//   mutable AnnotatedMutex mu_;
//   int count_ ABSL_GUARDED_BY(mu_) = 0;
//   void Bump() ABSL_LOCKS_EXCLUDED(mu_) { AnnotatedMutexLock lock(mu_); ++count_; }
//
// Thread-safety: that of std::mutex.
#pragma once

#include <mutex>

#include "absl/base/thread_annotations.h"

namespace vrc::machine {

class ABSL_LOCKABLE AnnotatedMutex {
 public:
  AnnotatedMutex() = default;
  AnnotatedMutex(const AnnotatedMutex&) = delete;
  AnnotatedMutex& operator=(const AnnotatedMutex&) = delete;

  void Lock() ABSL_EXCLUSIVE_LOCK_FUNCTION() { mu_.lock(); }
  void Unlock() ABSL_UNLOCK_FUNCTION() { mu_.unlock(); }
  bool TryLock() ABSL_EXCLUSIVE_TRYLOCK_FUNCTION(true) { return mu_.try_lock(); }

 private:
  std::mutex mu_;
};

// Holds an AnnotatedMutex for its scope.
class ABSL_SCOPED_LOCKABLE AnnotatedMutexLock {
 public:
  explicit AnnotatedMutexLock(AnnotatedMutex& mu) ABSL_EXCLUSIVE_LOCK_FUNCTION(mu) : mu_(mu) {
    mu_.Lock();
  }
  ~AnnotatedMutexLock() ABSL_UNLOCK_FUNCTION() { mu_.Unlock(); }
  AnnotatedMutexLock(const AnnotatedMutexLock&) = delete;
  AnnotatedMutexLock& operator=(const AnnotatedMutexLock&) = delete;

 private:
  AnnotatedMutex& mu_;
};

}  // namespace vrc::machine
