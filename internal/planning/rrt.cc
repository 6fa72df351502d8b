#include "internal/planning/rrt.h"

#include <algorithm>
#include <cmath>
#include <compare>
#include <limits>
// nanoflann 1.4's dynamic index leaves a bounding box unset until its first build; GCC 12 sees
// that through inlining. It is written before it is read.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <nanoflann.hpp>
#pragma GCC diagnostic pop

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"
#include "internal/common/rng.h"
#include "internal/planning/chain_kinematics.h"

namespace vrc::planning {
namespace {

// Points in the tree, as nanoflann's dataset adaptor wants them.
struct TreePoints {
  std::vector<Eigen::Vector3d> p_WE;
  size_t kdtree_get_point_count() const { return p_WE.size(); }
  double kdtree_get_pt(size_t i, size_t dim) const { return p_WE[i][dim]; }
  template <class BBox>
  bool kdtree_get_bbox(BBox&) const {
    return false;
  }
};
using KdTree =
    nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann::L2_Simple_Adaptor<double, TreePoints>,
                                               TreePoints, 3, size_t>;

// End-effector position and tool axis of every candidate q_near + u, u in the expansion set.
//
// For all 3^n combinations the tip point and axis are propagated backwards through the chain:
// level j holds the points of every combination of joints j..n-1 expressed in joint j-1's moving
// frame, so joint j's three transforms are applied to 3^(n-1-j) points each. That is about
// 1.5 * 3^n point transforms instead of 3^n full forward kinematics. Candidate c has digit
// d_j = (c / 3^j) % 3 for joint j and u_j = (d_j - 1) * e.
class Expander {
 public:
  Expander(const model::RobotModel& robot, ExpansionSet set, double step,
           const Eigen::Vector3d& axis_E)
      : robot_(robot), set_(set), step_(step), n_(robot.num_positions()) {
    tip_point_ = robot.X_LastE().translation();
    tip_axis_ = robot.X_LastE().linear() * axis_E;
    axis_E_ = axis_E;
    if (set_ == ExpansionSet::kAllCombinations) {
      num_ = 1;
      for (int j = 0; j < n_; ++j) num_ *= 3;
    } else {
      num_ = 2 * n_;
    }
    p_.resize(num_);
    axis_.resize(num_);
    scratch_p_.resize(num_);
    scratch_axis_.resize(num_);
  }

  int num_candidates() const { return num_; }
  const Eigen::Vector3d& p_WE(int c) const { return p_[c]; }
  const Eigen::Vector3d& axis_W(int c) const { return axis_[c]; }

  // False for u = 0 (the node itself) and for candidates outside the joint limits.
  bool IsCandidate(const Eigen::VectorXd& q_near, int c) const {
    if (set_ == ExpansionSet::kAllCombinations) {
      if (c == (num_ - 1) / 2) return false;  // all digits 1: u = 0
      for (int j = 0; j < n_; ++j, c /= 3) {
        const double q = q_near[j] + (c % 3 - 1) * step_;
        if (q < robot_.limits()[j].lower || q > robot_.limits()[j].upper) return false;
      }
      return true;
    }
    const int j = c / 2;
    const double q = q_near[j] + (c % 2 == 0 ? -step_ : step_);
    return q >= robot_.limits()[j].lower && q <= robot_.limits()[j].upper;
  }

  // How many joints candidate c changes.
  int JointsMoved(int c) const {
    if (set_ == ExpansionSet::kSingleJoint) return 1;
    int moved = 0;
    for (int j = 0; j < n_; ++j, c /= 3) moved += (c % 3 != 1);
    return moved;
  }

  void Configuration(const Eigen::VectorXd& q_near, int c, double* q) const {
    for (int j = 0; j < n_; ++j) q[j] = q_near[j];
    if (set_ == ExpansionSet::kAllCombinations) {
      for (int j = 0; j < n_; ++j, c /= 3) q[j] += (c % 3 - 1) * step_;
    } else {
      q[c / 2] += (c % 2 == 0 ? -step_ : step_);
    }
  }

  void Expand(const Eigen::VectorXd& q_near) {
    if (set_ == ExpansionSet::kSingleJoint) {
      Eigen::VectorXd q = q_near;
      for (int c = 0; c < num_; ++c) {
        Configuration(q_near, c, q.data());
        CalcTipPositionAndAxis(robot_, q, axis_E_, &p_[c], &axis_[c]);
      }
      return;
    }
    // Ping-pong between two buffers so that the last level lands in p_/axis_.
    std::vector<Eigen::Vector3d>* cur_p = (n_ % 2 == 0) ? &p_ : &scratch_p_;
    std::vector<Eigen::Vector3d>* cur_a = (n_ % 2 == 0) ? &axis_ : &scratch_axis_;
    std::vector<Eigen::Vector3d>* nxt_p = (n_ % 2 == 0) ? &scratch_p_ : &p_;
    std::vector<Eigen::Vector3d>* nxt_a = (n_ % 2 == 0) ? &scratch_axis_ : &axis_;
    (*cur_p)[0] = tip_point_;
    (*cur_a)[0] = tip_axis_;
    int size = 1;
    for (int j = n_ - 1; j >= 0; --j) {
      for (int d = 0; d < 3; ++d) {
        const Eigen::Isometry3d X =
            ChainJointTransform(robot_.chain()[j], q_near[j] + (d - 1) * step_);
        const Eigen::Matrix3d R = X.linear();
        const Eigen::Vector3d t = X.translation();
        for (int m = 0; m < size; ++m) {
          (*nxt_p)[d + 3 * m] = R * (*cur_p)[m] + t;
          (*nxt_a)[d + 3 * m] = R * (*cur_a)[m];
        }
      }
      size *= 3;
      std::swap(cur_p, nxt_p);
      std::swap(cur_a, nxt_a);
    }
    VRC_CHECK(cur_p == &p_) << "expansion buffers out of step";
  }

 private:
  const model::RobotModel& robot_;
  const ExpansionSet set_;
  const double step_;
  const int n_;
  int num_ = 0;
  Eigen::Vector3d tip_point_, tip_axis_, axis_E_;
  std::vector<Eigen::Vector3d> p_, axis_, scratch_p_, scratch_axis_;
};

// Order of the expansion candidates: nearest to q_rand first (see PlanRrt).
struct CandidateKey {
  int64_t distance2_grid;
  int joints_moved;
  int index;
  friend auto operator<=>(const CandidateKey&, const CandidateKey&) = default;
};

absl::Status ValidateOptions(const RrtOptions& o) {
  if (!(o.step > 0) || !std::isfinite(o.step)) {
    return absl::InvalidArgumentError(absl::StrCat("RRT step e must be > 0, got ", o.step));
  }
  if (!(o.goal_distance_m > 0) || !std::isfinite(o.goal_distance_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("RRT goal distance d_goal must be > 0 m, got ", o.goal_distance_m));
  }
  if (o.max_iterations <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("RRT Kmax must be > 0, got ", o.max_iterations));
  }
  if (!(o.motion_resolution > 0) || !std::isfinite(o.motion_resolution)) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion resolution must be > 0, got ", o.motion_resolution));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<bool> IsMotionFeasible(const model::RobotModel& robot,
                                      collision::CollisionChecker& checker,
                                      const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                      const std::optional<HorizontalConstraint>& constraint,
                                      double resolution) {
  if (constraint.has_value()) {
    const int steps = collision::MotionSteps(q0, q1, resolution);
    const Eigen::Vector3d axis_E = constraint->tool_axis_E.normalized();
    Eigen::VectorXd q(q0.size());
    Eigen::Vector3d p, axis;
    for (int i = 1; i <= steps; ++i) {
      collision::MotionConfiguration(q0, q1, i, steps, &q);
      CalcTipPositionAndAxis(robot, q, axis_E, &p, &axis);
      if (!constraint->IsSatisfiedByAxis(axis)) return false;
    }
  }
  return checker.IsMotionFree(q0, q1, resolution);
}

absl::StatusOr<RrtResult> PlanRrt(const model::RobotModel& robot,
                                  collision::CollisionChecker& checker,
                                  const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
                                  const std::optional<HorizontalConstraint>& constraint,
                                  const RrtOptions& options) {
  if (absl::Status s = ValidateOptions(options); !s.ok()) return s;
  const int n = robot.num_positions();
  if (q_start.size() != n || q_goal.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat("start and goal need ", n, " joints, got ",
                                                   q_start.size(), " and ", q_goal.size()));
  }
  const uint64_t queries_before = checker.stats().configurations;
  const uint64_t calls_before = checker.stats().calls;
  const Eigen::Vector3d axis_E =
      constraint.has_value() ? constraint->tool_axis_E.normalized() : Eigen::Vector3d::UnitZ();

  RrtResult result;
  auto finish = [&](bool solved) {
    result.solved = solved;
    result.cd_queries = checker.stats().configurations - queries_before;
    result.checker_calls = checker.stats().calls - calls_before;
    return result;
  };

  Eigen::Vector3d p_goal, unused_axis;
  CalcTipPositionAndAxis(robot, q_goal, axis_E, &p_goal, &unused_axis);

  std::vector<Eigen::VectorXd> nodes;
  std::vector<int> parents;
  TreePoints points;
  KdTree kdtree(3, points, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  double best_goal_distance = std::numeric_limits<double>::infinity();

  // Adds a node; returns true when the goal was reached from it.
  auto add_node = [&](const Eigen::VectorXd& q, const Eigen::Vector3d& p_WE,
                      int parent) -> absl::StatusOr<bool> {
    nodes.push_back(q);
    parents.push_back(parent);
    points.p_WE.push_back(p_WE);
    kdtree.addPoints(points.p_WE.size() - 1, points.p_WE.size() - 1);
    const double goal_distance = (p_WE - p_goal).norm();
    best_goal_distance = std::min(best_goal_distance, goal_distance);
    if (goal_distance >= options.goal_distance_m) return false;
    return IsMotionFeasible(robot, checker, q, q_goal, constraint, options.motion_resolution);
  };
  auto extract_path = [&]() {
    std::vector<Eigen::VectorXd> path;
    for (int i = static_cast<int>(nodes.size()) - 1; i >= 0; i = parents[i])
      path.push_back(nodes[i]);
    std::reverse(path.begin(), path.end());
    path.push_back(q_goal);
    return path;
  };

  Eigen::Vector3d p_start, start_axis;
  CalcTipPositionAndAxis(robot, q_start, axis_E, &p_start, &start_axis);
  absl::StatusOr<bool> reached = add_node(q_start, p_start, -1);
  if (!reached.ok()) return reached.status();
  result.tree_size = 1;
  if (*reached) {
    result.path = extract_path();
    return finish(true);
  }

  Rng rng(options.seed);
  Expander expander(robot, options.expansion, options.step, axis_E);
  const int chunk = std::max(1, checker.preferred_batch_size());
  Eigen::VectorXd q_rand(n);
  Eigen::Vector3d p_rand, rand_axis;
  std::vector<CandidateKey> heap;
  heap.reserve(expander.num_candidates());
  std::vector<int> chunk_ids;
  Eigen::MatrixXd batch(n, std::min(chunk, expander.num_candidates()));

  for (int iteration = 1; iteration <= options.max_iterations; ++iteration) {
    result.iterations = iteration;
    if (options.should_stop && options.should_stop()) {
      return absl::CancelledError(absl::StrCat("RRT stopped after ", iteration - 1,
                                               " iterations, tree size ", nodes.size()));
    }
    if (options.on_progress && iteration % options.progress_every == 0) {
      options.on_progress(RrtProgress{iteration, static_cast<int>(nodes.size()),
                                      checker.stats().configurations - queries_before,
                                      best_goal_distance});
    }
    for (int j = 0; j < n; ++j) {
      q_rand[j] = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    }
    CalcTipPositionAndAxis(robot, q_rand, axis_E, &p_rand, &rand_axis);

    size_t near_index = 0;
    double near_distance2 = 0;
    nanoflann::KNNResultSet<double, size_t> nearest(1);
    nearest.init(&near_index, &near_distance2);
    kdtree.findNeighbors(nearest, p_rand.data(), nanoflann::SearchParams());
    const Eigen::VectorXd q_near = nodes[near_index];

    // Candidates within limits and the constraint, as a min-heap on (distance to q_rand, number
    // of joints moved, index). Distances are compared on a 1e-12 m^2 grid: joints that do not move
    // the end effector (a wrist roll with the TCP on its axis) give candidates whose distances
    // differ only by rounding, and Alg. 1 does not say which of them to take. Taking the one that
    // moves the fewest joints keeps such joints still instead of letting rounding drive them to a
    // limit; the index then makes the order, and so the plan, reproducible.
    expander.Expand(q_near);
    heap.clear();
    for (int c = 0; c < expander.num_candidates(); ++c) {
      if (!expander.IsCandidate(q_near, c)) continue;
      if (constraint.has_value() && !constraint->IsSatisfiedByAxis(expander.axis_W(c))) continue;
      const double d2 = (expander.p_WE(c) - p_rand).squaredNorm();
      heap.push_back(CandidateKey{std::llround(d2 * 1e12), expander.JointsMoved(c), c});
    }
    std::make_heap(heap.begin(), heap.end(), std::greater<>());

    int chosen = -1;
    int examined = 0;
    const int budget =
        options.max_candidates > 0 ? options.max_candidates : std::numeric_limits<int>::max();
    while (!heap.empty() && chosen < 0 && examined < budget) {
      chunk_ids.clear();
      while (!heap.empty() &&
             static_cast<int>(chunk_ids.size()) < std::min(chunk, budget - examined)) {
        std::pop_heap(heap.begin(), heap.end(), std::greater<>());
        chunk_ids.push_back(heap.back().index);
        heap.pop_back();
      }
      if (batch.cols() != static_cast<Eigen::Index>(chunk_ids.size())) {
        batch.resize(n, static_cast<Eigen::Index>(chunk_ids.size()));
      }
      for (size_t k = 0; k < chunk_ids.size(); ++k) {
        expander.Configuration(q_near, chunk_ids[k],
                               batch.col(static_cast<Eigen::Index>(k)).data());
      }
      // The first free candidate of the chunk; with check_edges, its edge from q_near must be
      // free too, else the search goes on after it.
      Eigen::Index offset = 0;
      while (chosen < 0 && offset < batch.cols()) {
        absl::StatusOr<int> first =
            offset == 0 ? checker.FirstFreeConfiguration(batch)
                        : checker.FirstFreeConfiguration(batch.rightCols(batch.cols() - offset));
        if (!first.ok()) return first.status();
        if (*first < 0) break;
        const Eigen::Index found = offset + *first;
        if (options.check_edges) {
          absl::StatusOr<bool> edge = IsMotionFeasible(robot, checker, q_near, batch.col(found),
                                                       constraint, options.motion_resolution);
          if (!edge.ok()) return edge.status();
          if (!*edge) {
            offset = found + 1;
            continue;
          }
        }
        chosen = chunk_ids[static_cast<size_t>(found)];
      }
      examined += static_cast<int>(chunk_ids.size());
    }
    if (chosen < 0) continue;  // R is empty: every candidate infeasible

    Eigen::VectorXd q_new(n);
    expander.Configuration(q_near, chosen, q_new.data());
    absl::StatusOr<bool> at_goal =
        add_node(q_new, expander.p_WE(chosen), static_cast<int>(near_index));
    if (!at_goal.ok()) return at_goal.status();
    result.tree_size = static_cast<int>(nodes.size());
    if (*at_goal) {
      result.path = extract_path();
      return finish(true);
    }
  }
  return finish(false);
}

}  // namespace vrc::planning
