// Time-parameterised joint trajectories: the type every interpolator returns, the timing options
// they share, and the checks and sampling used by executors and tests.
//
// Units: time in seconds; positions, velocities and accelerations in the joints' own units
// (rad, rad/s, rad/s^2 for revolute joints; m, m/s, m/s^2 for prismatic ones).
//
// Thread-safety: every function here is a pure function of its arguments and may be called from
// many threads at once; the structs are plain values.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "internal/model/robot_model.h"

namespace vrc::interpolation {

// The commanded state of every joint at one instant.
struct TrajectoryPoint {
  double time_from_start_s = 0;
  Eigen::VectorXd positions;      // one entry per joint
  Eigen::VectorXd velocities;     // d positions / dt
  Eigen::VectorXd accelerations;  // d^2 positions / dt^2
};

// Samples of a motion, in strictly increasing time. Trajectories produced by this library start
// at t = 0, are sampled every TimingOptions::cycle_s, end exactly at a whole number of cycles, and
// start and end at rest (zero velocity). At the phase switches of a profile (where the
// acceleration jumps) a sample stores the acceleration of the phase that begins there; the final
// sample stores zero acceleration (the arm is at rest from then on).
struct Trajectory {
  std::vector<std::string> joint_names;
  std::vector<TrajectoryPoint> points;
  // Time of the last point; 0 for an empty or single-point trajectory.
  double duration_s() const;
};

struct TimingOptions {
  double cycle_s = 0.025;             // sampling period (interpolation cycle), > 0
  double velocity_scaling = 1.0;      // fraction of every max velocity used, in (0, 1]
  double acceleration_scaling = 1.0;  // fraction of every max acceleration used, in (0, 1]
};

// The interpolation cycles a trajectory may be sampled at. The lower bound keeps a trajectory's
// memory proportional to its duration at a rate drives take (CAN drives here run at 25 ms; fast
// fieldbus drives at 1 ms); the upper one is a cycle no controller runs.
inline constexpr double kMinCycleS = 1e-3;
inline constexpr double kMaxCycleS = 1.0;

// OK, or INVALID_ARGUMENT naming the offending field and value: cycle_s not in [kMinCycleS,
// kMaxCycleS], a scaling not in (0, 1] (NaN included).
absl::Status ValidateTimingOptions(const TimingOptions& options);

// OK, or INVALID_ARGUMENT naming the joint: lower > upper or NaN bounds (infinite bounds are
// allowed, for continuous joints), max_velocity or max_acceleration not finite and > 0.
// `joint_names` may be empty (joints are then named by index); otherwise it must have one entry
// per limit.
absl::Status ValidateJointLimits(absl::Span<const model::JointLimits> limits,
                                 absl::Span<const std::string> joint_names = {});

// The limits with max_velocity and max_acceleration multiplied by the options' scalings. The
// options are not validated here.
std::vector<model::JointLimits> ScaleLimits(absl::Span<const model::JointLimits> limits,
                                            const TimingOptions& options);

// OK, or INVALID_ARGUMENT naming `what`, the joint and the value: wrong size, a non-finite entry,
// or (when `limits` is given) a position outside [lower, upper].
absl::Status ValidateJointVector(const Eigen::VectorXd& q,
                                 absl::Span<const model::JointLimits> limits,
                                 absl::Span<const std::string> joint_names, absl::string_view what);

// Checks a trajectory against joint limits, as an executor must before anything moves:
//  - structure: at least one point; strictly increasing finite times; every vector has
//    limits.size() finite entries; joint_names empty or of that size;
//  - every stored position within [lower, upper], |velocity| <= max_velocity and
//    |acceleration| <= max_acceleration;
//  - the same limits for finite differences between samples: (q[k+1] - q[k]) / dt against
//    max_velocity, and the second divided difference over samples k-1, k, k+1 against
//    max_acceleration (so a trajectory whose stored derivatives lie cannot pass).
// A value passes when |value| <= limit + tolerance * max(1, |limit|) (absolute for small limits,
// relative for large ones). Returns INVALID_ARGUMENT naming the point index, time, joint, the
// quantity, its value and the limit, for the first violation found.
absl::Status CheckTrajectoryLimits(const Trajectory& trajectory,
                                   absl::Span<const model::JointLimits> limits,
                                   double tolerance = 1e-6);

// The state at time t: quintic Hermite interpolation between the two samples around t (it matches
// the stored position, velocity and acceleration at both). Before the first sample or after the
// last one it holds that sample's position with zero velocity and acceleration. Returns
// INVALID_ARGUMENT for an empty trajectory, a NaN t, or points whose vectors have different sizes.
absl::StatusOr<TrajectoryPoint> SampleTrajectory(const Trajectory& trajectory, double t);

}  // namespace vrc::interpolation
