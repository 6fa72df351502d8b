#include "internal/collision_service/content_cache.h"

#include <algorithm>
#include <deque>
#include <list>
#include <thread>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/common/mutex.h"

namespace vrc::rpc {

// A value queued or being built, shared by the Inserts waiting for it. Its mutable fields are
// guarded by State::mu (not expressible as an annotation across the two structs).
struct ContentCache::Build {
  Build(std::string k, uint64_t b, BuildFn f, std::string w)
      : key(std::move(k)), bytes(b), build(std::move(f)), what(std::move(w)) {}
  const std::string key;
  const uint64_t bytes;
  BuildFn build;  // released once run (it may hold the input, e.g. a scene's meshes)
  const std::string what;
  int waiters = 0;       // Inserts waiting for it
  bool started = false;  // taken by the build thread
  bool done = false;     // result is set
  absl::StatusOr<Value> result = absl::UnknownError("not built yet");
};

struct ContentCache::State {
  struct Entry {
    std::string key;
    uint64_t bytes = 0;
    Value value;
  };
  ContentCacheOptions options;

  mutable Mutex mu;
  std::list<Entry> lru ABSL_GUARDED_BY(mu);  // most recently used first
  std::unordered_map<std::string, std::list<Entry>::iterator> index ABSL_GUARDED_BY(mu);
  uint64_t cached_bytes ABSL_GUARDED_BY(mu) = 0;  // the sizes of the values in lru
  // Values queued or being built, by key: later Inserts of the same key wait for that build.
  std::unordered_map<std::string, std::shared_ptr<Build>> building ABSL_GUARDED_BY(mu);
  std::deque<std::shared_ptr<Build>> queue ABSL_GUARDED_BY(mu);  // not started, oldest first
  bool stopping ABSL_GUARDED_BY(mu) = false;
  CondVar work;   // the build thread's: queue or stopping changed
  CondVar built;  // the waiters': a build is done (or was failed at shutdown)
  std::thread thread;

  // What a change leaves to report once the lock is released: events, the new size, and the
  // values dropped (destroyed outside the lock: a big scene's BVHs take a while to free).
  struct Report {
    std::vector<CacheEvent> events;
    std::vector<Value> dropped;
    int values = -1;
    uint64_t bytes = 0;
  };

  void Event(CacheEvent e) const {
    if (options.on_event) options.on_event(e);
  }
  void Send(Report& report) const {
    for (CacheEvent e : report.events) Event(e);
    if (report.values >= 0) {
      if (options.on_size) options.on_size(report.values);
      if (options.on_bytes) options.on_bytes(report.bytes);
    }
    report = Report();
  }

  void DropLeastRecent(CacheEvent why, Report* report) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    cached_bytes -= lru.back().bytes;
    index.erase(lru.back().key);
    report->dropped.push_back(std::move(lru.back().value));
    lru.pop_back();
    report->events.push_back(why);
  }
  void Sized(Report* report) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    report->values = static_cast<int>(lru.size());
    report->bytes = cached_bytes;
  }

  // The build thread: takes the oldest queued build, makes room for its size, builds it outside
  // the lock and caches it unless nobody waits for it any more.
  void BuildLoop() {
    for (;;) {
      std::shared_ptr<Build> b;
      Report report;
      {
        MutexLock lock(&mu);
        while (!stopping && queue.empty()) work.Wait(&mu);
        if (stopping) {
          for (const std::shared_ptr<Build>& q : queue) {
            q->done = true;
            q->result = absl::UnavailableError(
                absl::StrCat(q->what, " was not built: the pod is shutting down"));
            building.erase(q->key);
          }
          queue.clear();
          built.NotifyAll();
          return;
        }
        b = std::move(queue.front());
        queue.pop_front();
        b->started = true;
        while (!lru.empty() && cached_bytes + b->bytes > options.max_bytes) {
          DropLeastRecent(CacheEvent::kEvictedBytes, &report);
        }
        if (!report.dropped.empty()) Sized(&report);
      }
      Send(report);
      absl::StatusOr<Value> result = b->build();
      b->build = nullptr;
      absl::StatusOr<Value> unwanted = absl::CancelledError("");
      {
        MutexLock lock(&mu);
        building.erase(b->key);
        if (b->waiters == 0) {
          report.events.push_back(CacheEvent::kBuildAbandoned);
          unwanted = std::move(result);
          result = absl::CancelledError("nobody waits for this build");
        } else if (result.ok()) {
          lru.push_front(Entry{b->key, b->bytes, *result});
          index[b->key] = lru.begin();
          cached_bytes += b->bytes;
          while (lru.size() > 1 && (static_cast<int>(lru.size()) > options.capacity ||
                                    cached_bytes > options.max_bytes)) {
            DropLeastRecent(static_cast<int>(lru.size()) > options.capacity
                                ? CacheEvent::kEvictedCount
                                : CacheEvent::kEvictedBytes,
                            &report);
          }
          Sized(&report);
        }
      }
      // Reported before the waiters are woken: what they see after Insert includes it.
      Send(report);
      {
        MutexLock lock(&mu);
        b->result = std::move(result);
        b->done = true;
        built.NotifyAll();
      }
      b.reset();
    }
  }
};

absl::Status CheckPerValueBounds(const std::string& what, uint64_t max_triangles,
                                 uint64_t max_one_bytes, uint64_t max_bytes) {
  if (max_triangles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_", what, "_triangles must be >= 1, got ", max_triangles));
  }
  if (max_one_bytes < 1 || max_one_bytes > max_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("max_", what, "_bytes must be in 1..max_bytes (",
                                                   max_bytes, "), got ", max_one_bytes));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::unique_ptr<ContentCache>> ContentCache::Create(ContentCacheOptions options) {
  if (options.capacity < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("cache capacity must be >= 1, got ", options.capacity));
  }
  if (options.max_bytes < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("cache max_bytes must be >= 1, got ", options.max_bytes));
  }
  auto state = std::make_unique<State>();
  state->options = std::move(options);
  State* s = state.get();
  state->thread = std::thread([s] { s->BuildLoop(); });
  return std::unique_ptr<ContentCache>(new ContentCache(std::move(state)));
}

ContentCache::ContentCache(std::unique_ptr<State> state) : state_(std::move(state)) {}
ContentCache::~ContentCache() {
  {
    MutexLock lock(&state_->mu);
    state_->stopping = true;
    state_->work.NotifyAll();
  }
  state_->thread.join();
}

ContentCache::Value ContentCache::Lookup(const std::string& key) {
  MutexLock lock(&state_->mu);
  auto it = state_->index.find(key);
  if (it == state_->index.end()) return nullptr;
  state_->lru.splice(state_->lru.begin(), state_->lru, it->second);
  return it->second->value;
}

absl::StatusOr<ContentCache::Value> ContentCache::Insert(const std::string& key, uint64_t bytes,
                                                         BuildFn build, const std::string& what,
                                                         const CacheWait& wait) {
  using SystemClock = std::chrono::system_clock;
  State& s = *state_;
  std::shared_ptr<Build> b;
  {
    MutexLock lock(&s.mu);
    if (auto it = s.index.find(key); it != s.index.end()) {
      s.lru.splice(s.lru.begin(), s.lru, it->second);
      return it->second->value;
    }
    if (auto it = s.building.find(key); it != s.building.end()) {
      b = it->second;
    } else {
      b = std::make_shared<Build>(key, bytes, std::move(build), what);
      s.building.emplace(key, b);
      s.queue.push_back(b);
      s.work.NotifyOne();
    }
    ++b->waiters;
  }
  for (;;) {
    // Asked outside the lock: `cancelled` may be a call into the RPC library.
    absl::Status gone;
    if (SystemClock::now() >= wait.deadline) {
      gone = absl::DeadlineExceededError(
          absl::StrCat("deadline exceeded while ", what, " was being built"));
    } else if (wait.cancelled && wait.cancelled()) {
      gone = absl::CancelledError(absl::StrCat("call cancelled while ", what, " was being built"));
    }
    bool abandoned = false;
    {
      MutexLock lock(&s.mu);
      if (b->done) {
        --b->waiters;
        return b->result;
      }
      if (gone.ok()) {
        SystemClock::time_point until = wait.deadline;
        if (wait.cancelled) until = std::min(until, SystemClock::now() + kCancelPoll);
        if (until == SystemClock::time_point::max()) {
          s.built.Wait(&s.mu);
        } else {
          s.built.WaitUntil(&s.mu, until);
        }
        continue;
      }
      --b->waiters;
      if (b->waiters == 0 && !b->started) {
        s.building.erase(key);
        if (auto it = std::find(s.queue.begin(), s.queue.end(), b); it != s.queue.end()) {
          s.queue.erase(it);
        }
        abandoned = true;
      }
    }
    if (abandoned) s.Event(CacheEvent::kBuildAbandoned);
    s.Event(gone.code() == absl::StatusCode::kCancelled ? CacheEvent::kWaitCancelled
                                                        : CacheEvent::kWaitDeadline);
    return gone;
  }
}

int ContentCache::size() const {
  MutexLock lock(&state_->mu);
  return static_cast<int>(state_->lru.size());
}

uint64_t ContentCache::bytes() const {
  MutexLock lock(&state_->mu);
  return state_->cached_bytes;
}

}  // namespace vrc::rpc
