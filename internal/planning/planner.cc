#include "internal/planning/planner.h"

#include <chrono>
#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/common/cpu_clock.h"
#include "internal/common/rng.h"
#include "internal/common/status_macros.h"
#include "internal/interpolation/ptp.h"
#include "internal/planning/chain_kinematics.h"

namespace vrc::planning {
namespace {

std::string ContactText(const collision::Contact& c) { return absl::StrCat(c.a, " vs ", c.b); }

// Limits, constraint and collision of an end configuration, with messages that say which.
absl::Status CheckEndpoint(const model::RobotModel& robot, collision::CollisionChecker& checker,
                           const Eigen::VectorXd& q,
                           const std::optional<HorizontalConstraint>& constraint,
                           const std::string& what) {
  if (absl::Status s = robot.CheckConfiguration(q, what); !s.ok()) return s;
  if (constraint.has_value()) {
    const Eigen::Isometry3d X_WE = robot.CalcEndEffectorPose(q);
    if (!constraint->IsSatisfied(X_WE)) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "%s violates the horizontal constraint: tool tilted %.2f deg, tolerance %.2f deg", what,
          constraint->TiltRad(X_WE) * 180 / M_PI, constraint->tolerance_rad * 180 / M_PI));
    }
  }
  absl::StatusOr<collision::Contact> contact = checker.FindContact(q);
  if (!contact.ok()) return contact.status();
  if (!contact->a.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " in collision: ", ContactText(*contact)));
  }
  return absl::OkStatus();
}

// A goal pose to a goal configuration: the first IK solution (from the start, then restarts) that
// is within the limits, keeps the constraint and is free.
absl::StatusOr<Eigen::VectorXd> SolveGoal(const model::RobotModel& robot,
                                          collision::CollisionChecker& checker,
                                          const PlanRequest& request, Rng* rng) {
  constexpr int kTries = 24;
  std::string last_problem;
  Eigen::VectorXd seed = request.q_start;
  for (int attempt = 0; attempt < kTries; ++attempt) {
    model::IkOptions ik;
    ik.num_random_restarts = attempt == 0 ? 0 : 8;
    absl::StatusOr<Eigen::VectorXd> q = robot.SolveIk(*request.X_WE_goal, seed, ik, rng);
    if (!q.ok()) {
      if (q.status().code() != absl::StatusCode::kNotFound) return q.status();
      last_problem = std::string(q.status().message());
    } else {
      absl::Status s = CheckEndpoint(robot, checker, *q, request.constraint, "goal");
      if (s.ok()) return *q;
      last_problem = std::string(s.message());
    }
    for (int j = 0; j < robot.num_positions(); ++j) {
      seed[j] = rng->Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    }
  }
  return absl::NotFoundError(
      absl::StrCat("goal pose: no collision-free IK solution within the limits (", kTries,
                   " attempts); last: ", last_problem));
}

// Every sample within limits (checked by the interpolator's contract checker), and every motion
// between consecutive samples free and within the constraint.
absl::Status CheckTrajectory(const model::RobotModel& robot, collision::CollisionChecker& checker,
                             const interpolation::Trajectory& trajectory,
                             const std::optional<HorizontalConstraint>& constraint,
                             double resolution, const std::string& what) {
  if (absl::Status s = interpolation::CheckTrajectoryLimits(trajectory, robot.limits()); !s.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat(what, " leaves the joint limits: ", s.message()));
  }
  const auto& points = trajectory.points;
  for (size_t k = 0; k + 1 < points.size(); ++k) {
    absl::StatusOr<bool> free = IsMotionFeasible(robot, checker, points[k].positions,
                                                 points[k + 1].positions, constraint, resolution);
    if (!free.ok()) return free.status();
    if (*free) continue;
    // Find what blocks it, for the message (slow path: only on failure).
    const Eigen::VectorXd& q0 = points[k].positions;
    const Eigen::VectorXd& q1 = points[k + 1].positions;
    const int steps = collision::MotionSteps(q0, q1, resolution);
    Eigen::VectorXd q;
    for (int i = 1; i <= steps; ++i) {
      collision::MotionConfiguration(q0, q1, i, steps, &q);
      if (constraint.has_value() && !constraint->IsSatisfied(robot.CalcEndEffectorPose(q))) {
        return absl::FailedPreconditionError(absl::StrFormat(
            "%s breaks the horizontal constraint at t=%.3f s (tool tilted %.2f deg)", what,
            points[k].time_from_start_s,
            constraint->TiltRad(robot.CalcEndEffectorPose(q)) * 180 / M_PI));
      }
      absl::StatusOr<collision::Contact> contact = checker.FindContact(q);
      if (!contact.ok()) return contact.status();
      if (!contact->a.empty()) {
        return absl::FailedPreconditionError(absl::StrFormat("%s collides at t=%.3f s: %s", what,
                                                             points[k].time_from_start_s,
                                                             ContactText(*contact)));
      }
    }
  }
  return absl::OkStatus();
}

// The tail of a search type (RRT, CONNECT): shortcuts the raw joint path, time-parameterises it
// and checks the trajectory, into result->waypoints, result->trajectory and the path counts.
absl::Status FinishSearchPath(const model::RobotModel& robot, collision::CollisionChecker& checker,
                              const PlanRequest& request, const std::string& what,
                              std::vector<Eigen::VectorXd> path, PlanResult* result) {
  result->stats.raw_path_waypoints = static_cast<int>(path.size());
  VRC_ASSIGN_OR_RETURN(
      result->waypoints,
      ShortcutPath(robot, checker, std::move(path), request.constraint, request.shortcut_iterations,
                   request.check_resolution, request.seed + 1));
  // Blending through the waypoints is faster but leaves the checked straight segments by up
  // to the blend deviation; when such a corner touches something, stop at every waypoint
  // instead, which follows exactly the segments the shortcutter checked.
  VRC_ASSIGN_OR_RETURN(result->trajectory,
                       interpolation::TimeParameterizePath(robot.limits(), robot.joint_names(),
                                                           result->waypoints, request.timing));
  absl::Status blended = CheckTrajectory(robot, checker, result->trajectory, request.constraint,
                                         request.check_resolution, what);
  if (blended.ok()) {
    return absl::OkStatus();
  }
  if (blended.code() != absl::StatusCode::kFailedPrecondition) return blended;
  interpolation::PathTimingOptions exact;
  exact.max_blend_deviation = 0;
  VRC_ASSIGN_OR_RETURN(result->trajectory, interpolation::TimeParameterizePath(
                                               robot.limits(), robot.joint_names(),
                                               result->waypoints, request.timing, exact));
  // This trajectory runs along the waypoint segments, so check those segments at the same
  // configurations the planner did (sampling them between the cycle samples instead would
  // look at other configurations of the same segment, and could refuse a path the planner
  // accepted for a graze finer than the check resolution).
  if (absl::Status s = interpolation::CheckTrajectoryLimits(result->trajectory, robot.limits());
      !s.ok()) {
    return absl::FailedPreconditionError(
        absl::StrCat(what, " leaves the joint limits: ", s.message()));
  }
  for (size_t k = 0; k + 1 < result->waypoints.size(); ++k) {
    VRC_ASSIGN_OR_RETURN(
        bool free, IsMotionFeasible(robot, checker, result->waypoints[k], result->waypoints[k + 1],
                                    request.constraint, request.check_resolution));
    if (!free) {
      return absl::FailedPreconditionError(
          absl::StrCat(what, ": the path segment from waypoint ", k, " to ", k + 1,
                       " is not free at the check resolution (", blended.message(), ")"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<PlanningType> ParsePlanningType(absl::string_view text) {
  const std::string t = absl::AsciiStrToLower(std::string(text));
  if (t == "ptp") return PlanningType::kPtp;
  if (t == "lin") return PlanningType::kLin;
  if (t == "circ") return PlanningType::kCirc;
  if (t == "rrt") return PlanningType::kRrt;
  if (t == "connect") return PlanningType::kConnect;
  return absl::InvalidArgumentError(absl::StrCat("unknown planning type '", std::string(text),
                                                 "' (expected ptp, lin, circ, rrt or connect)"));
}

const char* PlanningTypeName(PlanningType type) {
  switch (type) {
    case PlanningType::kPtp:
      return "ptp";
    case PlanningType::kLin:
      return "lin";
    case PlanningType::kCirc:
      return "circ";
    case PlanningType::kRrt:
      return "rrt";
    case PlanningType::kConnect:
      return "connect";
  }
  return "unknown";
}

absl::StatusOr<std::vector<Eigen::VectorXd>> ShortcutPath(
    const model::RobotModel& robot, collision::CollisionChecker& checker,
    std::vector<Eigen::VectorXd> path, const std::optional<HorizontalConstraint>& constraint,
    int iterations, double resolution, uint64_t seed) {
  Rng rng(seed);
  // Pairs (i, j) of the current path whose shortcut was found blocked: on a short path the same
  // pair is drawn again and again, and the checker is deterministic, so asking again would only
  // repeat its answer. Forgotten when the path changes. The draws, and so the path, are the same
  // as without it.
  std::vector<bool> blocked(path.size() * path.size(), false);
  for (int it = 0; it < iterations && path.size() > 2; ++it) {
    size_t i = rng.UniformIndex(path.size());
    size_t j = rng.UniformIndex(path.size());
    if (i > j) std::swap(i, j);
    if (j - i < 2 || blocked[i * path.size() + j]) continue;
    absl::StatusOr<bool> free =
        IsMotionFeasible(robot, checker, path[i], path[j], constraint, resolution);
    if (!free.ok()) return free.status();
    if (*free) {
      path.erase(path.begin() + static_cast<std::ptrdiff_t>(i) + 1,
                 path.begin() + static_cast<std::ptrdiff_t>(j));
      blocked.assign(path.size() * path.size(), false);
    } else {
      blocked[i * path.size() + j] = true;
    }
  }
  return path;
}

absl::StatusOr<PlanResult> Plan(const model::RobotModel& robot,
                                collision::CollisionChecker& checker, const PlanRequest& request) {
  const auto wall_start = std::chrono::steady_clock::now();
  const double cpu_start = ProcessCpuSeconds();
  const collision::QueryStats before = checker.stats();
  const collision::TransportStats transport_before = checker.transport_stats();

  if (request.q_goal.has_value() == request.X_WE_goal.has_value()) {
    return absl::InvalidArgumentError("give exactly one goal: joints or a pose");
  }
  if (request.X_WE_goal.has_value() && !request.X_WE_goal->matrix().allFinite()) {
    return absl::InvalidArgumentError("goal pose has a non-finite entry");
  }
  if (absl::Status s = interpolation::ValidateTimingOptions(request.timing); !s.ok()) return s;
  if (!(request.check_resolution > 0) || !std::isfinite(request.check_resolution)) {
    return absl::InvalidArgumentError(
        absl::StrCat("check resolution must be > 0, got ", request.check_resolution));
  }
  if (request.constraint.has_value() &&
      (!(request.constraint->tolerance_rad >= 0) || !request.constraint->tool_axis_E.allFinite() ||
       request.constraint->tool_axis_E.norm() < 1e-9)) {
    return absl::InvalidArgumentError(
        "horizontal constraint needs a finite non-zero tool axis "
        "and a tolerance >= 0");
  }
  if (absl::Status s = CheckEndpoint(robot, checker, request.q_start, request.constraint, "start");
      !s.ok()) {
    return s;
  }
  Rng rng(request.seed);
  PlanResult result;

  const bool cartesian = request.type == PlanningType::kLin || request.type == PlanningType::kCirc;
  Eigen::Isometry3d X_WE_goal = Eigen::Isometry3d::Identity();
  if (request.q_goal.has_value()) {
    if (absl::Status s = CheckEndpoint(robot, checker, *request.q_goal, request.constraint, "goal");
        !s.ok()) {
      return s;
    }
    result.q_goal = *request.q_goal;
    X_WE_goal = robot.CalcEndEffectorPose(*request.q_goal);
  } else if (cartesian) {
    X_WE_goal = *request.X_WE_goal;
  } else {
    VRC_ASSIGN_OR_RETURN(result.q_goal, SolveGoal(robot, checker, request, &rng));
  }

  const std::string what =
      absl::StrCat(absl::AsciiStrToUpper(PlanningTypeName(request.type)), " trajectory");
  bool trajectory_checked = false;
  switch (request.type) {
    case PlanningType::kPtp: {
      VRC_ASSIGN_OR_RETURN(result.trajectory,
                           interpolation::PlanPtp(robot.limits(), robot.joint_names(),
                                                  request.q_start, result.q_goal, request.timing));
      result.waypoints = {request.q_start, result.q_goal};
      break;
    }
    case PlanningType::kLin: {
      VRC_ASSIGN_OR_RETURN(result.trajectory,
                           interpolation::PlanLin(robot, request.q_start, X_WE_goal, request.timing,
                                                  request.cartesian));
      break;
    }
    case PlanningType::kCirc: {
      if (!request.p_W_via.has_value()) {
        return absl::InvalidArgumentError("CIRC needs a via point (--via-pose)");
      }
      VRC_ASSIGN_OR_RETURN(result.trajectory,
                           interpolation::PlanCirc(robot, request.q_start, *request.p_W_via,
                                                   X_WE_goal, request.timing, request.cartesian));
      break;
    }
    case PlanningType::kRrt: {
      RrtOptions options = request.rrt;
      options.seed = request.seed;
      const auto rrt_start = std::chrono::steady_clock::now();
      VRC_ASSIGN_OR_RETURN(RrtResult rrt, PlanRrt(robot, checker, request.q_start, result.q_goal,
                                                  request.constraint, options));
      result.stats.rrt_time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - rrt_start).count();
      result.stats.iterations = rrt.iterations;
      result.stats.tree_size = rrt.tree_size;
      result.stats.rrt_cd_queries = rrt.cd_queries;
      if (!rrt.solved) {
        return absl::NotFoundError(absl::StrFormat(
            "RRT found no path within Kmax=%d iterations (tree size %d, %d CD queries)",
            options.max_iterations, rrt.tree_size, rrt.cd_queries));
      }
      VRC_RETURN_IF_ERROR(
          FinishSearchPath(robot, checker, request, what, std::move(rrt.path), &result));
      trajectory_checked = true;
      break;
    }
    case PlanningType::kConnect: {
      ConnectOptions options = request.connect;
      options.seed = request.seed;
      options.motion_resolution = request.check_resolution;
      options.should_stop = request.rrt.should_stop;
      options.on_progress = request.rrt.on_progress;
      options.progress_every = request.rrt.progress_every;
      const auto search_start = std::chrono::steady_clock::now();
      VRC_ASSIGN_OR_RETURN(
          ConnectResult connect,
          PlanConnect(robot, checker, request.q_start, result.q_goal, request.constraint, options));
      result.stats.rrt_time_s =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - search_start).count();
      result.stats.iterations = connect.iterations;
      result.stats.tree_size = connect.start_tree_size + connect.goal_tree_size;
      result.stats.rrt_cd_queries = connect.cd_queries;
      if (!connect.solved) {
        return absl::NotFoundError(absl::StrFormat(
            "CONNECT found no path within %d iterations (trees of %d and %d nodes, %d CD "
            "queries)",
            options.max_iterations, connect.start_tree_size, connect.goal_tree_size,
            connect.cd_queries));
      }
      VRC_RETURN_IF_ERROR(
          FinishSearchPath(robot, checker, request, what, std::move(connect.path), &result));
      trajectory_checked = true;
      break;
    }
  }
  if (cartesian && !result.trajectory.points.empty()) {
    result.q_goal = result.trajectory.points.back().positions;
  }
  if (!trajectory_checked) {
    VRC_RETURN_IF_ERROR(CheckTrajectory(robot, checker, result.trajectory, request.constraint,
                                        request.check_resolution, what));
  }
  result.stats.waypoints = static_cast<int>(result.waypoints.size());
  const collision::QueryStats after = checker.stats();
  const collision::TransportStats transport = checker.transport_stats();
  result.stats.cd_queries = after.configurations - before.configurations;
  result.stats.checker_calls = after.calls - before.calls;
  result.stats.remote_calls = transport.remote_calls - transport_before.remote_calls;
  result.stats.speculative_checks =
      transport.speculative_configurations - transport_before.speculative_configurations;
  result.stats.bytes_sent = transport.bytes_sent - transport_before.bytes_sent;
  result.stats.bytes_received = transport.bytes_received - transport_before.bytes_received;
  result.stats.planning_time_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall_start).count();
  result.stats.process_time_s = ProcessCpuSeconds() - cpu_start;
  return result;
}

}  // namespace vrc::planning
