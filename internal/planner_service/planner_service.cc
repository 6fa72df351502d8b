#include "internal/planner_service/planner_service.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "internal/common/check.h"
#include "internal/metrics/metrics.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/status.h"

namespace vrc::rpc {
namespace {

using Clock = std::chrono::steady_clock;

double SecondsSince(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

std::string ResultLabel(const grpc::Status& status) {
  if (status.ok()) return "ok";
  return absl::AsciiStrToLower(
      absl::StatusCodeToString(static_cast<absl::StatusCode>(status.error_code())));
}

prometheus::Histogram::BucketBoundaries ExponentialBuckets(double start, double factor, int count) {
  prometheus::Histogram::BucketBoundaries b;
  double v = start;
  for (int i = 0; i < count; ++i, v *= factor) b.push_back(v);
  return b;
}

// Keeps the in-flight gauge right on every return path.
class InFlight {
 public:
  explicit InFlight(PlannerMetrics* metrics) : metrics_(metrics) {
    if (metrics_ != nullptr) metrics_->in_flight().Increment();
  }
  ~InFlight() {
    if (metrics_ != nullptr) metrics_->in_flight().Decrement();
  }
  InFlight(const InFlight&) = delete;
  InFlight& operator=(const InFlight&) = delete;

 private:
  PlannerMetrics* metrics_;
};

}  // namespace

// ------------------------------------------------------------------------------------------------
// In-process checkers

CheckerFactory MakeInProcessCheckerFactory(std::shared_ptr<const model::RobotModel> robot,
                                           collision::FclOptions options, int max_scenes,
                                           std::shared_ptr<PlannerMetrics> metrics) {
  VRC_CHECK(robot != nullptr);
  VRC_CHECK(max_scenes >= 1);
  struct Entry {
    std::string scene_hash;
    std::shared_ptr<const collision::FclCollisionChecker> prototype;
    uint64_t last_used = 0;
  };
  struct Cache {
    std::mutex mu;
    std::vector<Entry> entries;
    uint64_t clock = 0;
  };
  auto cache = std::make_shared<Cache>();
  return [robot = std::move(robot), options = std::move(options), max_scenes, cache,
          metrics = std::move(metrics)](const scene::Scene& scene, const std::string& scene_hash)
             -> absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> {
    {
      std::lock_guard<std::mutex> lock(cache->mu);
      for (Entry& e : cache->entries) {
        if (e.scene_hash == scene_hash) {
          e.last_used = ++cache->clock;
          return std::unique_ptr<collision::CollisionChecker>(e.prototype->Clone());
        }
      }
    }
    // Built outside the lock: a new scene does not hold up plans in the cached ones. Two
    // requests for the same new scene may both build it; the first one stored is kept.
    absl::StatusOr<std::unique_ptr<collision::FclCollisionChecker>> built =
        collision::FclCollisionChecker::Create(*robot, scene, options);
    if (!built.ok()) return built.status();
    if (metrics != nullptr) metrics->RecordSceneCheckerBuilt();
    std::shared_ptr<const collision::FclCollisionChecker> prototype = *std::move(built);
    std::lock_guard<std::mutex> lock(cache->mu);
    auto found = std::find_if(cache->entries.begin(), cache->entries.end(),
                              [&](const Entry& e) { return e.scene_hash == scene_hash; });
    if (found != cache->entries.end()) {
      found->last_used = ++cache->clock;
      return std::unique_ptr<collision::CollisionChecker>(found->prototype->Clone());
    }
    if (static_cast<int>(cache->entries.size()) >= max_scenes) {
      cache->entries.erase(std::min_element(
          cache->entries.begin(), cache->entries.end(),
          [](const Entry& a, const Entry& b) { return a.last_used < b.last_used; }));
    }
    cache->entries.push_back(Entry{scene_hash, prototype, ++cache->clock});
    return std::unique_ptr<collision::CollisionChecker>(prototype->Clone());
  };
}

// ------------------------------------------------------------------------------------------------
// Metrics

PlannerMetrics::PlannerMetrics(prometheus::Registry& registry)
    : plans_(prometheus::BuildCounter()
                 .Name("vrc_planner_plans_total")
                 .Help("Plan and PlanStream requests by planning type and result")
                 .Register(registry)),
      duration_(prometheus::BuildHistogram()
                    .Name("vrc_planner_planning_duration_seconds")
                    .Help("Wall-clock time of a plan request by planning type and result")
                    .Register(registry)),
      tree_size_(prometheus::BuildHistogram()
                     .Name("vrc_planner_tree_size_nodes")
                     .Help("RRT tree size of solved plans")
                     .Register(registry)
                     .Add({}, ExponentialBuckets(1, 2, 21))),
      cd_queries_(prometheus::BuildCounter()
                      .Name("vrc_planner_cd_queries_total")
                      .Help("Collision-detection queries (configurations) of solved plans")
                      .Register(registry)),
      remote_calls_(prometheus::BuildCounter()
                        .Name("vrc_planner_remote_calls_total")
                        .Help("RPCs to collision pods made by solved plans")
                        .Register(registry)
                        .Add({})),
      remote_latency_(prometheus::BuildHistogram()
                          .Name("vrc_planner_remote_call_duration_seconds")
                          .Help("Latency of one RPC to a collision pod, by method")
                          .Register(registry)),
      in_flight_(prometheus::BuildGauge()
                     .Name("vrc_planner_plans_in_flight")
                     .Help("Plan requests being worked on")
                     .Register(registry)
                     .Add({})),
      scene_builds_(prometheus::BuildCounter()
                        .Name("vrc_planner_scene_checkers_built_total")
                        .Help("In-process collision checkers built for a new scene")
                        .Register(registry)
                        .Add({})) {}

void PlannerMetrics::RecordPlan(absl::string_view type, absl::string_view result, double seconds) {
  const prometheus::Labels labels{{"type", std::string(type)}, {"result", std::string(result)}};
  plans_.Add(labels).Increment();
  duration_.Add(labels, ExponentialBuckets(0.001, 2, 20)).Observe(seconds);
}

void PlannerMetrics::RecordSolved(absl::string_view type, const planning::PlanStats& stats) {
  if (type == "rrt") tree_size_.Observe(stats.tree_size);
  cd_queries_.Add({{"type", std::string(type)}}).Increment(static_cast<double>(stats.cd_queries));
  remote_calls_.Increment(static_cast<double>(stats.remote_calls));
}

void PlannerMetrics::ObserveRemoteCall(absl::string_view method, double seconds) {
  remote_latency_.Add({{"method", std::string(method)}}, metrics::LatencyBucketsSeconds())
      .Observe(seconds);
}

// ------------------------------------------------------------------------------------------------
// The service

PlannerServiceImpl::PlannerServiceImpl(PlannerServiceOptions options)
    : options_(std::move(options)), default_scene_hash_(scene::SceneHash(options_.default_scene)) {
  VRC_CHECK(options_.robot != nullptr);
  VRC_CHECK(options_.checker_factory != nullptr);
  VRC_CHECK(options_.progress_every >= 1);
}

grpc::Status PlannerServiceImpl::RunPlan(
    grpc::ServerContext* context, const v1::PlanRequest& original,
    const std::function<bool(const v1::PlanProgress&)>& on_progress, v1::PlanResponse* response,
    v1::JointVector* measured_start) {
  const Clock::time_point start = Clock::now();
  PlannerMetrics* metrics = options_.metrics.get();
  InFlight in_flight(metrics);
  std::string type_label = "unknown";
  auto finish = [&](grpc::Status status) {
    if (metrics != nullptr)
      metrics->RecordPlan(type_label, ResultLabel(status), SecondsSince(start));
    return status;
  };
  const auto deadline = context->deadline();
  auto deadline_passed = [&] { return std::chrono::system_clock::now() >= deadline; };
  if (deadline_passed()) {
    return finish(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                               "the deadline passed before planning started"));
  }
  const v1::PlanRequest* request_ptr = &original;
  v1::PlanRequest executing;  // the request with the box's start and cycle, when executing
  if (original.execute() != v1::EXECUTE_MODE_NONE) {
    if (options_.machinebox == nullptr) {
      return finish(grpc::Status(grpc::StatusCode::FAILED_PRECONDITION,
                                 absl::StrCat("execute ", v1::ExecuteMode_Name(original.execute()),
                                              ": the planner has no machine box (start it with "
                                              "--machinebox HOST:PORT)")));
    }
    // The arm must be at rest before its measured position is the start: right after a motion
    // the drives are still catching up with the last setpoint.
    absl::StatusOr<v1::MachineBoxState> box =
        options_.machinebox->WaitForRest(options_.rest_timeout, options_.rest_tolerance);
    if (!box.ok()) return finish(ToGrpcStatus(box.status()));
    const std::vector<std::string> names(box->joint_names().begin(), box->joint_names().end());
    if (box->measured().values_size() != options_.robot->num_positions()) {
      return finish(grpc::Status(
          grpc::StatusCode::FAILED_PRECONDITION,
          absl::StrCat("machine box ", options_.machinebox->address(), " reports ",
                       box->measured().values_size(), " joints, the planner's robot ",
                       options_.robot->name(), " has ", options_.robot->num_positions())));
    }
    // Planning starts where the arm IS; a client that named a start must have named that one.
    if (original.start().values_size() > 0) {
      absl::Status matches =
          CheckStartMatches(original.start().values(), box->measured().values(), names);
      if (!matches.ok()) return finish(ToGrpcStatus(matches));
    }
    const double box_cycle_s = box->cycle_s();
    if (original.execute() == v1::EXECUTE_MODE_STREAM && original.cycle_s() != 0 &&
        std::abs(original.cycle_s() - box_cycle_s) > 1e-9) {
      return finish(grpc::Status(
          grpc::StatusCode::INVALID_ARGUMENT,
          absl::StrCat("cycle_s ", original.cycle_s(), " differs from the machine box's cycle ",
                       box_cycle_s, " s: a stream sends one sample per box cycle")));
    }
    executing = original;
    *executing.mutable_start() = box->measured();
    if (original.cycle_s() == 0) executing.set_cycle_s(box_cycle_s);
    if (measured_start != nullptr) *measured_start = box->measured();
    request_ptr = &executing;
  }
  const v1::PlanRequest& request = *request_ptr;
  if (!request.robot_hash().empty() && request.robot_hash() != options_.robot->content_hash()) {
    return finish(grpc::Status(
        grpc::StatusCode::FAILED_PRECONDITION,
        absl::StrCat("robot_hash ", request.robot_hash(), " does not match the planner's robot ",
                     options_.robot->content_hash(), " (robot ", options_.robot->name(),
                     "): kinematics, limits, geometry or TCP differ")));
  }
  if (!request.model_hash().empty() && request.model_hash() != options_.collision_model_hash) {
    return finish(grpc::Status(
        grpc::StatusCode::FAILED_PRECONDITION,
        absl::StrCat("model_hash ", request.model_hash(), " does not match the planner's model ",
                     options_.collision_model_hash, " (robot ", options_.robot->name(),
                     "): padding, allowed-collision matrix or collision geometry differ")));
  }
  absl::StatusOr<DecodedPlanRequest> decoded =
      PlanRequestFromProto(request, options_.robot->num_positions());
  if (!decoded.ok()) return finish(ToGrpcStatus(decoded.status()));
  planning::PlanRequest& plan_request = decoded->request;
  type_label = planning::PlanningTypeName(plan_request.type);

  const scene::Scene& scene = decoded->scene.has_value() ? *decoded->scene : options_.default_scene;
  const std::string scene_hash =
      decoded->scene.has_value() ? scene::SceneHash(*decoded->scene) : default_scene_hash_;
  absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> checker =
      options_.checker_factory(scene, scene_hash);
  if (!checker.ok()) return finish(ToGrpcStatus(checker.status()));

  // Stop when the deadline passes, the client cancels, or a progress event cannot be delivered.
  // IsCancelled() polls the completion queue, so it is asked at most once a millisecond.
  bool client_gone = false;
  Clock::time_point next_cancel_poll = start;
  plan_request.rrt.should_stop = [&] {
    if (client_gone || deadline_passed()) return true;
    const Clock::time_point now = Clock::now();
    if (now < next_cancel_poll) return false;
    next_cancel_poll = now + std::chrono::milliseconds(1);
    client_gone = context->IsCancelled();
    return client_gone;
  };
  if (on_progress) {
    plan_request.rrt.progress_every = options_.progress_every;
    plan_request.rrt.on_progress = [&](const planning::RrtProgress& p) {
      v1::PlanProgress event;
      PlanProgressToProto(p, SecondsSince(start), &event);
      if (!on_progress(event)) client_gone = true;
    };
  }

  absl::StatusOr<planning::PlanResult> result =
      planning::Plan(*options_.robot, **checker, plan_request);
  if (!result.ok()) {
    if (deadline_passed()) {
      return finish(grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED,
                                 absl::StrCat("deadline exceeded after ", SecondsSince(start),
                                              " s: ", result.status().message())));
    }
    if (result.status().code() == absl::StatusCode::kCancelled && client_gone) {
      return finish(
          grpc::Status(grpc::StatusCode::CANCELLED,
                       absl::StrCat("the client cancelled the plan: ", result.status().message())));
    }
    return finish(ToGrpcStatus(result.status()));
  }
  PlanResultToProto(*result, plan_request.timing.cycle_s, response);
  response->set_model_hash(options_.collision_model_hash);
  response->set_scene_hash(scene_hash);
  response->set_robot_hash(options_.robot->content_hash());
  response->set_collision(options_.collision);
  response->set_seed(plan_request.seed);
  if (metrics != nullptr) {
    metrics->RecordSolved(type_label, result->stats);
  }
  return finish(grpc::Status::OK);
}

grpc::Status PlannerServiceImpl::RunExecution(
    grpc::ServerContext* context, const v1::PlanRequest& request, const v1::PlanResponse& response,
    const std::function<bool(const v1::ExecutionProgress&)>& on_cycle,
    v1::ExecutionResult* result) {
  VRC_CHECK(options_.machinebox != nullptr);
  const std::string client_id = request.client_id().empty() ? "planner" : request.client_id();
  // The box wants its joint names on the trajectory (it refuses a trajectory without them).
  v1::Trajectory trajectory = response.trajectory();
  if (trajectory.joint_names_size() == 0) {
    for (const std::string& name : options_.robot->joint_names()) trajectory.add_joint_names(name);
  }
  // A client that goes away stops the arm: the observer's false cancels the box call.
  bool client_gone = false;
  const ExecutionObserver observer = [&](const v1::ExecutionProgress& p) {
    if (context->IsCancelled()) {
      client_gone = true;
      return false;
    }
    if (on_cycle && !on_cycle(p)) {
      client_gone = true;
      return false;
    }
    return true;
  };
  absl::StatusOr<ExecutionSummary> summary =
      request.execute() == v1::EXECUTE_MODE_STREAM
          ? options_.machinebox->Stream(trajectory, client_id, options_.stream_lead_cycles,
                                        observer)
          : options_.machinebox->Execute(trajectory, client_id, observer);
  if (!summary.ok()) {
    if (client_gone) {
      return grpc::Status(
          grpc::StatusCode::CANCELLED,
          absl::StrCat("the client went away during the execution: ", summary.status().message()));
    }
    return ToGrpcStatus(summary.status());
  }
  result->set_mode(request.execute());
  result->set_code(0);
  result->set_message("executed");
  result->set_cycles(summary->cycles);
  result->set_max_following_error(summary->max_following_error);
  result->set_machinebox(options_.machinebox->address());
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                      v1::PlanResponse* response) {
  v1::JointVector measured_start;
  grpc::Status status = RunPlan(context, *request, nullptr, response, &measured_start);
  if (!status.ok() || request->execute() == v1::EXECUTE_MODE_NONE) return status;
  v1::ExecutionResult result;
  status = RunExecution(context, *request, *response, nullptr, &result);
  if (!status.ok()) return status;
  *result.mutable_measured_start() = measured_start;
  *response->mutable_execution() = std::move(result);
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::PlanStream(grpc::ServerContext* context,
                                            const v1::PlanRequest* request,
                                            grpc::ServerWriter<v1::PlanEvent>* writer) {
  v1::PlanEvent result_event;
  v1::JointVector measured_start;
  grpc::Status status = RunPlan(
      context, *request,
      [writer](const v1::PlanProgress& progress) {
        v1::PlanEvent event;
        *event.mutable_progress() = progress;
        return writer->Write(event);
      },
      result_event.mutable_result(), &measured_start);
  if (!status.ok()) return status;
  if (!writer->Write(result_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED, "the client went away before the result");
  }
  if (request->execute() == v1::EXECUTE_MODE_NONE) return grpc::Status::OK;
  // The observer runs on the box client's threads while this one waits in RunExecution: the
  // writes never overlap.
  v1::PlanEvent end_event;
  v1::ExecutionResult* result = end_event.mutable_execution_result();
  status = RunExecution(
      context, *request, result_event.result(),
      [writer](const v1::ExecutionProgress& p) {
        v1::PlanEvent event;
        *event.mutable_execution() = p;
        return writer->Write(event);
      },
      result);
  if (!status.ok()) return status;
  *result->mutable_measured_start() = measured_start;
  if (!writer->Write(end_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED,
                        "the client went away before the execution result");
  }
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::GetPlannerInfo(grpc::ServerContext* /*context*/,
                                                const v1::GetPlannerInfoRequest* /*request*/,
                                                v1::PlannerInfo* response) {
  response->set_robot_name(options_.robot->name());
  JointLimitsToProto(*options_.robot, response->mutable_joints());
  response->set_model_hash(options_.collision_model_hash);
  response->set_robot_hash(options_.robot->content_hash());
  response->set_collision(options_.collision);
  response->set_collision_target(options_.collision_target);
  for (const std::string& h : options_.pod_model_hashes) response->add_pod_model_hashes(h);
  if (options_.machinebox != nullptr) response->set_machinebox(options_.machinebox->address());
  return grpc::Status::OK;
}

}  // namespace vrc::rpc
