#include "internal/peers/ompl_planner.h"

#include <ompl/base/PlannerData.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <exception>

#include "absl/strings/str_cat.h"
#include "internal/planning/chain_kinematics.h"

namespace vrc::peers {
namespace ob = ompl::base;
namespace og = ompl::geometric;

const char* OmplAlgorithmName(OmplAlgorithm algorithm) {
  return algorithm == OmplAlgorithm::kRrt ? "ompl-rrt" : "ompl-rrtconnect";
}

bool SeedOmplOnce(uint64_t seed) {
  static bool seeded = false;
  if (seeded) return true;
  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed));
  seeded = true;
  return ompl::RNG::getSeed() == static_cast<std::uint_fast32_t>(seed);
}

absl::StatusOr<OmplResult> PlanWithOmpl(
    const model::RobotModel& robot, collision::CollisionChecker& checker,
    const Eigen::VectorXd& q_start, const Eigen::VectorXd& q_goal,
    const std::optional<planning::HorizontalConstraint>& constraint, const OmplOptions& options) {
  const int n = robot.num_positions();
  if (q_start.size() != n || q_goal.size() != n) {
    return absl::InvalidArgumentError(absl::StrCat("start and goal need ", n, " joints"));
  }
  try {
    auto space = std::make_shared<ob::RealVectorStateSpace>(n);
    ob::RealVectorBounds bounds(n);
    for (int j = 0; j < n; ++j) {
      bounds.setLow(j, robot.limits()[j].lower);
      bounds.setHigh(j, robot.limits()[j].upper);
    }
    space->setBounds(bounds);
    og::SimpleSetup setup(space);
    const uint64_t before = checker.stats().configurations;
    const Eigen::Vector3d axis_E =
        constraint.has_value() ? constraint->tool_axis_E.normalized() : Eigen::Vector3d::UnitZ();
    absl::Status checker_error;
    setup.setStateValidityChecker([&](const ob::State* state) {
      const auto* values = state->as<ob::RealVectorStateSpace::StateType>()->values;
      Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(values, n);
      if (constraint.has_value()) {
        Eigen::Vector3d p, axis;
        planning::CalcTipPositionAndAxis(robot, q, axis_E, &p, &axis);
        if (!constraint->IsSatisfiedByAxis(axis)) return false;
      }
      absl::StatusOr<bool> free = checker.IsConfigurationFree(q);
      if (!free.ok()) {
        checker_error = free.status();
        return false;
      }
      return *free;
    });
    // OMPL checks a motion every fraction * (space extent) of distance; the extent of a box space
    // is its diagonal, so this fraction keeps consecutive checks within motion_resolution.
    setup.getSpaceInformation()->setStateValidityCheckingResolution(
        std::min(1.0, options.motion_resolution / space->getMaximumExtent()));
    ob::ScopedState<> start(space), goal(space);
    for (int j = 0; j < n; ++j) {
      start[j] = q_start[j];
      goal[j] = q_goal[j];
    }
    setup.setStartAndGoalStates(start, goal);
    ob::PlannerPtr planner;
    if (options.algorithm == OmplAlgorithm::kRrt) {
      auto rrt = std::make_shared<og::RRT>(setup.getSpaceInformation());
      if (options.range > 0) rrt->setRange(options.range);
      planner = rrt;
    } else {
      auto connect = std::make_shared<og::RRTConnect>(setup.getSpaceInformation());
      if (options.range > 0) connect->setRange(options.range);
      planner = connect;
    }
    setup.setPlanner(planner);
    const ob::PlannerStatus status = setup.solve(options.time_limit_s);
    if (!checker_error.ok()) return checker_error;
    OmplResult result;
    result.solved = status == ob::PlannerStatus::EXACT_SOLUTION;
    ob::PlannerData data(setup.getSpaceInformation());
    setup.getPlannerData(data);
    result.tree_size = static_cast<int>(data.numVertices());
    if (result.solved) {
      for (const ob::State* s : setup.getSolutionPath().getStates()) {
        const auto* values = s->as<ob::RealVectorStateSpace::StateType>()->values;
        result.path.emplace_back(Eigen::Map<const Eigen::VectorXd>(values, n));
      }
    }
    result.cd_queries = checker.stats().configurations - before;
    return result;
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("OMPL failed: ", e.what()));
  }
}

}  // namespace vrc::peers
