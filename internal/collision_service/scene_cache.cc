#include "internal/collision_service/scene_cache.h"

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

using collision::FclCollisionChecker;

class SceneCache::Entry {
 public:
  Entry(std::string hash, std::unique_ptr<const FclCollisionChecker> prototype, size_t max_pooled,
        uint64_t bytes)
      : hash_(std::move(hash)),
        prototype_(std::move(prototype)),
        max_pooled_(max_pooled),
        bytes_(bytes) {}
  const std::string& hash() const { return hash_; }
  uint64_t bytes() const { return bytes_; }  // the scene's estimated footprint

  std::unique_ptr<FclCollisionChecker> Take() {
    {
      MutexLock lock(&mu_);
      if (!pool_.empty()) {
        std::unique_ptr<FclCollisionChecker> checker = std::move(pool_.back());
        pool_.pop_back();
        return checker;
      }
    }
    return prototype_->Clone();
  }
  void Give(std::unique_ptr<FclCollisionChecker> checker) {
    MutexLock lock(&mu_);
    if (pool_.size() < max_pooled_) pool_.push_back(std::move(checker));
  }

 private:
  const std::string hash_;
  const std::unique_ptr<const FclCollisionChecker> prototype_;  // never checks; only Clone()d
  const size_t max_pooled_;
  const uint64_t bytes_;
  Mutex mu_;
  std::vector<std::unique_ptr<FclCollisionChecker>> pool_ ABSL_GUARDED_BY(mu_);
};

SceneCache::Lease::Lease(std::shared_ptr<Entry> entry)
    : entry_(std::move(entry)), checker_(entry_->Take()) {}
SceneCache::Lease::~Lease() { entry_->Give(std::move(checker_)); }

// A scene queued or being built, shared by the Inserts waiting for it. Its mutable fields are
// guarded by State::mu (not expressible as an annotation across the two structs).
struct SceneCache::Build {
  Build(std::string h, scene::Scene s, collision::FclFootprint f)
      : hash(std::move(h)), scene(std::move(s)), footprint(f) {}
  const std::string hash;
  scene::Scene scene;  // released once built (its meshes are shared, not copied)
  const collision::FclFootprint footprint;
  int waiters = 0;       // Inserts waiting for it
  bool started = false;  // taken by the build thread
  bool done = false;     // result is set
  absl::StatusOr<std::shared_ptr<Entry>> result = absl::UnknownError("not built yet");
};

struct SceneCache::State {
  std::shared_ptr<const model::RobotModel> robot;
  collision::FclOptions fcl;
  SceneCacheOptions options;

  mutable Mutex mu;
  std::list<std::shared_ptr<Entry>> lru ABSL_GUARDED_BY(mu);  // most recently used first
  std::unordered_map<std::string, std::list<std::shared_ptr<Entry>>::iterator> index
      ABSL_GUARDED_BY(mu);
  uint64_t cached_bytes ABSL_GUARDED_BY(mu) = 0;  // the footprints of the scenes in lru
  // Scenes queued or being built, by hash: later Inserts of the same scene wait for that build.
  std::unordered_map<std::string, std::shared_ptr<Build>> building ABSL_GUARDED_BY(mu);
  std::deque<std::shared_ptr<Build>> queue ABSL_GUARDED_BY(mu);  // not started, oldest first
  bool stopping ABSL_GUARDED_BY(mu) = false;
  CondVar work;   // the build thread's: queue or stopping changed
  CondVar built;  // the waiters': a build is done (or was failed at shutdown)
  std::thread thread;

  // What a change leaves to report once the lock is released: events, the new size, and the
  // scenes dropped (destroyed outside the lock: a big scene's BVHs take a while to free).
  struct Report {
    std::vector<SceneCacheEvent> events;
    std::vector<std::shared_ptr<Entry>> dropped;
    int scenes = -1;
    uint64_t bytes = 0;
  };

  void Event(SceneCacheEvent e) const {
    if (options.on_event) options.on_event(e);
  }
  void Send(Report& report) const {
    for (SceneCacheEvent e : report.events) Event(e);
    if (report.scenes >= 0) {
      if (options.on_size) options.on_size(report.scenes);
      if (options.on_bytes) options.on_bytes(report.bytes);
    }
    report = Report();
  }

  void DropLeastRecent(SceneCacheEvent why, Report* report) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    cached_bytes -= lru.back()->bytes();
    index.erase(lru.back()->hash());
    report->dropped.push_back(std::move(lru.back()));
    lru.pop_back();
    report->events.push_back(why);
  }
  void Sized(Report* report) const ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu) {
    report->scenes = static_cast<int>(lru.size());
    report->bytes = cached_bytes;
  }

  absl::Status CheckBounds(const collision::FclFootprint& f) const {
    if (f.triangles > options.max_scene_triangles) {
      Event(SceneCacheEvent::kRefusedTriangles);
      return absl::ResourceExhaustedError(
          absl::StrCat("scene has ", f.triangles, " mesh triangles, over the bound ",
                       "max_scene_triangles = ", options.max_scene_triangles));
    }
    if (f.bytes > options.max_scene_bytes) {
      Event(SceneCacheEvent::kRefusedBytes);
      return absl::ResourceExhaustedError(
          absl::StrCat("scene's collision geometry is estimated at ", f.bytes, " bytes (",
                       f.objects, " objects, ", f.triangles, " triangles, ", f.vertices,
                       " vertices), over the bound max_scene_bytes = ", options.max_scene_bytes));
    }
    return absl::OkStatus();
  }

  absl::StatusOr<std::shared_ptr<Entry>> BuildEntry(const Build& b) const {
    if (options.on_build) options.on_build();
    absl::StatusOr<std::unique_ptr<FclCollisionChecker>> checker =
        FclCollisionChecker::Create(*robot, b.scene, fcl);
    if (!checker.ok()) return checker.status();
    return std::make_shared<Entry>(b.hash, *std::move(checker), options.max_pooled_checkers,
                                   b.footprint.bytes);
  }

  // The build thread: takes the oldest queued build, makes room for its footprint, builds it
  // outside the lock and caches it unless nobody waits for it any more.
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
                absl::StrCat("scene ", q->hash, " was not built: the pod is shutting down"));
            building.erase(q->hash);
          }
          queue.clear();
          built.NotifyAll();
          return;
        }
        b = std::move(queue.front());
        queue.pop_front();
        b->started = true;
        while (!lru.empty() && cached_bytes + b->footprint.bytes > options.max_bytes) {
          DropLeastRecent(SceneCacheEvent::kEvictedBytes, &report);
        }
        if (!report.dropped.empty()) Sized(&report);
      }
      Send(report);
      absl::StatusOr<std::shared_ptr<Entry>> result = BuildEntry(*b);
      absl::StatusOr<std::shared_ptr<Entry>> unwanted = absl::CancelledError("");
      {
        MutexLock lock(&mu);
        building.erase(b->hash);
        if (b->waiters == 0) {
          report.events.push_back(SceneCacheEvent::kBuildAbandoned);
          unwanted = std::move(result);
          result = absl::CancelledError("nobody waits for this build");
        } else if (result.ok()) {
          lru.push_front(*result);
          index[b->hash] = lru.begin();
          cached_bytes += (*result)->bytes();
          while (lru.size() > 1 && (static_cast<int>(lru.size()) > options.capacity ||
                                    cached_bytes > options.max_bytes)) {
            DropLeastRecent(static_cast<int>(lru.size()) > options.capacity
                                ? SceneCacheEvent::kEvictedCount
                                : SceneCacheEvent::kEvictedBytes,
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
      b->scene = scene::Scene();
      b.reset();
    }
  }
};

absl::StatusOr<std::unique_ptr<SceneCache>> SceneCache::Create(
    std::shared_ptr<const model::RobotModel> robot, collision::FclOptions fcl,
    SceneCacheOptions options) {
  if (options.capacity < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("scene cache capacity must be >= 1, got ", options.capacity));
  }
  if (options.max_scene_triangles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_scene_triangles must be >= 1, got ", options.max_scene_triangles));
  }
  if (options.max_scene_bytes < 1 || options.max_scene_bytes > options.max_bytes) {
    return absl::InvalidArgumentError(absl::StrCat("max_scene_bytes must be in 1..max_bytes (",
                                                   options.max_bytes, "), got ",
                                                   options.max_scene_bytes));
  }
  auto state = std::make_unique<State>();
  state->robot = std::move(robot);
  state->fcl = std::move(fcl);
  state->options = std::move(options);
  State* s = state.get();
  state->thread = std::thread([s] { s->BuildLoop(); });
  return std::unique_ptr<SceneCache>(new SceneCache(std::move(state)));
}

SceneCache::SceneCache(std::unique_ptr<State> state) : state_(std::move(state)) {}
SceneCache::~SceneCache() {
  {
    MutexLock lock(&state_->mu);
    state_->stopping = true;
    state_->work.NotifyAll();
  }
  state_->thread.join();
}

std::shared_ptr<SceneCache::Entry> SceneCache::Lookup(const std::string& hash) {
  MutexLock lock(&state_->mu);
  auto it = state_->index.find(hash);
  if (it == state_->index.end()) return nullptr;
  state_->lru.splice(state_->lru.begin(), state_->lru, it->second);
  return *it->second;
}

absl::Status SceneCache::CheckBounds(const scene::Scene& scene) const {
  return state_->CheckBounds(collision::EstimateFclFootprint(scene));
}

absl::StatusOr<std::shared_ptr<SceneCache::Entry>> SceneCache::Insert(const std::string& hash,
                                                                      const scene::Scene& scene,
                                                                      const SceneWait& wait) {
  using SystemClock = std::chrono::system_clock;
  State& s = *state_;
  const collision::FclFootprint footprint = collision::EstimateFclFootprint(scene);
  if (absl::Status bounds = s.CheckBounds(footprint); !bounds.ok()) return bounds;
  std::shared_ptr<Build> b;
  {
    MutexLock lock(&s.mu);
    if (auto it = s.index.find(hash); it != s.index.end()) {
      s.lru.splice(s.lru.begin(), s.lru, it->second);
      return *it->second;
    }
    if (auto it = s.building.find(hash); it != s.building.end()) {
      b = it->second;
    } else {
      b = std::make_shared<Build>(hash, scene, footprint);
      s.building.emplace(hash, b);
      s.queue.push_back(b);
      s.work.NotifyOne();
    }
    ++b->waiters;
  }
  for (;;) {
    // Asked outside the lock: `cancelled` may be a call into the RPC library.
    absl::Status gone;
    if (SystemClock::now() >= wait.deadline) {
      gone = absl::DeadlineExceededError(absl::StrCat("deadline exceeded while scene ", hash, " (",
                                                      footprint.triangles,
                                                      " triangles) was being built"));
    } else if (wait.cancelled && wait.cancelled()) {
      gone = absl::CancelledError(absl::StrCat("call cancelled while scene ", hash, " (",
                                               footprint.triangles, " triangles) was being built"));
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
        s.building.erase(hash);
        if (auto it = std::find(s.queue.begin(), s.queue.end(), b); it != s.queue.end()) {
          s.queue.erase(it);
        }
        abandoned = true;
      }
    }
    if (abandoned) s.Event(SceneCacheEvent::kBuildAbandoned);
    s.Event(gone.code() == absl::StatusCode::kCancelled ? SceneCacheEvent::kWaitCancelled
                                                        : SceneCacheEvent::kWaitDeadline);
    return gone;
  }
}

int SceneCache::size() const {
  MutexLock lock(&state_->mu);
  return static_cast<int>(state_->lru.size());
}

uint64_t SceneCache::bytes() const {
  MutexLock lock(&state_->mu);
  return state_->cached_bytes;
}

FclCollisionChecker& SceneCache::LeaseFor(std::shared_ptr<Entry> entry,
                                          std::unique_ptr<Lease>* kept,
                                          std::unique_ptr<Lease>* own) {
  std::unique_ptr<Lease>& lease = kept != nullptr ? *kept : *own;
  if (lease == nullptr || lease->entry() != entry.get()) {
    lease.reset();  // back to its pool first: the new lease may take it again
    lease = std::make_unique<Lease>(std::move(entry));
  }
  return lease->checker();
}

}  // namespace vrc::rpc
