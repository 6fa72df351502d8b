#include "internal/collision_service/collision_service.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <semaphore>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/collision_metrics.h"
#include "internal/collision_service/model_cache.h"
#include "internal/collision_service/overload.h"
#include "internal/collision_service/scene_cache.h"
#include "internal/common/quote.h"
#include "internal/common/status_macros.h"
#include "internal/metrics/metrics.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/status.h"
#include "internal/rpc/tls.h"
#include "internal/scene/scene.h"
#include "prometheus/counter.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"

namespace vrc::rpc {
namespace {

using collision::FclCollisionChecker;
using Clock = std::chrono::steady_clock;
using enum CollisionMethod;

// Motions with more samples than this are checked sample by sample with cancellation checks in
// between (same configurations as IsMotionFree, via the shared MotionConfiguration).
constexpr int kLongMotionSteps = 4 * CollisionServiceImpl::kCancelCheckEvery;
constexpr int kMaxConcurrentChecks = 4096;

// Sets *out to the configurations `checker` examined while this is alive, however the call ends.
class CountConfigurations {
 public:
  CountConfigurations(const FclCollisionChecker& checker, uint64_t* out)
      : checker_(checker), before_(checker.stats().configurations), out_(out) {}
  ~CountConfigurations() { *out_ = checker_.stats().configurations - before_; }

 private:
  const FclCollisionChecker& checker_;
  const uint64_t before_;
  uint64_t* out_;
};

// OK while the call may go on; DEADLINE_EXCEEDED / CANCELLED once it may not. The deadline test
// is a clock read; IsCancelled() polls the call's completion queue (a few microseconds on a sync
// server), so it is asked between chunks of long work only, not for every small check.
absl::Status Alive(grpc::ServerContextBase* context, bool check_cancelled = true) {
  if (std::chrono::system_clock::now() >= context->deadline()) {
    return absl::DeadlineExceededError("deadline exceeded: the check was stopped");
  }
  if (check_cancelled && context->IsCancelled()) {
    return absl::CancelledError("call cancelled by the client");
  }
  return absl::OkStatus();
}

absl::StatusOr<double> PositiveStep(double value, absl::string_view field) {
  if (!std::isfinite(value) || !(value > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(field, " must be > 0 (rad or m), got ", value));
  }
  return value;
}

std::string Prefixed(absl::string_view prefix, const absl::Status& s) {
  return absl::StrCat(prefix, s.message());
}

// One call (or stream message) being handled: its context and whether it holds a compute slot.
struct Call {
  grpc::ServerContextBase* context;
  bool holds_slot = false;
};

// A check's model and its scene's checker for that model.
struct Resolved {
  std::shared_ptr<const CachedModel> model;
  std::shared_ptr<SceneCache::Entry> scene;
};

// Whether `hash` looks like a collision-model hash (lowercase hex SHA-256): only such a hash may
// key a model build (the build's messages quote it whole).
bool IsSha256Hex(const std::string& hash) {
  return hash.size() == 64 && std::all_of(hash.begin(), hash.end(), [](char c) {
           return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f');
         });
}

}  // namespace

struct CollisionServiceImpl::Impl {
  CollisionServiceOptions options;
  std::shared_ptr<const CachedModel> preloaded;  // --robot's; null for --robot none

  std::unique_ptr<ModelCache> models;
  std::unique_ptr<SceneCache> scenes;

  std::counting_semaphore<kMaxConcurrentChecks> slots{1};

  std::unique_ptr<prometheus::Registry> own_registry;  // when none was given
  std::unique_ptr<CollisionMetrics> metrics;
  // CheckStream calls begun and not yet deleted (the gauge above, for the bound); their operations
  // run on every completion-queue thread.
  std::atomic<int> open_stream_count{0};
  // Calls waiting in AcquireSlot (bounded by options.max_waiting_checks).
  std::atomic<int> waiting{0};

  explicit Impl(int max_concurrent) : slots(max_concurrent) {}

  // Runs body(call, &configurations) with metrics, the in-flight gauge and, for checks, a
  // compute slot (which the body gives up while it waits for a scene build, see AddScene).
  template <typename Body>
  absl::Status Run(CollisionMethod m, grpc::ServerContextBase* context, bool needs_slot,
                   Body&& body) {
    const Clock::time_point start = Clock::now();
    metrics->in_flight->Increment();
    uint64_t configurations = 0;
    Call call{context};
    absl::Status status = Alive(context, /*check_cancelled=*/false);
    if (status.ok() && needs_slot) {
      status = AcquireSlot(context);
      call.holds_slot = status.ok();
    }
    if (status.ok()) status = body(call, &configurations);
    if (call.holds_slot) slots.release();
    metrics->in_flight->Decrement();
    metrics->Record(m, status, configurations,
                    std::chrono::duration<double>(Clock::now() - start).count());
    return status;
  }

  absl::Status AcquireSlot(grpc::ServerContextBase* context) {
    if (slots.try_acquire()) return absl::OkStatus();
    // Shed what would only queue: a bounded wait keeps every answer prompt under overload.
    if (waiting.fetch_add(1) >= options.max_waiting_checks) {
      waiting.fetch_sub(1);
      metrics->checks_shed->Increment();
      return absl::ResourceExhaustedError(absl::StrCat(
          kOverloadedPrefix, options.max_waiting_checks, " checks already wait for the pod's ",
          options.max_concurrent_checks, " worker(s) (--max-waiting-checks); try another pod"));
    }
    absl::Status status = absl::OkStatus();
    const auto deadline = context->deadline();
    if (deadline == std::chrono::system_clock::time_point::max()) {
      slots.acquire();
    } else if (!slots.try_acquire_until(deadline)) {
      status = absl::DeadlineExceededError("deadline exceeded while waiting for a free worker");
    }
    waiting.fetch_sub(1);
    return status;
  }

  // What `insert` (a cache's Insert with the call's wait) returns. A call holding a compute slot
  // gives it up while it waits for the build (the build thread does the work; checks on other
  // models and scenes take the slot meanwhile) and takes one again afterwards when `reacquire` (it
  // has checks to compute). Ends at the call's deadline or cancellation.
  template <typename Insert>
  auto Built(Call& call, bool reacquire, Insert&& insert) -> decltype(insert(CacheWait())) {
    grpc::ServerContextBase* context = call.context;
    CacheWait wait;
    wait.deadline = context->deadline();
    wait.cancelled = [context] { return context->IsCancelled(); };
    const bool had_slot = call.holds_slot;
    if (had_slot) {
      slots.release();
      call.holds_slot = false;
    }
    auto result = insert(wait);
    if (result.ok() && had_slot && reacquire) {
      VRC_RETURN_IF_ERROR(AcquireSlot(context));
      call.holds_slot = true;
    }
    return result;
  }

  // `scene` (hashing to `hash`, within the bounds) from the cache or built for `model` (Built).
  absl::StatusOr<std::shared_ptr<SceneCache::Entry>> AddScene(Call& call, const CachedModel& model,
                                                              const std::string& hash,
                                                              const scene::Scene& scene,
                                                              bool reacquire) {
    return Built(call, reacquire, [&](const CacheWait& wait) {
      return scenes->Insert(model.scene_model(), hash, scene, wait);
    });
  }

  // The model named `hash` from the cache or built from `package` (Built). *was_cached as
  // ModelCache::Insert's.
  absl::StatusOr<std::shared_ptr<const CachedModel>> AddModel(Call& call, const std::string& hash,
                                                              const v1::RobotPackage& package,
                                                              double padding_m, bool reacquire,
                                                              bool* was_cached = nullptr) {
    const model::RobotPackage p = RobotPackageFromProto(package);
    return Built(call, reacquire, [&](const CacheWait& wait) {
      return models->Insert(hash, p, padding_m, wait, was_cached);
    });
  }

  static absl::Status NotRegistered(const std::string& hash) {
    return absl::NotFoundError(absl::StrCat("model ", QuoteClientText(hash), " not registered"));
  }

  absl::StatusOr<std::shared_ptr<const CachedModel>> ResolveModel(Call& call,
                                                                  const v1::CheckContext& c) {
    if (c.model_hash().empty()) {
      return absl::InvalidArgumentError(
          "context.model_hash is empty (GetModelInfo and RegisterModel return it)");
    }
    if (std::shared_ptr<const CachedModel> model = models->Lookup(c.model_hash())) {
      metrics->model_hits->Increment();
      return model;
    }
    metrics->model_misses->Increment();
    if (!c.has_model()) return NotRegistered(c.model_hash());
    if (!IsSha256Hex(c.model_hash())) {
      return absl::InvalidArgumentError(absl::StrCat(
          "context.model_hash ", QuoteClientText(c.model_hash()), " is no lowercase hex SHA-256"));
    }
    absl::StatusOr<std::shared_ptr<const CachedModel>> model =
        AddModel(call, c.model_hash(), c.model(), c.model_padding_m(), /*reacquire=*/true);
    if (!model.ok())
      return absl::Status(model.status().code(), Prefixed("context.model: ", model.status()));
    return model;
  }

  absl::StatusOr<Resolved> Resolve(Call& call, const v1::CheckContext& c) {
    Resolved resolved;
    VRC_ASSIGN_OR_RETURN(resolved.model, ResolveModel(call, c));
    if (c.scene_hash().empty()) {
      return absl::InvalidArgumentError(
          "context.scene_hash is empty (RegisterScene returns it; the empty scene has one too)");
    }
    if ((resolved.scene = scenes->Lookup(resolved.model->hash, c.scene_hash()))) {
      metrics->cache_hits->Increment();
      return resolved;
    }
    metrics->cache_misses->Increment();
    if (!c.has_scene()) {
      return absl::NotFoundError(
          absl::StrCat("scene ", QuoteClientText(c.scene_hash()), " not registered"));
    }
    absl::StatusOr<scene::Scene> scene = SceneFromProto(c.scene());
    if (!scene.ok()) {
      return absl::InvalidArgumentError(Prefixed("context.", scene.status()));
    }
    if (absl::Status bounds = scenes->CheckBounds(*scene); !bounds.ok()) {
      return absl::Status(bounds.code(), Prefixed("context.", bounds));
    }
    const std::string hash = scene::SceneHash(*scene);
    if (hash != c.scene_hash()) {
      return absl::InvalidArgumentError(absl::StrCat("context.scene hashes to ", hash,
                                                     ", not context.scene_hash ",
                                                     QuoteClientText(c.scene_hash())));
    }
    VRC_ASSIGN_OR_RETURN(resolved.scene,
                         AddScene(call, *resolved.model, hash, *scene, /*reacquire=*/true));
    return resolved;
  }

  absl::Status CheckMotionSteps(const Eigen::VectorXd& from, const Eigen::VectorXd& to,
                                double max_step, absl::string_view field) const {
    const int steps = collision::MotionSteps(from, to, max_step);
    if (steps > options.max_batch_configurations) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, " = ", max_step, " samples the motion in ", steps,
                       " configurations, more than the ", options.max_batch_configurations,
                       " a call may check"));
    }
    return absl::OkStatus();
  }

  // IsMotionFree, with cancellation checks along a long motion.
  absl::StatusOr<bool> MotionFree(grpc::ServerContextBase* context, FclCollisionChecker& checker,
                                  const Eigen::VectorXd& from, const Eigen::VectorXd& to,
                                  double max_step) {
    const int steps = collision::MotionSteps(from, to, max_step);
    if (steps <= kLongMotionSteps) return checker.IsMotionFree(from, to, max_step);
    Eigen::VectorXd q(from.size());
    for (int i = 1; i <= steps; ++i) {
      if (i > 1 && i % kCancelCheckEvery == 1) VRC_RETURN_IF_ERROR(Alive(context));
      collision::MotionConfiguration(from, to, i, steps, &q);
      absl::StatusOr<bool> free = checker.IsConfigurationFree(q);
      if (!free.ok() || !*free) return free;
    }
    return true;
  }

  absl::Status DoCheckLinkPose(Call& call, const v1::CheckLinkPoseRequest& r,
                               v1::CheckResponse* out, uint64_t* configurations) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    if (r.link_index() >= static_cast<uint32_t>(robot.num_links())) {
      return absl::InvalidArgumentError(absl::StrCat("link_index ", r.link_index(),
                                                     " out of range: robot ", robot.name(), " has ",
                                                     robot.num_links(), " links"));
    }
    VRC_ASSIGN_OR_RETURN(Eigen::Isometry3d X_WL, PoseFromProto(r.pose(), "pose"));
    SceneCache::Lease lease(std::move(entry));
    const uint64_t before = lease.checker().stats().configurations;
    CountConfigurations count(lease.checker(), configurations);
    VRC_ASSIGN_OR_RETURN(bool free,
                         lease.checker().IsLinkPoseFree(static_cast<int>(r.link_index()), X_WL));
    out->set_free(free);
    out->set_configurations_checked(lease.checker().stats().configurations - before);
    return absl::OkStatus();
  }

  absl::Status DoCheckLinkPoses(Call& call, const v1::CheckLinkPosesRequest& r,
                                v1::CheckResponse* out, uint64_t* configurations) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    if (r.poses_size() != robot.num_links()) {
      return absl::InvalidArgumentError(absl::StrCat("poses has ", r.poses_size(), " poses, robot ",
                                                     robot.name(), " has ", robot.num_links(),
                                                     " links"));
    }
    std::vector<Eigen::Isometry3d> X_WL(r.poses_size());
    for (int i = 0; i < r.poses_size(); ++i) {
      VRC_ASSIGN_OR_RETURN(X_WL[i], PoseFromProto(r.poses(i), absl::StrCat("poses[", i, "]")));
    }
    SceneCache::Lease lease(std::move(entry));
    const uint64_t before = lease.checker().stats().configurations;
    CountConfigurations count(lease.checker(), configurations);
    VRC_ASSIGN_OR_RETURN(bool free, lease.checker().AreLinkPosesFree(X_WL));
    out->set_free(free);
    out->set_configurations_checked(lease.checker().stats().configurations - before);
    return absl::OkStatus();
  }

  absl::Status DoCheckAngles(Call& call, const v1::CheckAnglesRequest& r, v1::CheckResponse* out,
                             uint64_t* configurations,
                             std::unique_ptr<SceneCache::Lease>* kept = nullptr) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    VRC_ASSIGN_OR_RETURN(Eigen::VectorXd q,
                         JointsFromProto(r.positions(), robot.num_positions(), "positions"));
    std::unique_ptr<SceneCache::Lease> own;
    FclCollisionChecker& checker = SceneCache::LeaseFor(std::move(entry), kept, &own);
    const uint64_t before = checker.stats().configurations;
    CountConfigurations count(checker, configurations);
    VRC_ASSIGN_OR_RETURN(bool free, checker.IsConfigurationFree(q));
    out->set_free(free);
    out->set_configurations_checked(checker.stats().configurations - before);
    return absl::OkStatus();
  }

  absl::Status DoCheckMotion(Call& call, const v1::CheckMotionRequest& r, v1::CheckResponse* out,
                             uint64_t* configurations,
                             std::unique_ptr<SceneCache::Lease>* kept = nullptr) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    const int n = robot.num_positions();
    VRC_ASSIGN_OR_RETURN(Eigen::VectorXd from, JointsFromProto(r.from(), n, "from"));
    VRC_ASSIGN_OR_RETURN(Eigen::VectorXd to, JointsFromProto(r.to(), n, "to"));
    VRC_ASSIGN_OR_RETURN(double max_step, PositiveStep(r.max_step(), "max_step"));
    VRC_RETURN_IF_ERROR(CheckMotionSteps(from, to, max_step, "max_step"));
    std::unique_ptr<SceneCache::Lease> own;
    FclCollisionChecker& checker = SceneCache::LeaseFor(std::move(entry), kept, &own);
    const uint64_t before = checker.stats().configurations;
    CountConfigurations count(checker, configurations);
    VRC_ASSIGN_OR_RETURN(bool free, MotionFree(call.context, checker, from, to, max_step));
    out->set_free(free);
    out->set_configurations_checked(checker.stats().configurations - before);
    return absl::OkStatus();
  }

  // One CheckStream message: its answer in *response, a failed check's status inside it. Not OK
  // when the stream must end (cancelled, past its deadline); any other error is the check's alone.
  absl::Status StreamMessage(grpc::ServerContextBase* context,
                             const v1::StreamCheckRequest& request,
                             v1::StreamCheckResponse* response,
                             std::unique_ptr<SceneCache::Lease>* lease) {
    response->Clear();
    response->set_id(request.id());
    const absl::Status status =
        Run(kCheckStream, context, true, [&](Call& call, uint64_t* configurations) -> absl::Status {
          switch (request.check_case()) {
            case v1::StreamCheckRequest::kBatch:
              return DoCheckBatch(call, request.batch(), response->mutable_batch(), configurations,
                                  lease);
            case v1::StreamCheckRequest::kMotion:
              return DoCheckMotion(call, request.motion(), response->mutable_check(),
                                   configurations, lease);
            case v1::StreamCheckRequest::kAngles:
              return DoCheckAngles(call, request.angles(), response->mutable_check(),
                                   configurations, lease);
            case v1::StreamCheckRequest::CHECK_NOT_SET:
              break;
          }
          return absl::InvalidArgumentError("check is not set (batch, motion or angles)");
        });
    if (!status.ok()) {
      response->clear_result();
      response->set_status_code(static_cast<int32_t>(status.code()));
      response->set_status_message(std::string(status.message()));
    }
    if (status.code() == absl::StatusCode::kCancelled) return status;
    return Alive(context, /*check_cancelled=*/false);
  }

  absl::Status DoCheckBatch(Call& call, const v1::CheckBatchRequest& r, v1::CheckBatchResponse* out,
                            uint64_t* configurations,
                            std::unique_ptr<SceneCache::Lease>* kept = nullptr) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    const int n = robot.num_positions();
    if (r.mode() != v1::CheckBatchRequest::MODE_ALL &&
        r.mode() != v1::CheckBatchRequest::MODE_FIRST_FREE) {
      const std::string name = v1::CheckBatchRequest::Mode_Name(r.mode());  // "" when unknown
      return absl::InvalidArgumentError(
          absl::StrCat("mode is ", name.empty() ? absl::StrCat(static_cast<int>(r.mode())) : name,
                       ": set MODE_ALL or MODE_FIRST_FREE"));
    }
    if (r.num_joints() != static_cast<uint32_t>(n)) {
      return absl::InvalidArgumentError(absl::StrCat("num_joints is ", r.num_joints(), ", robot ",
                                                     robot.name(), " has ", n, " joints"));
    }
    VRC_ASSIGN_OR_RETURN(
        Eigen::MatrixXd q_batch,
        BatchFromProto(r.positions(), n, options.max_batch_configurations, "positions"));
    const bool with_motion = r.motion_from_size() > 0;
    Eigen::VectorXd from;
    double max_step = 0;
    if (with_motion) {
      if (r.mode() != v1::CheckBatchRequest::MODE_FIRST_FREE) {
        return absl::InvalidArgumentError(
            "motion_from is set with mode MODE_ALL: a motion goes with MODE_FIRST_FREE");
      }
      VRC_ASSIGN_OR_RETURN(from, JointsFromProto(r.motion_from(), n, "motion_from"));
      VRC_ASSIGN_OR_RETURN(max_step, PositiveStep(r.motion_max_step(), "motion_max_step"));
    }
    metrics->batch_size->Observe(static_cast<double>(q_batch.cols()));

    std::unique_ptr<SceneCache::Lease> own;
    FclCollisionChecker& checker = SceneCache::LeaseFor(std::move(entry), kept, &own);
    const uint64_t before = checker.stats().configurations;
    CountConfigurations count(checker, configurations);
    const Eigen::Index columns = q_batch.cols();
    int first_free = -1;
    if (r.mode() == v1::CheckBatchRequest::MODE_ALL) {
      out->mutable_free()->Reserve(static_cast<int>(columns));
      for (Eigen::Index offset = 0; offset < columns; offset += kCancelCheckEvery) {
        if (offset > 0) VRC_RETURN_IF_ERROR(Alive(call.context));
        const Eigen::Index k = std::min<Eigen::Index>(kCancelCheckEvery, columns - offset);
        VRC_ASSIGN_OR_RETURN(std::vector<bool> free,
                             checker.AreConfigurationsFree(q_batch.middleCols(offset, k)));
        for (Eigen::Index i = 0; i < k; ++i) {
          out->add_free(free[i]);
          if (free[i] && first_free < 0) first_free = static_cast<int>(offset + i);
        }
      }
    } else {
      // FirstFreeConfiguration in chunks, then (with motion_from) the motion to the column found;
      // when that motion is not free, go on after it: what the RRT's edge-checked expansion does
      // (CollisionChecker::FirstFreeConfigurationWithMotion), counting the same configurations.
      Eigen::Index offset = 0;
      while (offset < columns) {
        if (offset > 0) VRC_RETURN_IF_ERROR(Alive(call.context));
        const Eigen::Index k = std::min<Eigen::Index>(kCancelCheckEvery, columns - offset);
        VRC_ASSIGN_OR_RETURN(int found,
                             checker.FirstFreeConfiguration(q_batch.middleCols(offset, k)));
        if (found < 0) {
          offset += k;
          continue;
        }
        const Eigen::Index column = offset + found;
        if (!with_motion) {
          first_free = static_cast<int>(column);
          break;
        }
        const Eigen::VectorXd to = q_batch.col(column);
        VRC_RETURN_IF_ERROR(CheckMotionSteps(from, to, max_step, "motion_max_step"));
        VRC_ASSIGN_OR_RETURN(bool motion_free,
                             MotionFree(call.context, checker, from, to, max_step));
        if (motion_free) {
          first_free = static_cast<int>(column);
          break;
        }
        out->add_blocked_motion(static_cast<int>(column));
        offset = column + 1;
      }
    }
    out->set_first_free(first_free);
    out->set_configurations_checked(checker.stats().configurations - before);
    return absl::OkStatus();
  }

  absl::Status DoFindContact(Call& call, const v1::CheckAnglesRequest& r,
                             v1::FindContactResponse* out) {
    VRC_ASSIGN_OR_RETURN(Resolved resolved, Resolve(call, r.context()));
    const model::RobotModel& robot = *resolved.model->robot;
    std::shared_ptr<SceneCache::Entry> entry = std::move(resolved.scene);
    VRC_ASSIGN_OR_RETURN(Eigen::VectorXd q,
                         JointsFromProto(r.positions(), robot.num_positions(), "positions"));
    SceneCache::Lease lease(std::move(entry));
    VRC_ASSIGN_OR_RETURN(collision::Contact contact, lease.checker().FindContact(q));
    out->set_in_contact(!contact.a.empty());
    out->set_a(contact.a);
    out->set_b(contact.b);
    return absl::OkStatus();
  }

  // The model a request names by `hash`; empty: the one the pod was started with.
  absl::StatusOr<std::shared_ptr<const CachedModel>> NamedModel(const std::string& hash) {
    if (hash.empty()) {
      if (preloaded == nullptr) {
        return absl::InvalidArgumentError(
            "model_hash is empty, and this pod was started with --robot none: name the model "
            "(RegisterModel returns its hash)");
      }
      return preloaded;
    }
    std::shared_ptr<const CachedModel> model = models->Lookup(hash);
    if (model == nullptr) return NotRegistered(hash);
    return model;
  }

  absl::Status DoRegisterScene(Call& call, const v1::RegisterSceneRequest& r,
                               v1::RegisterSceneResponse* out) {
    VRC_ASSIGN_OR_RETURN(std::shared_ptr<const CachedModel> model, NamedModel(r.model_hash()));
    VRC_ASSIGN_OR_RETURN(scene::Scene scene, SceneFromProto(r.scene()));
    VRC_RETURN_IF_ERROR(scenes->CheckBounds(scene));
    const std::string hash = scene::SceneHash(scene);
    out->set_scene_hash(hash);
    if (scenes->Lookup(model->hash, hash) != nullptr) {
      out->set_already_cached(true);
      return absl::OkStatus();
    }
    out->set_already_cached(false);
    return AddScene(call, *model, hash, scene, /*reacquire=*/false).status();
  }

  absl::Status DoRegisterModel(Call& call, const v1::RegisterModelRequest& r,
                               v1::RegisterModelResponse* out) {
    if (!r.model_hash().empty() && !IsSha256Hex(r.model_hash())) {
      return absl::InvalidArgumentError(absl::StrCat("model_hash ", QuoteClientText(r.model_hash()),
                                                     " is no lowercase hex SHA-256"));
    }
    bool was_cached = false;
    VRC_ASSIGN_OR_RETURN(std::shared_ptr<const CachedModel> model,
                         AddModel(call, r.model_hash(), r.package(), r.padding_m(),
                                  /*reacquire=*/false, &was_cached));
    (was_cached ? metrics->model_hits : metrics->model_misses)->Increment();
    out->set_model_hash(model->hash);
    out->set_already_cached(was_cached);
    return absl::OkStatus();
  }
};

CollisionServiceImpl::CollisionServiceImpl(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
CollisionServiceImpl::~CollisionServiceImpl() = default;

absl::StatusOr<std::unique_ptr<CollisionServiceImpl>> CollisionServiceImpl::Create(
    std::shared_ptr<const model::RobotModel> robot, const CollisionServiceOptions& options,
    prometheus::Registry* registry) {
  if (!std::isfinite(options.padding_m) || options.padding_m < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("--padding must be >= 0 (m), got ", options.padding_m));
  }
  if (options.scene_cache_size < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--scene-cache must be >= 1, got ", options.scene_cache_size));
  }
  if (options.max_scene_triangles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-scene-triangles must be >= 1, got ", options.max_scene_triangles));
  }
  if (options.max_scene_bytes < 1 || options.max_scene_bytes > options.scene_cache_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-scene-mib must be in 1..--scene-cache-mib (",
                     options.scene_cache_bytes >> 20, "), got ", options.max_scene_bytes >> 20));
  }
  if (options.max_model_triangles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-model-triangles must be >= 1, got ", options.max_model_triangles));
  }
  if (options.max_model_bytes < 1 || options.max_model_bytes > options.model_cache_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-model-mib must be in 1..--model-cache-mib (",
                     options.model_cache_bytes >> 20, "), got ", options.max_model_bytes >> 20));
  }
  if (options.max_batch_configurations < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-batch must be >= 1, got ", options.max_batch_configurations));
  }
  if (options.max_open_streams < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-streams must be >= 1, got ", options.max_open_streams));
  }
  if (options.max_waiting_checks < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-waiting-checks must be >= 0, got ", options.max_waiting_checks));
  }
  if (options.max_concurrent_checks < 1 || options.max_concurrent_checks > kMaxConcurrentChecks) {
    return absl::InvalidArgumentError(absl::StrCat("--threads must be in 1..", kMaxConcurrentChecks,
                                                   ", got ", options.max_concurrent_checks));
  }
  auto impl = std::make_unique<Impl>(options.max_concurrent_checks);
  impl->options = options;
  if (registry == nullptr) {
    impl->own_registry = std::make_unique<prometheus::Registry>();
    registry = impl->own_registry.get();
  }
  impl->metrics = std::make_unique<CollisionMetrics>(*registry);
  CollisionMetrics* const m = impl->metrics.get();

  ModelCacheOptions model_options;
  model_options.max_bytes = options.model_cache_bytes;
  model_options.max_model_bytes = options.max_model_bytes;
  model_options.max_model_triangles = options.max_model_triangles;
  model_options.on_build = [m] { m->model_builds->Increment(); };
  model_options.on_size = [m](int models) { m->models_cached->Set(static_cast<double>(models)); };
  model_options.on_bytes = [m](uint64_t bytes) {
    m->model_cache_bytes->Set(static_cast<double>(bytes));
  };
  model_options.on_event = [m](CacheEvent e) {
    m->model_events[static_cast<size_t>(e)]->Increment();
  };
  absl::StatusOr<std::unique_ptr<ModelCache>> models = ModelCache::Create(std::move(model_options));
  if (!models.ok()) return models.status();
  impl->models = *std::move(models);

  SceneCacheOptions cache_options;
  cache_options.capacity = options.scene_cache_size;
  cache_options.max_bytes = options.scene_cache_bytes;
  cache_options.max_scene_bytes = options.max_scene_bytes;
  cache_options.max_scene_triangles = options.max_scene_triangles;
  cache_options.on_bytes = [m](uint64_t bytes) {
    m->scene_cache_bytes->Set(static_cast<double>(bytes));
  };
  cache_options.on_event = [m](SceneCacheEvent e) {
    m->scene_events[static_cast<size_t>(e)]->Increment();
  };
  cache_options.on_build = [m] { m->scene_builds->Increment(); };
  cache_options.on_size = [m](int scenes) { m->scenes_cached->Set(static_cast<double>(scenes)); };
  absl::StatusOr<std::unique_ptr<SceneCache>> cache =
      SceneCache::Create(nullptr, collision::FclOptions(), std::move(cache_options));
  if (!cache.ok()) return cache.status();
  impl->scenes = *std::move(cache);

  if (robot != nullptr) {
    // Pinned: the pod's own model stays whatever clients register.
    VRC_ASSIGN_OR_RETURN(impl->preloaded, MakeCachedModel(std::move(robot), options.padding_m));
    impl->models->Pin(impl->preloaded);
    // The empty scene (self-collision only) is always there; building it also validates the
    // robot's geometry and the padding before the pod reports SERVING.
    const scene::Scene empty;
    absl::StatusOr<std::shared_ptr<SceneCache::Entry>> entry =
        impl->scenes->Insert(impl->preloaded->scene_model(), scene::SceneHash(empty), empty);
    if (!entry.ok()) return entry.status();
  }
  return std::unique_ptr<CollisionServiceImpl>(new CollisionServiceImpl(std::move(impl)));
}

const std::string& CollisionServiceImpl::model_hash() const {
  static const std::string* const kNone = new std::string();
  return impl_->preloaded != nullptr ? impl_->preloaded->hash : *kNone;
}

grpc::Status CollisionServiceImpl::GetModelInfo(grpc::ServerContext* context,
                                                const v1::GetModelInfoRequest* request,
                                                v1::ModelInfo* out) {
  return ToGrpcStatus(impl_->Run(kGetModelInfo, context, false, [&](Call&, uint64_t*) {
    VRC_ASSIGN_OR_RETURN(std::shared_ptr<const CachedModel> model,
                         impl_->NamedModel(request->model_hash()));
    const model::RobotModel& robot = *model->robot;
    out->set_robot_name(robot.name());
    JointLimitsToProto(robot, out->mutable_joints());
    for (const model::Link& link : robot.links()) out->add_links(link.name);
    out->set_model_hash(model->hash);
    out->set_padding_m(model->padding_m);
    out->set_triangles(model->triangles);
    out->set_max_batch_configurations(
        static_cast<uint32_t>(impl_->options.max_batch_configurations));
    out->set_transport(TransportOf(*context));
    return absl::OkStatus();
  }));
}

grpc::Status CollisionServiceImpl::RegisterModel(grpc::ServerContext* context,
                                                 const v1::RegisterModelRequest* request,
                                                 v1::RegisterModelResponse* response) {
  return ToGrpcStatus(impl_->Run(kRegisterModel, context, true, [&](Call& call, uint64_t*) {
    return impl_->DoRegisterModel(call, *request, response);
  }));
}

grpc::Status CollisionServiceImpl::RegisterScene(grpc::ServerContext* context,
                                                 const v1::RegisterSceneRequest* request,
                                                 v1::RegisterSceneResponse* response) {
  return ToGrpcStatus(impl_->Run(kRegisterScene, context, true, [&](Call& call, uint64_t*) {
    return impl_->DoRegisterScene(call, *request, response);
  }));
}

grpc::Status CollisionServiceImpl::CheckLinkPose(grpc::ServerContext* context,
                                                 const v1::CheckLinkPoseRequest* request,
                                                 v1::CheckResponse* response) {
  return ToGrpcStatus(
      impl_->Run(kCheckLinkPose, context, true, [&](Call& call, uint64_t* configurations) {
        return impl_->DoCheckLinkPose(call, *request, response, configurations);
      }));
}

grpc::Status CollisionServiceImpl::CheckLinkPoses(grpc::ServerContext* context,
                                                  const v1::CheckLinkPosesRequest* request,
                                                  v1::CheckResponse* response) {
  return ToGrpcStatus(
      impl_->Run(kCheckLinkPoses, context, true, [&](Call& call, uint64_t* configurations) {
        return impl_->DoCheckLinkPoses(call, *request, response, configurations);
      }));
}

grpc::Status CollisionServiceImpl::CheckAngles(grpc::ServerContext* context,
                                               const v1::CheckAnglesRequest* request,
                                               v1::CheckResponse* response) {
  return ToGrpcStatus(
      impl_->Run(kCheckAngles, context, true, [&](Call& call, uint64_t* configurations) {
        return impl_->DoCheckAngles(call, *request, response, configurations);
      }));
}

grpc::Status CollisionServiceImpl::CheckBatch(grpc::ServerContext* context,
                                              const v1::CheckBatchRequest* request,
                                              v1::CheckBatchResponse* response) {
  return ToGrpcStatus(
      impl_->Run(kCheckBatch, context, true, [&](Call& call, uint64_t* configurations) {
        return impl_->DoCheckBatch(call, *request, response, configurations);
      }));
}

grpc::Status CollisionServiceImpl::CheckMotion(grpc::ServerContext* context,
                                               const v1::CheckMotionRequest* request,
                                               v1::CheckResponse* response) {
  return ToGrpcStatus(
      impl_->Run(kCheckMotion, context, true, [&](Call& call, uint64_t* configurations) {
        return impl_->DoCheckMotion(call, *request, response, configurations);
      }));
}

grpc::Status CollisionServiceImpl::FindContact(grpc::ServerContext* context,
                                               const v1::CheckAnglesRequest* request,
                                               v1::FindContactResponse* response) {
  return ToGrpcStatus(impl_->Run(kFindContact, context, true, [&](Call& call, uint64_t*) {
    return impl_->DoFindContact(call, *request, response);
  }));
}

// The stream keeps the scene's checker it leased for its first message while later messages name
// the same scene, so a plan's self-pair history stays with its stream whatever other streams and
// calls do on the pod (the pool alone hands the most recently returned checker to whoever asks).
// One CheckStream call, bound to one completion queue and so to one thread: its state needs no
// lock. Reads a message, answers it, reads the next; ends when the client half-closes, the stream
// breaks, or a check ends it (deadline, cancellation). It deletes itself once both its Finish and
// the call's done notification came back (a request that never became a call: at once).
class CollisionServiceImpl::StreamCall {
 public:
  StreamCall(CollisionServiceImpl* service, grpc::ServerCompletionQueue* cq)
      : service_(service), cq_(cq), stream_(&context_) {
    context_.AsyncNotifyWhenDone(&done_tag_);
    service_->RequestCheckStream(&context_, &stream_, cq_, cq_, &op_tag_);
  }

 private:
  enum class State { kRequested, kReading, kWriting, kFinishing };
  struct Tag final : AsyncTag {
    Tag(StreamCall* c, void (StreamCall::*f)(bool)) : call(c), on(f) {}
    void Proceed(bool ok) override { (call->*on)(ok); }
    StreamCall* call;
    void (StreamCall::*on)(bool);
  };

  void OnOperation(bool ok) {
    Impl& impl = *service_->impl_;
    switch (state_) {
      case State::kRequested:
        if (!ok) {  // the server is shutting down: no call, so no done notification either
          delete this;
          return;
        }
        new StreamCall(service_, cq_);  // the next call on this queue
        if (impl.open_stream_count.fetch_add(1) >= impl.options.max_open_streams) {
          refused_ = true;
          impl.metrics->streams_refused->Increment();
          Finish(absl::ResourceExhaustedError(
              absl::StrCat("collisiond: ", impl.options.max_open_streams,
                           " CheckStreams are open (--max-streams); retry, or ask another pod")));
          return;
        }
        impl.metrics->open_streams->Increment();
        Read();
        return;
      case State::kReading: {
        if (!ok) {  // the client half-closed, or the call ended
          Finish(absl::OkStatus());
          return;
        }
        const absl::Status ended = impl.StreamMessage(&context_, request_, &response_, &lease_);
        if (!ended.ok()) {
          Finish(ended);
          return;
        }
        state_ = State::kWriting;
        stream_.Write(response_, &op_tag_);
        return;
      }
      case State::kWriting:
        if (!ok) {  // the stream broke: nobody is left to tell
          Finish(absl::OkStatus());
          return;
        }
        Read();
        return;
      case State::kFinishing:
        finished_ = true;
        MaybeDelete();
        return;
    }
  }

  void OnDone(bool) {
    done_ = true;
    MaybeDelete();
  }

  void Read() {
    state_ = State::kReading;
    stream_.Read(&request_, &op_tag_);
  }
  void Finish(const absl::Status& status) {
    lease_.reset();
    state_ = State::kFinishing;
    stream_.Finish(ToGrpcStatus(status), &op_tag_);
  }
  void MaybeDelete() {
    if (!finished_ || !done_) return;
    if (!refused_) service_->impl_->metrics->open_streams->Decrement();
    service_->impl_->open_stream_count.fetch_sub(1);
    delete this;
  }

  CollisionServiceImpl* const service_;
  grpc::ServerCompletionQueue* const cq_;
  grpc::ServerContext context_;
  grpc::ServerAsyncReaderWriter<v1::StreamCheckResponse, v1::StreamCheckRequest> stream_;
  Tag op_tag_{this, &StreamCall::OnOperation};
  Tag done_tag_{this, &StreamCall::OnDone};
  State state_ = State::kRequested;
  bool finished_ = false;
  bool done_ = false;
  bool refused_ = false;  // ended at once for --max-streams: never counted as open
  v1::StreamCheckRequest request_;
  v1::StreamCheckResponse response_;
  std::unique_ptr<SceneCache::Lease> lease_;
};

void CollisionServiceImpl::Listen(grpc::ServerCompletionQueue* cq) { new StreamCall(this, cq); }

}  // namespace vrc::rpc
