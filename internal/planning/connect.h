// A bidirectional joint-space planner of the RRT-Connect family (`--type connect`): one tree grows
// from the start, one from the goal, and each new node of one tree is offered to the other as a
// target it tries to reach in one straight motion.
//
// Distances are unweighted Euclidean (L2) in joint space (rad, or m for prismatic joints): the
// nearest node and the extension length `range` use it. Nearest neighbours are a linear scan over
// one contiguous array per tree; on Pick & Place the trees hold tens of nodes, where a scan beats
// any index (the README has the measurement).
//
// Every planning step is one call into the checker, so that through remote pods it stays one
// message per step (a checker that answers FirstFreeConfigurationWithMotion whole):
//  - extend: from the nearest node q_near of the growing tree towards a uniform sample q_rand, the
//    configuration at L2 distance min(range, |q_rand - q_near|) along the way goes to one
//    FirstFreeConfigurationWithMotion(q_near, {candidate}) (the candidate first, then the motion
//    to it): when both are free it becomes a node;
//  - connect: from the other tree's nearest node towards that new node, the candidates are the new
//    node itself (the whole straight motion: the trees join when it is free) and, when it is
//    farther than range, the bounded step towards it, again one FirstFreeConfigurationWithMotion:
//    the trees join, or the other tree takes the bounded step, or nothing happens. Classic
//    RRT-Connect repeats bounded steps until it arrives or is trapped (one call each); here one
//    call tries the whole way and otherwise takes one bounded step.
//  More bounded fallback steps (l/2, l/4 after a blocked l) were measured and cost more queries
//  than they save on Pick & Place (the README has the numbers).
// Before the first iteration one IsMotionFree tries the direct motion start -> goal.
//
// Feasible means: within the joint limits (start and goal are checked; every candidate lies on a
// segment between configurations within the limits, which are a box, so it is within them), then
// the constraint (when given), then collision-free. The constraint is evaluated here, before the
// call, at every configuration the checker will examine on a candidate's motion
// (collision::MotionSteps / MotionConfiguration at motion_resolution); candidates whose motion
// leaves it are not sent. So with the constraint a step is still one call and the verdict is the
// one "constraint, then collision, at every sample" gives.
//
// Every tree edge, and the joining motion, is checked at motion_resolution when it is added
// (no lazy edges), so a returned path is free at that resolution as it stands.
//
// Repeatable: all randomness comes from options.seed (vrc::Rng); nothing depends on time, and the
// nearest-node ties go to the oldest node. The checker is deterministic, so the same seed gives a
// bit-identical path in-process and through any number of pods.
//
// Thread-safety: PlanConnect uses only its arguments; the checker must not be shared with another
// thread during the call.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/collision/collision_checker.h"
#include "internal/model/robot_model.h"
#include "internal/planning/constraint.h"
#include "internal/planning/rrt.h"

namespace vrc::planning {

// The largest iteration bound a plan may ask for: a tree grows by at most two nodes per iteration
// (one extension, one connection step), and the nearest-node scan is linear, so this bounds both
// memory (about 2 M nodes of 8 bytes per joint) and the time of an unsolvable request.
inline constexpr int kMaxConnectIterations = 100'000;

struct ConnectOptions {
  // Longest extension (joint-space L2, rad or m). 0: a fifth of the diagonal of the joint-limit
  // box, OMPL RRT-Connect's default range.
  double range = 0;
  // Iterations (one extension and, when it added a node, one connection each), at most
  // kMaxConnectIterations. Reaching it ends the search unsolved.
  int max_iterations = 10'000;
  // Largest joint change between configurations checked along every motion.
  double motion_resolution = 0.01;
  uint64_t seed = 1;
  // Called every progress_every iterations (never when empty); best_goal_distance_m is the closest
  // any start-tree node's end effector came to the goal's.
  std::function<void(const RrtProgress&)> on_progress;
  int progress_every = 1000;
  // Polled every iteration; planning stops with CANCELLED when it returns true.
  std::function<bool()> should_stop;
};

struct ConnectResult {
  bool solved = false;
  std::vector<Eigen::VectorXd> path;  // q_start ... q_goal when solved, every edge checked
  int iterations = 0;
  int start_tree_size = 0;
  int goal_tree_size = 0;
  uint64_t cd_queries = 0;  // configurations the checker examined during the search
  uint64_t checker_calls = 0;
};

// Errors: INVALID_ARGUMENT for bad options ("connect range must be >= 0, got -1", an iteration
// bound outside 1..kMaxConnectIterations, a resolution that is not > 0, progress_every < 1 with a
// progress callback) or a start/goal of the wrong size or outside the limits; CANCELLED when
// should_stop said so; a checker error is passed on. Start and goal are assumed free and within
// the constraint (planning::Plan checks them first). Running out of iterations is not an error:
// the result says solved = false.
absl::StatusOr<ConnectResult> PlanConnect(const model::RobotModel& robot,
                                          collision::CollisionChecker& checker,
                                          const Eigen::VectorXd& q_start,
                                          const Eigen::VectorXd& q_goal,
                                          const std::optional<HorizontalConstraint>& constraint,
                                          const ConnectOptions& options);

}  // namespace vrc::planning
