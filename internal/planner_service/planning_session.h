// PlanningSession: the planner's work on a request, without gRPC. One session object serves every
// request of a planner (its robot, model, default scene, checker factory and box); Plan() takes
// one request as the client sent it (PlanCall) and, in this order:
//   1. refuses it DEADLINE_EXCEEDED when the caller's deadline already passed;
//   2. when it executes: waits for the machine box's arm to be at rest and plans from its measured
//      joints (a start the client named must be the box's, MachineBoxPort::CheckStart; a stream's
//      cycle must be the box's; a missing cycle becomes the box's);
//   3. checks the client's robot hash and collision model hash against the planner's;
//   4. decodes the rest of the request (PlanCall::decode), picks its scene (else the default
//      scene) and a checker for it (CheckerFactory);
//   5. plans (planning::Plan) until done, the deadline passes (DEADLINE_EXCEEDED), the caller goes
//      away or a progress event cannot be delivered (CANCELLED);
//   6. counts the request in PlannerMetrics (robot label: robot_name()) and reports the plan.
// Execute() then plays the plan on the box (whole, or streamed one sample per box cycle). In a
// shared cell (PlanningSessionOptions::cell) it first asks the cell to admit the trajectory
// (Cell::Begin: checked against the other robots' running motions at the same times; refused
// FAILED_PRECONDITION "robot B would touch A at t=... s (link / link); A's motion ends in ... s",
// and then the box is not asked to move), and ends it in the cell when the box call returns.
//
// Errors keep the most specific code, with these texts (others pass through from the box, the
// decoder, the factory and planning::Plan):
//   FAILED_PRECONDITION "execute EXECUTE_MODE_STREAM: the planner has no machine box (start it
//     with --machinebox HOST:PORT)", "machine box ADDR reports 3 joints, the planner's robot R has
//     2", "robot_hash H does not match the planner's robot ...", "model_hash H does not match the
//     planner's model ...", the box's "start joint 'j1' = ... plan from the measured position";
//   INVALID_ARGUMENT "cycle_s 0.01 differs from the machine box's cycle 0.004 s: a stream sends
//     one sample per box cycle";
//   DEADLINE_EXCEEDED "the deadline passed before planning started", "deadline exceeded after
//     T s: <planner's message>";
//   CANCELLED "the client cancelled the plan: ...", "the client went away during the execution:
//     <box's message>".
//
// Thread-safety: Plan and Execute may run concurrently from many threads; the options' factory
// and box must allow that.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/time/time.h"
#include "internal/common/clock.h"
#include "internal/model/robot_model.h"
#include "internal/planner_service/cell.h"
#include "internal/planner_service/checker_factory.h"
#include "internal/planner_service/machinebox_port.h"
#include "internal/planner_service/planner_metrics.h"
#include "internal/planning/planner.h"
#include "internal/scene/scene.h"

namespace vrc::planner {

struct PlanningSessionOptions {
  std::shared_ptr<const model::RobotModel> robot;
  // What the planner calls this robot (PlanRequest.robot_name, the metrics' robot label,
  // messages); "": the model's name (robot->name()).
  std::string robot_name;
  // CollisionModelHash of the planner's robot, padding and allowed-collision matrix.
  std::string collision_model_hash;
  scene::Scene default_scene;  // used when a request has no scene
  CheckerFactory checker_factory;
  int progress_every = 1000;  // a progress event every this many RRT iterations (>= 1)
  std::shared_ptr<PlannerMetrics> metrics;  // null: no metrics
  // The machine box plans are executed on; null: execution refused.
  std::shared_ptr<MachineBoxPort> machinebox;
  // Before an execution: how long to wait for the arm to come to rest (every measured joint
  // within rest_tolerance, rad or m, of the box's setpoint) before its position is the start.
  absl::Duration rest_timeout = absl::Seconds(5);
  double rest_tolerance = 0.001;
  // Streamed execution: setpoints sent ahead of the one the box plays (>= 1).
  int stream_lead_cycles = 10;
  // Measures the time a plan takes (messages, progress, metrics); null: a steady clock of the
  // session's own, else borrowed (must outlive the session).
  Clock* clock = nullptr;
  // The shared cell this robot works in (cell.h), shared with the cell's other robots' sessions;
  // null: none (the robot's motions are checked against no other robot's). X_WB: the robot's
  // root link in the cell's world. With a machine box too, the session joins the cell (Cell::Join)
  // measured by its box (WaitForRest with no wait: the measured joints when at rest).
  std::shared_ptr<Cell> cell;
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
};

// OK, or INVALID_ARGUMENT naming the planner's flag: "--progress-every must be >= 1",
// "--stream-lead-cycles 0 must be >= 1".
absl::Status ValidatePlanningSessionOptions(const PlanningSessionOptions& options);

// PlanCall::wait_for_cell: how often a waiting motion asks the cell again.
inline constexpr absl::Duration kCellWaitPoll = absl::Milliseconds(20);

enum class ExecuteMode {
  kNone,           // plan only
  kAfterPlanning,  // plan, then play the whole trajectory (MachineBoxPort::Execute)
  kStream,         // plan, then stream the trajectory's samples (MachineBoxPort::Stream)
};

// The box's start and cycle a request that executes plans with (PlanCall::decode).
struct ExecutionStart {
  std::vector<double> q_start;  // the box's measured joints
  double cycle_s = 0;           // the request's cycle, or the box's when the request has none
};

// A decoded request: what planning::Plan runs and the scene it runs in.
struct PlanInput {
  planning::PlanRequest request;
  std::optional<scene::Scene> scene;  // unset: the planner's default scene
};

// A request as the client sent it: the fields checked before it is decoded, unvalidated, and the
// decoder of the rest.
struct PlanCall {
  ExecuteMode execute = ExecuteMode::kNone;
  std::string execute_name;   // how the client names `execute`, for messages
  std::vector<double> start;  // as sent; may be empty when executing (then the box's)
  double cycle_s = 0;         // as sent; 0: the default, or when executing the box's cycle
  std::string robot_hash;     // RobotModel::content_hash the client planned for; empty: any
  std::string model_hash;     // collision model hash the client expects; empty: any
  std::string client_id;      // who takes control of the box; empty: "planner"
  // In a shared cell, a motion that would touch another robot's running motion waits (polling
  // every kCellWaitPoll, until the caller's deadline or until no other robot moves) and is checked
  // again, instead of being refused at once.
  bool wait_for_cell = false;
  // Decodes and validates the request (INVALID_ARGUMENT naming the field). `start` null: as sent;
  // else with its start and cycle in place of the request's. Called at most once per Plan, after
  // the checks above, so that their errors come first.
  std::function<absl::StatusOr<PlanInput>(const ExecutionStart* start)> decode;
};

// The caller's side of a request: both are asked from the thread running Plan or Execute (and
// from the box's threads during an execution).
struct CallHooks {
  std::function<bool()> deadline_passed;  // true once the caller's deadline passed
  // True once the caller went away. May be slow: a plan asks at most once a millisecond.
  std::function<bool()> cancelled;
};

// PlanStream: an RRT progress event and the seconds since the request began; false when it could
// not be delivered (the plan stops, CANCELLED).
using ProgressObserver = std::function<bool(const planning::RrtProgress&, double elapsed_s)>;

// A plan, with what the response reports about it.
struct PlanReport {
  planning::PlanResult result;
  double cycle_s = 0;      // the trajectory's sampling period
  std::string scene_hash;  // scene::SceneHash of the scene planned in
  uint64_t seed = 0;
  std::vector<double> measured_start;  // executing: the box's joints the plan starts from
};

class PlanningSession {
 public:
  // Preconditions (checked): robot and checker_factory set, progress_every >= 1.
  explicit PlanningSession(PlanningSessionOptions options);

  const PlanningSessionOptions& options() const { return options_; }
  // options().robot_name, or the model's name when that is empty.
  const std::string& robot_name() const { return robot_name_; }

  // One plan (steps 1 to 6 above). `on_progress` may be empty.
  absl::StatusOr<PlanReport> Plan(const PlanCall& call, const CallHooks& hooks,
                                  const ProgressObserver& on_progress) const;

  // Plays `plan` (Plan's report for `call`, which executes: call.execute != kNone) on the box
  // under call.client_id; `on_cycle` (may be empty) sees every cycle and returns false to stop,
  // as the caller going away (hooks.cancelled) does: then CANCELLED.
  absl::StatusOr<ExecutionSummary> Execute(const PlanCall& call, const PlanReport& plan,
                                           const CallHooks& hooks,
                                           const ExecutionObserver& on_cycle) const;

 private:
  const PlanningSessionOptions options_;
  const std::string robot_name_;
  const std::string default_scene_hash_;
  std::unique_ptr<SteadyClock> own_clock_;
  Clock* clock_;
};

}  // namespace vrc::planner
