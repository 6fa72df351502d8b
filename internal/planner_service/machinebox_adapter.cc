#include "internal/planner_service/machinebox_adapter.h"

#include <utility>
#include <vector>

#include "internal/rpc/convert.h"

namespace vrc::rpc {
namespace {

planner::BoxMode BoxModeFromProto(v1::MachineState state) {
  switch (state) {
    case v1::MACHINE_STATE_IDLE:
      return planner::BoxMode::kIdle;
    case v1::MACHINE_STATE_TRAJECTORY:
      return planner::BoxMode::kTrajectory;
    case v1::MACHINE_STATE_STREAM:
      return planner::BoxMode::kStream;
    case v1::MACHINE_STATE_STOPPING:
      return planner::BoxMode::kStopping;
    case v1::MACHINE_STATE_FAULT:
      return planner::BoxMode::kFault;
    case v1::MACHINE_STATE_SHUTDOWN:
      return planner::BoxMode::kShutdown;
    default:
      return planner::BoxMode::kUnspecified;
  }
}

v1::MachineState BoxModeToProto(planner::BoxMode mode) {
  switch (mode) {
    case planner::BoxMode::kIdle:
      return v1::MACHINE_STATE_IDLE;
    case planner::BoxMode::kTrajectory:
      return v1::MACHINE_STATE_TRAJECTORY;
    case planner::BoxMode::kStream:
      return v1::MACHINE_STATE_STREAM;
    case planner::BoxMode::kStopping:
      return v1::MACHINE_STATE_STOPPING;
    case planner::BoxMode::kFault:
      return v1::MACHINE_STATE_FAULT;
    case planner::BoxMode::kShutdown:
      return v1::MACHINE_STATE_SHUTDOWN;
    case planner::BoxMode::kUnspecified:
      break;
  }
  return v1::MACHINE_STATE_UNSPECIFIED;
}

std::vector<double> ValuesOf(const v1::JointVector& v) {
  return std::vector<double>(v.values().begin(), v.values().end());
}

// The client's observer, relaying each cycle to the session's in the core's types.
ExecutionObserver Relay(const planner::ExecutionObserver& observer) {
  if (!observer) return nullptr;
  return [&observer](const v1::ExecutionProgress& p) {
    planner::ExecutionProgress progress;
    progress.cycle = p.cycle();
    progress.mode = BoxModeFromProto(p.state());
    progress.setpoint = ValuesOf(p.setpoint());
    progress.measured = ValuesOf(p.measured());
    progress.following_error = ValuesOf(p.following_error());
    progress.trajectory_time_s = p.trajectory_time_s();
    progress.trajectory_end_s = p.trajectory_end_s();
    return observer(progress);
  };
}

planner::ExecutionSummary SummaryOf(const ExecutionSummary& summary) {
  return planner::ExecutionSummary{summary.cycles, summary.max_following_error};
}

}  // namespace

MachineBoxAdapter::MachineBoxAdapter(std::string address) : client_(std::move(address)) {}

absl::StatusOr<planner::BoxState> MachineBoxAdapter::WaitForRest(absl::Duration timeout,
                                                                 double tolerance) {
  absl::StatusOr<v1::MachineBoxState> state = client_.WaitForRest(timeout, tolerance);
  if (!state.ok()) return state.status();
  planner::BoxState out;
  out.joint_names.assign(state->joint_names().begin(), state->joint_names().end());
  out.measured = ValuesOf(state->measured());
  out.cycle_s = state->cycle_s();
  return out;
}

absl::Status MachineBoxAdapter::CheckStart(absl::Span<const double> requested,
                                           const planner::BoxState& state) const {
  return CheckStartMatches(requested, state.measured, state.joint_names);
}

absl::StatusOr<planner::ExecutionSummary> MachineBoxAdapter::Execute(
    const interpolation::Trajectory& trajectory, double cycle_s, const std::string& client_id,
    const planner::ExecutionObserver& observer) {
  v1::Trajectory wire;
  TrajectoryToProto(trajectory, cycle_s, &wire);
  absl::StatusOr<ExecutionSummary> summary = client_.Execute(wire, client_id, Relay(observer));
  if (!summary.ok()) return summary.status();
  return SummaryOf(*summary);
}

absl::StatusOr<planner::ExecutionSummary> MachineBoxAdapter::Stream(
    const interpolation::Trajectory& trajectory, double cycle_s, const std::string& client_id,
    int lead_cycles, const planner::ExecutionObserver& observer) {
  v1::Trajectory wire;
  TrajectoryToProto(trajectory, cycle_s, &wire);
  absl::StatusOr<ExecutionSummary> summary =
      client_.Stream(wire, client_id, lead_cycles, Relay(observer));
  if (!summary.ok()) return summary.status();
  return SummaryOf(*summary);
}

void ExecutionProgressToProto(const planner::ExecutionProgress& progress,
                              v1::ExecutionProgress* out) {
  out->set_cycle(progress.cycle);
  out->set_state(BoxModeToProto(progress.mode));
  out->mutable_setpoint()->mutable_values()->Assign(progress.setpoint.begin(),
                                                    progress.setpoint.end());
  out->mutable_measured()->mutable_values()->Assign(progress.measured.begin(),
                                                    progress.measured.end());
  out->mutable_following_error()->mutable_values()->Assign(progress.following_error.begin(),
                                                           progress.following_error.end());
  out->set_trajectory_time_s(progress.trajectory_time_s);
  out->set_trajectory_end_s(progress.trajectory_end_s);
}

}  // namespace vrc::rpc
