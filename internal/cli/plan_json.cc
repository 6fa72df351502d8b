#include "internal/cli/plan_json.h"

#include <cmath>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "internal/common/file.h"

namespace vrc::cli {
namespace {

std::vector<double> ToVector(const Eigen::VectorXd& v) { return {v.data(), v.data() + v.size()}; }

// p[key] as a vector (empty when absent); INVALID_ARGUMENT naming point k and the key.
absl::StatusOr<Eigen::VectorXd> Numbers(const nlohmann::json& p, const char* key, size_t k,
                                        absl::string_view path) {
  if (!p.contains(key)) return Eigen::VectorXd();
  const nlohmann::json& list = p[key];
  if (!list.is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(path, ": trajectory.points[", k, "].", key, " is not a list"));
  }
  Eigen::VectorXd out(static_cast<Eigen::Index>(list.size()));
  Eigen::Index j = 0;
  for (const nlohmann::json& v : list) {
    // JSON has no NaN: nlohmann writes one as null. It is read back as NaN so that the executor,
    // not the file reader, refuses it (naming point and joint).
    if (v.is_null()) {
      out[j++] = std::nan("");
    } else if (v.is_number()) {
      out[j++] = v.get<double>();
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": trajectory.points[", k, "].", key, " has a non-number"));
    }
  }
  return out;
}

}  // namespace

nlohmann::json PlanToJson(const planning::PlanRequest& request,
                          const absl::StatusOr<planning::PlanResult>& result,
                          const std::string& checker_hash) {
  nlohmann::json j;
  j["success"] = result.ok();
  nlohmann::json provenance;
  provenance["seed"] = request.seed;
  provenance["model_hash"] = checker_hash;
  provenance["planner"] = {
      {"type", planning::PlanningTypeName(request.type)},
      {"constraint", request.constraint.has_value() ? "horizontal" : "none"},
      {"constraint_tolerance_deg",
       request.constraint.has_value() ? request.constraint->tolerance_rad * 180 / M_PI : 0.0},
      {"e", request.rrt.step},
      {"d_goal", request.rrt.goal_distance_m},
      {"Kmax", request.rrt.max_iterations},
      {"max_candidates", request.rrt.max_candidates},
      {"expansion",
       request.rrt.expansion == planning::ExpansionSet::kAllCombinations ? "all" : "single"},
      {"shortcut_iterations", request.shortcut_iterations},
      {"verdict_memo", request.rrt.memoize_verdicts},
      {"connect_iterations", request.connect.max_iterations},
      {"connect_range", request.connect.range},
      {"check_resolution", request.check_resolution},
      {"cycle_s", request.timing.cycle_s},
      {"velocity_scaling", request.timing.velocity_scaling},
      {"acceleration_scaling", request.timing.acceleration_scaling}};
  j["provenance"] = provenance;
  if (!result.ok()) {
    j["error"] = absl::StrCat(absl::StatusCodeToString(result.status().code()), ": ",
                              result.status().message());
    return j;
  }
  const planning::PlanStats& s = result->stats;
  j["planning_time_s"] = s.planning_time_s;
  j["process_time_s"] = s.process_time_s;
  j["rrt_time_s"] = s.rrt_time_s;
  j["tree_size"] = s.tree_size;
  j["iterations"] = s.iterations;
  j["collision_queries"] = s.cd_queries;
  j["rrt_collision_queries"] = s.rrt_cd_queries;
  j["raw_path_waypoints"] = s.raw_path_waypoints;
  j["waypoints"] = s.waypoints;
  if (s.remote_calls > 0) {  // a planner checking on collisiond pods
    j["remote_calls"] = s.remote_calls;
    j["speculative_checks"] = s.speculative_checks;
    j["bytes_sent"] = s.bytes_sent;
    j["bytes_received"] = s.bytes_received;
  }
  nlohmann::json points = nlohmann::json::array();
  for (const auto& p : result->trajectory.points) {
    points.push_back({{"time_from_start_s", p.time_from_start_s},
                      {"positions", ToVector(p.positions)},
                      {"velocities", ToVector(p.velocities)}});
  }
  j["trajectory"] = {{"joint_names", result->trajectory.joint_names},
                     {"cycle_s", request.timing.cycle_s},
                     {"points", points}};
  return j;
}

absl::StatusOr<PlanFileTrajectory> ParsePlanTrajectory(absl::string_view text,
                                                       absl::string_view path) {
  const nlohmann::json doc = nlohmann::json::parse(text, nullptr, /*allow_exceptions=*/false);
  if (doc.is_discarded() || !doc.is_object()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": not a JSON object"));
  }
  if (doc.contains("success") && doc["success"].is_boolean() && !doc["success"].get<bool>()) {
    const std::string error = doc.contains("error") && doc["error"].is_string()
                                  ? doc["error"].get<std::string>()
                                  : "unknown error";
    return absl::FailedPreconditionError(
        absl::StrCat(path, ": the plan failed (", error, "): nothing to execute"));
  }
  const nlohmann::json& t = doc.contains("trajectory") ? doc["trajectory"] : doc;
  if (!t.is_object() || !t.contains("points") || !t["points"].is_array()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": no trajectory.points array"));
  }
  PlanFileTrajectory out;
  if (t.contains("joint_names")) {
    if (!t["joint_names"].is_array()) {
      return absl::InvalidArgumentError(absl::StrCat(path, ": trajectory.joint_names not a list"));
    }
    for (const nlohmann::json& name : t["joint_names"]) {
      if (!name.is_string()) {
        return absl::InvalidArgumentError(
            absl::StrCat(path, ": trajectory.joint_names has a non-string entry"));
      }
      out.trajectory.joint_names.push_back(name.get<std::string>());
    }
  }
  if (t.contains("cycle_s") && t["cycle_s"].is_number()) out.cycle_s = t["cycle_s"].get<double>();
  size_t k = 0;
  for (const nlohmann::json& p : t["points"]) {
    if (!p.is_object() || !p.contains("time_from_start_s") || !p["time_from_start_s"].is_number()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": trajectory.points[", k, "] has no time_from_start_s"));
    }
    interpolation::TrajectoryPoint point;
    point.time_from_start_s = p["time_from_start_s"].get<double>();
    absl::StatusOr<Eigen::VectorXd> positions = Numbers(p, "positions", k, path);
    if (!positions.ok()) return positions.status();
    absl::StatusOr<Eigen::VectorXd> velocities = Numbers(p, "velocities", k, path);
    if (!velocities.ok()) return velocities.status();
    absl::StatusOr<Eigen::VectorXd> accelerations = Numbers(p, "accelerations", k, path);
    if (!accelerations.ok()) return accelerations.status();
    point.positions = *std::move(positions);
    point.velocities = *std::move(velocities);
    point.accelerations = *std::move(accelerations);
    out.trajectory.points.push_back(std::move(point));
    ++k;
  }
  return out;
}

absl::StatusOr<PlanFileTrajectory> ReadPlanTrajectory(const std::string& path) {
  absl::StatusOr<std::string> text = ReadTextFile(path, "plan");
  if (!text.ok()) return absl::NotFoundError(absl::StrCat("cannot read ", path));
  return ParsePlanTrajectory(*text, path);
}

}  // namespace vrc::cli
