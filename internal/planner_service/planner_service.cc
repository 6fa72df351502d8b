#include "internal/planner_service/planner_service.h"

#include <chrono>
#include <map>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "internal/common/check.h"
#include "internal/common/quote.h"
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
// may plan, never move. Refused before any planning, and before its robot is looked up.
grpc::Status AuthorizeExecution(const grpc::ServerContext& context,
                                const v1::PlanRequest& request) {
  if (ExecuteModeFromProto(request.execute()) == planner::ExecuteMode::kNone) {
    return grpc::Status::OK;
  }
  return AuthorizeAction(context, kExecuteAction);
}

std::string NameOf(const PlannerRobotOptions& robot) {
  if (!robot.robot_name.empty() || robot.robot == nullptr) return robot.robot_name;
  return robot.robot->name();
}

}  // namespace

absl::Status ValidatePlannerServiceOptions(const PlannerServiceOptions& options) {
  if (absl::Status s = planner::ValidatePlanningSessionOptions(options); !s.ok()) return s;
  for (const PlannerRobotOptions& robot : options.more_robots) {
    if (absl::Status s = planner::ValidatePlanningSessionOptions(robot); !s.ok()) return s;
  }
  if (!(options.padding_m >= 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("--padding must be >= 0, got ", options.padding_m));
  }
  if (options.max_concurrent_plans < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--max-concurrent-plans must be >= 1, got ", options.max_concurrent_plans));
  }
  std::map<std::string, size_t> position_of;
  position_of[NameOf(options)] = 1;
  for (size_t i = 0; i < options.more_robots.size(); ++i) {
    const std::string name = NameOf(options.more_robots[i]);
    if (auto [it, inserted] = position_of.emplace(name, i + 2); !inserted) {
      return absl::InvalidArgumentError(
          absl::StrCat("robot name '", name, "' is given to robots ", it->second, " and ", i + 2));
    }
  }
  return absl::OkStatus();
}

PlannerServiceImpl::PlannerServiceImpl(PlannerServiceOptions options)
    : collision_(options.collision), max_concurrent_plans_(options.max_concurrent_plans) {
  std::vector<PlannerRobotOptions> more = std::move(options.more_robots);
  robots_.push_back(std::make_unique<const Robot>(std::move(options)));
  for (PlannerRobotOptions& robot : more) {
    robots_.push_back(std::make_unique<const Robot>(std::move(robot)));
  }
  for (size_t i = 0; i < robots_.size(); ++i) {
    for (size_t j = 0; j < i; ++j) {
      VRC_CHECK(robots_[i]->session.robot_name() != robots_[j]->session.robot_name());
    }
  }
}

absl::StatusOr<const PlannerServiceImpl::Robot*> PlannerServiceImpl::RobotFor(
    const std::string& name) const {
  if (name.empty() && robots_.size() == 1) return robots_[0].get();
  std::vector<std::string> names;
  for (const std::unique_ptr<const Robot>& robot : robots_) {
    if (robot->session.robot_name() == name) return robot.get();
    names.push_back(robot->session.robot_name());
  }
  if (name.empty()) {
    return absl::InvalidArgumentError(absl::StrCat("robot_name is empty and the planner serves ",
                                                   robots_.size(), " robots: name one of ",
                                                   absl::StrJoin(names, ", ")));
  }
  return absl::NotFoundError(absl::StrCat("robot_name '", QuoteClientText(name),
                                          "' is not a robot of this planner; it serves ",
                                          absl::StrJoin(names, ", ")));
}

planner::PlanCall PlannerServiceImpl::CallOf(const grpc::ServerContext& context, const Robot& robot,
                                             const v1::PlanRequest& request) const {
  planner::PlanCall call;
  call.execute = ExecuteModeFromProto(request.execute());
  call.execute_name = v1::ExecuteMode_Name(request.execute());
  call.start.assign(request.start().values().begin(), request.start().values().end());
  call.cycle_s = request.cycle_s();
  call.robot_hash = request.robot_hash();
  call.model_hash = request.model_hash();
  call.wait_for_cell = request.wait_for_cell();
  // Under TLS the box's log and lease name the caller's identity, not the request's free text.
  call.client_id = ClientOf(context, request.client_id());
  const int num_joints = robot.session.options().robot->num_positions();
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

void PlannerServiceImpl::EncodePlan(const Robot& robot, const planner::PlanReport& plan,
                                    v1::PlanResponse* response) const {
  PlanResultToProto(plan.result, plan.cycle_s, response);
  response->set_model_hash(robot.session.options().collision_model_hash);
  response->set_scene_hash(plan.scene_hash);
  response->set_robot_hash(robot.session.options().robot->content_hash());
  response->set_robot_name(robot.session.robot_name());
  response->set_collision(collision_);
  response->set_seed(plan.seed);
}

void PlannerServiceImpl::EncodeExecution(const Robot& robot, const v1::PlanRequest& request,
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
  out->set_machinebox(robot.session.options().machinebox->address());
}

absl::StatusOr<std::shared_ptr<void>> PlannerServiceImpl::Admit(const Robot& robot) {
  if (plans_in_progress_.fetch_add(1) >= max_concurrent_plans_) {
    plans_in_progress_.fetch_sub(1);
    if (robot.session.options().metrics != nullptr) {
      robot.session.options().metrics->RecordShed(robot.session.robot_name());
    }
    return absl::ResourceExhaustedError(
        absl::StrCat("planner overloaded: ", max_concurrent_plans_,
                     " plans already in progress (--max-concurrent-plans); try again later"));
  }
  return std::shared_ptr<void>(nullptr, [this](void*) { plans_in_progress_.fetch_sub(1); });
}

grpc::Status PlannerServiceImpl::Begin(const grpc::ServerContext& context,
                                       const v1::PlanRequest& request, const Robot** robot,
                                       std::shared_ptr<void>* place) {
  if (grpc::Status s = AuthorizeExecution(context, request); !s.ok()) return s;
  absl::StatusOr<const Robot*> named = RobotFor(request.robot_name());
  if (!named.ok()) return ToGrpcStatus(named.status());
  absl::StatusOr<std::shared_ptr<void>> admitted = Admit(**named);
  if (!admitted.ok()) return ToGrpcStatus(admitted.status());
  *robot = *named;
  *place = *std::move(admitted);
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::Plan(grpc::ServerContext* context, const v1::PlanRequest* request,
                                      v1::PlanResponse* response) {
  const Robot* robot = nullptr;
  std::shared_ptr<void> place;
  if (grpc::Status s = Begin(*context, *request, &robot, &place); !s.ok()) return s;
  const planner::PlanningSession& session = robot->session;
  const planner::PlanCall call = CallOf(*context, *robot, *request);
  const planner::CallHooks hooks = HooksOf(context);
  absl::StatusOr<planner::PlanReport> plan = session.Plan(call, hooks, nullptr);
  if (!plan.ok()) return ToGrpcStatus(plan.status());
  EncodePlan(*robot, *plan, response);
  if (call.execute == planner::ExecuteMode::kNone) return grpc::Status::OK;
  absl::StatusOr<planner::ExecutionSummary> summary = session.Execute(call, *plan, hooks, nullptr);
  if (!summary.ok()) return ToGrpcStatus(summary.status());
  EncodeExecution(*robot, *request, *plan, *summary, response->mutable_execution());
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::PlanStream(grpc::ServerContext* context,
                                            const v1::PlanRequest* request,
                                            grpc::ServerWriter<v1::PlanEvent>* writer) {
  const Robot* robot = nullptr;
  std::shared_ptr<void> place;
  if (grpc::Status s = Begin(*context, *request, &robot, &place); !s.ok()) return s;
  const planner::PlanningSession& session = robot->session;
  const planner::PlanCall call = CallOf(*context, *robot, *request);
  const planner::CallHooks hooks = HooksOf(context);
  absl::StatusOr<planner::PlanReport> plan =
      session.Plan(call, hooks, [writer](const planning::RrtProgress& progress, double elapsed_s) {
        v1::PlanEvent event;
        PlanProgressToProto(progress, elapsed_s, event.mutable_progress());
        return writer->Write(event);
      });
  if (!plan.ok()) return ToGrpcStatus(plan.status());
  v1::PlanEvent result_event;
  EncodePlan(*robot, *plan, result_event.mutable_result());
  if (!writer->Write(result_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED, "the client went away before the result");
  }
  if (call.execute == planner::ExecuteMode::kNone) return grpc::Status::OK;
  // The observer runs on the box client's threads while this one waits in Execute: the writes
  // never overlap.
  absl::StatusOr<planner::ExecutionSummary> summary =
      session.Execute(call, *plan, hooks, [writer](const planner::ExecutionProgress& p) {
        v1::PlanEvent event;
        ExecutionProgressToProto(p, event.mutable_execution());
        return writer->Write(event);
      });
  if (!summary.ok()) return ToGrpcStatus(summary.status());
  v1::PlanEvent end_event;
  EncodeExecution(*robot, *request, *plan, *summary, end_event.mutable_execution_result());
  if (!writer->Write(end_event)) {
    return grpc::Status(grpc::StatusCode::CANCELLED,
                        "the client went away before the execution result");
  }
  return grpc::Status::OK;
}

grpc::Status PlannerServiceImpl::GetPlannerInfo(grpc::ServerContext* context,
                                                const v1::GetPlannerInfoRequest* /*request*/,
                                                v1::PlannerInfo* response) {
  for (const std::unique_ptr<const Robot>& robot : robots_) {
    const planner::PlanningSessionOptions& options = robot->session.options();
    v1::RobotInfo* info = response->add_robots();
    info->set_name(robot->session.robot_name());
    JointLimitsToProto(*options.robot, info->mutable_joints());
    info->set_model_hash(options.collision_model_hash);
    info->set_robot_hash(options.robot->content_hash());
    if (options.machinebox != nullptr) info->set_machinebox(options.machinebox->address());
    info->set_tip_link(options.robot->links()[options.robot->tip_link()].name);
    PoseToProto(options.robot->X_TipE(), info->mutable_tcp());
    info->set_model_name(options.robot->name());
    info->set_collision_target(robot->collision_target);
    for (const std::string& h : robot->pod_model_hashes) info->add_pod_model_hashes(h);
  }
  // The single-robot fields: the first robot, as a planner of one robot always reported it.
  const v1::RobotInfo& first = response->robots(0);
  response->set_robot_name(first.name());
  *response->mutable_joints() = first.joints();
  response->set_model_hash(first.model_hash());
  response->set_robot_hash(first.robot_hash());
  response->set_collision(collision_);
  response->set_collision_target(first.collision_target());
  *response->mutable_pod_model_hashes() = first.pod_model_hashes();
  response->set_machinebox(first.machinebox());
  response->set_transport(TransportOf(*context));
  return grpc::Status::OK;
}

}  // namespace vrc::rpc
