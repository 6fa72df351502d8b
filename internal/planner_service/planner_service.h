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
// Thread-safety: the service is safe for concurrent calls; the factory must be too.
#pragma once

#include <grpcpp/grpcpp.h>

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

// The session's options (machinebox: a MachineBoxAdapter, machinebox_adapter.h) and what the
// service reports besides.
struct PlannerServiceOptions : planner::PlanningSessionOptions {
  std::string collision = "none";  // none, links, arm, angles or batch (reported)
  std::string collision_target;    // gRPC target of the pods ("" in-process)
  std::vector<std::string> pod_model_hashes;
  // Robot link padding (m, >= 0) of the planner's collision model: the checkers the factory
  // makes use it, and collision_model_hash covers it.
  double padding_m = 0;
};

// ValidatePlanningSessionOptions, then the padding: OK, or INVALID_ARGUMENT naming the planner's
// flag ("--padding must be >= 0, got -1").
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
  // The session's view of `request` (which must outlive the call); its client_id the caller's
  // identity under TLS (rpc::ClientOf).
  planner::PlanCall CallOf(const grpc::ServerContext& context,
                           const v1::PlanRequest& request) const;
  // The response's plan fields from the session's report.
  void EncodePlan(const planner::PlanReport& plan, v1::PlanResponse* response) const;
  void EncodeExecution(const v1::PlanRequest& request, const planner::PlanReport& plan,
                       const planner::ExecutionSummary& summary, v1::ExecutionResult* out) const;

  const std::string collision_;
  const std::string collision_target_;
  const std::vector<std::string> pod_model_hashes_;
  const planner::PlanningSession session_;
};

}  // namespace vrc::rpc
