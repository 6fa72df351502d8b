// OMPL's planners on our problem and our collision checker: the reference a user would otherwise
// pick, run beside Alg. 1 in the same benchmark. Validity = joint limits (the state space bounds),
// the constraint, then the checker; motions are checked by OMPL's discrete motion validator at
// the given resolution.
#pragma once

#include <Eigen/Core>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/collision/collision_checker.h"
#include "internal/model/robot_model.h"
#include "internal/planning/constraint.h"

namespace vrc::peers {

enum class OmplAlgorithm { kRrt, kRrtConnect };

struct OmplOptions {
  OmplAlgorithm algorithm = OmplAlgorithm::kRrtConnect;
  double time_limit_s = 60;
  // Largest joint change between checked configurations of a motion (rad); OMPL's
  // longest-valid-segment fraction is derived from it.
  double motion_resolution = 0.01;
  // OMPL's RRT range (max extension, in joint-space distance); 0: OMPL's default.
  double range = 0;
};

struct OmplResult {
  bool solved = false;  // an exact solution
  std::vector<Eigen::VectorXd> path;
  int tree_size = 0;  // vertices in the planner data (both trees for RRTConnect)
  uint64_t cd_queries = 0;
};

// Seeds OMPL's process-wide generator. OMPL allows this once, before its first random draw;
// later runs in the process then follow one fixed sequence. Returns false if too late.
bool SeedOmplOnce(uint64_t seed);

// Errors: INVALID_ARGUMENT for wrong sizes; INTERNAL when OMPL throws (caught here).
absl::StatusOr<OmplResult> PlanWithOmpl(
    const model::RobotModel& robot, collision::CollisionChecker& checker,
    const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
    const std::optional<planning::HorizontalConstraint>& constraint, const OmplOptions& options);

const char* OmplAlgorithmName(OmplAlgorithm algorithm);

}  // namespace vrc::peers
