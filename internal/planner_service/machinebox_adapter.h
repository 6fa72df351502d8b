// MachineBoxAdapter: the planning session's MachineBoxPort over the gRPC MachineBoxClient, and
// the conversion of a box cycle back to the PlanEvent the planner relays to its client.
//
// Errors and units as MachineBoxClient has them (machinebox_service/machinebox_client.h). A
// trajectory crosses bit for bit (convert.h's TrajectoryToProto).
//
// Thread-safety: as MachineBoxClient, safe for concurrent calls.
#pragma once

#include <memory>
#include <string>

#include "internal/machinebox_service/machinebox_client.h"
#include "internal/planner_service/machinebox_port.h"
#include "vrc/v1/planner.pb.h"

namespace vrc::rpc {

class MachineBoxAdapter final : public planner::MachineBoxPort {
 public:
  // Not contacted here: each call asks the box at `address` (HOST:PORT).
  explicit MachineBoxAdapter(std::string address);

  const std::string& address() const override { return client_.address(); }
  absl::StatusOr<planner::BoxState> WaitForRest(absl::Duration timeout, double tolerance) override;
  // CheckStartMatches with the box's start tolerance.
  absl::Status CheckStart(absl::Span<const double> requested,
                          const planner::BoxState& state) const override;
  absl::StatusOr<planner::ExecutionSummary> Execute(
      const interpolation::Trajectory& trajectory, double cycle_s, const std::string& client_id,
      const planner::ExecutionObserver& observer) override;
  absl::StatusOr<planner::ExecutionSummary> Stream(
      const interpolation::Trajectory& trajectory, double cycle_s, const std::string& client_id,
      int lead_cycles, const planner::ExecutionObserver& observer) override;

 private:
  MachineBoxClient client_;
};

// A box cycle as PlanEvent.execution carries it.
void ExecutionProgressToProto(const planner::ExecutionProgress& progress,
                              v1::ExecutionProgress* out);

}  // namespace vrc::rpc
