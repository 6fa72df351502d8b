// Plays an interpolation::Trajectory at the machine box's cycle, one setpoint per cycle, under a
// time scaling s in [0, 1]: each cycle advances the trajectory's own time by s * cycle. Pause,
// Stop and the speed override move s towards a target (0 or override / 100) as fast as the joint
// acceleration limits allow: the scale of each cycle is the one closest to the target whose
// setpoint keeps every joint's finite-difference acceleration (the same quantity CheckStep
// checks) within its limit, found by bisection between the current and the target scale. Keeping
// the scale is always allowed, so the arm follows the trajectory's path exactly, only slower, and
// slowing down may wait while the trajectory itself already brakes at the limit.
//
// Units: joint frame (rad or m), seconds.
// Thread-safety: none (the controller's cycle owns its player).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/types/span.h"
#include "internal/interpolation/trajectory.h"
#include "internal/machine/setpoint_check.h"
#include "internal/model/robot_model.h"

namespace vrc::machine {

// Everything a trajectory must pass before anything moves, in this order:
//  1. interpolation::CheckTrajectoryLimits against `limits` (structure: points, increasing finite
//     times, vector sizes, names; every stored and finite-difference value within the limits);
//     its message, which names the point index and joint, is kept;
//  2. the setpoints the box will actually send at full speed: the trajectory resampled every
//     cycle_s from its first point's time (the last one at its end), checked step by step with
//     CheckStep (tolerance 1e-6), starting from rest at the first point and ending with a held
//     cycle at the last one (so it must start and end at rest):
//     "cycle 12 (t=0.3000 s): joint 'a1' acceleration 45 exceeds limit 2 (...)".
// INVALID_ARGUMENT for every failure.
absl::Status ValidateForPlayback(const interpolation::Trajectory& trajectory,
                                 absl::Span<const model::JointLimits> limits, double cycle_s);

class TrajectoryPlayer {
 public:
  // `trajectory` must have passed ValidateForPlayback with the same limits and cycle (checked
  // loosely with VRC_CHECK: non-empty, consistent sizes). initial_scale in [0, 1].
  TrajectoryPlayer(interpolation::Trajectory trajectory, std::vector<model::JointLimits> limits,
                   double cycle_s, double initial_scale);

  // The setpoint of the next cycle. The first call returns the first point; each later call moves
  // the scale towards target_scale (clamped to [0, 1]) within the acceleration limits and
  // advances the trajectory time by scale * cycle_s, never past the end. After at_end(), the
  // last point again.
  Eigen::VectorXd Next(double target_scale);
  // The same into `q`, for the cycle: no allocation when q has the joints' size.
  void Next(double target_scale, Eigen::VectorXd* q);

  // Next() was called at least once.
  bool started() const { return started_; }
  // The last setpoint returned is the trajectory's final point.
  bool at_end() const { return at_end_; }
  // The last setpoint returned equals the one before (scale 0, or holding at the end).
  bool at_rest() const { return started_ && (history_.v.array() == 0).all(); }
  double scale() const { return scale_; }
  double time_s() const { return time_s_; }  // trajectory time of the last setpoint
  double end_time_s() const;
  // The setpoint at trajectory time t (clamped to the trajectory); exactly a stored point when t
  // is within 1e-9 s of its time.
  Eigen::VectorXd PositionAt(double t) const;
  void PositionAt(double t, Eigen::VectorXd* out) const;  // the same, into `out`

 private:
  bool Feasible(const Eigen::VectorXd& q) const;

  interpolation::Trajectory trajectory_;
  std::vector<model::JointLimits> limits_;
  double cycle_s_;
  double scale_;
  double time_s_ = 0;
  bool started_ = false;
  bool at_end_ = false;
  CommandHistory history_;
  Eigen::VectorXd candidate_;  // the scale search's trial setpoint
};

}  // namespace vrc::machine
