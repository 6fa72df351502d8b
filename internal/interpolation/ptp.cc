#include "internal/interpolation/ptp.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"
#include "internal/common/status_macros.h"

namespace vrc::interpolation {
namespace {

// Rates above this are treated as this (a motion of a few ulp would otherwise overflow).
constexpr double kMaxRate = 1e300;

// Limits are checked with this tolerance after planning; a failure is a bug, reported as INTERNAL.
constexpr double kSelfCheckTolerance = 1e-9;

absl::Status SelfCheck(const Trajectory& trajectory, absl::Span<const model::JointLimits> limits,
                       absl::string_view what) {
  const absl::Status status = CheckTrajectoryLimits(trajectory, limits, kSelfCheckTolerance);
  if (!status.ok()) {
    return absl::InternalError(
        absl::StrCat(what, ": planned trajectory fails its own limit check: ", status.message()));
  }
  return absl::OkStatus();
}

TrajectoryPoint RestPoint(double t, const Eigen::VectorXd& q) {
  TrajectoryPoint p;
  p.time_from_start_s = t;
  p.positions = q;
  p.velocities = Eigen::VectorXd::Zero(q.size());
  p.accelerations = Eigen::VectorXd::Zero(q.size());
  return p;
}

// The fastest common-phase profile moving every joint by dq within `limits`, already rounded to
// whole cycles. Precondition: dq is not all zero and limits are valid.
absl::StatusOr<std::pair<TrapezoidProfile, int64_t>> PtpProfile(
    absl::Span<const model::JointLimits> limits, const Eigen::VectorXd& dq, double cycle_s) {
  if (!dq.allFinite()) {
    return absl::InvalidArgumentError("motion overflows: the joint distance is not finite");
  }
  double max_rate = kMaxRate;
  double max_acceleration = kMaxRate;
  for (Eigen::Index i = 0; i < dq.size(); ++i) {
    const double d = std::abs(dq[i]);
    if (d == 0) continue;
    max_rate = std::min(max_rate, limits[static_cast<size_t>(i)].max_velocity / d);
    max_acceleration =
        std::min(max_acceleration, limits[static_cast<size_t>(i)].max_acceleration / d);
  }
  if (!(max_rate > 0 && max_acceleration > 0)) {  // limits tiny against the distance
    return absl::InvalidArgumentError("motion too long for the joint limits");
  }
  const TrapezoidProfile fastest = FastestTrapezoid(max_rate, max_acceleration);
  VRC_ASSIGN_OR_RETURN(const int64_t cycles, CyclesCovering(fastest.duration_s, cycle_s));
  const double duration_s = static_cast<double>(cycles) * cycle_s;
  TrapezoidProfile profile = fastest.Stretched(duration_s / fastest.duration_s);
  profile.duration_s = duration_s;
  profile.accel_time_s = std::min(profile.accel_time_s, 0.5 * duration_s);
  return std::make_pair(profile, cycles);
}

// Appends samples k = 1..cycles (k = 0 only when `include_start`) of the PTP from q_start to
// q_goal along `profile`, with times offset by t0_cycles cycles.
void AppendPtpSamples(const TrapezoidProfile& profile, int64_t cycles, int64_t t0_cycles,
                      double cycle_s, const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
                      bool include_start, std::vector<TrajectoryPoint>* points) {
  const Eigen::VectorXd dq = q_goal - q_start;
  const Eigen::VectorXd q_lo = q_start.cwiseMin(q_goal);
  const Eigen::VectorXd q_hi = q_start.cwiseMax(q_goal);
  for (int64_t k = include_start ? 0 : 1; k <= cycles; ++k) {
    const double t = static_cast<double>(k) * cycle_s;
    const double t_global = static_cast<double>(t0_cycles + k) * cycle_s;
    if (k == cycles) {
      points->push_back(RestPoint(t_global, q_goal));
      continue;
    }
    double sigma = 0, sigma_dot = 0, sigma_ddot = 0;
    profile.Evaluate(t, &sigma, &sigma_dot, &sigma_ddot);
    TrajectoryPoint p;
    p.time_from_start_s = t_global;
    p.positions = (q_start + dq * sigma).cwiseMax(q_lo).cwiseMin(q_hi);
    p.velocities = dq * sigma_dot;
    p.accelerations = dq * sigma_ddot;
    points->push_back(std::move(p));
  }
}

absl::Status ValidateCommon(absl::Span<const model::JointLimits> limits,
                            absl::Span<const std::string> joint_names,
                            const TimingOptions& options) {
  VRC_RETURN_IF_ERROR(ValidateTimingOptions(options));
  VRC_RETURN_IF_ERROR(ValidateJointLimits(limits, joint_names));
  if (limits.empty()) return absl::InvalidArgumentError("no joints (limits are empty)");
  return absl::OkStatus();
}

// ---- Linear segments with parabolic blends ----------------------------------------------------

// Segment j runs from waypoint j to j + 1 in nominal time duration_s[j] at constant velocity;
// blend k is centred on waypoint k's nominal time.
struct BlendPlan {
  std::vector<double> segment_s;          // nominal segment durations T_j
  std::vector<Eigen::VectorXd> velocity;  // v_j for j = 0..n-1
  std::vector<double> blend_s;            // tb_k for k = 0..n
  std::vector<double> deviation;          // per-joint max corner deviation at waypoint k
  std::vector<double> fit_ratio;          // (tb_j + tb_{j+1}) / (2 T_j); <= 1 when blends fit
};

void ComputeBlends(absl::Span<const model::JointLimits> limits,
                   const std::vector<Eigen::VectorXd>& w, BlendPlan* plan) {
  const size_t n = w.size() - 1;
  const Eigen::Index dof = w[0].size();
  plan->velocity.resize(n);
  for (size_t j = 0; j < n; ++j) plan->velocity[j] = (w[j + 1] - w[j]) / plan->segment_s[j];
  plan->blend_s.assign(n + 1, 0.0);
  plan->deviation.assign(n + 1, 0.0);
  for (size_t k = 0; k <= n; ++k) {
    const Eigen::VectorXd v_in = k == 0 ? Eigen::VectorXd::Zero(dof) : plan->velocity[k - 1];
    const Eigen::VectorXd v_out = k == n ? Eigen::VectorXd::Zero(dof) : plan->velocity[k];
    const Eigen::VectorXd dv = v_out - v_in;
    double tb = 0;
    for (Eigen::Index i = 0; i < dof; ++i) {
      tb = std::max(tb, std::abs(dv[i]) / limits[static_cast<size_t>(i)].max_acceleration);
    }
    plan->blend_s[k] = tb;
    // The start and end blends stay on the first and last segments: no corner is cut there.
    plan->deviation[k] = (k == 0 || k == n) ? 0.0 : dv.cwiseAbs().maxCoeff() * tb / 8;
  }
  plan->fit_ratio.resize(n);
  for (size_t j = 0; j < n; ++j) {
    plan->fit_ratio[j] = (plan->blend_s[j] + plan->blend_s[j + 1]) / (2 * plan->segment_s[j]);
  }
}

// Slows segments down until every blend fits and every deviation is within `max_deviation`.
absl::Status FitBlends(absl::Span<const model::JointLimits> limits,
                       const std::vector<Eigen::VectorXd>& w, double max_deviation,
                       BlendPlan* plan) {
  constexpr int kLocalIterations = 50;
  constexpr double kMargin = 1 + 1e-9;
  const size_t n = w.size() - 1;
  // Factor by which segment durations must grow for the constraints of `plan` (1: none).
  auto needs = [&](std::vector<double>* need) {
    need->assign(n, 1.0);
    bool any = false;
    for (size_t k = 1; k < n; ++k) {
      if (plan->deviation[k] > max_deviation) {
        const double f = std::sqrt(plan->deviation[k] / max_deviation) * kMargin;
        (*need)[k - 1] = std::max((*need)[k - 1], f);
        (*need)[k] = std::max((*need)[k], f);
        any = true;
      }
    }
    for (size_t j = 0; j < n; ++j) {
      if (plan->fit_ratio[j] > 1) {
        const double f = std::sqrt(plan->fit_ratio[j]) * kMargin;
        for (size_t m = (j == 0 ? 0 : j - 1); m <= std::min(n - 1, j + 1); ++m) {
          (*need)[m] = std::max((*need)[m], f);
        }
        any = true;
      }
    }
    return any;
  };
  std::vector<double> need;
  for (int iteration = 0; iteration < kLocalIterations; ++iteration) {
    ComputeBlends(limits, w, plan);
    if (!needs(&need)) return absl::OkStatus();
    for (size_t j = 0; j < n; ++j) plan->segment_s[j] *= need[j];
  }
  // Uniform slow-down by F divides every blend time by F and multiplies every segment time by F:
  // deviations and fit ratios fall by F^2, so one step suffices.
  ComputeBlends(limits, w, plan);
  double worst = 1;
  for (size_t k = 1; k < n; ++k) worst = std::max(worst, plan->deviation[k] / max_deviation);
  for (size_t j = 0; j < n; ++j) worst = std::max(worst, plan->fit_ratio[j]);
  const double factor = std::sqrt(worst) * kMargin;
  for (double& t : plan->segment_s) t *= factor;
  ComputeBlends(limits, w, plan);
  if (needs(&need)) return absl::InternalError("path timing: blends do not converge");
  return absl::OkStatus();
}

struct Piece {
  double t0;  // nominal (unstretched) time at which the piece starts
  Eigen::VectorXd q0, v0, a;
};

absl::StatusOr<Trajectory> BlendedPath(absl::Span<const model::JointLimits> limits,
                                       std::vector<std::string> joint_names,
                                       const std::vector<Eigen::VectorXd>& w,
                                       const TimingOptions& options, double max_deviation,
                                       int64_t rest_mode_cycles) {
  const size_t n = w.size() - 1;
  BlendPlan plan;
  plan.segment_s.resize(n);
  for (size_t j = 0; j < n; ++j) {
    double t = 0;
    for (Eigen::Index i = 0; i < w[j].size(); ++i) {
      t = std::max(t,
                   std::abs(w[j + 1][i] - w[j][i]) / limits[static_cast<size_t>(i)].max_velocity);
    }
    plan.segment_s[j] = t;
  }
  VRC_RETURN_IF_ERROR(FitBlends(limits, w, max_deviation, &plan));

  std::vector<Piece> pieces;
  double tau = plan.blend_s[0] / 2;  // nominal time of waypoint k
  for (size_t k = 0; k <= n; ++k) {
    const double tb = plan.blend_s[k];
    const Eigen::VectorXd v_in = k == 0 ? Eigen::VectorXd::Zero(w[0].size()) : plan.velocity[k - 1];
    const Eigen::VectorXd v_out = k == n ? Eigen::VectorXd::Zero(w[0].size()) : plan.velocity[k];
    if (tb > 0) pieces.push_back({tau - tb / 2, w[k] - v_in * (tb / 2), v_in, (v_out - v_in) / tb});
    if (k == n) break;
    const double linear_s = plan.segment_s[k] - tb / 2 - plan.blend_s[k + 1] / 2;
    if (linear_s > 0) {
      pieces.push_back(
          {tau + tb / 2, w[k] + v_out * (tb / 2), v_out, Eigen::VectorXd::Zero(w[0].size())});
    }
    tau += plan.segment_s[k];
  }
  const double nominal_s = tau + plan.blend_s[n] / 2;
  VRC_ASSIGN_OR_RETURN(const int64_t cycles, CyclesCovering(nominal_s, options.cycle_s));
  if (cycles > rest_mode_cycles) return absl::UnavailableError("rest mode is faster");
  const double duration_s = static_cast<double>(cycles) * options.cycle_s;
  const double stretch = duration_s / nominal_s;  // >= 1

  Trajectory trajectory;
  trajectory.joint_names = std::move(joint_names);
  trajectory.points.reserve(static_cast<size_t>(cycles) + 1);
  size_t piece = 0;
  for (int64_t k = 0; k <= cycles; ++k) {
    const double t = static_cast<double>(k) * options.cycle_s;
    if (k == cycles) {
      trajectory.points.push_back(RestPoint(t, w[n]));
      break;
    }
    const double tau_k = t / stretch;
    while (piece + 1 < pieces.size() && pieces[piece + 1].t0 <= tau_k) ++piece;
    const Piece& p = pieces[piece];
    const double dtau = std::max(0.0, tau_k - p.t0);
    TrajectoryPoint point;
    point.time_from_start_s = t;
    point.positions = p.q0 + p.v0 * dtau + p.a * (0.5 * dtau * dtau);
    for (Eigen::Index i = 0; i < point.positions.size(); ++i) {
      const model::JointLimits& l = limits[static_cast<size_t>(i)];
      point.positions[i] = std::clamp(point.positions[i], l.lower, l.upper);
    }
    point.velocities = (p.v0 + p.a * dtau) / stretch;
    point.accelerations = p.a / (stretch * stretch);
    trajectory.points.push_back(std::move(point));
  }
  return trajectory;
}

}  // namespace

double TrapezoidProfile::peak_rate() const { return 1 / (duration_s - accel_time_s); }

double TrapezoidProfile::peak_acceleration() const {
  return 1 / (accel_time_s * (duration_s - accel_time_s));
}

void TrapezoidProfile::Evaluate(double t, double* sigma, double* sigma_dot,
                                double* sigma_ddot) const {
  if (t <= 0 && duration_s > 0) {
    *sigma = 0;
    *sigma_dot = 0;
    *sigma_ddot = t == 0 ? peak_acceleration() : 0;
    return;
  }
  if (t >= duration_s) {
    *sigma = 1;
    *sigma_dot = 0;
    *sigma_ddot = 0;
    return;
  }
  const double a = peak_acceleration();
  const double v = peak_rate();
  if (t < accel_time_s) {
    *sigma = 0.5 * a * t * t;
    *sigma_dot = a * t;
    *sigma_ddot = a;
  } else if (t < duration_s - accel_time_s) {
    *sigma = 0.5 * v * accel_time_s + v * (t - accel_time_s);
    *sigma_dot = v;
    *sigma_ddot = 0;
  } else {
    const double r = duration_s - t;
    *sigma = 1 - 0.5 * a * r * r;
    *sigma_dot = a * r;
    *sigma_ddot = -a;
  }
}

TrapezoidProfile TrapezoidProfile::Stretched(double factor) const {
  return TrapezoidProfile{accel_time_s * factor, duration_s * factor};
}

TrapezoidProfile FastestTrapezoid(double max_rate, double max_acceleration) {
  VRC_CHECK(std::isfinite(max_rate) && max_rate > 0) << max_rate;
  VRC_CHECK(std::isfinite(max_acceleration) && max_acceleration > 0) << max_acceleration;
  // With c = T - Ta (the time the cruise ends), sigma(T) = 1 needs rate 1/c and acceleration
  // 1/(Ta c): minimise T = Ta + c subject to c >= 1/max_rate, Ta c >= 1/max_acceleration, Ta <= c.
  const double c_min = 1 / max_rate;
  const double k_min = 1 / max_acceleration;
  if (c_min * c_min <= k_min) {  // never reaches max_rate: triangular
    const double ta = std::sqrt(k_min);
    return TrapezoidProfile{ta, 2 * ta};
  }
  return TrapezoidProfile{k_min / c_min, c_min + k_min / c_min};
}

absl::StatusOr<int64_t> CyclesCovering(double duration_s, double cycle_s) {
  const double cycles = duration_s / cycle_s;
  if (!std::isfinite(cycles) || cycles < 0 ||
      cycles > static_cast<double>(kMaxTrajectorySamples - 1)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "motion of ", duration_s, " s needs ", cycles, " cycles of ", cycle_s,
        " s, more than the maximum ", kMaxTrajectorySamples - 1, " (raise cycle_s or the limits)"));
  }
  return std::max<int64_t>(1, static_cast<int64_t>(std::ceil(cycles - 1e-9)));
}

absl::StatusOr<Trajectory> PlanPtp(absl::Span<const model::JointLimits> limits,
                                   std::vector<std::string> joint_names,
                                   const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
                                   const TimingOptions& options) {
  VRC_RETURN_IF_ERROR(ValidateCommon(limits, joint_names, options));
  VRC_RETURN_IF_ERROR(ValidateJointVector(q_start, limits, joint_names, "PTP start"));
  VRC_RETURN_IF_ERROR(ValidateJointVector(q_goal, limits, joint_names, "PTP goal"));
  const std::vector<model::JointLimits> scaled = ScaleLimits(limits, options);

  Trajectory trajectory;
  trajectory.joint_names = std::move(joint_names);
  const Eigen::VectorXd dq = q_goal - q_start;
  if ((dq.array() == 0).all()) {
    trajectory.points.push_back(RestPoint(0, q_start));
    return trajectory;
  }
  VRC_ASSIGN_OR_RETURN(const auto profile_and_cycles, PtpProfile(scaled, dq, options.cycle_s));
  const auto& [profile, cycles] = profile_and_cycles;
  trajectory.points.reserve(static_cast<size_t>(cycles) + 1);
  AppendPtpSamples(profile, cycles, 0, options.cycle_s, q_start, q_goal, true, &trajectory.points);
  VRC_RETURN_IF_ERROR(SelfCheck(trajectory, scaled, "PTP"));
  return trajectory;
}

absl::StatusOr<Trajectory> TimeParameterizePath(absl::Span<const model::JointLimits> limits,
                                                std::vector<std::string> joint_names,
                                                const std::vector<Eigen::VectorXd>& waypoints,
                                                const TimingOptions& options,
                                                const PathTimingOptions& path_options) {
  VRC_RETURN_IF_ERROR(ValidateCommon(limits, joint_names, options));
  if (!std::isfinite(path_options.max_blend_deviation) || path_options.max_blend_deviation < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("PathTimingOptions.max_blend_deviation = ", path_options.max_blend_deviation,
                     " must be finite and >= 0"));
  }
  if (waypoints.empty()) return absl::InvalidArgumentError("path has no waypoints");
  std::vector<Eigen::VectorXd> w;
  w.reserve(waypoints.size());
  for (size_t j = 0; j < waypoints.size(); ++j) {
    VRC_RETURN_IF_ERROR(
        ValidateJointVector(waypoints[j], limits, joint_names, absl::StrCat("waypoint ", j)));
    if (w.empty() || waypoints[j] != w.back()) w.push_back(waypoints[j]);
  }
  const std::vector<model::JointLimits> scaled = ScaleLimits(limits, options);
  if (w.size() == 1) {
    Trajectory trajectory;
    trajectory.joint_names = std::move(joint_names);
    trajectory.points.push_back(RestPoint(0, w[0]));
    return trajectory;
  }

  // Rest at every waypoint: one PTP per segment, each a whole number of cycles.
  std::vector<std::pair<TrapezoidProfile, int64_t>> segments;
  int64_t rest_cycles = 0;
  for (size_t j = 0; j + 1 < w.size(); ++j) {
    VRC_ASSIGN_OR_RETURN(auto segment, PtpProfile(scaled, w[j + 1] - w[j], options.cycle_s));
    rest_cycles += segment.second;
    if (rest_cycles > kMaxTrajectorySamples - 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("path needs more than ", kMaxTrajectorySamples - 1, " cycles"));
    }
    segments.push_back(segment);
  }

  if (path_options.max_blend_deviation > 0) {
    absl::StatusOr<Trajectory> blended =
        BlendedPath(scaled, joint_names, w, options, path_options.max_blend_deviation, rest_cycles);
    if (blended.ok()) {
      VRC_RETURN_IF_ERROR(SelfCheck(*blended, scaled, "path timing"));
      return blended;
    }
    // UNAVAILABLE: stopping at every waypoint is faster; anything else is an error.
    if (!absl::IsUnavailable(blended.status())) return blended.status();
  }

  Trajectory trajectory;
  trajectory.joint_names = std::move(joint_names);
  trajectory.points.reserve(static_cast<size_t>(rest_cycles) + 1);
  int64_t t0_cycles = 0;
  for (size_t j = 0; j < segments.size(); ++j) {
    AppendPtpSamples(segments[j].first, segments[j].second, t0_cycles, options.cycle_s, w[j],
                     w[j + 1], j == 0, &trajectory.points);
    t0_cycles += segments[j].second;
  }
  VRC_RETURN_IF_ERROR(SelfCheck(trajectory, scaled, "path timing"));
  return trajectory;
}

}  // namespace vrc::interpolation
