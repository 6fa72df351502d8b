// The plan file: the one JSON object a planning run is reported as (`hmi plan --json` prints it,
// `--out` writes it) and the reader of its trajectory (`hmi execute` plays it). Both ends of the
// file live here, so that what one writes the other reads.
//
// JSON: {"success", "planning_time_s", "process_time_s", "rrt_time_s", "tree_size",
//        "iterations", "collision_queries", "rrt_collision_queries", "raw_path_waypoints",
//        "waypoints", "trajectory": {"joint_names", "cycle_s", "points": [{"time_from_start_s",
//        "positions", "velocities"}]}, "provenance": {"seed", "model_hash", "planner": {...}},
//        "error" (only when success is false)}
// A plan whose checker made remote calls (a planner on collisiond pods) also has
// "remote_calls", "speculative_checks", "bytes_sent" and "bytes_received".
//
// Thread-safety: pure functions.
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/interpolation/trajectory.h"
#include "internal/planning/planner.h"

namespace vrc::cli {

// The JSON object of one planning run (see the top of this file). `checker_hash` goes to
// provenance.model_hash.
nlohmann::json PlanToJson(const planning::PlanRequest& request,
                          const absl::StatusOr<planning::PlanResult>& result,
                          const std::string& checker_hash);

// A trajectory read from a plan file, with the cycle it was sampled at (0 when the file has no
// cycle_s).
struct PlanFileTrajectory {
  interpolation::Trajectory trajectory;
  double cycle_s = 0;
};

// The trajectory of a plan file's text: the "trajectory" object of PlanToJson's output, or that
// object alone. `path` names the file in messages. Reads what the file says without judging it
// against a robot (the executor does): missing velocities or accelerations stay empty vectors,
// a JSON null among the numbers (nlohmann's spelling of NaN) becomes NaN, so that the machine
// box refuses it and names point and joint.
// Errors: INVALID_ARGUMENT naming the path and the field for text that is not a JSON object, no
// trajectory.points list, a point without time_from_start_s, a non-list or non-number entry;
// FAILED_PRECONDITION for a plan whose "success" is false (nothing to execute), quoting its
// error.
absl::StatusOr<PlanFileTrajectory> ParsePlanTrajectory(absl::string_view text,
                                                       absl::string_view path);
// The same for a file: NOT_FOUND "cannot read PATH" when it cannot be read.
absl::StatusOr<PlanFileTrajectory> ReadPlanTrajectory(const std::string& path);

}  // namespace vrc::cli
