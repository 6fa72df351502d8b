#include "internal/planner_service/plan_convert.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "internal/common/status_macros.h"
#include "internal/rpc/convert.h"

namespace vrc::rpc {
namespace {

// A double field whose zero means `fallback`; otherwise it must be finite and > 0 (and <= max
// when given).
absl::StatusOr<double> PositiveOrDefault(double value, double fallback, absl::string_view field,
                                         std::optional<double> max = std::nullopt) {
  if (value == 0) return fallback;
  if (std::isnan(value)) return absl::InvalidArgumentError(absl::StrCat(field, " is NaN"));
  if (!std::isfinite(value)) return absl::InvalidArgumentError(absl::StrCat(field, " is infinite"));
  if (value < 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, " must be > 0, got ", value));
  }
  if (max.has_value() && value > *max) {
    return absl::InvalidArgumentError(
        absl::StrCat(field, " = ", value, " must be in (0, ", *max, "]"));
  }
  return value;
}

absl::StatusOr<planning::PlanningType> TypeFromProto(int type) {
  switch (type) {
    case v1::PLANNING_TYPE_PTP:
      return planning::PlanningType::kPtp;
    case v1::PLANNING_TYPE_LIN:
      return planning::PlanningType::kLin;
    case v1::PLANNING_TYPE_CIRC:
      return planning::PlanningType::kCirc;
    case v1::PLANNING_TYPE_RRT:
      return planning::PlanningType::kRrt;
    case v1::PLANNING_TYPE_CONNECT:
    case v1::PLANNING_TYPE_UNSPECIFIED:  // the default type
      return planning::PlanningType::kConnect;
    default:
      return absl::InvalidArgumentError(absl::StrCat("type: unknown planning type ", type,
                                                     " (set PTP, LIN, CIRC, RRT or CONNECT)"));
  }
}

v1::PlanningType TypeToProto(planning::PlanningType type) {
  switch (type) {
    case planning::PlanningType::kPtp:
      return v1::PLANNING_TYPE_PTP;
    case planning::PlanningType::kLin:
      return v1::PLANNING_TYPE_LIN;
    case planning::PlanningType::kCirc:
      return v1::PLANNING_TYPE_CIRC;
    case planning::PlanningType::kRrt:
      return v1::PLANNING_TYPE_RRT;
    case planning::PlanningType::kConnect:
      return v1::PLANNING_TYPE_CONNECT;
  }
  return v1::PLANNING_TYPE_UNSPECIFIED;
}

absl::Status RrtFromProto(const v1::RrtParameters& in, planning::PlanRequest* out) {
  const planning::RrtOptions defaults;
  const planning::PlanRequest request_defaults;
  planning::RrtOptions& rrt = out->rrt;
  VRC_ASSIGN_OR_RETURN(rrt.step, PositiveOrDefault(in.step(), defaults.step, "rrt.step"));
  VRC_ASSIGN_OR_RETURN(
      rrt.goal_distance_m,
      PositiveOrDefault(in.goal_distance_m(), defaults.goal_distance_m, "rrt.goal_distance_m"));
  if (in.max_iterations() < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("rrt.max_iterations must be > 0, got ", in.max_iterations()));
  }
  rrt.max_iterations = in.max_iterations() == 0 ? defaults.max_iterations : in.max_iterations();
  switch (in.expansion()) {
    case v1::EXPANSION_SET_UNSPECIFIED:
    case v1::EXPANSION_SET_ALL:
      rrt.expansion = planning::ExpansionSet::kAllCombinations;
      break;
    case v1::EXPANSION_SET_SINGLE_JOINT:
      rrt.expansion = planning::ExpansionSet::kSingleJoint;
      break;
    default:
      return absl::InvalidArgumentError(
          absl::StrCat("rrt.expansion: unknown expansion set ", static_cast<int>(in.expansion())));
  }
  if (in.max_candidates() < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("rrt.max_candidates must be >= 0, got ", in.max_candidates()));
  }
  rrt.max_candidates = in.max_candidates();
  rrt.check_edges = !in.skip_edge_checks();
  rrt.memoize_verdicts = !in.skip_verdict_memo();
  if (in.shortcut_iterations() < 0) {
    out->shortcut_iterations = 0;
  } else if (in.shortcut_iterations() == 0) {
    out->shortcut_iterations = request_defaults.shortcut_iterations;
  } else {
    out->shortcut_iterations = in.shortcut_iterations();
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<DecodedPlanRequest> PlanRequestFromProto(const v1::PlanRequest& in, int num_joints) {
  DecodedPlanRequest decoded;
  planning::PlanRequest& out = decoded.request;
  const planning::PlanRequest defaults;
  VRC_ASSIGN_OR_RETURN(out.type, TypeFromProto(in.type()));
  VRC_ASSIGN_OR_RETURN(out.q_start,
                       JointsFromProto(in.start().values(), num_joints, "start.values"));
  switch (in.goal_case()) {
    case v1::PlanRequest::kGoalJoints: {
      VRC_ASSIGN_OR_RETURN(
          out.q_goal, JointsFromProto(in.goal_joints().values(), num_joints, "goal_joints.values"));
      break;
    }
    case v1::PlanRequest::kGoalPose: {
      VRC_ASSIGN_OR_RETURN(out.X_WE_goal, PoseFromProto(in.goal_pose(), "goal_pose"));
      break;
    }
    case v1::PlanRequest::GOAL_NOT_SET:
      return absl::InvalidArgumentError("goal: not set (goal_joints or goal_pose)");
  }
  if (in.has_via_position_m()) {
    VRC_ASSIGN_OR_RETURN(out.p_W_via, Vector3FromProto(in.via_position_m(), "via_position_m"));
  } else if (out.type == planning::PlanningType::kCirc) {
    return absl::InvalidArgumentError("via_position_m: CIRC needs a via point");
  }
  if (in.has_constraint()) {
    planning::HorizontalConstraint c;
    VRC_ASSIGN_OR_RETURN(Eigen::Vector3d axis,
                         Vector3FromProto(in.constraint().tool_axis_e(), "constraint.tool_axis_e"));
    if (!axis.isZero(0)) c.tool_axis_E = axis;
    VRC_ASSIGN_OR_RETURN(c.tolerance_rad,
                         PositiveOrDefault(in.constraint().tolerance_rad(), c.tolerance_rad,
                                           "constraint.tolerance_rad"));
    out.constraint = c;
  }
  out.seed = in.seed() == 0 ? 1 : in.seed();
  if (in.has_scene()) {
    VRC_ASSIGN_OR_RETURN(decoded.scene, SceneFromProto(in.scene()));
  }
  decoded.model_hash = in.model_hash();
  decoded.robot_hash = in.robot_hash();
  VRC_ASSIGN_OR_RETURN(out.timing.velocity_scaling,
                       PositiveOrDefault(in.velocity_scaling(), defaults.timing.velocity_scaling,
                                         "velocity_scaling", 1.0));
  VRC_ASSIGN_OR_RETURN(
      out.timing.acceleration_scaling,
      PositiveOrDefault(in.acceleration_scaling(), defaults.timing.acceleration_scaling,
                        "acceleration_scaling", 1.0));
  VRC_ASSIGN_OR_RETURN(out.timing.cycle_s,
                       PositiveOrDefault(in.cycle_s(), defaults.timing.cycle_s, "cycle_s"));
  VRC_RETURN_IF_ERROR(RrtFromProto(in.rrt(), &out));
  if (in.connect().max_iterations() < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("connect.max_iterations must be > 0, got ", in.connect().max_iterations()));
  }
  if (in.connect().max_iterations() > 0) {
    out.connect.max_iterations = in.connect().max_iterations();
  }
  if (in.connect().range() != 0) {
    VRC_ASSIGN_OR_RETURN(out.connect.range,
                         PositiveOrDefault(in.connect().range(), 0, "connect.range"));
  }
  return decoded;
}

absl::Status CheckRequestRepresentable(const planning::PlanRequest& request) {
  const planning::PlanRequest defaults;
  auto refuse = [](absl::string_view what) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " cannot be sent to a planner (the protocol reads it as the default)"));
  };
  if (request.seed == 0) return refuse("seed 0");
  if (request.timing.cycle_s == 0) return refuse("a cycle of 0");
  if (request.timing.velocity_scaling == 0) return refuse("velocity scaling 0");
  if (request.timing.acceleration_scaling == 0) return refuse("acceleration scaling 0");
  if (request.type == planning::PlanningType::kRrt) {
    if (request.rrt.step == 0) return refuse("RRT step 0");
    if (request.rrt.goal_distance_m == 0) return refuse("RRT goal distance 0");
    if (request.rrt.max_iterations == 0) return refuse("RRT Kmax 0");
  }
  if (request.type == planning::PlanningType::kConnect && request.connect.max_iterations == 0) {
    return refuse("a CONNECT iteration bound of 0");
  }
  if (request.constraint.has_value()) {
    if (request.constraint->tolerance_rad == 0) return refuse("a constraint tolerance of 0");
    if (request.constraint->tool_axis_E.isZero(0)) return refuse("a zero tool axis");
  }
  if (request.check_resolution != defaults.check_resolution) {
    return absl::InvalidArgumentError(absl::StrCat("check resolution ", request.check_resolution,
                                                   ": a planner always checks at ",
                                                   defaults.check_resolution));
  }
  if (request.rrt.motion_resolution != defaults.rrt.motion_resolution) {
    return absl::InvalidArgumentError(
        absl::StrCat("RRT motion resolution ", request.rrt.motion_resolution,
                     ": a planner always checks at ", defaults.rrt.motion_resolution));
  }
  const interpolation::CartesianLimits& c = request.cartesian;
  const interpolation::CartesianLimits d;
  if (c.max_linear_velocity != d.max_linear_velocity ||
      c.max_linear_acceleration != d.max_linear_acceleration ||
      c.max_angular_velocity != d.max_angular_velocity ||
      c.max_angular_acceleration != d.max_angular_acceleration) {
    return absl::InvalidArgumentError("Cartesian limits other than the defaults cannot be sent");
  }
  return absl::OkStatus();
}

void PlanRequestToProto(const planning::PlanRequest& request, const scene::Scene* scene,
                        const std::string& model_hash, const std::string& robot_hash,
                        v1::PlanRequest* out) {
  out->Clear();
  out->set_type(TypeToProto(request.type));
  JointsToProto(request.q_start, out->mutable_start()->mutable_values());
  if (request.q_goal.has_value()) {
    JointsToProto(*request.q_goal, out->mutable_goal_joints()->mutable_values());
  } else if (request.X_WE_goal.has_value()) {
    PoseToProto(*request.X_WE_goal, out->mutable_goal_pose());
  }
  if (request.p_W_via.has_value()) Vector3ToProto(*request.p_W_via, out->mutable_via_position_m());
  if (request.constraint.has_value()) {
    Vector3ToProto(request.constraint->tool_axis_E,
                   out->mutable_constraint()->mutable_tool_axis_e());
    out->mutable_constraint()->set_tolerance_rad(request.constraint->tolerance_rad);
  }
  out->set_seed(request.seed);
  if (scene != nullptr) SceneToProto(*scene, out->mutable_scene());
  out->set_model_hash(model_hash);
  out->set_robot_hash(robot_hash);
  out->set_velocity_scaling(request.timing.velocity_scaling);
  out->set_acceleration_scaling(request.timing.acceleration_scaling);
  out->set_cycle_s(request.timing.cycle_s);
  v1::RrtParameters* rrt = out->mutable_rrt();
  rrt->set_step(request.rrt.step);
  rrt->set_goal_distance_m(request.rrt.goal_distance_m);
  rrt->set_max_iterations(request.rrt.max_iterations);
  rrt->set_expansion(request.rrt.expansion == planning::ExpansionSet::kSingleJoint
                         ? v1::EXPANSION_SET_SINGLE_JOINT
                         : v1::EXPANSION_SET_ALL);
  rrt->set_max_candidates(request.rrt.max_candidates);
  rrt->set_skip_edge_checks(!request.rrt.check_edges);
  rrt->set_skip_verdict_memo(!request.rrt.memoize_verdicts);
  rrt->set_shortcut_iterations(request.shortcut_iterations == 0 ? -1 : request.shortcut_iterations);
  out->mutable_connect()->set_max_iterations(request.connect.max_iterations);
  out->mutable_connect()->set_range(request.connect.range);
}

void PlanStatsToProto(const planning::PlanStats& s, v1::PlanStats* out) {
  out->set_planning_time_s(s.planning_time_s);
  out->set_process_time_s(s.process_time_s);
  out->set_rrt_time_s(s.rrt_time_s);
  out->set_iterations(s.iterations);
  out->set_tree_size(s.tree_size);
  out->set_cd_queries(s.cd_queries);
  out->set_rrt_cd_queries(s.rrt_cd_queries);
  out->set_checker_calls(s.checker_calls);
  out->set_remote_calls(s.remote_calls);
  out->set_speculative_checks(s.speculative_checks);
  out->set_bytes_sent(s.bytes_sent);
  out->set_bytes_received(s.bytes_received);
  out->set_raw_path_waypoints(s.raw_path_waypoints);
  out->set_waypoints(s.waypoints);
}

planning::PlanStats PlanStatsFromProto(const v1::PlanStats& in) {
  planning::PlanStats s;
  s.planning_time_s = in.planning_time_s();
  s.process_time_s = in.process_time_s();
  s.rrt_time_s = in.rrt_time_s();
  s.iterations = in.iterations();
  s.tree_size = in.tree_size();
  s.cd_queries = in.cd_queries();
  s.rrt_cd_queries = in.rrt_cd_queries();
  s.checker_calls = in.checker_calls();
  s.remote_calls = in.remote_calls();
  s.speculative_checks = in.speculative_checks();
  s.bytes_sent = in.bytes_sent();
  s.bytes_received = in.bytes_received();
  s.raw_path_waypoints = in.raw_path_waypoints();
  s.waypoints = in.waypoints();
  return s;
}

void PlanResultToProto(const planning::PlanResult& result, double cycle_s, v1::PlanResponse* out) {
  TrajectoryToProto(result.trajectory, cycle_s, out->mutable_trajectory());
  out->clear_waypoints();
  for (const Eigen::VectorXd& q : result.waypoints) {
    JointsToProto(q, out->add_waypoints()->mutable_values());
  }
  JointsToProto(result.q_goal, out->mutable_goal()->mutable_values());
  PlanStatsToProto(result.stats, out->mutable_stats());
}

absl::StatusOr<planning::PlanResult> PlanResultFromProto(const v1::PlanResponse& in) {
  planning::PlanResult result;
  VRC_ASSIGN_OR_RETURN(result.trajectory, TrajectoryFromProto(in.trajectory()));
  const int n = static_cast<int>(result.trajectory.joint_names.size());
  for (int k = 0; k < in.waypoints_size(); ++k) {
    VRC_ASSIGN_OR_RETURN(Eigen::VectorXd q, JointsFromProto(in.waypoints(k).values(), n,
                                                            absl::StrCat("waypoints[", k, "]")));
    result.waypoints.push_back(std::move(q));
  }
  VRC_ASSIGN_OR_RETURN(result.q_goal, JointsFromProto(in.goal().values(), n, "goal.values"));
  result.stats = PlanStatsFromProto(in.stats());
  return result;
}

void PlanProgressToProto(const planning::RrtProgress& progress, double elapsed_s,
                         v1::PlanProgress* out) {
  out->set_iteration(progress.iteration);
  out->set_tree_size(progress.tree_size);
  out->set_cd_queries(progress.cd_queries);
  out->set_best_goal_distance_m(progress.best_goal_distance_m);
  out->set_elapsed_s(elapsed_s);
}

}  // namespace vrc::rpc
