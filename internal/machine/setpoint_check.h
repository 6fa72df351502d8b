// The machine box's last line of defence: every setpoint is checked against the joint limits
// before it goes to the drives, with velocity and acceleration taken as finite differences of the
// setpoints actually commanded (one cycle apart), so a setpoint sequence that would make the arm
// jump is refused whatever produced it (trajectory playback, a stream client, a stop ramp).
//
// Units: joint frame (rad or m), seconds.
// Thread-safety: pure functions of their arguments.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "internal/model/robot_model.h"

namespace vrc::machine {

// The commanded motion so far: the last setpoint sent and the velocity it was reached with
// ((q - previous q) / cycle; zero when the arm stood at q for a cycle or more).
struct CommandHistory {
  Eigen::VectorXd q;
  Eigen::VectorXd v;
};

struct StepCheckOptions {
  double cycle_s = 0.025;  // time between two setpoints, > 0
  // A velocity or acceleration passes when |value| <= limit * (1 + tolerance) + 1e-9; a position
  // when it is within [lower, upper] widened by 1e-6 * max(1, |bound|) (the slack of
  // interpolation::CheckTrajectoryLimits).
  double tolerance = 1e-6;
};

// OK when `q` may be commanded next: limits.size() finite entries within the position limits
// and, when `history` is given, the velocity (q - history.q) / cycle_s and the acceleration
// (velocity - history.v) / cycle_s within the limits. Without a history (the first setpoint of a
// motion, which starts within the start tolerance of the measured position) only the position is
// checked. INVALID_ARGUMENT naming the joint (by `joint_names`, or "joint #i"), the quantity, its
// value and the limit: "joint 'a2' velocity 1.6 exceeds limit 1 (step 0.04 in 0.025 s)".
absl::Status CheckStep(const Eigen::VectorXd& q, const CommandHistory* history,
                       absl::Span<const model::JointLimits> limits,
                       absl::Span<const std::string> joint_names, const StepCheckOptions& options);

// The history after commanding `q` one cycle after `history` (or from rest when null).
CommandHistory Advance(const CommandHistory* history, const Eigen::VectorXd& q, double cycle_s);
// The same in place, for the cycle: `history` becomes the history after commanding `q` one cycle
// after it (from rest when `from_rest`). `q` may be history->q. No allocation when history->q and
// history->v already have q's size.
void AdvanceInPlace(const Eigen::VectorXd& q, double cycle_s, bool from_rest,
                    CommandHistory* history);

// One cycle of braking along the direction of the last commanded velocity: every joint's
// velocity is scaled by one common factor in [0, 1) chosen so that no joint decelerates by more
// than its max_acceleration, so the arm keeps to its current straight line in joint space and
// comes to rest as fast as its most constrained joint allows. Returns the next setpoint; it
// equals history.q once the history is at rest.
Eigen::VectorXd BrakeStep(const CommandHistory& history,
                          absl::Span<const model::JointLimits> limits, double cycle_s);
// The same into `out` (no allocation when it already has the history's size).
void BrakeStepInto(const CommandHistory& history, absl::Span<const model::JointLimits> limits,
                   double cycle_s, Eigen::VectorXd* out);

// True when the history's velocity is zero in every joint (nothing to brake).
bool AtRest(const CommandHistory& history);

// OK when every joint of `first` (the first setpoint of a motion: a trajectory's first point, a
// stream's first setpoint) is within `start_tolerance` of `measured`. FAILED_PRECONDITION naming
// the joint otherwise: "joint 'a2': trajectory starts at 0.3 but the measured position is 0.1
// (start tolerance 0.005)", `what` being "trajectory" there.
absl::Status CheckStartPosition(const Eigen::VectorXd& first, const Eigen::VectorXd& measured,
                                absl::Span<const std::string> joint_names, double start_tolerance,
                                absl::string_view what);

}  // namespace vrc::machine
