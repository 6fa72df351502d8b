#include "internal/interpolation/trajectory.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace vrc::interpolation {
namespace {

std::string JointLabel(absl::Span<const std::string> joint_names, size_t i) {
  if (i < joint_names.size() && !joint_names[i].empty()) {
    return absl::StrCat("joint '", joint_names[i], "'");
  }
  return absl::StrCat("joint #", i);
}

bool WithinLimit(double value, double limit, double tolerance) {
  return std::abs(value) <= limit + tolerance * std::max(1.0, std::abs(limit));
}

}  // namespace

double Trajectory::duration_s() const {
  if (points.empty()) return 0;
  return points.back().time_from_start_s;
}

absl::Status ValidateTimingOptions(const TimingOptions& options) {
  if (!(options.cycle_s >= kMinCycleS && options.cycle_s <= kMaxCycleS)) {
    return absl::InvalidArgumentError(absl::StrCat("TimingOptions.cycle_s = ", options.cycle_s,
                                                   " s must be in [", kMinCycleS, ", ", kMaxCycleS,
                                                   "] s"));
  }
  if (!(options.velocity_scaling > 0 && options.velocity_scaling <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "TimingOptions.velocity_scaling = ", options.velocity_scaling, " must be in (0, 1]"));
  }
  if (!(options.acceleration_scaling > 0 && options.acceleration_scaling <= 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("TimingOptions.acceleration_scaling = ", options.acceleration_scaling,
                     " must be in (0, 1]"));
  }
  return absl::OkStatus();
}

absl::Status ValidateJointLimits(absl::Span<const model::JointLimits> limits,
                                 absl::Span<const std::string> joint_names) {
  if (!joint_names.empty() && joint_names.size() != limits.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(joint_names.size(), " joint names for ", limits.size(), " joint limits"));
  }
  for (size_t i = 0; i < limits.size(); ++i) {
    const model::JointLimits& l = limits[i];
    if (std::isnan(l.lower) || std::isnan(l.upper) || l.lower > l.upper) {
      return absl::InvalidArgumentError(absl::StrCat(JointLabel(joint_names, i),
                                                     ": position limits [", l.lower, ", ", l.upper,
                                                     "] are not an interval"));
    }
    if (!std::isfinite(l.max_velocity) || l.max_velocity <= 0) {
      return absl::InvalidArgumentError(absl::StrCat(JointLabel(joint_names, i),
                                                     ": max_velocity = ", l.max_velocity,
                                                     " must be finite and > 0"));
    }
    if (!std::isfinite(l.max_acceleration) || l.max_acceleration <= 0) {
      return absl::InvalidArgumentError(absl::StrCat(JointLabel(joint_names, i),
                                                     ": max_acceleration = ", l.max_acceleration,
                                                     " must be finite and > 0"));
    }
  }
  return absl::OkStatus();
}

std::vector<model::JointLimits> ScaleLimits(absl::Span<const model::JointLimits> limits,
                                            const TimingOptions& options) {
  std::vector<model::JointLimits> scaled(limits.begin(), limits.end());
  for (model::JointLimits& l : scaled) {
    l.max_velocity *= options.velocity_scaling;
    l.max_acceleration *= options.acceleration_scaling;
  }
  return scaled;
}

absl::Status ValidateJointVector(const Eigen::VectorXd& q,
                                 absl::Span<const model::JointLimits> limits,
                                 absl::Span<const std::string> joint_names,
                                 absl::string_view what) {
  if (static_cast<size_t>(q.size()) != limits.size()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " has ", q.size(), " entries, expected ", limits.size()));
  }
  for (size_t i = 0; i < limits.size(); ++i) {
    const double v = q[static_cast<Eigen::Index>(i)];
    if (!std::isfinite(v)) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": ", JointLabel(joint_names, i), " = ", v, " is not finite"));
    }
    if (v < limits[i].lower || v > limits[i].upper) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": ", JointLabel(joint_names, i), " = ",
                                                     v, " outside [", limits[i].lower, ", ",
                                                     limits[i].upper, "]"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckTrajectoryLimits(const Trajectory& trajectory,
                                   absl::Span<const model::JointLimits> limits, double tolerance) {
  if (!(tolerance >= 0) || !std::isfinite(tolerance)) {
    return absl::InvalidArgumentError(
        absl::StrCat("tolerance = ", tolerance, " must be finite and >= 0"));
  }
  const std::vector<std::string>& names = trajectory.joint_names;
  if (!names.empty() && names.size() != limits.size()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "trajectory names ", names.size(), " joints, limits are given for ", limits.size()));
  }
  const std::vector<TrajectoryPoint>& points = trajectory.points;
  if (points.empty()) return absl::InvalidArgumentError("trajectory has no points");
  const auto n = static_cast<Eigen::Index>(limits.size());

  for (size_t k = 0; k < points.size(); ++k) {
    const TrajectoryPoint& p = points[k];
    const double t = p.time_from_start_s;
    if (!std::isfinite(t)) {
      return absl::InvalidArgumentError(absl::StrCat("point ", k, ": time ", t, " not finite"));
    }
    if (k > 0 && !(t > points[k - 1].time_from_start_s)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("point %d: time %.9g s not after the previous point's %.9g s", k, t,
                          points[k - 1].time_from_start_s));
    }
    if (p.positions.size() != n || p.velocities.size() != n || p.accelerations.size() != n) {
      return absl::InvalidArgumentError(absl::StrCat(
          "point ", k, ": vectors have ", p.positions.size(), "/", p.velocities.size(), "/",
          p.accelerations.size(), " entries (positions/velocities/accelerations), expected ", n));
    }
    for (Eigen::Index i = 0; i < n; ++i) {
      const model::JointLimits& l = limits[static_cast<size_t>(i)];
      const std::string joint = JointLabel(names, static_cast<size_t>(i));
      const double q = p.positions[i];
      const double v = p.velocities[i];
      const double a = p.accelerations[i];
      if (!std::isfinite(q) || !std::isfinite(v) || !std::isfinite(a)) {
        return absl::InvalidArgumentError(absl::StrCat(
            "point ", k, ": ", joint, " has a non-finite value (q=", q, ", v=", v, ", a=", a, ")"));
      }
      const double slack_lo = tolerance * std::max(1.0, std::abs(l.lower));
      const double slack_hi = tolerance * std::max(1.0, std::abs(l.upper));
      if (q < l.lower - slack_lo || q > l.upper + slack_hi) {
        return absl::InvalidArgumentError(
            absl::StrFormat("point %d (t=%.4f s): %s position %.9g outside [%.9g, %.9g]", k, t,
                            joint, q, l.lower, l.upper));
      }
      if (!WithinLimit(v, l.max_velocity, tolerance)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("point %d (t=%.4f s): %s velocity %.9g exceeds limit %.9g", k, t, joint,
                            v, l.max_velocity));
      }
      if (!WithinLimit(a, l.max_acceleration, tolerance)) {
        return absl::InvalidArgumentError(
            absl::StrFormat("point %d (t=%.4f s): %s acceleration %.9g exceeds limit %.9g", k, t,
                            joint, a, l.max_acceleration));
      }
    }
  }

  // Finite differences: the velocity over each interval and the second divided difference over
  // each pair of adjacent intervals. For a C1 motion with piecewise continuous acceleration both
  // are weighted averages of the true derivative, so a trajectory within its limits passes.
  for (size_t k = 1; k < points.size(); ++k) {
    const double dt = points[k].time_from_start_s - points[k - 1].time_from_start_s;
    for (Eigen::Index i = 0; i < n; ++i) {
      const model::JointLimits& l = limits[static_cast<size_t>(i)];
      const double v = (points[k].positions[i] - points[k - 1].positions[i]) / dt;
      if (!WithinLimit(v, l.max_velocity, tolerance)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "points %d-%d (t=%.4f s): %s finite-difference velocity %.9g exceeds limit %.9g", k - 1,
            k, points[k].time_from_start_s, JointLabel(names, static_cast<size_t>(i)), v,
            l.max_velocity));
      }
    }
  }
  // Accelerations after every segment's velocity: a jump at point k is then reported as the
  // velocity of points k-1..k, not as the acceleration at point k-1 it also causes.
  for (size_t k = 1; k + 1 < points.size(); ++k) {
    const double dt = points[k].time_from_start_s - points[k - 1].time_from_start_s;
    const double dt_next = points[k + 1].time_from_start_s - points[k].time_from_start_s;
    for (Eigen::Index i = 0; i < n; ++i) {
      const double v = (points[k].positions[i] - points[k - 1].positions[i]) / dt;
      const double v_next = (points[k + 1].positions[i] - points[k].positions[i]) / dt_next;
      const double a = 2 * (v_next - v) / (dt + dt_next);
      const model::JointLimits& l = limits[static_cast<size_t>(i)];
      if (!WithinLimit(a, l.max_acceleration, tolerance)) {
        return absl::InvalidArgumentError(absl::StrFormat(
            "point %d (t=%.4f s): %s finite-difference acceleration %.9g exceeds limit %.9g", k,
            points[k].time_from_start_s, JointLabel(names, static_cast<size_t>(i)), a,
            l.max_acceleration));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<TrajectoryPoint> SampleTrajectory(const Trajectory& trajectory, double t) {
  const std::vector<TrajectoryPoint>& points = trajectory.points;
  if (points.empty()) return absl::InvalidArgumentError("trajectory has no points");
  if (std::isnan(t)) return absl::InvalidArgumentError("sample time is NaN");
  const Eigen::Index n = points.front().positions.size();
  for (size_t k = 0; k < points.size(); ++k) {
    const TrajectoryPoint& p = points[k];
    if (p.positions.size() != n || p.velocities.size() != n || p.accelerations.size() != n) {
      return absl::InvalidArgumentError(
          absl::StrCat("point ", k, ": vectors of different sizes, expected ", n));
    }
  }
  TrajectoryPoint out;
  out.time_from_start_s = t;
  auto hold = [&](const TrajectoryPoint& p) {
    out.positions = p.positions;
    out.velocities = Eigen::VectorXd::Zero(n);
    out.accelerations = Eigen::VectorXd::Zero(n);
    return out;
  };
  if (t <= points.front().time_from_start_s) {
    if (t == points.front().time_from_start_s) {
      TrajectoryPoint first = points.front();
      return first;
    }
    return hold(points.front());
  }
  if (t >= points.back().time_from_start_s) {
    if (t == points.back().time_from_start_s) {
      TrajectoryPoint last = points.back();
      return last;
    }
    return hold(points.back());
  }
  // First point strictly after t; its predecessor is at or before t.
  const auto it = std::upper_bound(
      points.begin(), points.end(), t,
      [](double time, const TrajectoryPoint& p) { return time < p.time_from_start_s; });
  const TrajectoryPoint& p1 = *it;
  const TrajectoryPoint& p0 = *(it - 1);
  const double h = p1.time_from_start_s - p0.time_from_start_s;
  if (!(h > 0)) return absl::InvalidArgumentError("trajectory times are not increasing");
  const double u = (t - p0.time_from_start_s) / h;

  // p(u) = sum c_j u^j with the end conditions expressed per unit of u.
  const Eigen::VectorXd dp = p1.positions - p0.positions;
  const Eigen::VectorXd v0 = h * p0.velocities;
  const Eigen::VectorXd v1 = h * p1.velocities;
  const Eigen::VectorXd a0 = h * h * p0.accelerations;
  const Eigen::VectorXd a1 = h * h * p1.accelerations;
  const Eigen::VectorXd c3 = 10 * dp - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1;
  const Eigen::VectorXd c4 = -15 * dp + 8 * v0 + 7 * v1 + 1.5 * a0 - a1;
  const Eigen::VectorXd c5 = 6 * dp - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1;
  const double u2 = u * u;
  const double u3 = u2 * u;
  const double u4 = u3 * u;
  const double u5 = u4 * u;
  out.positions = p0.positions + v0 * u + 0.5 * a0 * u2 + c3 * u3 + c4 * u4 + c5 * u5;
  out.velocities = (v0 + a0 * u + 3 * c3 * u2 + 4 * c4 * u3 + 5 * c5 * u4) / h;
  out.accelerations = (a0 + 6 * c3 * u + 12 * c4 * u2 + 20 * c5 * u3) / (h * h);
  return out;
}

}  // namespace vrc::interpolation
