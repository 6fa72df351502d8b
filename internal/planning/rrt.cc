#include "internal/planning/rrt.h"

#include <algorithm>
#include <cmath>
#include <compare>
#include <limits>
#include <utility>
// nanoflann 1.4's dynamic index leaves a bounding box unset until its first build; GCC 12 sees
// that through inlining. It is written before it is read.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <nanoflann.hpp>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

#include "absl/container/flat_hash_map.h"
#include "absl/container/flat_hash_set.h"
#include "absl/numeric/int128.h"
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
// Configurations are given by lattice coordinates k (see rrt.h): joint j is at
// q_origin_j + k_j * e, always computed by JointValue, so that a lattice point reached along
// different branches is the same configuration to the last bit (and so gets the same verdict from
// the checker, which the memo relies on).
//
// For all 3^n combinations the tip point and axis are propagated backwards through the chain:
// level j holds the points of every combination of joints j..n-1 expressed in joint j-1's moving
// frame, so joint j's three transforms are applied to 3^(n-1-j) points each. That is about
// 1.5 * 3^n point transforms instead of 3^n full forward kinematics. Candidate c has digit
// d_j = (c / 3^j) % 3 for joint j and u_j = (d_j - 1) * e.
class Expander {
 public:
  // track_axes false: only the tip points are propagated (no constraint asks for the axes), which
  // halves the work of Expand; axis_W must not be called then.
  Expander(const model::RobotModel& robot, ExpansionSet set, const Eigen::VectorXd& q_origin,
           double step, const Eigen::Vector3d& axis_E, bool track_axes)
      : robot_(robot),
        set_(set),
        q_origin_(q_origin),
        step_(step),
        n_(robot.num_positions()),
        track_axes_(track_axes) {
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
    q_.resize(n_);
    // Each candidate's step per joint (-1, 0, +1) and how many joints it moves, once: the loops
    // below run for every candidate of every iteration (728 x n for six joints), and dividing by
    // 3 there was about 6 % of a whole Pick & Place plan's instructions.
    offset_.assign(static_cast<size_t>(num_) * n_, 0);
    moved_.assign(num_, 0);
    for (int c = 0; c < num_; ++c) {
      int8_t* u = &offset_[static_cast<size_t>(c) * n_];
      if (set_ == ExpansionSet::kAllCombinations) {
        for (int j = 0, rest = c; j < n_; ++j, rest /= 3) u[j] = static_cast<int8_t>(rest % 3 - 1);
      } else {
        u[c / 2] = (c % 2 == 0) ? -1 : 1;
      }
      for (int j = 0; j < n_; ++j) moved_[c] += (u[j] != 0);
    }
    within_limits_.resize(3 * static_cast<size_t>(n_));
  }

  int num_candidates() const { return num_; }
  const Eigen::Vector3d& p_WE(int c) const { return p_[c]; }
  const Eigen::Vector3d& axis_W(int c) const {
    VRC_CHECK(track_axes_) << "Expander::axis_W without track_axes";
    return axis_[c];
  }

  // The one place lattice coordinates become joint values.
  double JointValue(int j, int64_t k) const {
    return q_origin_[j] + static_cast<double>(k) * step_;
  }

  void Configuration(const int64_t* k, double* q) const {
    for (int j = 0; j < n_; ++j) q[j] = JointValue(j, k[j]);
  }

  // Lattice coordinates of candidate c of the node at k_near.
  void CandidateLattice(const int64_t* k_near, int c, int64_t* k) const {
    const int8_t* u = &offset_[static_cast<size_t>(c) * n_];
    for (int j = 0; j < n_; ++j) k[j] = k_near[j] + u[j];
  }

  // False for u = 0 (the node itself) and for candidates outside the joint limits. Valid for the
  // k_near of the last Expand().
  bool IsCandidate(int c) const {
    if (moved_[c] == 0) return false;
    if (all_within_limits_) return true;
    const int8_t* u = &offset_[static_cast<size_t>(c) * n_];
    for (int j = 0; j < n_; ++j) {
      if (!within_limits_[3 * j + u[j] + 1]) return false;
    }
    return true;
  }

  // How many joints candidate c changes.
  int JointsMoved(int c) const { return moved_[c]; }

  void Expand(const int64_t* k_near) {
    all_within_limits_ = true;
    for (int j = 0; j < n_; ++j) {
      for (int d = 0; d < 3; ++d) {
        const bool ok = WithinLimits(j, k_near[j] + d - 1);
        within_limits_[3 * j + d] = ok;
        all_within_limits_ = all_within_limits_ && ok;
      }
    }
    if (set_ == ExpansionSet::kSingleJoint) {
      std::vector<int64_t> k(n_);
      for (int c = 0; c < num_; ++c) {
        CandidateLattice(k_near, c, k.data());
        Configuration(k.data(), q_.data());
        CalcTipPositionAndAxis(robot_, q_, axis_E_, &p_[c], &axis_[c]);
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
            ChainJointTransform(robot_.chain()[j], JointValue(j, k_near[j] + d - 1));
        const Eigen::Matrix3d R = X.linear();
        const Eigen::Vector3d t = X.translation();
        for (int m = 0; m < size; ++m) (*nxt_p)[d + 3 * m] = R * (*cur_p)[m] + t;
        if (!track_axes_) continue;
        for (int m = 0; m < size; ++m) (*nxt_a)[d + 3 * m] = R * (*cur_a)[m];
      }
      size *= 3;
      std::swap(cur_p, nxt_p);
      std::swap(cur_a, nxt_a);
    }
    VRC_CHECK(cur_p == &p_) << "expansion buffers out of step";
  }

 private:
  bool WithinLimits(int j, int64_t k) const {
    const double q = JointValue(j, k);
    return q >= robot_.limits()[j].lower && q <= robot_.limits()[j].upper;
  }

  const model::RobotModel& robot_;
  const ExpansionSet set_;
  const Eigen::VectorXd q_origin_;
  const double step_;
  const int n_;
  const bool track_axes_;
  int num_ = 0;
  Eigen::Vector3d tip_point_, tip_axis_, axis_E_;
  std::vector<Eigen::Vector3d> p_, axis_, scratch_p_, scratch_axis_;
  Eigen::VectorXd q_;
  std::vector<int8_t> offset_;  // [c * n + j]: candidate c's step of joint j, in units of e
  std::vector<int> moved_;      // [c]: joints candidate c moves
  // Of the last Expand()'s node: [3 j + d], whether joint j at k_near_j + d - 1 is within limits.
  std::vector<bool> within_limits_;
  bool all_within_limits_ = false;
};

// Packs lattice coordinates into one 128-bit memo key: joint j gets a field of just enough bits
// for every k_j a node or candidate can have, which is bounded by the joint limits (candidates
// outside them are dropped before any lookup) and by Kmax (a node is at most Kmax steps from the
// start), whichever is tighter. When the fields do not fit, there is no memo.
class LatticeKeys {
 public:
  LatticeKeys(const model::RobotModel& robot, const Eigen::VectorXd& q_start, double step,
              int max_iterations) {
    const int n = robot.num_positions();
    // Margins: one step for rounding at the limits, one for a candidate of a node at the bound.
    const double reach = static_cast<double>(max_iterations) + 2;
    int total_bits = 0;
    for (int j = 0; j < n; ++j) {
      const double lo = std::floor((robot.limits()[j].lower - q_start[j]) / step) - 2;
      const double hi = std::ceil((robot.limits()[j].upper - q_start[j]) / step) + 2;
      // The start itself is a node even when it lies outside the limits.
      const int64_t k_min = static_cast<int64_t>(std::min(0.0, std::max(lo, -reach)));
      const int64_t k_max = static_cast<int64_t>(std::max(0.0, std::min(hi, reach)));
      const uint64_t span = static_cast<uint64_t>(k_max - k_min);
      int bits = 0;
      while (bits < 64 && (span >> bits) != 0) ++bits;
      k_min_.push_back(k_min);
      k_max_.push_back(k_max);
      shift_.push_back(total_bits);
      total_bits += bits;
    }
    packs_ = total_bits <= 128;
  }

  bool packs() const { return packs_; }

  absl::uint128 Key(const int64_t* k) const {
    absl::uint128 key = 0;
    for (size_t j = 0; j < shift_.size(); ++j) {
      VRC_CHECK(k[j] >= k_min_[j] && k[j] <= k_max_[j])
          << "lattice coordinate " << k[j] << " of joint " << j << " outside [" << k_min_[j] << ", "
          << k_max_[j] << "]";
      key |= absl::uint128(static_cast<uint64_t>(k[j] - k_min_[j])) << shift_[j];
    }
    return key;
  }

 private:
  std::vector<int64_t> k_min_, k_max_;
  std::vector<int> shift_;
  bool packs_ = false;
};

// Order of the expansion candidates: nearest to q_rand first (see PlanRrt).
struct CandidateKey {
  int64_t distance2_grid;
  int joints_moved;
  int index;
  friend auto operator<=>(const CandidateKey&, const CandidateKey&) = default;
};

// std::llround for 0 <= x < 2^63, without the library call (it was 2 % of a plan): truncation is
// exact, and so is the fraction x - trunc(x) below 2^52 (above, doubles are integers).
int64_t RoundNonNegative(double x) {
  const int64_t r = static_cast<int64_t>(x);
  return x - static_cast<double>(r) >= 0.5 ? r + 1 : r;
}

absl::Status ValidateOptions(const RrtOptions& o) {
  if (!(o.step > 0) || !std::isfinite(o.step)) {
    return absl::InvalidArgumentError(absl::StrCat("RRT step e must be > 0, got ", o.step));
  }
  if (!(o.goal_distance_m > 0) || !std::isfinite(o.goal_distance_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("RRT goal distance d_goal must be > 0 m, got ", o.goal_distance_m));
  }
  if (o.max_iterations <= 0 || o.max_iterations > kMaxRrtIterations) {
    return absl::InvalidArgumentError(absl::StrCat("RRT Kmax must be in 1..", kMaxRrtIterations,
                                                   " (the tree's memory bound), got ",
                                                   o.max_iterations));
  }
  if (!(o.motion_resolution > 0) || !std::isfinite(o.motion_resolution)) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion resolution must be > 0, got ", o.motion_resolution));
  }
  return absl::OkStatus();
}

}  // namespace

bool MotionKeepsConstraint(const model::RobotModel& robot, const Eigen::VectorXd& q0,
                           const Eigen::VectorXd& q1, const HorizontalConstraint& constraint,
                           double resolution) {
  const int steps = collision::MotionSteps(q0, q1, resolution);
  const Eigen::Vector3d axis_E = constraint.tool_axis_E.normalized();
  // The tool axis turns no faster than the joints do: moving revolute joint j by dq_j turns E by
  // |dq_j| about a unit axis (prismatic joints do not turn it), so between two configurations the
  // axis's angle to +z changes by at most the L1 norm of their revolute joint differences. One
  // sample step of this motion changes it by at most `turn_per_step`, and a sample whose tilt is
  // `margin` below the tolerance proves the next floor(margin / turn_per_step) samples without
  // looking at them. The answer is the one looking at every sample gives.
  double turn_per_step = 0;
  for (int j = 0; j < q0.size(); ++j) {
    if (robot.chain()[j].type != model::JointType::kPrismatic) {
      turn_per_step += std::abs(q1[j] - q0[j]);
    }
  }
  turn_per_step /= steps;
  Eigen::VectorXd q(q0.size());
  Eigen::Vector3d p, axis;
  const double cos_tolerance = std::cos(constraint.tolerance_rad);
  // Samples proven by the one at i (i itself included); 0 when i breaks the constraint.
  auto proven_from = [&](int i) -> int {
    if (i == 0) {
      q = q0;
    } else {
      collision::MotionConfiguration(q0, q1, i, steps, &q);
    }
    // The axis's z alone; within 1e-12 of the threshold, where its rounding could differ from
    // the full forward kinematics' (which IsSatisfiedByAxis is defined on), that decides.
    double z = CalcToolAxisWorldZ(robot, q, axis_E);
    if (std::abs(z - cos_tolerance) <= 1e-12) {
      CalcTipPositionAndAxis(robot, q, axis_E, &p, &axis);
      if (!constraint.IsSatisfiedByAxis(axis)) return 0;
      z = axis.z();
    } else if (z < cos_tolerance) {
      return 0;
    }
    // 1e-6 rad kept back: acos amplifies the rounding of z near 1 (a tilt of 0 is known only to
    // within about 5e-8 rad).
    const double margin = constraint.tolerance_rad - std::acos(std::clamp(z, -1.0, 1.0)) - 1e-6;
    if (margin <= 0) return 1;
    if (!(turn_per_step > 0)) return steps + 1;
    return 1 + static_cast<int>(std::min(margin / turn_per_step, static_cast<double>(steps)));
  };
  // The end first (a motion that tilts away is refused after one look), then forwards from q0.
  const int end_proves = proven_from(steps);
  if (end_proves == 0) return false;
  const int last_unproven = steps - end_proves;  // samples after it are proven by the end
  int next = std::max(1, proven_from(0));        // q0 is not a sample, but proves as one
  while (next <= last_unproven) {
    const int proves = proven_from(next);
    if (proves == 0) return false;
    next += proves;
  }
  return true;
}

absl::StatusOr<bool> IsMotionFeasible(const model::RobotModel& robot,
                                      collision::CollisionChecker& checker,
                                      const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                      const std::optional<HorizontalConstraint>& constraint,
                                      double resolution) {
  if (constraint.has_value() && !MotionKeepsConstraint(robot, q0, q1, *constraint, resolution)) {
    return false;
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
  std::vector<int64_t> node_k;  // lattice coordinates, n per node
  std::vector<int> parents;
  TreePoints points;
  KdTree kdtree(3, points, nanoflann::KDTreeSingleIndexAdaptorParams(16));
  double best_goal_distance = std::numeric_limits<double>::infinity();

  // Adds a node; returns true when the goal was reached from it.
  auto add_node = [&](const Eigen::VectorXd& q, const int64_t* k, const Eigen::Vector3d& p_WE,
                      int parent) -> absl::StatusOr<bool> {
    nodes.push_back(q);
    node_k.insert(node_k.end(), k, k + n);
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

  // The start is lattice point 0 (q_start + 0 * e is q_start bit for bit).
  const std::vector<int64_t> k_start(n, 0);
  Eigen::Vector3d p_start, start_axis;
  CalcTipPositionAndAxis(robot, q_start, axis_E, &p_start, &start_axis);
  absl::StatusOr<bool> reached = add_node(q_start, k_start.data(), p_start, -1);
  if (!reached.ok()) return reached.status();
  result.tree_size = 1;
  if (*reached) {
    result.path = extract_path();
    return finish(true);
  }

  Rng rng(options.seed);
  Expander expander(robot, options.expansion, q_start, options.step, axis_E,
                    /*track_axes=*/constraint.has_value());
  const LatticeKeys keys(robot, q_start, options.step, options.max_iterations);
  const bool memo = options.memoize_verdicts && keys.packs();
  // The checker's verdicts so far. Only verdicts the checker gave go in: FirstFreeConfiguration
  // examines its columns in order up to the first free one, so those before it are in collision
  // and the ones after it are unknown.
  absl::flat_hash_set<absl::uint128> known_free, known_colliding;
  absl::flat_hash_map<std::pair<absl::uint128, int>, bool> known_edges;  // (q_near, candidate)
  const int chunk = std::max(1, checker.preferred_batch_size());
  Eigen::VectorXd q_rand(n);
  Eigen::Vector3d p_rand, rand_axis;
  std::vector<CandidateKey> heap;
  heap.reserve(expander.num_candidates());
  std::vector<int> chunk_ids;
  // For each candidate of the pending chunk answered "in collision" by the memo: how many chunk
  // candidates precede it. It counts as a memo hit only if the search gets past them.
  std::vector<int> skipped_after;
  std::vector<absl::uint128> chunk_keys;
  Eigen::MatrixXd batch(n, std::min(chunk, expander.num_candidates()));
  std::vector<int64_t> k_cand(n), k_column(n);
  Eigen::VectorXd q_cand(n);
  // Without a constraint an edge needs only the collision check, so a chunk's node and edge
  // checks go to the checker as one FirstFreeConfigurationWithMotion call. With the constraint,
  // the edge's constraint comes before its collision check (as for nodes), which that call cannot
  // do: two calls per found candidate then.
  const bool one_call_steps = options.check_edges && !constraint.has_value();
  std::vector<int> blocked;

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
    const int64_t* k_near = &node_k[near_index * static_cast<size_t>(n)];
    const absl::uint128 near_key = memo ? keys.Key(k_near) : 0;

    // Candidates within limits and the constraint, as a min-heap on (distance to q_rand, number
    // of joints moved, index). Distances are compared on a 1e-12 m^2 grid: joints that do not move
    // the end effector (a wrist roll with the TCP on its axis) give candidates whose distances
    // differ only by rounding, and Alg. 1 does not say which of them to take. Taking the one that
    // moves the fewest joints keeps such joints still instead of letting rounding drive them to a
    // limit; the index then makes the order, and so the plan, reproducible.
    expander.Expand(k_near);
    heap.clear();
    for (int c = 0; c < expander.num_candidates(); ++c) {
      if (!expander.IsCandidate(c)) continue;
      if (constraint.has_value() && !constraint->IsSatisfiedByAxis(expander.axis_W(c))) continue;
      const double d2 = (expander.p_WE(c) - p_rand).squaredNorm();
      heap.push_back(CandidateKey{RoundNonNegative(d2 * 1e12), expander.JointsMoved(c), c});
    }
    std::make_heap(heap.begin(), heap.end(), std::greater<>());

    int chosen = -1;
    // With check_edges, whether the edge q_near -> candidate c (at q) is feasible.
    auto edge_feasible = [&](int c, const Eigen::VectorXd& q) -> absl::StatusOr<bool> {
      if (!options.check_edges) return true;
      if (memo) {
        if (auto it = known_edges.find({near_key, c}); it != known_edges.end()) {
          ++result.edge_memo_hits;
          return it->second;
        }
      }
      absl::StatusOr<bool> edge =
          IsMotionFeasible(robot, checker, q_near, q, constraint, options.motion_resolution);
      if (edge.ok() && memo) known_edges.emplace(std::make_pair(near_key, c), *edge);
      return edge;
    };
    // Hands the pending chunk (candidates the memo knows nothing about, nearest first) to the
    // checker: the first free candidate whose edge is feasible is chosen.
    auto check_chunk = [&]() -> absl::Status {
      int stop = static_cast<int>(chunk_ids.size());  // index of the chosen candidate, or the end
      if (!chunk_ids.empty()) {
        if (batch.cols() != static_cast<Eigen::Index>(chunk_ids.size())) {
          batch.resize(n, static_cast<Eigen::Index>(chunk_ids.size()));
        }
        chunk_keys.clear();
        for (size_t i = 0; i < chunk_ids.size(); ++i) {
          expander.CandidateLattice(k_near, chunk_ids[i], k_column.data());
          expander.Configuration(k_column.data(), batch.col(static_cast<Eigen::Index>(i)).data());
          if (memo) chunk_keys.push_back(keys.Key(k_column.data()));
        }
        if (one_call_steps) {
          // Node and edge checks of the whole chunk in one checker call (one round trip on a
          // remote checker). It reports every verdict it found, so the memo learns as much as
          // from the two-call path below, and the node chosen is the same.
          absl::StatusOr<int> first = checker.FirstFreeConfigurationWithMotion(
              q_near, batch, options.motion_resolution, &blocked);
          if (!first.ok()) return first.status();
          const Eigen::Index found = *first < 0 ? batch.cols() : *first;
          if (memo) {
            size_t b = 0;
            for (Eigen::Index i = 0; i < found; ++i) {
              if (b < blocked.size() && blocked[b] == i) {
                ++b;
                known_free.insert(chunk_keys[i]);
                known_edges.emplace(std::make_pair(near_key, chunk_ids[i]), false);
              } else {
                known_colliding.insert(chunk_keys[i]);
              }
            }
            if (found < batch.cols()) {
              known_free.insert(chunk_keys[found]);
              known_edges.emplace(std::make_pair(near_key, chunk_ids[found]), true);
            }
          }
          if (found < batch.cols()) {
            chosen = chunk_ids[found];
            stop = static_cast<int>(found);
          }
        }
        Eigen::Index offset = 0;
        while (!one_call_steps && chosen < 0 && offset < batch.cols()) {
          absl::StatusOr<int> first =
              offset == 0 ? checker.FirstFreeConfiguration(batch)
                          : checker.FirstFreeConfiguration(batch.rightCols(batch.cols() - offset));
          if (!first.ok()) return first.status();
          const Eigen::Index found = *first < 0 ? batch.cols() : offset + *first;
          if (memo) {
            for (Eigen::Index i = offset; i < found; ++i) known_colliding.insert(chunk_keys[i]);
            if (found < batch.cols()) known_free.insert(chunk_keys[found]);
          }
          if (found == batch.cols()) break;
          q_cand = batch.col(found);
          absl::StatusOr<bool> edge = edge_feasible(chunk_ids[found], q_cand);
          if (!edge.ok()) return edge.status();
          if (!*edge) {
            offset = found + 1;
            continue;
          }
          chosen = chunk_ids[found];
          stop = static_cast<int>(found);
        }
      }
      for (int preceding : skipped_after) result.cd_memo_hits += preceding <= stop ? 1 : 0;
      chunk_ids.clear();
      skipped_after.clear();
      return absl::OkStatus();
    };

    // Candidates nearest first, as Alg. 1 orders them. The memo answers some of them; the others
    // go to the checker in chunks, in the same order, so the first feasible candidate is the same
    // one as without the memo.
    int examined = 0;
    const int budget =
        options.max_candidates > 0 ? options.max_candidates : std::numeric_limits<int>::max();
    while (chosen < 0 && !heap.empty() && examined < budget) {
      std::pop_heap(heap.begin(), heap.end(), std::greater<>());
      const int c = heap.back().index;
      heap.pop_back();
      ++examined;
      if (memo) {
        expander.CandidateLattice(k_near, c, k_cand.data());
        const absl::uint128 key = keys.Key(k_cand.data());
        if (known_colliding.contains(key)) {
          skipped_after.push_back(static_cast<int>(chunk_ids.size()));
          continue;
        }
        if (known_free.contains(key)) {
          // The unknown candidates before it come first.
          if (absl::Status s = check_chunk(); !s.ok()) return s;
          if (chosen >= 0) break;
          ++result.cd_memo_hits;
          expander.Configuration(k_cand.data(), q_cand.data());
          absl::StatusOr<bool> edge = edge_feasible(c, q_cand);
          if (!edge.ok()) return edge.status();
          if (*edge) chosen = c;
          continue;
        }
      }
      chunk_ids.push_back(c);
      if (static_cast<int>(chunk_ids.size()) == chunk) {
        if (absl::Status s = check_chunk(); !s.ok()) return s;
      }
    }
    if (chosen < 0) {
      if (absl::Status s = check_chunk(); !s.ok()) return s;
    }
    if (chosen < 0) continue;  // R is empty: every candidate infeasible

    std::vector<int64_t> k_new(n);
    expander.CandidateLattice(k_near, chosen, k_new.data());
    Eigen::VectorXd q_new(n);
    expander.Configuration(k_new.data(), q_new.data());
    absl::StatusOr<bool> at_goal =
        add_node(q_new, k_new.data(), expander.p_WE(chosen), static_cast<int>(near_index));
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
