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

// The setpoint at trajectory time t, into `out`: a stored point when t is within kSnapS of its
// time, else the quintic between the two stored points around t. The quintic is
// interpolation::SampleTrajectory's own, written here per joint with the same operations in the
// same order (so bit for bit the same positions: trajectory_player_test compares them), because
// SampleTrajectory allocates its point and temporaries and this runs every cycle.
void SampleInto(const interpolation::Trajectory& trajectory, double t, Eigen::VectorXd* out) {
  const std::vector<interpolation::TrajectoryPoint>& points = trajectory.points;
  t = std::clamp(t, points.front().time_from_start_s, points.back().time_from_start_s);
  const auto it = std::upper_bound(points.begin(), points.end(), t,
                                   [](double time, const interpolation::TrajectoryPoint& p) {
                                     return time < p.time_from_start_s;
                                   });
  if (it != points.end() && it->time_from_start_s - t <= kSnapS) {
    *out = it->positions;
    return;
  }
  if (it == points.begin()) {  // not reached: t >= the first time
    *out = it->positions;
    return;
  }
  const auto before = it - 1;
  if (t - before->time_from_start_s <= kSnapS || it == points.end()) {
    *out = before->positions;
    return;
  }
  const interpolation::TrajectoryPoint& p0 = *before;
  const interpolation::TrajectoryPoint& p1 = *it;
  const double h = p1.time_from_start_s - p0.time_from_start_s;
  const Eigen::Index n = p0.positions.size();
  VRC_CHECK(h > 0 && p1.positions.size() == n && p0.velocities.size() == n &&
            p1.velocities.size() == n && p0.accelerations.size() == n &&
            p1.accelerations.size() == n)
      << "sampling a trajectory that was not validated (times or vector sizes)";
  const double u = (t - p0.time_from_start_s) / h;
  const double u2 = u * u;
  const double u3 = u2 * u;
  const double u4 = u3 * u;
  const double u5 = u4 * u;
  out->resize(n);
  for (Eigen::Index j = 0; j < n; ++j) {
    // p(u) = sum c_j u^j with the end conditions expressed per unit of u.
    const double dp = p1.positions[j] - p0.positions[j];
    const double v0 = h * p0.velocities[j];
    const double v1 = h * p1.velocities[j];
    const double a0 = h * h * p0.accelerations[j];
    const double a1 = h * h * p1.accelerations[j];
    const double c3 = 10 * dp - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1;
    const double c4 = -15 * dp + 8 * v0 + 7 * v1 + 1.5 * a0 - a1;
    const double c5 = 6 * dp - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1;
    (*out)[j] = p0.positions[j] + v0 * u + 0.5 * a0 * u2 + c3 * u3 + c4 * u4 + c5 * u5;
  }
}

Eigen::VectorXd SampleAt(const interpolation::Trajectory& trajectory, double t) {
  Eigen::VectorXd q;
  SampleInto(trajectory, t, &q);
  return q;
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
  // Sized once, so that Next(scale, &q) allocates nothing.
  const Eigen::Index n = trajectory_.points.front().positions.size();
  history_.q = Eigen::VectorXd::Zero(n);
  history_.v = Eigen::VectorXd::Zero(n);
  candidate_ = Eigen::VectorXd::Zero(n);
}

double TrajectoryPlayer::end_time_s() const { return trajectory_.points.back().time_from_start_s; }

Eigen::VectorXd TrajectoryPlayer::PositionAt(double t) const { return SampleAt(trajectory_, t); }

void TrajectoryPlayer::PositionAt(double t, Eigen::VectorXd* out) const {
  SampleInto(trajectory_, t, out);
}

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
  Eigen::VectorXd q;
  Next(target_scale, &q);
  return q;
}

void TrajectoryPlayer::Next(double target_scale, Eigen::VectorXd* q) {
  target_scale = std::clamp(target_scale, 0.0, 1.0);
  if (!started_) {
    started_ = true;
    PositionAt(time_s_, q);
    AdvanceInPlace(*q, cycle_s_, /*from_rest=*/true, &history_);
    at_end_ = time_s_ >= end_time_s();
    return;
  }
  if (at_end_) {
    AdvanceInPlace(history_.q, cycle_s_, /*from_rest=*/false, &history_);
    *q = history_.q;
    return;
  }
  const double t_end = end_time_s();
  auto feasible_at = [&](double s) {
    PositionAt(std::min(time_s_ + s * cycle_s_, t_end), &candidate_);
    return Feasible(candidate_);
  };
  double scale = scale_;
  if (target_scale != scale_) {
    if (feasible_at(target_scale)) {
      scale = target_scale;
    } else {
      // Keeping the scale is feasible (the trajectory is within its limits and a uniform slow
      // down only lowers accelerations), so search between it and the target.
      double feasible = scale_;
      double infeasible = target_scale;
      for (int i = 0; i < kScaleBisections; ++i) {
        const double mid = 0.5 * (feasible + infeasible);
        if (feasible_at(mid)) {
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
  PositionAt(time_s_, q);
  AdvanceInPlace(*q, cycle_s_, /*from_rest=*/false, &history_);
  at_end_ = time_s_ >= t_end;
}

}  // namespace vrc::machine
