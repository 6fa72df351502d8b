// LogRateLimiter: at most one log line per interval for messages a client can cause (a request
// that fails to parse, a refused connection), so that no client can fill a service's log; the
// lines left out are counted and the count goes out with the next line.
//
//   static LogRateLimiter limiter;  // one per kind of message
//   int64_t left_out = 0;
//   if (limiter.Allow(absl::GetCurrentTimeNanos(), &left_out)) Print(message, left_out);
//
// Thread-safety: Allow may be called from any thread (lock-free; never blocks, usable in a
// library callback).
#pragma once

#include <atomic>
#include <cstdint>

namespace vrc {

class LogRateLimiter {
 public:
  explicit LogRateLimiter(int64_t interval_ns = 1'000'000'000) : interval_ns_(interval_ns) {}

  // True when a line may be written at `now_ns` (the first call, then once `interval_ns` has
  // passed since the last allowed one); *left_out is then the number of calls refused since that
  // one. False (and counted) otherwise.
  bool Allow(int64_t now_ns, int64_t* left_out) {
    int64_t last = last_ns_.load(std::memory_order_relaxed);
    if ((allowed_once_.load(std::memory_order_relaxed) && now_ns - last < interval_ns_) ||
        !last_ns_.compare_exchange_strong(last, now_ns, std::memory_order_relaxed)) {
      refused_.fetch_add(1, std::memory_order_relaxed);
      return false;
    }
    allowed_once_.store(true, std::memory_order_relaxed);
    *left_out = refused_.exchange(0, std::memory_order_relaxed);
    return true;
  }

 private:
  const int64_t interval_ns_;
  std::atomic<int64_t> last_ns_{0};
  std::atomic<bool> allowed_once_{false};
  std::atomic<int64_t> refused_{0};
};

}  // namespace vrc
