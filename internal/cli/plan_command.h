// The planning part of the command line, shared by `hmi plan --local` and `hmi plan --planner`:
// flags for the planner's parameters, the request built from them, and a short summary of a run.
// The JSON object a plan is reported as is plan_json.h's. `hmi plan --local` and
// `hmi plan --planner` print the same summary and object: the remote client converts the
// planner's response back to a PlanResult (planner_service/plan_convert.h) and calls the same
// functions.
#pragma once

#include <string>

#include "absl/status/statusor.h"
#include "internal/cli/flags.h"
#include "internal/cli/problem.h"
#include "internal/planning/planner.h"

namespace vrc::cli {

struct PlannerFlags {
  std::string type = "connect";    // the default type (planning::PlanRequest's)
  int connect_iterations = 10000;  // ConnectOptions::max_iterations
  double range = 0;                // ConnectOptions::range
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
  // --velocity-scaling, --acceleration-scaling, --cycle-ms, --padding, --verdict-memo,
  // --connect-iterations, --range.
  void Register(FlagSet* flags);
};

// The request for a problem and planner flags. INVALID_ARGUMENT naming the flag for bad values.
absl::StatusOr<planning::PlanRequest> BuildRequest(const Problem& problem,
                                                   const PlannerFlags& flags);

// A short human-readable summary of a run.
std::string PlanSummary(const Problem& problem, const planning::PlanRequest& request,
                        const absl::StatusOr<planning::PlanResult>& result);

}  // namespace vrc::cli
