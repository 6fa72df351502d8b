#include "internal/planner_service/planning_session.h"

#include <chrono>
#include <cmath>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "internal/common/check.h"
#include "internal/common/quote.h"

namespace vrc::planner {
namespace {

std::string ResultLabel(const absl::Status& status) {
  if (status.ok()) return "ok";
  return absl::AsciiStrToLower(absl::StatusCodeToString(status.code()));
}

// Keeps the in-flight gauge right on every return path.
class InFlight {
 public:
  InFlight(PlannerMetrics* metrics, absl::string_view robot)
      : gauge_(metrics == nullptr ? nullptr : &metrics->in_flight(robot)) {
    if (gauge_ != nullptr) gauge_->Increment();
  }
  ~InFlight() {
    if (gauge_ != nullptr) gauge_->Decrement();
  }
  InFlight(const InFlight&) = delete;
  InFlight& operator=(const InFlight&) = delete;

 private:
  prometheus::Gauge* gauge_;
};

}  // namespace

absl::Status ValidatePlanningSessionOptions(const PlanningSessionOptions& options) {
  if (options.progress_every < 1) {
    return absl::InvalidArgumentError("--progress-every must be >= 1");
  }
  if (options.stream_lead_cycles < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("--stream-lead-cycles ", options.stream_lead_cycles, " must be >= 1"));
  }
  return absl::OkStatus();
}

PlanningSession::PlanningSession(PlanningSessionOptions options)
    : options_(std::move(options)),
      robot_name_(options_.robot_name.empty() && options_.robot != nullptr ? options_.robot->name()
                                                                           : options_.robot_name),
      default_scene_hash_(scene::SceneHash(options_.default_scene)),
      own_clock_(options_.clock == nullptr ? std::make_unique<SteadyClock>() : nullptr),
      clock_(options_.clock == nullptr ? own_clock_.get() : options_.clock) {
  VRC_CHECK(options_.robot != nullptr);
  VRC_CHECK(options_.checker_factory != nullptr);
  VRC_CHECK(options_.progress_every >= 1);
  // The robot's in-flight series exists (at 0) from the start, as the planner's always did.
  if (options_.metrics != nullptr) options_.metrics->in_flight(robot_name_);
  // Until it moves, the other robots of the cell see this one where its box measures it (at rest).
  if (options_.cell != nullptr && options_.machinebox != nullptr) {
    options_.cell->Join(
        CellMember{robot_name_, options_.robot, options_.X_WB},
        [box = options_.machinebox,
         tolerance = options_.rest_tolerance]() -> absl::StatusOr<Eigen::VectorXd> {
          absl::StatusOr<BoxState> state = box->WaitForRest(absl::ZeroDuration(), tolerance);
          if (!state.ok()) return state.status();
          return Eigen::Map<const Eigen::VectorXd>(
              state->measured.data(), static_cast<Eigen::Index>(state->measured.size()));
        });
  }
}

absl::StatusOr<PlanReport> PlanningSession::Plan(const PlanCall& call, const CallHooks& hooks,
                                                 const ProgressObserver& on_progress) const {
  const MonoTime start = clock_->Now();
  auto seconds_since_start = [&] {
    return std::chrono::duration<double>(clock_->Now() - start).count();
  };
  PlannerMetrics* metrics = options_.metrics.get();
  InFlight in_flight(metrics, robot_name_);
  std::string type_label = "unknown";
  auto finish = [&](absl::StatusOr<PlanReport> outcome) {
    if (metrics != nullptr) {
      metrics->RecordPlan(robot_name_, type_label, ResultLabel(outcome.status()),
                          seconds_since_start());
    }
    return outcome;
  };
  if (hooks.deadline_passed()) {
    return finish(absl::DeadlineExceededError("the deadline passed before planning started"));
  }
  const model::RobotModel& robot = *options_.robot;
  std::optional<ExecutionStart> execution_start;
  if (call.execute != ExecuteMode::kNone) {
    if (options_.machinebox == nullptr) {
      return finish(absl::FailedPreconditionError(
          absl::StrCat("execute ", call.execute_name,
                       ": the planner has no machine box (start it with --machinebox HOST:PORT)")));
    }
    // The arm must be at rest before its measured position is the start: right after a motion
    // the drives are still catching up with the last setpoint.
    absl::StatusOr<BoxState> box =
        options_.machinebox->WaitForRest(options_.rest_timeout, options_.rest_tolerance);
    if (!box.ok()) return finish(box.status());
    if (static_cast<int>(box->measured.size()) != robot.num_positions()) {
      return finish(absl::FailedPreconditionError(absl::StrCat(
          "machine box ", options_.machinebox->address(), " reports ", box->measured.size(),
          " joints, the planner's robot ", robot_name_, " has ", robot.num_positions())));
    }
    // Planning starts where the arm IS; a client that named a start must have named that one.
    if (!call.start.empty()) {
      absl::Status matches = options_.machinebox->CheckStart(call.start, *box);
      if (!matches.ok()) return finish(matches);
    }
    if (call.execute == ExecuteMode::kStream && call.cycle_s != 0 &&
        std::abs(call.cycle_s - box->cycle_s) > 1e-9) {
      return finish(absl::InvalidArgumentError(
          absl::StrCat("cycle_s ", call.cycle_s, " differs from the machine box's cycle ",
                       box->cycle_s, " s: a stream sends one sample per box cycle")));
    }
    execution_start =
        ExecutionStart{std::move(box->measured), call.cycle_s == 0 ? box->cycle_s : call.cycle_s};
  }
  if (!call.robot_hash.empty() && call.robot_hash != robot.content_hash()) {
    return finish(absl::FailedPreconditionError(
        absl::StrCat("robot_hash ", QuoteClientText(call.robot_hash),
                     " does not match the planner's robot ", robot.content_hash(), " (robot ",
                     robot_name_, "): kinematics, limits, geometry or TCP differ")));
  }
  if (!call.model_hash.empty() && call.model_hash != options_.collision_model_hash) {
    return finish(absl::FailedPreconditionError(absl::StrCat(
        "model_hash ", QuoteClientText(call.model_hash), " does not match the planner's model ",
        options_.collision_model_hash, " (robot ", robot_name_,
        "): padding, allowed-collision matrix or collision geometry differ")));
  }
  absl::StatusOr<PlanInput> input =
      call.decode(execution_start.has_value() ? &*execution_start : nullptr);
  if (!input.ok()) return finish(input.status());
  planning::PlanRequest& request = input->request;
  type_label = planning::PlanningTypeName(request.type);

  const scene::Scene& scene = input->scene.has_value() ? *input->scene : options_.default_scene;
  const std::string scene_hash =
      input->scene.has_value() ? scene::SceneHash(*input->scene) : default_scene_hash_;
  absl::StatusOr<std::unique_ptr<collision::CollisionChecker>> checker =
      options_.checker_factory(scene, scene_hash);
  if (!checker.ok()) return finish(checker.status());

  // Stop when the deadline passes, the client goes away, or a progress event cannot be
  // delivered. `cancelled` may be slow (gRPC polls its completion queue), so it is asked at most
  // once a millisecond.
  bool client_gone = false;
  MonoTime next_cancel_poll = start;
  request.rrt.should_stop = [&] {
    if (client_gone || hooks.deadline_passed()) return true;
    const MonoTime now = clock_->Now();
    if (now < next_cancel_poll) return false;
    next_cancel_poll = now + std::chrono::milliseconds(1);
    client_gone = hooks.cancelled();
    return client_gone;
  };
  if (on_progress) {
    request.rrt.progress_every = options_.progress_every;
    request.rrt.on_progress = [&](const planning::RrtProgress& p) {
      if (!on_progress(p, seconds_since_start())) client_gone = true;
    };
  }

  absl::StatusOr<planning::PlanResult> result = planning::Plan(robot, **checker, request);
  if (!result.ok()) {
    if (hooks.deadline_passed()) {
      return finish(absl::DeadlineExceededError(absl::StrCat(
          "deadline exceeded after ", seconds_since_start(), " s: ", result.status().message())));
    }
    if (result.status().code() == absl::StatusCode::kCancelled && client_gone) {
      return finish(absl::CancelledError(
          absl::StrCat("the client cancelled the plan: ", result.status().message())));
    }
    return finish(result.status());
  }
  PlanReport report;
  report.result = *std::move(result);
  report.cycle_s = request.timing.cycle_s;
  report.scene_hash = scene_hash;
  report.seed = request.seed;
  if (execution_start.has_value()) report.measured_start = std::move(execution_start->q_start);
  if (metrics != nullptr) metrics->RecordSolved(robot_name_, type_label, report.result.stats);
  return finish(std::move(report));
}

absl::StatusOr<ExecutionSummary> PlanningSession::Execute(const PlanCall& call,
                                                          const PlanReport& plan,
                                                          const CallHooks& hooks,
                                                          const ExecutionObserver& on_cycle) const {
  VRC_CHECK(call.execute != ExecuteMode::kNone);
  VRC_CHECK(options_.machinebox != nullptr);
  const std::string client_id = call.client_id.empty() ? "planner" : call.client_id;
  // The box wants its joint names on the trajectory (it refuses a trajectory without them).
  const interpolation::Trajectory* trajectory = &plan.result.trajectory;
  interpolation::Trajectory named;
  if (trajectory->joint_names.empty()) {
    named = *trajectory;
    named.joint_names = options_.robot->joint_names();
    trajectory = &named;
  }
  if (options_.cell != nullptr) {
    const CellMember member{robot_name_, options_.robot, options_.X_WB};
    absl::Status admitted = options_.cell->Begin(member, *trajectory);
    // Waiting helps only while another robot moves (one at rest stays in the way).
    while (admitted.code() == absl::StatusCode::kFailedPrecondition && call.wait_for_cell &&
           options_.cell->OthersBusyFor(robot_name_) > 0 && !hooks.deadline_passed() &&
           !hooks.cancelled()) {
      clock_->SleepUntil(clock_->Now() + absl::ToChronoNanoseconds(kCellWaitPoll));
      admitted = options_.cell->Begin(member, *trajectory);
    }
    if (!admitted.ok()) return admitted;
  }
  // A client that goes away stops the arm: the observer's false cancels the box call.
  bool client_gone = false;
  const ExecutionObserver observer = [&](const ExecutionProgress& p) {
    if (hooks.cancelled()) {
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
      call.execute == ExecuteMode::kStream
          ? options_.machinebox->Stream(*trajectory, plan.cycle_s, client_id,
                                        options_.stream_lead_cycles, observer)
          : options_.machinebox->Execute(*trajectory, plan.cycle_s, client_id, observer);
  // The motion ends in the cell however the box call ended.
  if (options_.cell != nullptr) options_.cell->End(robot_name_);
  if (!summary.ok() && client_gone) {
    return absl::CancelledError(
        absl::StrCat("the client went away during the execution: ", summary.status().message()));
  }
  return summary;
}

}  // namespace vrc::planner
