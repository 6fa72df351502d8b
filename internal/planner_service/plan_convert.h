// Conversion between planning::PlanRequest / PlanResult and vrc.v1.PlanRequest / PlanResponse:
// the planner service decodes requests and encodes results with it, and `hmi plan --planner`
// does the reverse, so both ends of the wire share one definition of every field.
//
// Defaults: a zero field of the proto means the default planning::PlanRequest (and RrtOptions)
// has (seed 1, e = 0.05 rad, d_goal = 0.05 m, Kmax = 150000, all combinations, 200 shortcut
// attempts, scalings 1, cycle 25 ms, a 10 degree constraint about +z of E), which are also
// cli::PlannerFlags' defaults; a test holds the three together. Values the proto cannot carry
// (a zero that it would read as "default") are refused on the client side by
// CheckRequestRepresentable instead of being silently changed.
//
// Poses cross as rotation matrices (convert.h), joint values as doubles: a request decoded on the
// planner is bit for bit the request the client built, so the plan is the one the client would
// have computed in-process with the same checker verdicts.
#pragma once

#include <optional>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "internal/planning/planner.h"
#include "internal/scene/scene.h"
#include "vrc/v1/planner.pb.h"

namespace vrc::rpc {

// What a v1::PlanRequest carries besides the planning request itself.
struct DecodedPlanRequest {
  planning::PlanRequest request;
  std::optional<scene::Scene> scene;  // unset: the planner's default scene
  std::string model_hash;             // empty: plan with whatever model the planner has
  std::string robot_hash;             // empty: not checked (see PlanRequest.robot_hash)
};

// Decodes and validates a request for a robot with `num_joints` joints. INVALID_ARGUMENT naming
// the field: "type: unknown planning type 42 (set PTP, LIN, CIRC, RRT or CONNECT)" (UNSPECIFIED is
// CONNECT, the default type), "start.values[2] is
// NaN", "goal_joints.values has 5 joint values, the robot has 6", "goal: not set (goal_joints or
// goal_pose)", "via_position_m: CIRC needs a via point", "rrt.step must be > 0, got -1",
// "velocity_scaling = 2 must be in (0, 1]", scene errors as SceneFromProto names them. Limits,
// collision and the constraint at start and goal are the planner's to check (planning::Plan).
absl::StatusOr<DecodedPlanRequest> PlanRequestFromProto(const v1::PlanRequest& in, int num_joints);

// OK when PlanRequestToProto carries `request` exactly. INVALID_ARGUMENT naming the setting
// otherwise: seed 0, a zero cycle or scaling, for RRT a zero step, goal distance or Kmax, for
// CONNECT a zero iteration bound (the proto reads all these zeros as defaults), a constraint with a
// zero tolerance or tool axis, a check resolution or RRT motion resolution other than the default
// 0.01, or non-default Cartesian limits (neither is a field of the proto).
absl::Status CheckRequestRepresentable(const planning::PlanRequest& request);

// Encodes a request. `scene` null: no scene field (the planner's default scene); otherwise that
// scene, also when it is empty. `model_hash` (collision::CollisionModelHash) and `robot_hash`
// (model::RobotModel::content_hash, TCP included) empty: not checked by the planner. The
// request's callbacks (progress, should_stop) do not cross the wire.
void PlanRequestToProto(const planning::PlanRequest& request, const scene::Scene* scene,
                        const std::string& model_hash, const std::string& robot_hash,
                        v1::PlanRequest* out);

void PlanStatsToProto(const planning::PlanStats& stats, v1::PlanStats* out);
planning::PlanStats PlanStatsFromProto(const v1::PlanStats& in);

// The trajectory (sampled every cycle_s), waypoints, goal and stats. The caller sets the
// response's model_hash, scene_hash, collision and seed.
void PlanResultToProto(const planning::PlanResult& result, double cycle_s, v1::PlanResponse* out);
// The inverse, for clients. INVALID_ARGUMENT naming the field for a malformed response (as
// TrajectoryFromProto checks the trajectory; waypoints and goal must have its joint count).
// Accelerations absent from the response come back as zeros.
absl::StatusOr<planning::PlanResult> PlanResultFromProto(const v1::PlanResponse& in);

void PlanProgressToProto(const planning::RrtProgress& progress, double elapsed_s,
                         v1::PlanProgress* out);

}  // namespace vrc::rpc
