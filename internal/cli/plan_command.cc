#include "internal/cli/plan_command.h"

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/common/status_macros.h"

namespace vrc::cli {
void PlannerFlags::Register(FlagSet* flags) {
  flags->Add("type", &type,
             "planning type: ptp | lin | circ | rrt (the paper's Alg. 1) | connect (the default: "
             "bidirectional joint-space search)");
  flags->Add("connect-iterations", &connect_iterations, "CONNECT: the iteration bound (1..100000)");
  flags->Add(
      "range", &range,
      "CONNECT: longest extension, joint-space L2 (rad; 0: a fifth of the limits' diagonal)");
  flags->Add("seed", &seed, "random seed (same seed, same plan)");
  flags->Add("step", &step, "RRT expansion step e (rad)");
  flags->Add("goal-distance", &goal_distance_m, "RRT d_goal (m, end-effector distance)");
  flags->Add("kmax", &max_iterations, "RRT Kmax, the iteration limit");
  flags->Add("max-candidates", &max_candidates,
             "RRT: candidates examined per expansion step, nearest first (0: all, as Alg. 1)");
  flags->Add("expansion", &expansion, "RRT expansion set: all (3^n-1) | single (2n)");
  flags->Add("shortcut-iterations", &shortcut_iterations, "RRT path shortcut attempts");
  flags->Add("velocity-scaling", &velocity_scaling, "fraction of the velocity limits, (0, 1]");
  flags->Add("acceleration-scaling", &acceleration_scaling,
             "fraction of the acceleration limits, (0, 1]");
  flags->Add("cycle-ms", &cycle_ms, "interpolation cycle of the returned trajectory (ms)");
  flags->Add("padding", &padding_m, "robot link padding for collision checks (m)");
  flags->Add("verdict-memo", &verdict_memo,
             "RRT: never ask the checker twice about a configuration or edge (false: every "
             "repeat is checked and counted, as Alg. 1 does; the plan is the same)");
}

absl::StatusOr<planning::PlanRequest> BuildRequest(const Problem& problem,
                                                   const PlannerFlags& flags) {
  planning::PlanRequest request;
  VRC_ASSIGN_OR_RETURN(request.type, planning::ParsePlanningType(flags.type));
  request.q_start = problem.q_start;
  request.q_goal = problem.q_goal;
  request.X_WE_goal = problem.X_WE_goal;
  request.p_W_via = problem.p_W_via;
  request.constraint = problem.constraint;
  request.seed = flags.seed;
  request.rrt.step = flags.step;
  request.rrt.goal_distance_m = flags.goal_distance_m;
  request.rrt.max_iterations = flags.max_iterations;
  if (flags.max_candidates < 0) return absl::InvalidArgumentError("--max-candidates must be >= 0");
  request.rrt.max_candidates = flags.max_candidates;
  if (flags.expansion == "all") {
    request.rrt.expansion = planning::ExpansionSet::kAllCombinations;
  } else if (flags.expansion == "single") {
    request.rrt.expansion = planning::ExpansionSet::kSingleJoint;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("--expansion: unknown '", flags.expansion, "' (all or single)"));
  }
  if (flags.shortcut_iterations < 0) {
    return absl::InvalidArgumentError("--shortcut-iterations must be >= 0");
  }
  request.shortcut_iterations = flags.shortcut_iterations;
  request.rrt.memoize_verdicts = flags.verdict_memo;
  request.connect.max_iterations = flags.connect_iterations;
  request.connect.range = flags.range;
  request.timing.cycle_s = flags.cycle_ms / 1000.0;
  request.timing.velocity_scaling = flags.velocity_scaling;
  request.timing.acceleration_scaling = flags.acceleration_scaling;
  return request;
}

std::string PlanSummary(const Problem& problem, const planning::PlanRequest& request,
                        const absl::StatusOr<planning::PlanResult>& result) {
  std::string out = absl::StrFormat("%s %s on %s (%d joints, seed %d)%s\n",
                                    absl::AsciiStrToUpper(planning::PlanningTypeName(request.type)),
                                    result.ok() ? "plan" : "planning failed", problem.name,
                                    problem.robot->num_positions(), request.seed,
                                    request.constraint.has_value() ? ", box kept level" : "");
  if (!result.ok()) {
    absl::StrAppend(&out, "  error: ", result.status().message(), "\n");
    return out;
  }
  const planning::PlanStats& s = result->stats;
  absl::StrAppendFormat(&out, "  planning time   %.3f s real, %.3f s process\n", s.planning_time_s,
                        s.process_time_s);
  if (request.type == planning::PlanningType::kRrt ||
      request.type == planning::PlanningType::kConnect) {
    absl::StrAppendFormat(&out, "  %-15s %.3f s, %d iterations, tree %d nodes\n",
                          request.type == planning::PlanningType::kRrt ? "RRT" : "CONNECT",
                          s.rrt_time_s, s.iterations, s.tree_size);
    absl::StrAppendFormat(&out, "  path            %d nodes, %d after shortcutting\n",
                          s.raw_path_waypoints, s.waypoints);
  }
  absl::StrAppendFormat(&out, "  CD queries      %d (%d in the search)\n", s.cd_queries,
                        s.rrt_cd_queries);
  if (s.remote_calls > 0) {
    absl::StrAppendFormat(&out, "  collision pods  %d calls, %d bytes sent, %d received\n",
                          s.remote_calls, s.bytes_sent, s.bytes_received);
  }
  absl::StrAppendFormat(&out, "  trajectory      %.3f s, %d points every %.0f ms\n",
                        result->trajectory.duration_s(), result->trajectory.points.size(),
                        request.timing.cycle_s * 1000);
  return out;
}

}  // namespace vrc::cli
