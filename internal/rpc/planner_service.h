// The planner service (vrc.v1.PlannerService) on gRPC's synchronous API: every request runs
// planning::Plan on the server's thread pool with a collision checker of its own, made by a
// CheckerFactory, so the in-process FCL checker and the remote checkers (collisiond pods) serve
// the same planner code.
//
// Per request: the scene is the request's (else the planner's default scene); a request naming a
// model hash other than the planner's collision model hash, or a robot hash other than its robot's
// content hash (TCP included), gets FAILED_PRECONDITION; the client's
// deadline is honoured (the RRT polls it every iteration and the call's cancellation every
// millisecond, so a plan past its deadline stops promptly with DEADLINE_EXCEEDED, a cancelled one
// with CANCELLED); errors map as planner.proto documents.
//
// Execution (PlanRequest.execute, with a machine box configured): before planning the service asks
// the box for the measured joints and plans from them (a request start further than
// kMachineBoxStartTolerance from them is refused, FAILED_PRECONDITION naming both); after planning
// it plays the trajectory on the box (ExecuteTrajectory, or StreamSetpoints one sample per box
// cycle) and relays the box's per-cycle feedback as PlanEvent.execution, then an
// execution_result. The box's refusals and aborts end the call with the box's code and message.
//
// Thread-safety: the service is safe for concurrent calls; the factory must be too.
#pragma once

#include <grpcpp/grpcpp.h>

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/time/time.h"
#include "internal/collision/collision_checker.h"
#include "internal/collision/fcl_checker.h"
#include "internal/model/robot_model.h"
#include "internal/rpc/machinebox_client.h"
#include "internal/rpc/plan_convert.h"
#include "internal/scene/scene.h"
#include "prometheus/counter.h"
#include "prometheus/family.h"
#include "prometheus/gauge.h"
#include "prometheus/histogram.h"
#include "prometheus/registry.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc::rpc {

class PlannerMetrics;

// Makes the checker for one plan in `scene` (scene_hash == scene::SceneHash(scene)). Called once
// per request, from many threads at once. Its errors end the request (UNAVAILABLE when no pod
// answers, FAILED_PRECONDITION for a pod with another model, ...).
// A remote checker reports its transport counters (remote calls, bytes, speculative checks)
// through TransportStats (transport_stats()), which planning::Plan turns into PlanStats.
using CheckerFactory = std::function<absl::StatusOr<std::unique_ptr<collision::CollisionChecker>>(
    const scene::Scene& scene, const std::string& scene_hash)>;

// --collision none: an FclCollisionChecker per scene hash, built on first use (at most
// `max_scenes` kept, the least recently used dropped) and Clone()d for every plan. `options`
// should carry the allowed-collision matrix, computed once per process. `metrics` (may be null)
// counts the checker builds.
CheckerFactory MakeInProcessCheckerFactory(std::shared_ptr<const model::RobotModel> robot,
                                           collision::FclOptions options, int max_scenes = 16,
                                           std::shared_ptr<PlannerMetrics> metrics = nullptr);

// The planner's Prometheus metrics (names vrc_planner_<what>_<unit>):
//   vrc_planner_plans_total{type,result}                 counter; result "ok" or the status code
//                                                        in lower case ("deadline_exceeded")
//   vrc_planner_planning_duration_seconds{type,result}   histogram, wall clock of the request
//   vrc_planner_tree_size_nodes                          histogram of solved RRT plans
//   vrc_planner_cd_queries_total{type}                   counter, configurations checked
//   vrc_planner_remote_calls_total                       counter, RPCs to collision pods
//   vrc_planner_remote_call_duration_seconds{method}     histogram, fed through ObserveRemoteCall
//   vrc_planner_plans_in_flight                          gauge
//   vrc_planner_scene_checkers_built_total               counter, checker (BVH) builds per scene
// Thread-safe.
class PlannerMetrics {
 public:
  explicit PlannerMetrics(prometheus::Registry& registry);

  // One request ended: `result` "ok" or a lower-case status code name.
  void RecordPlan(absl::string_view type, absl::string_view result, double seconds);
  void RecordSolved(absl::string_view type, const planning::PlanStats& stats);
  // The hook for remote checkers: one RPC to a pod took `seconds` (method "CheckStream",
  // "CheckAngles", ...).
  void ObserveRemoteCall(absl::string_view method, double seconds);
  void RecordSceneCheckerBuilt() { scene_builds_.Increment(); }
  prometheus::Gauge& in_flight() { return in_flight_; }

 private:
  prometheus::Family<prometheus::Counter>& plans_;
  prometheus::Family<prometheus::Histogram>& duration_;
  prometheus::Histogram& tree_size_;
  prometheus::Family<prometheus::Counter>& cd_queries_;
  prometheus::Counter& remote_calls_;
  prometheus::Family<prometheus::Histogram>& remote_latency_;
  prometheus::Gauge& in_flight_;
  prometheus::Counter& scene_builds_;
};

struct PlannerServiceOptions {
  std::shared_ptr<const model::RobotModel> robot;
  // CollisionModelHash of the planner's robot, padding and allowed-collision matrix.
  std::string collision_model_hash;
  scene::Scene default_scene;  // used when a request has no scene
  CheckerFactory checker_factory;
  std::string collision = "none";  // none, links, arm, angles or batch (reported)
  std::string collision_target;    // gRPC target of the pods ("" in-process)
  std::vector<std::string> pod_model_hashes;
  int progress_every = 1000;  // PlanStream: a progress event every this many RRT iterations
  std::shared_ptr<PlannerMetrics> metrics;  // null: no metrics
  // The machine box plans are executed on (planner --machinebox); null: execution refused.
  std::shared_ptr<MachineBoxClient> machinebox;
  // Before an execution: how long to wait for the arm to come to rest (every measured joint
  // within rest_tolerance, rad or m, of the box's setpoint) before its position is the start.
  absl::Duration rest_timeout = absl::Seconds(5);
  double rest_tolerance = 0.001;
  // STREAM: setpoints sent ahead of the one the box plays (>= 1).
  int stream_lead_cycles = 10;
};

class PlannerServiceImpl final : public v1::PlannerService::Service {
 public:
  explicit PlannerServiceImpl(PlannerServiceOptions options);

  grpc::Status Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                    v1::PlanResponse* response) override;
  grpc::Status PlanStream(grpc::ServerContext* context, const v1::PlanRequest* request,
                          grpc::ServerWriter<v1::PlanEvent>* writer) override;
  grpc::Status GetPlannerInfo(grpc::ServerContext* context,
                              const v1::GetPlannerInfoRequest* request,
                              v1::PlannerInfo* response) override;

 private:
  // One plan; `on_progress` (may be empty) receives progress events and returns false to stop.
  // When the request executes, `measured_start` receives the box's measured joints it started
  // from.
  grpc::Status RunPlan(grpc::ServerContext* context, const v1::PlanRequest& request,
                       const std::function<bool(const v1::PlanProgress&)>& on_progress,
                       v1::PlanResponse* response, v1::JointVector* measured_start);
  // Plays `response`'s trajectory on the box as `request` asks; `on_cycle` (may be empty) sees
  // every cycle and returns false to stop. Fills *result on success.
  grpc::Status RunExecution(grpc::ServerContext* context, const v1::PlanRequest& request,
                            const v1::PlanResponse& response,
                            const std::function<bool(const v1::ExecutionProgress&)>& on_cycle,
                            v1::ExecutionResult* result);

  const PlannerServiceOptions options_;
  const std::string default_scene_hash_;
};

}  // namespace vrc::rpc
