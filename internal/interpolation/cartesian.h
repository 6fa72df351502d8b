// Cartesian interpolation of the tool centre point (TCP, the model's end-effector frame E): LIN
// (straight line) and CIRC (circular arc through a via point), time-parameterised and converted to
// joint trajectories by inverse kinematics at every interpolation cycle.
//
// Frames and units: poses X_WE of E in the world W (the model's root frame); metres, radians,
// seconds. Orientation is interpolated by slerp from the start orientation to the goal
// orientation (the shorter way round).
//
// Profile: one rest-to-rest trapezoid (ptp.h, TrapezoidProfile) on the normalised path parameter
// sigma in [0, 1]; its rate and acceleration are the largest that keep the TCP's linear speed and
// acceleration and its angular speed and acceleration within CartesianLimits scaled by the
// TimingOptions' velocity_scaling and acceleration_scaling (whichever of translation and rotation
// is slower decides). The duration is rounded up to a whole number of cycles and sampled every
// cycle from t = 0 to the exact end. For CIRC the linear budget includes the centripetal
// acceleration v^2 / r: the speed is capped so that v^2 / r <= a_max / 2 and the tangential
// acceleration is limited to sqrt(3)/2 a_max, so the total stays within a_max.
//
// Joint space: q at t = 0 is q_start exactly; every later sample solves IK for the path pose
// seeded from the previous sample (no random restarts; deterministic), to 1e-9 m / 1e-9 rad, or
// when that does not converge (near singularities) to the model's default IkOptions tolerances.
// Stored velocities and accelerations are finite differences of the samples (central; one-sided
// from rest at the ends), i.e. exactly what CheckTrajectoryLimits measures. When a joint exceeds
// its velocity or acceleration limit (times the scalings) the whole profile is slowed down
// uniformly in time and the IK repeated, until the limits hold. A joint step larger than its full
// velocity limit allows in one cycle is examined by re-solving the interval in small chained steps:
// if the joint motion does not spread out over the sub-steps, it is a jump to another IK branch (a
// singularity or a joint limit on the path) and the motion is refused.
//
// Errors:
//  - INVALID_ARGUMENT: q_start of the wrong size, not finite or outside the limits; a goal pose
//    that is not finite or whose rotation is not orthonormal; a via point that is not finite,
//    coincides with the start or goal (closer than 1e-6 m) or is collinear with them; invalid
//    timing options or Cartesian limits (each naming the field and value); a motion needing more
//    than kMaxTrajectorySamples samples.
//  - NOT_FOUND: IK finds no pose on the path ("LIN: no IK solution at t=... s ..."), e.g. the goal
//    or part of the line is out of reach or beyond joint limits.
//  - FAILED_PRECONDITION: an IK branch jump ("LIN: IK branch jump at t=... s ..."), or the joint
//    limits cannot be met even slowed down by kMaxCartesianSlowdown.
// A motion whose start and goal poses coincide (translation and rotation below 1e-12) is a
// single point at t = 0 holding q_start. Collisions are not checked here.
//
// Continuous joints: the model's IK wraps them into [-pi, pi], so a LIN across that seam is
// refused as a branch jump.
//
// Thread-safety: pure functions of their arguments (RobotModel is immutable); safe to call from
// many threads at once.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"

namespace vrc::interpolation {

struct CartesianLimits {
  double max_linear_velocity = 0.25;      // m/s, of the TCP origin
  double max_linear_acceleration = 1.0;   // m/s^2
  double max_angular_velocity = 1.0;      // rad/s, of the TCP frame
  double max_angular_acceleration = 4.0;  // rad/s^2
};

// The most a LIN/CIRC profile is slowed down (time stretch factor) to meet joint limits.
inline constexpr double kMaxCartesianSlowdown = 1e3;

// OK, or INVALID_ARGUMENT naming the field: every limit must be finite and > 0.
absl::Status ValidateCartesianLimits(const CartesianLimits& limits);

// LIN: the TCP moves on the straight line from FK(q_start) to X_WE_goal's origin, orientation
// slerped (see the file comment for profile, IK and errors).
absl::StatusOr<Trajectory> PlanLin(const model::RobotModel& model, const Eigen::VectorXd& q_start,
                                   const Eigen::Isometry3d& X_WE_goal, const TimingOptions& options,
                                   const CartesianLimits& cartesian_limits = {});

// CIRC: the TCP origin moves on the circle through FK(q_start), p_W_via and X_WE_goal's origin,
// along the arc from the start through the via point to the goal (at constant speed along the
// arc, apart from the ramps). The via point constrains the position only: the orientation is
// slerped from the start to the goal orientation over the whole arc, whatever the orientation at
// the via point would be.
absl::StatusOr<Trajectory> PlanCirc(const model::RobotModel& model, const Eigen::VectorXd& q_start,
                                    const Eigen::Vector3d& p_W_via,
                                    const Eigen::Isometry3d& X_WE_goal,
                                    const TimingOptions& options,
                                    const CartesianLimits& cartesian_limits = {});

}  // namespace vrc::interpolation
