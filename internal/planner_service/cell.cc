#include "internal/planner_service/cell.h"

#include <algorithm>
#include <chrono>
#include <utility>
#include <vector>

#include "absl/strings/str_format.h"
#include "internal/collision/fcl_checker.h"
#include "internal/common/check.h"

namespace vrc::planner {
namespace {

double SecondsBetween(MonoTime from, MonoTime to) {
  return std::chrono::duration<double>(to - from).count();
}

}  // namespace

void CellLinkPoses(const CellMember& member, const Eigen::VectorXd& q,
                   std::vector<Eigen::Isometry3d>* X_WL) {
  member.robot->CalcLinkPoses(q, X_WL);  // in the robot's base frame B
  for (Eigen::Isometry3d& X : *X_WL) X = member.X_WB * X;
}

Eigen::VectorXd TrajectoryPositionAt(const interpolation::Trajectory& trajectory, double t_s) {
  const std::vector<interpolation::TrajectoryPoint>& points = trajectory.points;
  VRC_CHECK(!points.empty());
  if (t_s <= points.front().time_from_start_s) return points.front().positions;
  if (t_s >= points.back().time_from_start_s) return points.back().positions;
  const auto after = std::upper_bound(
      points.begin(), points.end(), t_s,
      [](double t, const interpolation::TrajectoryPoint& p) { return t < p.time_from_start_s; });
  const interpolation::TrajectoryPoint& p1 = *after;
  const interpolation::TrajectoryPoint& p0 = *(after - 1);
  const double s = (t_s - p0.time_from_start_s) / (p1.time_from_start_s - p0.time_from_start_s);
  return p0.positions + s * (p1.positions - p0.positions);
}

Cell::Cell(std::string name, double padding_m, Clock* clock)
    : name_(std::move(name)),
      padding_m_(padding_m),
      own_clock_(clock == nullptr ? std::make_unique<SteadyClock>() : nullptr),
      clock_(clock == nullptr ? own_clock_.get() : clock) {
  VRC_CHECK(padding_m >= 0);
}

absl::Status Cell::Begin(const CellMember& member, const interpolation::Trajectory& trajectory) {
  VRC_CHECK(member.robot != nullptr);
  if (trajectory.points.empty()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("robot %s: a trajectory with no point cannot be executed", member.name));
  }
  for (const interpolation::TrajectoryPoint& p : trajectory.points) {
    if (p.positions.size() != member.robot->num_positions()) {
      return absl::InvalidArgumentError(
          absl::StrFormat("robot %s: a trajectory point has %d positions, the robot %d",
                          member.name, p.positions.size(), member.robot->num_positions()));
    }
  }
  // The robots that have not moved yet, measured before the lock (their boxes are asked).
  std::vector<std::pair<CellMember, Measure>> unmoved;
  {
    MutexLock lock(&mu_);
    for (const auto& [name, joined] : joined_) {
      if (name != member.name && !running_.contains(name)) unmoved.push_back(joined);
    }
  }
  std::vector<std::pair<CellMember, Eigen::VectorXd>> measured;
  for (const auto& [other, measure] : unmoved) {
    absl::StatusOr<Eigen::VectorXd> q = measure();
    if (q.ok() && q->size() == other.robot->num_positions()) measured.emplace_back(other, *q);
  }
  MutexLock lock(&mu_);
  const MonoTime now = clock_->Now();
  // Every other robot: those that moved as the cell keeps them, the others where measured.
  std::vector<Running> at_rest;
  for (auto& [other, q] : measured) {
    if (running_.contains(other.name)) continue;  // it started meanwhile
    interpolation::TrajectoryPoint rest;
    rest.positions = std::move(q);
    at_rest.push_back(Running{other, interpolation::Trajectory{{}, {rest}}, now, false});
  }
  std::vector<const Running*> others;
  for (const auto& [other_name, other] : running_) {
    if (other_name != member.name) others.push_back(&other);
  }
  for (const Running& other : at_rest) others.push_back(&other);
  std::vector<Eigen::Isometry3d> X_WL_b, X_WL_a;
  for (const Running* other_running : others) {
    const Running& other = *other_running;
    const std::string& other_name = other.member.name;
    const double other_elapsed_s = SecondsBetween(other.start, now);
    const double other_ends_in_s = std::max(0.0, other.trajectory.duration_s() - other_elapsed_s);
    for (const interpolation::TrajectoryPoint& p : trajectory.points) {
      const double t_s = p.time_from_start_s;
      CellLinkPoses(member, p.positions, &X_WL_b);
      CellLinkPoses(other.member, TrajectoryPositionAt(other.trajectory, other_elapsed_s + t_s),
                    &X_WL_a);
      const std::optional<collision::RobotPairContact> contact = collision::FindRobotPairContact(
          *member.robot, X_WL_b, *other.member.robot, X_WL_a, padding_m_);
      if (!contact.has_value()) continue;
      const std::string other_state =
          other.moving ? absl::StrFormat("%s's motion ends in %.3f s", other_name, other_ends_in_s)
                       : absl::StrFormat("%s is at rest there", other_name);
      return absl::FailedPreconditionError(
          absl::StrFormat("robot %s would touch %s at t=%.3f s (%s / %s); %s", member.name,
                          other_name, t_s, member.robot->link(contact->link_a).name,
                          other.member.robot->link(contact->link_b).name, other_state));
    }
  }
  running_.insert_or_assign(member.name, Running{member, trajectory, now, /*moving=*/true});
  return absl::OkStatus();
}

void Cell::Join(const CellMember& member, Measure measure) {
  VRC_CHECK(member.robot != nullptr);
  MutexLock lock(&mu_);
  joined_.insert_or_assign(member.name, std::make_pair(member, std::move(measure)));
}

void Cell::End(const std::string& name) {
  MutexLock lock(&mu_);
  const auto it = running_.find(name);
  if (it == running_.end() || !it->second.moving) return;
  Running& ended = it->second;
  interpolation::TrajectoryPoint rest;
  rest.positions =
      TrajectoryPositionAt(ended.trajectory, SecondsBetween(ended.start, clock_->Now()));
  ended.trajectory.points = {rest};
  ended.moving = false;
}

double Cell::OthersBusyFor(const std::string& name) const {
  MutexLock lock(&mu_);
  const MonoTime now = clock_->Now();
  double busy_s = 0;
  for (const auto& [other_name, other] : running_) {
    if (other_name == name || !other.moving) continue;
    busy_s = std::max(busy_s, other.trajectory.duration_s() - SecondsBetween(other.start, now));
  }
  return busy_s;
}

}  // namespace vrc::planner
