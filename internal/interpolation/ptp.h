// Joint-space interpolation: synchronised trapezoidal point-to-point motion (PTP) and the time
// parameterisation of piecewise-linear joint paths (for example a shortcut RRT path).
//
// Inputs are joint vectors in the joints' units (rad or m) and limits as model::JointLimits
// (max_velocity, max_acceleration > 0), so these functions need no robot model. Every function
// validates its inputs and returns INVALID_ARGUMENT (naming the value) rather than crashing:
// wrong joint counts, NaN or infinite entries, positions outside [lower, upper], invalid limits
// or timing options (see ValidateTimingOptions).
//
// Thread-safety: pure functions; safe to call from many threads at once.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"

namespace vrc::interpolation {

// A rest-to-rest trapezoidal profile of a normalised path parameter sigma from 0 to 1: constant
// acceleration for accel_time_s, constant rate, then the mirror-image deceleration, ending at
// duration_s (accel_time_s <= duration_s / 2; equality is the triangular profile). Joint i of a
// synchronised motion follows q_i(t) = q_start_i + (q_goal_i - q_start_i) * sigma(t), so every
// joint switches phase at the same instants.
struct TrapezoidProfile {
  double accel_time_s = 0;
  double duration_s = 0;

  double peak_rate() const;          // d sigma / dt while cruising, 1/s
  double peak_acceleration() const;  // |d^2 sigma / dt^2| while accelerating, 1/s^2
  // sigma and its derivatives at t; right-continuous (a phase switch reports the new phase);
  // t <= 0 gives the start, t >= duration_s the end at rest (rate and acceleration 0).
  void Evaluate(double t, double* sigma, double* sigma_dot, double* sigma_ddot) const;
  // The same profile slowed down uniformly: times multiplied by factor >= 1 (rates divided by
  // factor, accelerations by factor^2).
  TrapezoidProfile Stretched(double factor) const;
};

// The fastest TrapezoidProfile with peak_rate() <= max_rate and peak_acceleration() <=
// max_acceleration (both finite and > 0; checked with VRC_CHECK: callers validate).
TrapezoidProfile FastestTrapezoid(double max_rate, double max_acceleration);

// The most samples (cycles + 1) a trajectory of this library may have; a longer motion is refused
// with INVALID_ARGUMENT rather than allocating without bound.
inline constexpr int64_t kMaxTrajectorySamples = 10'000'000;

// The number of cycles that covers `duration_s` (>= 0), rounded up (a duration within 1e-9 cycles
// of a whole number counts as that number), at least 1. INVALID_ARGUMENT when that is more than
// kMaxTrajectorySamples - 1 cycles or the duration is not finite.
absl::StatusOr<int64_t> CyclesCovering(double duration_s, double cycle_s);

// Synchronised trapezoidal PTP from q_start to q_goal. All joints start and stop together and
// share their acceleration, cruise and deceleration phases (the motion is a straight line in
// joint space); each joint stays within its own max_velocity * velocity_scaling and
// max_acceleration * acceleration_scaling. The profile is the fastest such common-phase
// trapezoid: it is set by the largest |dq_i| / v_i and the largest |dq_i| / a_i, which usually
// come from one "leading" joint that then moves in its own minimum time (when the
// velocity-leading and acceleration-leading joints differ, the common phases make the motion
// slightly longer than the slowest joint alone would need). The duration is then rounded UP to a
// whole number of cycles by stretching the profile uniformly in time (which only lowers
// velocities and accelerations), and sampled every cycle_s from t = 0 to the exact end; the first
// and last points are exactly q_start and q_goal, at rest.
// q_start == q_goal (exactly) gives a single point at t = 0.
// Errors: INVALID_ARGUMENT for sizes that differ between limits, joint_names (may be empty) and
// the vectors, NaN/inf entries, q_start or q_goal outside the limits, invalid limits or options,
// or a motion that would need more than kMaxTrajectorySamples samples.
absl::StatusOr<Trajectory> PlanPtp(absl::Span<const model::JointLimits> limits,
                                   std::vector<std::string> joint_names,
                                   const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
                                   const TimingOptions& options);

struct PathTimingOptions {
  // How far the motion may cut a corner at an interior waypoint, per joint (rad or m). With
  // blending the trajectory passes within this distance of every interior waypoint instead of
  // through it. 0: stop at every waypoint (exact path, slower).
  double max_blend_deviation = 0.01;
};

// Time-parameterises the piecewise-linear joint path through `waypoints` (at least one, the first
// is the start) within the scaled joint limits. The result starts and ends at rest exactly at the
// first and last waypoints; consecutive duplicate waypoints are dropped, and a path of one
// distinct waypoint gives a single point at t = 0.
//
// max_blend_deviation == 0: each segment is a synchronised PTP (PlanPtp) rounded to whole cycles,
// at rest at every waypoint; every waypoint is exactly one of the samples.
//
// max_blend_deviation > 0 (parabolic blends, "linear segments with parabolic blends"): each
// segment is traversed at a constant joint velocity vector (a straight line in joint space, every
// joint within its velocity limit), and around each waypoint a constant-acceleration blend of
// duration tb switches from the incoming to the outgoing velocity (every joint within its
// acceleration limit; the start and end blends are the acceleration from and deceleration to
// rest, and do not leave the path). Segments are slowed down, locally first and uniformly as a
// last resort, until the blends fit into their segments and every corner deviation is within
// bounds. Deviation bound: at the waypoint's nominal time the trajectory is |dv_i| * tb / 8 <=
// max_blend_deviation away from the waypoint in every joint i (dv the velocity change), and the
// blend stays inside the triangle of the waypoint and the two blend end points on the adjacent
// segments, so positions stay within the joint limits. The whole motion is then stretched
// uniformly in time to a whole number of cycles (which keeps the geometric path) and sampled
// every cycle_s. If stopping at every waypoint (as for max_blend_deviation == 0) would be faster
// (very short segments force slow blends), that is returned instead.
//
// Errors: as PlanPtp (naming the waypoint index), plus an empty waypoint list or a negative or
// non-finite max_blend_deviation.
absl::StatusOr<Trajectory> TimeParameterizePath(absl::Span<const model::JointLimits> limits,
                                                std::vector<std::string> joint_names,
                                                const std::vector<Eigen::VectorXd>& waypoints,
                                                const TimingOptions& options,
                                                const PathTimingOptions& path_options = {});

}  // namespace vrc::interpolation
