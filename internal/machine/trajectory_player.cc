#include "internal/machine/trajectory_player.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/common/check.h"
#include "internal/interpolation/ptp.h"

namespace vrc::machine {
namespace {

// Stored points within this of a sample time are used as they are, so that playing a trajectory
// sampled at the box's cycle sends its points bit for bit despite rounding in the time sums.
constexpr double kSnapS = 1e-9;

// The bisection steps of the scale search: 2^-30 of the scale change, far below what a drive
// resolves.
constexpr int kScaleBisections = 30;

Eigen::VectorXd SampleAt(const interpolation::Trajectory& trajectory, double t) {
  const std::vector<interpolation::TrajectoryPoint>& points = trajectory.points;
  t = std::clamp(t, points.front().time_from_start_s, points.back().time_from_start_s);
  const auto it = std::upper_bound(points.begin(), points.end(), t,
                                   [](double time, const interpolation::TrajectoryPoint& p) {
                                     return time < p.time_from_start_s;
                                   });
  if (it != points.end() && it->time_from_start_s - t <= kSnapS) return it->positions;
  if (it == points.begin()) return it->positions;  // not reached: t >= the first time
  const auto before = it - 1;
  if (t - before->time_from_start_s <= kSnapS || it == points.end()) return before->positions;
  // SampleTrajectory checks every point's sizes, so give it only the two around t (O(1) per
  // sample instead of O(points)).
  interpolation::Trajectory window;
  window.points = {*before, *it};
  absl::StatusOr<interpolation::TrajectoryPoint> p = interpolation::SampleTrajectory(window, t);
  VRC_CHECK(p.ok()) << "sampling a validated trajectory failed: " << p.status().message();
  return std::move(p->positions);
}

}  // namespace

absl::Status ValidateForPlayback(const interpolation::Trajectory& trajectory,
                                 absl::Span<const model::JointLimits> limits, double cycle_s) {
  VRC_CHECK(cycle_s > 0) << "cycle_s = " << cycle_s;
  if (absl::Status s = interpolation::CheckTrajectoryLimits(trajectory, limits); !s.ok()) {
    return s;
  }
  const double t0 = trajectory.points.front().time_from_start_s;
  const double t_end = trajectory.points.back().time_from_start_s;
  const double cycles = std::ceil((t_end - t0) / cycle_s);
  if (cycles > static_cast<double>(interpolation::kMaxTrajectorySamples)) {
    return absl::InvalidArgumentError(
        absl::StrFormat("trajectory lasts %.9g s, more than %d cycles of %.9g s", t_end - t0,
                        interpolation::kMaxTrajectorySamples, cycle_s));
  }
  const StepCheckOptions options{cycle_s, 1e-6};
  const std::vector<std::string>& names = trajectory.joint_names;
  Eigen::VectorXd q = SampleAt(trajectory, t0);
  if (absl::Status s = CheckStep(q, nullptr, limits, names, options); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrFormat("cycle 0 (t=%.4f s): %s", t0, s.message()));
  }
  CommandHistory history = Advance(nullptr, q, cycle_s);
  for (int64_t k = 1; t0 < t_end; ++k) {
    // t0 + k * cycle rather than a running sum, so that the times of a trajectory sampled at
    // this cycle are met exactly.
    const double t = std::min(t0 + static_cast<double>(k) * cycle_s, t_end);
    q = SampleAt(trajectory, t);
    if (absl::Status s = CheckStep(q, &history, limits, names, options); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("cycle %d (t=%.4f s): %s", k, t, s.message()));
    }
    history = Advance(&history, q, cycle_s);
    if (t >= t_end) break;
  }
  // After the last point the box holds it: the arm must be able to stop there in one cycle.
  if (absl::Status s = CheckStep(q, &history, limits, names, options); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("holding the last point (t=%.4f s): %s; a trajectory must end at rest",
                        t_end, s.message()));
  }
  return absl::OkStatus();
}

TrajectoryPlayer::TrajectoryPlayer(interpolation::Trajectory trajectory,
                                   std::vector<model::JointLimits> limits, double cycle_s,
                                   double initial_scale)
    : trajectory_(std::move(trajectory)),
      limits_(std::move(limits)),
      cycle_s_(cycle_s),
      scale_(std::clamp(initial_scale, 0.0, 1.0)) {
  VRC_CHECK(!trajectory_.points.empty()) << "TrajectoryPlayer needs a validated trajectory";
  VRC_CHECK(trajectory_.points.front().positions.size() ==
            static_cast<Eigen::Index>(limits_.size()))
      << "trajectory and limits disagree on the joint count";
  VRC_CHECK(cycle_s_ > 0) << "cycle_s = " << cycle_s_;
  time_s_ = trajectory_.points.front().time_from_start_s;
}

double TrajectoryPlayer::end_time_s() const { return trajectory_.points.back().time_from_start_s; }

Eigen::VectorXd TrajectoryPlayer::PositionAt(double t) const { return SampleAt(trajectory_, t); }

bool TrajectoryPlayer::Feasible(const Eigen::VectorXd& q) const {
  // The acceleration half of CheckStep, without building messages (the search calls it ~30
  // times a cycle). Velocities need no check: a scale <= 1 never exceeds the trajectory's own.
  for (Eigen::Index i = 0; i < q.size(); ++i) {
    const double v = (q[i] - history_.q[i]) / cycle_s_;
    const double a = (v - history_.v[i]) / cycle_s_;
    const double limit = limits_[static_cast<size_t>(i)].max_acceleration;
    if (std::abs(a) > limit + 1e-6 * std::max(1.0, limit)) return false;
  }
  return true;
}

Eigen::VectorXd TrajectoryPlayer::Next(double target_scale) {
  target_scale = std::clamp(target_scale, 0.0, 1.0);
  if (!started_) {
    started_ = true;
    const Eigen::VectorXd q = PositionAt(time_s_);
    history_ = Advance(nullptr, q, cycle_s_);
    at_end_ = time_s_ >= end_time_s();
    return q;
  }
  if (at_end_) {
    history_ = Advance(&history_, history_.q, cycle_s_);
    return history_.q;
  }
  const double t_end = end_time_s();
  auto candidate = [&](double s) { return PositionAt(std::min(time_s_ + s * cycle_s_, t_end)); };
  double scale = scale_;
  if (target_scale != scale_) {
    if (Feasible(candidate(target_scale))) {
      scale = target_scale;
    } else {
      // Keeping the scale is feasible (the trajectory is within its limits and a uniform slow
      // down only lowers accelerations), so search between it and the target.
      double feasible = scale_;
      double infeasible = target_scale;
      for (int i = 0; i < kScaleBisections; ++i) {
        const double mid = 0.5 * (feasible + infeasible);
        if (Feasible(candidate(mid))) {
          feasible = mid;
        } else {
          infeasible = mid;
        }
      }
      scale = feasible;
    }
  }
  scale_ = scale;
  time_s_ = std::min(time_s_ + scale_ * cycle_s_, t_end);
  // A running sum of scaled steps lands a rounding error short of the end: that is the end.
  if (t_end - time_s_ <= kSnapS) time_s_ = t_end;
  const Eigen::VectorXd q = PositionAt(time_s_);
  history_ = Advance(&history_, q, cycle_s_);
  at_end_ = time_s_ >= t_end;
  return q;
}

}  // namespace vrc::machine
