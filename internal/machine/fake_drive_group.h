// Test-only DriveGroup: records every command the machine box gives, and answers state requests
// from a scripted module model (positions follow the setpoints at once, or stand still), with
// faults, silence, bus errors and slow answers (advancing a FakeClock) injected per test.
//
// Thread-safety: every method locks one mutex, so a test thread may inspect and script it while
// the controller's cycle thread uses it.
#pragma once

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "absl/types/span.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"
#include "internal/drives/drive_group.h"

namespace vrc::machine::testing {

class FakeDriveGroup final : public drives::DriveGroup {
 public:
  struct Sent {
    std::vector<double> positions;  // module frame, by module index
    absl::Duration step;
    MonoTime time{};
  };

  FakeDriveGroup(std::vector<int> ids, std::vector<drives::ModuleLimits> limits,
                 FakeClock* clock = nullptr)
      : ids_(std::move(ids)), limits_(std::move(limits)), clock_(clock) {
    const size_t n = ids_.size();
    position_.assign(n, 0.0);
    silent_.assign(n, false);
    fault_.assign(n, false);
    fault_reason_.assign(n, "");
    halted_.assign(n, false);
  }

  // --- DriveGroup ---
  int num_modules() const override { return static_cast<int>(ids_.size()); }
  const std::vector<int>& module_ids() const override { return ids_; }

  absl::StatusOr<std::vector<drives::ModuleLimits>> Discover(absl::Duration) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++discovers_;
    return limits_;
  }
  absl::Status Reset(absl::Duration) override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++resets_;
    if (!reset_error_.ok()) return reset_error_;
    for (size_t m = 0; m < ids_.size(); ++m) {
      if (sticky_fault_) continue;
      fault_[m] = false;
      fault_reason_[m].clear();
      halted_[m] = false;
    }
    return absl::OkStatus();
  }
  absl::Status Home(absl::Duration) override { return absl::OkStatus(); }
  absl::Status Halt() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++halts_;
    halt_at_sent_.push_back(sent_.size());
    for (size_t m = 0; m < ids_.size(); ++m) halted_[m] = true;
    return absl::OkStatus();
  }
  absl::Status SendSetpoints(absl::Span<const double> positions, absl::Duration step) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    if (!send_error_.ok()) return send_error_;
    sent_.push_back(Sent{std::vector<double>(positions.begin(), positions.end()), step,
                         clock_ != nullptr ? clock_->Now() : MonoTime{}});
    if (follow_) {
      for (size_t m = 0; m < positions.size(); ++m) {
        if (!halted_[m] && !fault_[m]) position_[m] = positions[m];
      }
    }
    return absl::OkStatus();
  }
  absl::Status RefreshWatchdog() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++watchdogs_;
    return watchdog_error_;
  }
  absl::Status RequestState() override ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    ++requests_;
    return absl::OkStatus();
  }
  using drives::DriveGroup::CollectState;
  absl::Status CollectState(absl::Duration timeout, std::vector<drives::ModuleState>* out) override
      ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    last_collect_timeout_ = timeout;
    if (clock_ != nullptr && collect_advance_ > Nanos(0)) {
      clock_->Advance(collect_advance_);
      collect_advance_ = Nanos(0);
    }
    if (!collect_error_.ok()) return collect_error_;
    std::vector<drives::ModuleState>& states = *out;
    states.resize(ids_.size());
    for (size_t m = 0; m < ids_.size(); ++m) {
      drives::ModuleState& s = states[m];
      s.id = ids_[m];
      s.position = position_[m];
      s.answered = !silent_[m];
      s.homed = true;
      s.halted = halted_[m];
      s.fault = fault_[m];
      s.fault_reason = fault_reason_[m];
    }
    return absl::OkStatus();
  }
  bool synchronised_motion() const override { return true; }

  // --- Scripting ---
  void SetPosition(int module, double p) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    position_[static_cast<size_t>(module)] = p;
  }
  void SetFollow(bool follow) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    follow_ = follow;
  }
  void SetSilent(int module, bool silent) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    silent_[static_cast<size_t>(module)] = silent;
  }
  void SetFault(int module, const std::string& reason) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    fault_[static_cast<size_t>(module)] = true;
    fault_reason_[static_cast<size_t>(module)] = reason;
    halted_[static_cast<size_t>(module)] = true;
  }
  void SetStickyFault(bool sticky) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    sticky_fault_ = sticky;
  }
  void SetResetError(absl::Status s) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    reset_error_ = std::move(s);
  }
  void SetSendError(absl::Status s) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    send_error_ = std::move(s);
  }
  void SetWatchdogError(absl::Status s) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    watchdog_error_ = std::move(s);
  }
  void SetCollectError(absl::Status s) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    collect_error_ = std::move(s);
  }
  // The next CollectState advances the fake clock by d first (a slow bus: the cycle overruns).
  void AdvanceClockInNextCollect(Nanos d) ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    collect_advance_ = d;
  }

  // --- Inspection ---
  std::vector<Sent> sent() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return sent_;
  }
  size_t sent_count() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return sent_.size();
  }
  int halts() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return halts_;
  }
  // sent_count() at each Halt.
  std::vector<size_t> halt_at_sent() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return halt_at_sent_;
  }
  int resets() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return resets_;
  }
  int watchdogs() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return watchdogs_;
  }
  int requests() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return requests_;
  }
  absl::Duration last_collect_timeout() const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return last_collect_timeout_;
  }
  double position(int module) const ABSL_LOCKS_EXCLUDED(mu_) {
    MutexLock lock(&mu_);
    return position_[static_cast<size_t>(module)];
  }

 private:
  mutable Mutex mu_;
  const std::vector<int> ids_;
  const std::vector<drives::ModuleLimits> limits_;
  FakeClock* clock_;  // not guarded: set once; FakeClock is thread-safe
  std::vector<double> position_ ABSL_GUARDED_BY(mu_);
  std::vector<bool> silent_ ABSL_GUARDED_BY(mu_);
  std::vector<bool> fault_ ABSL_GUARDED_BY(mu_);
  std::vector<bool> halted_ ABSL_GUARDED_BY(mu_);
  std::vector<std::string> fault_reason_ ABSL_GUARDED_BY(mu_);
  bool follow_ ABSL_GUARDED_BY(mu_) = true;
  bool sticky_fault_ ABSL_GUARDED_BY(mu_) = false;
  absl::Status reset_error_ ABSL_GUARDED_BY(mu_);
  absl::Status send_error_ ABSL_GUARDED_BY(mu_);
  absl::Status watchdog_error_ ABSL_GUARDED_BY(mu_);
  absl::Status collect_error_ ABSL_GUARDED_BY(mu_);
  Nanos collect_advance_ ABSL_GUARDED_BY(mu_){0};
  std::vector<Sent> sent_ ABSL_GUARDED_BY(mu_);
  std::vector<size_t> halt_at_sent_ ABSL_GUARDED_BY(mu_);
  int discovers_ ABSL_GUARDED_BY(mu_) = 0;
  int resets_ ABSL_GUARDED_BY(mu_) = 0;
  int halts_ ABSL_GUARDED_BY(mu_) = 0;
  int watchdogs_ ABSL_GUARDED_BY(mu_) = 0;
  int requests_ ABSL_GUARDED_BY(mu_) = 0;
  absl::Duration last_collect_timeout_ ABSL_GUARDED_BY(mu_) = absl::ZeroDuration();
};

}  // namespace vrc::machine::testing
