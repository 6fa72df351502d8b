// The planner service (vrc.v1.PlannerService) on gRPC's synchronous API: a thin adapter over
// planner::PlanningSession (planning_session.h), which does the work of every request on the
// server's thread pool with a collision checker of its own, made by a CheckerFactory, so the
// in-process FCL checker and the remote checkers (collisiond pods) serve the same planner code.
//
// Per request the service decodes the vrc.v1.PlanRequest (plan_convert.h), hands the session the
// call's deadline and cancellation (the RRT polls the deadline every iteration and the call's
// cancellation every millisecond, so a plan past its deadline stops promptly with
// DEADLINE_EXCEEDED, a cancelled one with CANCELLED), encodes the session's report and maps its
// status to gRPC's, keeping code and message; errors are as planner.proto and planning_session.h
// document. A request naming a model hash other than the planner's collision model hash, or a
// robot hash other than its robot's content hash (TCP included), gets FAILED_PRECONDITION.
//
// Execution (PlanRequest.execute, with a machine box configured): the session plans from the
// box's measured joints (a request start further than kMachineBoxStartTolerance from them is
// refused, FAILED_PRECONDITION naming both) and then plays the trajectory on the box
// (ExecuteTrajectory, or StreamSetpoints one sample per box cycle); the service relays the box's
// per-cycle feedback as PlanEvent.execution, then an execution_result. The box's refusals and
// aborts end the call with the box's code and message.
//
// Several robots (planner --robots): each has its own PlanningSession (model, checker factory,
// default scene, machine box), and a request names its robot (PlanRequest.robot_name, see
// RobotFor): it is planned with that robot's model and executed only on that robot's box. A
// request refused for its robot name never reaches a session (not counted in the metrics).
//
// Thread-safety: the service is safe for concurrent calls; the factories must be too.
#pragma once

#include <grpcpp/grpcpp.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "internal/planner_service/checker_factory.h"
#include "internal/planner_service/planner_metrics.h"
#include "internal/planner_service/planning_session.h"
#include "vrc/v1/planner.grpc.pb.h"

namespace vrc::rpc {

// The session's pieces under the names the service's callers build its options with.
using planner::CheckerFactory;
using planner::MakeInProcessCheckerFactory;
using planner::PlannerMetrics;

// One robot the planner serves: its session's options (robot, robot_name, collision model hash,
// default scene, checker factory, metrics, machinebox: a MachineBoxAdapter, machinebox_adapter.h)
// and what the service reports about its pods.
struct PlannerRobotOptions : planner::PlanningSessionOptions {
  std::string collision_target;               // gRPC target of its pods ("" in-process)
  std::vector<std::string> pod_model_hashes;  // as its pods reported them at start
};

// The inherited fields are the planner's first robot (its default when it is the only one, and
// what PlannerInfo's single-robot fields describe); more_robots the others (planner --robots).
struct PlannerServiceOptions : PlannerRobotOptions {
  std::string collision = "none";  // none, links, arm, angles or batch (reported)
  // Robot link padding (m, >= 0) of the planner's collision model: the checkers the factories
  // make use it, and every collision_model_hash covers it.
  double padding_m = 0;
  // Each with its own session (model, factory, machine box); every robot's name
  // (PlanningSession::robot_name) must differ from the others'.
  std::vector<PlannerRobotOptions> more_robots;
  // Plan requests (Plan, PlanStream) in progress at once, across robots; one more is refused at
  // once with RESOURCE_EXHAUSTED "planner overloaded: ..." and counted in
  // vrc_planner_plans_shed_total, rather than sharing the planner's cores ever more thinly until
  // every plan misses its deadline. >= 1.
  int max_concurrent_plans = 64;
};

// ValidatePlanningSessionOptions for every robot, then the padding and the robots' names: OK, or
// INVALID_ARGUMENT naming the planner's flag ("--padding must be >= 0, got -1") or the name
// given twice ("robot name 'arm' is given to robots 1 and 2").
absl::Status ValidatePlannerServiceOptions(const PlannerServiceOptions& options);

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
  struct Robot {
    explicit Robot(PlannerRobotOptions options)
        : collision_target(options.collision_target),
          pod_model_hashes(options.pod_model_hashes),
          session(std::move(options)) {}
    const std::string collision_target;
    const std::vector<std::string> pod_model_hashes;
    const planner::PlanningSession session;
  };
  // The robot a request names (PlanRequest.robot_name): "" the only one; INVALID_ARGUMENT when
  // there are several, NOT_FOUND for a name the planner does not serve (both list the names).
  absl::StatusOr<const Robot*> RobotFor(const std::string& name) const;
  // The session's view of `request` (which must outlive the call) for `robot`; its client_id the
  // caller's identity under TLS (rpc::ClientOf).
  planner::PlanCall CallOf(const grpc::ServerContext& context, const Robot& robot,
                           const v1::PlanRequest& request) const;
  // The response's plan fields from the session's report.
  void EncodePlan(const Robot& robot, const planner::PlanReport& plan,
                  v1::PlanResponse* response) const;
  void EncodeExecution(const Robot& robot, const v1::PlanRequest& request,
                       const planner::PlanReport& plan, const planner::ExecutionSummary& summary,
                       v1::ExecutionResult* out) const;

  // Takes one of the max_concurrent_plans places for the request's duration (the returned holder
  // gives it back), or RESOURCE_EXHAUSTED naming the bound, counted for `robot`.
  absl::StatusOr<std::shared_ptr<void>> Admit(const Robot& robot);
  // What every plan request passes before its work: the right to execute (when it does), the
  // robot it names (RobotFor), a place (Admit). On OK *robot is its robot and *place holds the
  // place until released.
  grpc::Status Begin(const grpc::ServerContext& context, const v1::PlanRequest& request,
                     const Robot** robot, std::shared_ptr<void>* place);

  const std::string collision_;
  const int max_concurrent_plans_;
  std::atomic<int> plans_in_progress_{0};
  std::vector<std::unique_ptr<const Robot>> robots_;  // never empty; [0] the first robot
};

}  // namespace vrc::rpc
