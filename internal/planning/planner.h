// One entry point for every planning type (PTP, LIN, CIRC, RRT, CONNECT): validates the start and
// the goal, plans, collision-checks the whole result and returns it sampled at the interpolation
// cycle. The planner service and `hmi plan --local` both call this, with any CollisionChecker.
//
// Thread-safety: Plan uses only its arguments; the checker must not be used by another thread
// during the call.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <functional>
#include <optional>
#include <string>
#include <vector>
#include "absl/strings/string_view.h"

#include "absl/status/statusor.h"
#include "internal/collision/collision_checker.h"
#include "internal/interpolation/cartesian.h"
#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"
#include "internal/planning/connect.h"
#include "internal/planning/constraint.h"
#include "internal/planning/rrt.h"

namespace vrc::planning {

// kRrt is the paper's Alg. 1 (its tables); kConnect the bidirectional planner of connect.h, the
// default for a request that names no type (see the README: it plans Pick & Place in
// milliseconds where Alg. 1 takes most of a second).
enum class PlanningType { kPtp, kLin, kCirc, kRrt, kConnect };

// "ptp", "lin", "circ", "rrt", "connect" (any case). INVALID_ARGUMENT naming the text otherwise.
absl::StatusOr<PlanningType> ParsePlanningType(absl::string_view text);
const char* PlanningTypeName(PlanningType type);

struct PlanRequest {
  PlanningType type = PlanningType::kConnect;  // the default type
  Eigen::VectorXd q_start;
  // The goal: joints, or a pose of E in the world (solved by IK for PTP, RRT and CONNECT; LIN and
  // CIRC move the TCP to it along their path). Exactly one must be set; LIN and CIRC accept a joint
  // goal too and move to its forward-kinematics pose.
  std::optional<Eigen::VectorXd> q_goal;
  std::optional<Eigen::Isometry3d> X_WE_goal;
  std::optional<Eigen::Vector3d> p_W_via;  // CIRC only: a point of the arc (m, world)
  std::optional<HorizontalConstraint> constraint;
  interpolation::TimingOptions timing;
  interpolation::CartesianLimits cartesian;
  // Its seed is replaced by `seed`. Its should_stop, on_progress and progress_every also serve
  // CONNECT (they replace connect's).
  RrtOptions rrt;
  // CONNECT: its seed, motion_resolution (check_resolution) and callbacks (rrt's) are replaced.
  ConnectOptions connect;
  uint64_t seed = 1;
  // Random shortcut attempts on an RRT or CONNECT path before time parameterisation (0: none).
  int shortcut_iterations = 200;
  // Largest joint change (rad or m) between configurations checked along any motion.
  double check_resolution = 0.01;
};

struct PlanStats {
  double planning_time_s = 0;  // wall clock, the whole Plan call
  double process_time_s = 0;   // CPU time of this process during the call
  double rrt_time_s = 0;       // wall clock of the RRT/CONNECT search alone (0 for PTP/LIN/CIRC)
  int iterations = 0;
  int tree_size = 0;
  uint64_t cd_queries = 0;      // configurations the checker examined, result checks included
  uint64_t rrt_cd_queries = 0;  // of which the RRT/CONNECT search
  uint64_t checker_calls = 0;
  // The checker's transport counters during the call (collision::TransportStats; 0 in-process).
  uint64_t remote_calls = 0;
  uint64_t speculative_checks = 0;
  uint64_t bytes_sent = 0;
  uint64_t bytes_received = 0;
  int raw_path_waypoints = 0;
  int waypoints = 0;  // after shortcutting
};

struct PlanResult {
  interpolation::Trajectory trajectory;
  // The joint path the trajectory follows (RRT, CONNECT, PTP).
  std::vector<Eigen::VectorXd> waypoints;
  Eigen::VectorXd q_goal;  // the goal configuration reached
  PlanStats stats;
};

// Errors, each naming the value or the pair:
//  INVALID_ARGUMENT: a start or goal of the wrong size, NaN, outside the limits ("goal: joint
//    'joint_3' = 2.9 outside [-2.6, 2.6]"), violating the constraint, or in collision ("start in
//    collision: link_3 vs table"); a missing or doubled goal; CIRC without a via point; bad
//    timing or RRT options.
//  NOT_FOUND: a goal pose with no collision-free IK solution; RRT found no path within Kmax;
//    CONNECT none within its iteration bound ("CONNECT found no path within 200 iterations ...").
//  FAILED_PRECONDITION: an interpolated motion (PTP/LIN/CIRC) collides or breaks the constraint
//    on its way, naming the time and the pair.
//  CANCELLED: rrt.should_stop said so (RRT and CONNECT). Checker errors pass through.
absl::StatusOr<PlanResult> Plan(const model::RobotModel& robot,
                                collision::CollisionChecker& checker, const PlanRequest& request);

// Random shortcutting (as OMPL's PathSimplifier does): `iterations` times, pick two waypoints at
// random and, when the straight motion between them is feasible, drop those in between. A pair
// found blocked is not checked again until the path changes (the checker would give the same
// answer). Deterministic for a given seed.
absl::StatusOr<std::vector<Eigen::VectorXd>> ShortcutPath(
    const model::RobotModel& robot, collision::CollisionChecker& checker,
    std::vector<Eigen::VectorXd> path, const std::optional<HorizontalConstraint>& constraint,
    int iterations, double resolution, uint64_t seed);

}  // namespace vrc::planning
