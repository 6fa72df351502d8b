// End to end: `hmi plan --local` on the bundled Pick & Place scenario, checked independently of
// the planner: the returned trajectory is reloaded from JSON and tested against the robot's
// limits, the workspace (at a finer resolution than the planner uses) and the constraint.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

#include "internal/collision/fcl_checker.h"
#include "internal/model/robot_model.h"
#include "internal/planning/constraint.h"
#include "internal/scene/scenario.h"
#include "internal/testing/service_process.h"
#include "internal/testing/test_robots.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

using testing::Exec;
using testing::ExecResult;

std::string Hmi() { return std::string(VRC_BINARY_DIR) + "/bin/hmi"; }
std::string ScenarioPath() {
  return std::string(VRC_BINARY_DIR) + "/share/vrc/scenarios/pick-place.yaml";
}

class PickPlaceEndToEnd : public ::testing::TestWithParam<bool> {};

TEST_P(PickPlaceEndToEnd, RrtTrajectoryIsFreeWithinLimitsAndKeepsTheBoxLevel) {
  const bool constrained = GetParam();
  const ExecResult run =
      Exec(Hmi() + " plan --local --scenario pick-place --type rrt --seed 4 --json" +
           (constrained ? " --constraint horizontal" : ""));
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  ASSERT_TRUE(j["success"].get<bool>());
  EXPECT_GT(j["tree_size"].get<int>(), 1);
  EXPECT_GT(j["collision_queries"].get<int>(), 0);
  EXPECT_EQ(j["provenance"]["seed"].get<int>(), 4);
  EXPECT_EQ(j["provenance"]["planner"]["Kmax"].get<int>(), 150000);

  auto scenario = scene::LoadScenarioFile(ScenarioPath());
  ASSERT_TRUE(scenario.ok()) << scenario.status();
  model::LoadOptions load;
  load.tip_link = scenario->tip_link;
  load.X_TipE = scenario->X_TipE;
  auto robot = model::RobotModel::LoadUrdfFile(scenario->robot_urdf, load);
  ASSERT_TRUE(robot.ok()) << robot.status();
  auto checker = collision::FclCollisionChecker::Create(*robot, scenario->scene);
  ASSERT_TRUE(checker.ok());
  EXPECT_EQ(j["provenance"]["model_hash"].get<std::string>(), (*checker)->checker_hash());

  const auto& points = j["trajectory"]["points"];
  ASSERT_GE(points.size(), 2u);
  const double cycle_s = j["trajectory"]["cycle_s"].get<double>();
  planning::HorizontalConstraint level{scenario->horizontal.tool_axis_E,
                                       scenario->horizontal.tolerance_rad};
  Eigen::VectorXd previous;
  double previous_t = -1;
  for (size_t k = 0; k < points.size(); ++k) {
    const std::vector<double> q_values = points[k]["positions"].get<std::vector<double>>();
    const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(q_values.data(), q_values.size());
    const double t = points[k]["time_from_start_s"].get<double>();
    EXPECT_NEAR(t, k * cycle_s, 1e-9) << "sampled every cycle";
    EXPECT_TRUE(robot->CheckConfiguration(q).ok()) << robot->CheckConfiguration(q);
    if (k == 0) {
      EXPECT_TRUE(q.isApprox(scenario->q_start, 1e-9));
    }
    if (k + 1 == points.size()) {
      EXPECT_TRUE(q.isApprox(scenario->q_goal, 1e-6));
    }
    if (k > 0) {
      for (int i = 0; i < q.size(); ++i) {
        EXPECT_LE(std::abs(q[i] - previous[i]) / (t - previous_t),
                  robot->limits()[i].max_velocity * (1 + 1e-6))
            << "joint " << i << " too fast at t=" << t;
      }
      // Four times finer than the planner's own check.
      EXPECT_TRUE(*(*checker)->IsMotionFree(previous, q, 0.0025)) << "collision near t=" << t;
      if (constrained) {
        const int steps = collision::MotionSteps(previous, q, 0.0025);
        for (int s = 1; s <= steps; ++s) {
          const Eigen::VectorXd qs = previous + (q - previous) * (double(s) / steps);
          EXPECT_TRUE(level.IsSatisfied(robot->CalcEndEffectorPose(qs)))
              << "box tilted " << level.TiltRad(robot->CalcEndEffectorPose(qs)) * 180 / M_PI
              << " deg near t=" << t;
        }
      }
    }
    previous = q;
    previous_t = t;
  }
}

INSTANTIATE_TEST_SUITE_P(Con, PickPlaceEndToEnd, ::testing::Values(false, true),
                         [](const ::testing::TestParamInfo<bool>& param) {
                           return param.param ? "Con1" : "Con0";
                         });

TEST(HmiPlanTest, SameSeedSamePlan) {
  const std::string cmd = Hmi() + " plan --local --scenario pick-place --type rrt --seed 9 --json";
  const ExecResult a = Exec(cmd), b = Exec(cmd);
  ASSERT_EQ(a.exit_code, 0);
  ASSERT_EQ(b.exit_code, 0);
  const nlohmann::json ja = nlohmann::json::parse(a.out), jb = nlohmann::json::parse(b.out);
  EXPECT_EQ(ja["trajectory"], jb["trajectory"]);
  EXPECT_EQ(ja["tree_size"], jb["tree_size"]);
  EXPECT_EQ(ja["collision_queries"], jb["collision_queries"]);
}

TEST(HmiPlanTest, StraightPtpThroughTheWallIsRefusedNamingThePair) {
  const ExecResult run =
      Exec(Hmi() + " plan --local --scenario pick-place --type ptp --json 2>/dev/null");
  EXPECT_EQ(run.exit_code, 1);
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_FALSE(j["success"].get<bool>());
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr("collides at t="));
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr(" vs "));
}

TEST(HmiPlanTest, BadInputExitsNonZeroWithAClearMessage) {
  struct Case {
    std::string args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {"--scenario pick-place --goal-joints 0,0,0,0,0", "has 5 values, the robot has 6 joints"},
      {"--scenario pick-place --goal-joints 0,0,0,0,0,nan", "'nan' is not a finite number"},
      {"--scenario pick-place --goal-joints 0,0,0,0,0,99", "goal: joint"},
      {"--scenario pick-place --type zigzag", "unknown planning type 'zigzag'"},
      {"--robot /nonexistent.urdf --start-joints 0 --goal-joints 0", "/nonexistent.urdf"},
      {"--scenario pick-place --goal-pose 5,5,5,0,0,0", "no collision-free IK solution"},
      {"--scenario no-such-scenario", "no-such-scenario"},
  };
  for (const Case& c : cases) {
    const ExecResult run = Exec(Hmi() + " plan --local --quiet " + c.args + " 2>&1");
    EXPECT_NE(run.exit_code, 0) << c.args;
    EXPECT_THAT(run.out, HasSubstr(c.message)) << c.args;
  }
}

// MoveIt's Panda (../shared/robots) from its SRDF: ready -> extended in free space with the fingers
// held open beyond their URDF limit, checked on a checker of our own with the same robot.
TEST(HmiPlanTest, PandaFromItsSrdfPlansBetweenNamedStates) {
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath();
  const std::string robot_flags = " --robot " + testing::PandaUrdfPath() + " --srdf " +
                                  testing::PandaSrdfPath() + " --group panda_arm --package-path " +
                                  testing::PandaRobotsDir();
  const std::string held = " --held-joints panda_finger_joint1=0.065,panda_finger_joint2=0.065";
  const ExecResult run = Exec(Hmi() + " plan --local" + robot_flags + held +
                              " --start-joints ready --goal-joints extended --type ptp --json");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  ASSERT_TRUE(j["success"].get<bool>()) << j.dump();
  EXPECT_EQ(j["trajectory"]["joint_names"].size(), 7u);

  auto robot = testing::LoadPanda("panda_arm",
                                  {{"panda_finger_joint1", 0.065}, {"panda_finger_joint2", 0.065}});
  ASSERT_TRUE(robot.ok()) << robot.status();
  auto checker = collision::FclCollisionChecker::Create(*robot, scene::Scene{});
  ASSERT_TRUE(checker.ok()) << checker.status();
  EXPECT_EQ(j["provenance"]["model_hash"].get<std::string>(), (*checker)->checker_hash());
  const auto& points = j["trajectory"]["points"];
  ASSERT_GE(points.size(), 2u);
  Eigen::VectorXd previous;
  for (size_t k = 0; k < points.size(); ++k) {
    const std::vector<double> v = points[k]["positions"].get<std::vector<double>>();
    const Eigen::VectorXd q = Eigen::Map<const Eigen::VectorXd>(v.data(), v.size());
    EXPECT_TRUE(robot->CheckConfiguration(q).ok()) << robot->CheckConfiguration(q);
    if (k == 0) {
      EXPECT_TRUE(q.isApprox(*robot->NamedConfiguration("ready"), 1e-9));
    }
    if (k + 1 == points.size()) {
      EXPECT_TRUE(q.isApprox(*robot->NamedConfiguration("extended"), 1e-6));
    }
    if (k > 0) {
      EXPECT_TRUE(*(*checker)->IsMotionFree(previous, q, 0.0025)) << "near point " << k;
    }
    previous = q;
  }

  // Held elsewhere (the default: closed), the model hash differs.
  const ExecResult closed = Exec(Hmi() + " plan --local" + robot_flags +
                                 " --start-joints ready --goal-joints extended --type ptp --json");
  ASSERT_EQ(closed.exit_code, 0) << closed.out;
  EXPECT_NE(nlohmann::json::parse(closed.out)["provenance"]["model_hash"],
            j["provenance"]["model_hash"]);

  const ExecResult bad = Exec(Hmi() + " plan --local --quiet" + robot_flags +
                              " --start-joints ready --goal-joints folded 2>&1");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_THAT(bad.out, HasSubstr("no group_state 'folded' of group 'panda_arm'"));
}

}  // namespace
}  // namespace vrc
