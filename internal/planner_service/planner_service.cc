#include "internal/planner_service/planner_service.h"

#include <chrono>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/planner_service/machinebox_adapter.h"
#include "internal/planner_service/plan_convert.h"
#include "internal/rpc/authz.h"
#include "internal/rpc/convert.h"
#include "internal/rpc/status.h"
#include "internal/rpc/tls.h"

namespace vrc::rpc {
namespace {

planner::ExecuteMode ExecuteModeFromProto(v1::ExecuteMode mode) {
  switch (mode) {
    case v1::EXECUTE_MODE_NONE:
      return planner::ExecuteMode::kNone;
    case v1::EXECUTE_MODE_STREAM:
      return planner::ExecuteMode::kStream;
    default:  // AFTER_PLANNING, and any other value that asks for an execution
      return planner::ExecuteMode::kAfterPlanning;
  }
}

planner::CallHooks HooksOf(grpc::ServerContext* context) {
  planner::CallHooks hooks;
  hooks.deadline_passed = [deadline = context->deadline()] {
    return std::chrono::system_clock::now() >= deadline;
  };
  hooks.cancelled = [context] { return context->IsCancelled(); };
  return hooks;
}

// A request that executes needs the right to "/vrc.v1.PlannerService/Execute" (authz.h): a viewer
// may plan, never move. Refused before any planning.
grpc::Status AuthorizeExecution(const grpc::ServerContext& context, const planner::PlanCall& call) {
  if (call.execute == planner::ExecuteMode::kNone) return grpc::Status::OK;
  return AuthorizeAction(context, kExecuteAction);
}

}  // namespace

absl::Status ValidatePlannerServiceOptions(const PlannerServiceOptions& options) {
  if (absl::Status s = planner::ValidatePlanningSessionOptions(options); !s.ok()) return s;
  if (!(options.padding_m >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--padding must be >= 0, got ", options.padding_m));
  }
  return absl::OkStatus();
}

PlannerServiceImpl::PlannerServiceImpl(PlannerServiceOptions options)
    : collision_(options.collision),
      collision_target_(options.collision_target),
      pod_model_hashes_(options.pod_model_hashes),
      session_(std::move(options)) {}

planner::PlanCall PlannerServiceImpl::CallOf(const grpc::ServerContext& context,
                                             const v1::PlanRequest& request) const {
  planner::PlanCall call;
  call.execute = ExecuteModeFromProto(request.execute());
  call.execute_name = v1::ExecuteMode_Name(request.execute());
  call.start.assign(request.start().values().begin(), request.start().values().end());
  call.cycle_s = request.cycle_s();
  call.robot_hash = request.robot_hash();
  call.model_hash = request.model_hash();
  // Under TLS the box's log and lease name the caller's identity, not the request's free text.
  call.client_id = ClientOf(context, request.client_id());
  const int num_joints = session_.options().robot->num_positions();
  call.decode = [&request, num_joints](
                    const planner::ExecutionStart* start) -> absl::StatusOr<planner::PlanInput> {
    absl::StatusOr<DecodedPlanRequest> decoded;
    if (start == nullptr) {
      decoded = PlanRequestFromProto(request, num_joints);
    } else {
      v1::PlanRequest executing = request;
      executing.mutable_start()->mutable_values()->Assign(start->q_start.begin(),
                                                          start->q_start.end());
      executing.set_cycle_s(start->cycle_s);
      decoded = PlanRequestFromProto(executing, num_joints);
    }
    if (!decoded.ok()) return decoded.status();
    return planner::PlanInput{std::move(decoded->request), std::move(decoded->scene)};
  };
  return call;
}

void PlannerServiceImpl::EncodePlan(const planner::PlanReport& plan,
                                    v1::PlanResponse* response) const {
  PlanResultToProto(plan.result, plan.cycle_s, response);
  response->set_model_hash(session_.options().collision_model_hash);
  response->set_scene_hash(plan.scene_hash);
  response->set_robot_hash(session_.options().robot->content_hash());
  response->set_collision(collision_);
  response->set_seed(plan.seed);
}

void PlannerServiceImpl::EncodeExecution(const v1::PlanRequest& request,
                                         const planner::PlanReport& plan,
                                         const planner::ExecutionSummary& summary,
                                         v1::ExecutionResult* out) const {
  out->set_mode(request.execute());
  out->set_code(0);
  out->set_message("executed");
  out->set_cycles(summary.cycles);
  out->set_max_following_error(summary.max_following_error);
  out->mutable_measured_start()->mutable_values()->Assign(plan.measured_start.begin(),
                                                          plan.measured_start.end());
  out->set_machinebox(session_.options().machinebox->address());
}

grpc::Status PlannerServiceImpl::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                      v1::PlanResponse* response) {
  const planner::PlanCall call = CallOf(*context, *request);
  if (grpc::Status s = AuthorizeExecution(*context, call); !s.ok()) return s;
  const planner::CallHooks hooks = HooksOf(context);
  absl::StatusOr<planner::PlanReport> plan = session_.Plan(call, hooks, nullptr);
  if (!plan.ok()) return ToGrpcStatus(plan.status());
  EncodePlan(*plan, response);
  if (call.execute == planner::ExecuteMode::kNone) return grpc::Status::OK;
  absl::StatusOr<planner::ExecutionSummary> summary = session_.Execute(call, *plan, hooks, nullptr);
  if (!summary.ok()) return ToGrpcStatus(summary.status());
  EncodeExecution(*request, *plan, *summary, response->mutable_execution());
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::PlanStream(grpc::ServerContext* context,
                                            const v1::PlanRequest* request,
                                            grpc::ServerWriter<v1::PlanEvent>* writer) {
  const planner::PlanCall call = CallOf(*context, *request);
  if (grpc::Status s = AuthorizeExecution(*context, call); !s.ok()) return s;
  const planner::CallHooks hooks = HooksOf(context);
  absl::StatusOr<planner::PlanReport> plan =
      session_.Plan(call, hooks, [writer](const planning::RrtProgress& progress, double elapsed_s) {
        v1::PlanEvent event;
        PlanProgressToProto(progress, elapsed_s, event.mutable_progress());
        return writer->Write(event);
      });
  if (!plan.ok()) return ToGrpcStatus(plan.status());
  v1::PlanEvent result_event;
  EncodePlan(*plan, result_event.mutable_result());
  if (!writer->Write(result_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED, "the client went away before the result");
  }
  if (call.execute == planner::ExecuteMode::kNone) return grpc::Status::OK;
  // The observer runs on the box client's threads while this one waits in Execute: the writes
  // never overlap.
  absl::StatusOr<planner::ExecutionSummary> summary =
      session_.Execute(call, *plan, hooks, [writer](const planner::ExecutionProgress& p) {
        v1::PlanEvent event;
        ExecutionProgressToProto(p, event.mutable_execution());
        return writer->Write(event);
      });
  if (!summary.ok()) return ToGrpcStatus(summary.status());
  v1::PlanEvent end_event;
  EncodeExecution(*request, *plan, *summary, end_event.mutable_execution_result());
  if (!writer->Write(end_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED,
                        "the client went away before the execution result");
  }
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::GetPlannerInfo(grpc::ServerContext* context,
                                                const v1::GetPlannerInfoRequest* /*request*/,
                                                v1::PlannerInfo* response) {
  const planner::PlanningSessionOptions& options = session_.options();
  response->set_robot_name(options.robot->name());
  JointLimitsToProto(*options.robot, response->mutable_joints());
  response->set_model_hash(options.collision_model_hash);
  response->set_robot_hash(options.robot->content_hash());
  response->set_collision(collision_);
  response->set_collision_target(collision_target_);
  for (const std::string& h : pod_model_hashes_) response->add_pod_model_hashes(h);
  if (options.machinebox != nullptr) response->set_machinebox(options.machinebox->address());
  response->set_transport(TransportOf(*context));
  return grpc::Status::OK;
}

}  // namespace vrc::rpc
