// The planning part of the command line, shared by `hmi plan --local` and `hmi plan --planner`:
// flags for the planner's parameters, the request built from them, and the one JSON object a plan
// is reported as.
//
// JSON: {"success", "planning_time_s", "process_time_s", "tree_size", "collision_queries",
//        "iterations", "trajectory": {"joint_names", "cycle_s", "points": [{"time_from_start_s",
//        "positions", "velocities"}]}, "provenance": {"seed", "model_hash", "planner": {...}},
//        "error" (only when success is false)}
// A plan whose checker made remote calls (a planner on collisiond pods) also has
// "remote_calls", "speculative_checks", "bytes_sent" and "bytes_received". `hmi plan --local`
// and `hmi plan --planner` print the same object: the remote client converts the planner's
// response back to a PlanResult (rpc/plan_convert.h) and calls the same functions.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/planning/planner.h"

namespace vrc::cli {

struct PlannerFlags {
  std::string type = "ptp";
  uint64_t seed = 1;
  double step = 0.05;
  double goal_distance_m = 0.05;
  int max_iterations = 150000;
  int max_candidates = 0;
  std::string expansion = "all";  // all | single
  int shortcut_iterations = 200;
  double velocity_scaling = 1.0;
  double acceleration_scaling = 1.0;
  double cycle_ms = 25;
  double padding_m = 0.0;
  bool verdict_memo = true;  // RrtOptions::memoize_verdicts

  // --type, --seed, --step, --goal-distance, --kmax, --expansion, --shortcut-iterations,
  // --velocity-scaling, --acceleration-scaling, --cycle-ms, --padding, --verdict-memo.
  void Register(FlagSet* flags);
};

// The request for a problem and planner flags. INVALID_ARGUMENT naming the flag for bad values.
absl::StatusOr<planning::PlanRequest> BuildRequest(const Problem& problem,
                                                   const PlannerFlags& flags);

// The JSON object of one planning run (see the top of this file).
nlohmann::json PlanToJson(const planning::PlanRequest& request,
                          const absl::StatusOr<planning::PlanResult>& result,
                          const std::string& model_hash);

// A short human-readable summary of a run.
std::string PlanSummary(const Problem& problem, const planning::PlanRequest& request,
                        const absl::StatusOr<planning::PlanResult>& result);

}  // namespace vrc::cli
