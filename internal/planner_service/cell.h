// A shared cell: robots of one planner that work in one workspace (the robot list's `cell:`),
// each at its base pose X_WB in the cell's world W. The cell keeps the trajectory each of its
// robots is executing (its start time on the cell's clock) and admits a new motion only when it
// does not touch any of them at the same times.
//
// The cross-check: robot B's trajectory, starting now, is sampled at its own points (its cycle);
// at each sample time t (from B's start) every other robot A of the cell is at its running
// trajectory's position at (now - A's start) + t, linearly interpolated between its points, or at
// its last point once its motion has ended (it rests there). B's links at X_WB_B * X_BL(q_B(t))
// are tested against A's at X_WB_A * X_AL(q_A(t)) (collision::FindRobotPairContact, both grown by
// the cell's padding). The first touch refuses B's motion, FAILED_PRECONDITION:
//   "robot arm_right would touch arm_left at t=1.250 s (link_3 / link_5); arm_left's motion ends
//   in 2.400 s"
// (B's link first, then A's; t from B's start). A robot whose motion ended (End) rests in the cell
// where its trajectory was when it ended (its end, or where the box stopped it early as far as the
// trajectory's timing tells), and is checked there: "...; arm_left is at rest there". A robot
// that has not moved through the cell since the planner started rests where Join's measurement
// says (its box's measured joints, asked at every Begin of another robot until it moves); one
// that cannot be measured (no box, box unreachable or its arm moving) is not checked.
//
// Frames: each robot's model plans in its own base frame B (the URDF root); only this check puts
// the robots in one world. Thread-safety: all methods may be called concurrently; Begin's check
// and its registration are one step (two robots admitted at once were checked against each other).
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <map>
#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "internal/common/clock.h"
#include "internal/common/mutex.h"
#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"

namespace vrc::planner {

// One robot of a cell.
struct CellMember {
  std::string name;                                        // unique in the cell
  std::shared_ptr<const model::RobotModel> robot;          // not null
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();  // its root link in the cell's world
};

// The robot's link poses in the cell's world at chain positions q.
void CellLinkPoses(const CellMember& member, const Eigen::VectorXd& q,
                   std::vector<Eigen::Isometry3d>* X_WL);

// The position of `trajectory` at time t_s from its start: linear between its points, its first
// point before the start, its last after the end. Precondition: at least one point.
Eigen::VectorXd TrajectoryPositionAt(const interpolation::Trajectory& trajectory, double t_s);

class Cell {
 public:
  // `clock` must outlive the cell (null: a steady clock of its own); padding_m >= 0.
  Cell(std::string name, double padding_m, Clock* clock = nullptr);

  const std::string& name() const { return name_; }

  // Where a robot is, when asked: its measured chain positions, or an error (then unknown).
  using Measure = std::function<absl::StatusOr<Eigen::VectorXd>()>;
  // Makes `member` known to the cell before it moves: until its first Begin, every other robot's
  // Begin asks `measure` (outside the cell's lock) and checks against it at rest there.
  void Join(const CellMember& member, Measure measure);

  // Checks `trajectory` of `member` (starting now) against every other running motion of the
  // cell; OK registers it as member's running motion (replacing any it had), else
  // FAILED_PRECONDITION as above and nothing is registered. INVALID_ARGUMENT for a trajectory
  // with no point or with positions of the wrong size.
  absl::Status Begin(const CellMember& member, const interpolation::Trajectory& trajectory);
  // member's motion ended (or was refused by its box): from now on it rests at its trajectory's
  // position at the time elapsed since its start (clamped to the end). Idempotent.
  void End(const std::string& name);
  // Seconds until the last running motion of the others of `name` ends (0: none moves).
  double OthersBusyFor(const std::string& name) const;

 private:
  struct Running {
    CellMember member;
    interpolation::Trajectory trajectory;
    MonoTime start;
    bool moving = true;  // false: ended; `trajectory` is then one point, where it rests
  };

  const std::string name_;
  const double padding_m_;
  std::unique_ptr<SteadyClock> own_clock_;
  Clock* clock_;
  mutable Mutex mu_;
  std::map<std::string, Running> running_ ABSL_GUARDED_BY(mu_);
  std::map<std::string, std::pair<CellMember, Measure>> joined_ ABSL_GUARDED_BY(mu_);
};

}  // namespace vrc::planner
