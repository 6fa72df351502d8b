#include "internal/planning/connect.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/rng.h"
#include "internal/planning/chain_kinematics.h"

namespace vrc::planning {
namespace {

// One tree: node configurations in one contiguous array (n values per node) and parent indices.
class Tree {
 public:
  explicit Tree(int n) : n_(n) {}

  int size() const { return static_cast<int>(parent_.size()); }
  Eigen::Map<const Eigen::VectorXd> node(int i) const {
    return Eigen::Map<const Eigen::VectorXd>(&q_[static_cast<size_t>(i) * n_], n_);
  }
  int Add(const Eigen::VectorXd& q, int parent) {
    q_.insert(q_.end(), q.data(), q.data() + n_);
    parent_.push_back(parent);
    return size() - 1;
  }
  // The node nearest to q (squared L2); ties go to the lowest index.
  int Nearest(const Eigen::VectorXd& q) const {
    int best = 0;
    double best_d2 = std::numeric_limits<double>::infinity();
    const double* p = q_.data();
    for (int i = 0, count = size(); i < count; ++i, p += n_) {
      double d2 = 0;
      for (int j = 0; j < n_; ++j) {
        const double d = p[j] - q[j];
        d2 += d * d;
      }
      if (d2 < best_d2) {
        best_d2 = d2;
        best = i;
      }
    }
    return best;
  }
  // Node i, its parent, ... the root.
  void AppendPathToRoot(int i, std::vector<Eigen::VectorXd>* path) const {
    for (; i >= 0; i = parent_[i]) path->push_back(node(i));
  }

 private:
  const int n_;
  std::vector<double> q_;
  std::vector<int> parent_;
};

absl::Status ValidateOptions(const ConnectOptions& o) {
  if (!(o.range >= 0) || !std::isfinite(o.range)) {
    return absl::InvalidArgumentError(absl::StrCat("connect range must be >= 0, got ", o.range));
  }
  if (o.max_iterations <= 0 || o.max_iterations > kMaxConnectIterations) {
    return absl::InvalidArgumentError(absl::StrCat("connect iteration bound must be in 1..",
                                                   kMaxConnectIterations, ", got ",
                                                   o.max_iterations));
  }
  if (!(o.motion_resolution > 0) || !std::isfinite(o.motion_resolution)) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion resolution must be > 0, got ", o.motion_resolution));
  }
  if (o.on_progress && o.progress_every < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("progress_every must be >= 1, got ", o.progress_every));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<ConnectResult> PlanConnect(const model::RobotModel& robot,
                                          collision::CollisionChecker& checker,
                                          const Eigen::VectorXd& q_start,
                                          const Eigen::VectorXd& q_goal,
                                          const std::optional<HorizontalConstraint>& constraint,
                                          const ConnectOptions& options) {
  if (absl::Status s = ValidateOptions(options); !s.ok()) return s;
  const int n = robot.num_positions();
  if (q_start.size() != n || q_goal.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat("start and goal need ", n, " joints, got ",
                                                   q_start.size(), " and ", q_goal.size()));
  }
  if (absl::Status s = robot.CheckConfiguration(q_start, "start"); !s.ok()) return s;
  if (absl::Status s = robot.CheckConfiguration(q_goal, "goal"); !s.ok()) return s;
  const uint64_t queries_before = checker.stats().configurations;
  const uint64_t calls_before = checker.stats().calls;
  const double resolution = options.motion_resolution;

  double range = options.range;
  if (range == 0) {
    double diagonal2 = 0;
    for (const model::JointLimits& l : robot.limits()) {
      diagonal2 += (l.upper - l.lower) * (l.upper - l.lower);
    }
    range = 0.2 * std::sqrt(diagonal2);
  }

  ConnectResult result;
  Tree trees[2] = {Tree(n), Tree(n)};  // [0] grows from the start, [1] from the goal
  trees[0].Add(q_start, -1);
  trees[1].Add(q_goal, -1);
  auto finish = [&](bool solved) {
    result.solved = solved;
    result.start_tree_size = trees[0].size();
    result.goal_tree_size = trees[1].size();
    result.cd_queries = checker.stats().configurations - queries_before;
    result.checker_calls = checker.stats().calls - calls_before;
    return result;
  };

  // The direct motion first: one call.
  if (!constraint.has_value() ||
      MotionKeepsConstraint(robot, q_start, q_goal, *constraint, resolution)) {
    absl::StatusOr<bool> direct = checker.IsMotionFree(q_start, q_goal, resolution);
    if (!direct.ok()) return direct.status();
    if (*direct) {
      result.path = {q_start, q_goal};
      return finish(true);
    }
  }

  const Eigen::Vector3d axis_E =
      constraint.has_value() ? constraint->tool_axis_E.normalized() : Eigen::Vector3d::UnitZ();
  Eigen::Vector3d p_goal, p, axis;
  CalcTipPositionAndAxis(robot, q_goal, axis_E, &p_goal, &axis);
  CalcTipPositionAndAxis(robot, q_start, axis_E, &p, &axis);
  double best_goal_distance = (p - p_goal).norm();

  Eigen::MatrixXd batch(n, 2);
  std::vector<Eigen::VectorXd> candidates;
  // One step of `tree` from its node `from` towards `target`, in one checker call. The candidates
  // are `target` itself when `whole` or when it is within range, and the bounded step of length
  // range towards it when it is not; a candidate whose motion leaves the constraint is dropped
  // before the call. *added: the new node's index (-1: none); *reached: the candidate taken is the
  // target itself (with `whole`, no node is added for it: it is already in the other tree).
  auto step = [&](Tree& tree, int from, const Eigen::VectorXd& target, bool whole, int* added,
                  bool* reached) -> absl::Status {
    *added = -1;
    *reached = false;
    const Eigen::VectorXd q_from = tree.node(from);
    const double distance = (target - q_from).norm();
    if (distance == 0) {
      *reached = true;
      return absl::OkStatus();
    }
    candidates.clear();
    std::vector<bool> is_target;
    if (whole || distance <= range) {
      candidates.push_back(target);
      is_target.push_back(true);
    }
    const double l = std::min(range, distance);
    if (l < distance) {
      candidates.push_back(q_from + (target - q_from) * (l / distance));
      is_target.push_back(false);
    }
    int columns = 0;
    std::vector<int> column_of;  // candidate index of each batch column
    for (size_t c = 0; c < candidates.size(); ++c) {
      if (constraint.has_value() &&
          !MotionKeepsConstraint(robot, q_from, candidates[c], *constraint, resolution)) {
        continue;
      }
      batch.col(columns++) = candidates[c];
      column_of.push_back(static_cast<int>(c));
    }
    if (columns == 0) return absl::OkStatus();
    absl::StatusOr<int> first = checker.FirstFreeConfigurationWithMotion(
        q_from, batch.leftCols(columns), resolution, nullptr);
    if (!first.ok()) return first.status();
    if (*first < 0) return absl::OkStatus();
    const int c = column_of[*first];
    if (is_target[c] && whole) {
      *reached = true;
      return absl::OkStatus();
    }
    *added = tree.Add(candidates[c], from);
    *reached = is_target[c];
    return absl::OkStatus();
  };

  Rng rng(options.seed);
  Eigen::VectorXd q_rand(n);
  int a = 0;  // the tree that extends this iteration
  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    result.iterations = iteration;
    if (options.should_stop && options.should_stop()) {
      return absl::CancelledError(absl::StrCat("connect stopped after ", iteration - 1,
                                               " iterations, trees of ", trees[0].size(), " and ",
                                               trees[1].size(), " nodes"));
    }
    if (options.on_progress && iteration % options.progress_every == 0) {
      options.on_progress(RrtProgress{iteration, trees[0].size() + trees[1].size(),
                                      checker.stats().configurations - queries_before,
                                      best_goal_distance});
    }
    for (int j = 0; j < n; ++j) {
      q_rand[j] = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    }
    Tree& grow = trees[a];
    Tree& other = trees[1 - a];
    int added = -1;
    bool reached = false;
    if (absl::Status s =
            step(grow, grow.Nearest(q_rand), q_rand, /*whole=*/false, &added, &reached);
        !s.ok()) {
      return s;
    }
    if (added >= 0) {
      const Eigen::VectorXd q_new = grow.node(added);
      if (a == 0) {
        CalcTipPositionAndAxis(robot, q_new, axis_E, &p, &axis);
        best_goal_distance = std::min(best_goal_distance, (p - p_goal).norm());
      }
      const int near_other = other.Nearest(q_new);
      int other_added = -1;
      bool joined = false;
      if (absl::Status s = step(other, near_other, q_new, /*whole=*/true, &other_added, &joined);
          !s.ok()) {
        return s;
      }
      if (joined) {
        // grow: root ... q_new; other: near_other ... root.
        std::vector<Eigen::VectorXd> path;
        grow.AppendPathToRoot(added, &path);
        std::reverse(path.begin(), path.end());
        other.AppendPathToRoot(near_other, &path);
        if (a == 1) std::reverse(path.begin(), path.end());
        // A target at distance 0 from the other tree's node joins without a motion: once only.
        path.erase(std::unique(path.begin(), path.end()), path.end());
        result.path = std::move(path);
        return finish(true);
      }
      if (other_added >= 0 && a == 1) {
        CalcTipPositionAndAxis(robot, other.node(other_added), axis_E, &p, &axis);
        best_goal_distance = std::min(best_goal_distance, (p - p_goal).norm());
      }
    }
    a = 1 - a;
  }
  return finish(false);
}

}  // namespace vrc::planning
