// The RRT of the paper's Alg. 1 (service-based motion planning of industrial robots): uniform
// samples in the joint limits, nearest node by end-effector position, and an expansion step that
// tries every joint-angle change u in a fixed set U from the nearest node, keeping the feasible
// candidate nearest to the sample.
//
// Feasible means: within the joint limits, then the constraint (when given), then collision-free,
// in that order. Ordering the candidates by distance to the sample and stopping at the first
// feasible one selects exactly the node Alg. 1 selects while checking far fewer configurations;
// the collision checker receives the candidates in that order through FirstFreeConfiguration, so a
// remote checker can do a whole expansion step in one call.
//
// Every node lies on the lattice q_start + k * e (k an integer vector), since each one is its
// parent plus a change u in U. Node configurations are computed from k, q_j = q_start_j + k_j * e,
// so equal lattice points are bit-identical whichever way the tree reached them; with
// memoize_verdicts, a configuration (or edge) the checker has judged once is not sent again.
//
// Distances are the 3D Euclidean distance between end-effector positions (the paper's metric).
// The goal is reached when a new node's end effector is within goal_distance_m of the goal's and a
// checked joint-space motion (constraint included) connects it to the exact goal configuration; if
// that motion is not free, the tree keeps growing.
//
// Thread-safety: PlanRrt uses only its arguments; the checker must not be shared with another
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

namespace vrc::planning {

enum class ExpansionSet {
  kAllCombinations,  // every combination of -e, 0, +e per joint except all-zero: 3^n - 1
  kSingleJoint,      // one joint by -e or +e: 2n
};

struct RrtProgress {
  int iteration = 0;
  int tree_size = 0;
  uint64_t cd_queries = 0;
  double best_goal_distance_m = 0;  // closest any node's end effector came to the goal's
};

// The largest Kmax a plan may ask for: it bounds the tree's memory (at most one node per
// iteration), so that one plan's tree fits within the planner's 1 GiB container limit (the
// README has the measured cost of a node).
inline constexpr int kMaxRrtIterations = 1'000'000;

struct RrtOptions {
  // Joint change e of the expansion set (rad for revolute joints, m for prismatic ones). 0.05 rad
  // moves a 1 m arm's end effector by at most about 5 cm per step.
  double step = 0.05;
  // d_goal: how close (m) a node's end effector must come to the goal's before the final
  // connection is tried.
  double goal_distance_m = 0.05;
  // Kmax, at most kMaxRrtIterations. The tree grows by at most one node per iteration.
  int max_iterations = 150000;
  ExpansionSet expansion = ExpansionSet::kAllCombinations;
  // At most this many candidates, nearest to q_rand first, are examined in one expansion step;
  // when none of them is feasible the step adds nothing. 0: all of them, exactly as Alg. 1.
  // Samples that pull a node straight into an obstacle (the floor, a wall) otherwise make the
  // step examine hundreds of candidates to add a node that slides sideways along it.
  int max_candidates = 0;
  // Also check the edge q_near -> q_new at motion_resolution (constraint included) before a
  // candidate is taken; a candidate whose edge is not free counts as infeasible. Alg. 1 checks
  // only the nodes, and on Pick & Place half of its paths then graze an obstacle between two
  // nodes (found by checking the paths at 0.01 rad); false gives the paper's exact behaviour.
  bool check_edges = true;
  // Remember the checker's verdict on every candidate configuration (and, with check_edges, every
  // edge) it has judged during this call, keyed by lattice coordinates, and answer repeats from
  // that memo instead of sending them again. The tree, path and iteration count are identical
  // either way (the checker is deterministic); only cd_queries and checker_calls drop. On Pick &
  // Place about half of the candidates examined are repeats: the same node is q_near again, or
  // neighbouring nodes share candidates. Falls back to no memo when the lattice coordinates do not
  // pack into 128 bits (many joints with a wide range in steps of e). Memory: about 40 bytes per
  // distinct configuration judged.
  bool memoize_verdicts = true;
  // Largest joint change between checked configurations of the final connecting motion and,
  // with check_edges, of every tree edge.
  double motion_resolution = 0.01;
  uint64_t seed = 1;
  // Called every progress_every iterations (and never when empty).
  std::function<void(const RrtProgress&)> on_progress;
  int progress_every = 1000;
  // Polled every iteration; planning stops with CANCELLED (or DEADLINE_EXCEEDED from the
  // callback's caller) when it returns true.
  std::function<bool()> should_stop;
};

struct RrtResult {
  bool solved = false;
  std::vector<Eigen::VectorXd> path;  // q_start ... q_goal when solved
  int iterations = 0;
  int tree_size = 0;
  // Configurations the checker examined (nodes, edges, the final connection).
  uint64_t cd_queries = 0;
  uint64_t checker_calls = 0;
  // Candidate configurations whose verdict came from the memo (memoize_verdicts) instead of the
  // checker: without the memo the checker would have examined each of them once more, so
  // cd_queries + cd_memo_hits (+ the configurations of edges in edge_memo_hits) is the count
  // without the memo.
  uint64_t cd_memo_hits = 0;
  // Edges q_near -> candidate (check_edges) whose verdict came from the memo.
  uint64_t edge_memo_hits = 0;
};

// Errors: INVALID_ARGUMENT for bad options (non-positive step, goal distance, iterations) or a
// start/goal of the wrong size; CANCELLED when should_stop said so; a checker error is passed on.
// Running out of iterations is not an error: the result says solved = false.
absl::StatusOr<RrtResult> PlanRrt(const model::RobotModel& robot,
                                  collision::CollisionChecker& checker,
                                  const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
                                  const std::optional<HorizontalConstraint>& constraint,
                                  const RrtOptions& options);

// Whether the constraint holds at every configuration collision::MotionSteps samples on the
// straight motion q0 -> q1 (q0 itself excluded, q1 included), as the checker would examine them.
// No checker call. Samples that a bound on how fast the tool axis can turn proves are not
// evaluated (see rrt.cc); the answer is the one evaluating every sample gives.
bool MotionKeepsConstraint(const model::RobotModel& robot, const Eigen::VectorXd& q0,
                           const Eigen::VectorXd& q1, const HorizontalConstraint& constraint,
                           double resolution);

// Checks the straight joint-space motion q0 -> q1 as collision::MotionSteps samples it: the
// constraint at every sample (when given), then collision through the checker. Counts go to the
// checker's stats.
absl::StatusOr<bool> IsMotionFeasible(const model::RobotModel& robot,
                                      collision::CollisionChecker& checker,
                                      const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                      const std::optional<HorizontalConstraint>& constraint,
                                      double resolution);

}  // namespace vrc::planning
