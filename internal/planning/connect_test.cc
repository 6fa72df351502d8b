#include "internal/planning/connect.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>

#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/planning/chain_kinematics.h"
#include "internal/planning/planner.h"
#include "internal/scene/scenario.h"
#include "internal/testing/test_robots.h"

namespace vrc::planning {
namespace {

using ::testing::HasSubstr;

// Every segment of `path` feasible at `resolution` on `checker` (constraint included).
void ExpectPathFeasible(const model::RobotModel& robot, collision::CollisionChecker& checker,
                        const std::vector<Eigen::VectorXd>& path,
                        const std::optional<HorizontalConstraint>& constraint, double resolution) {
  ASSERT_GE(path.size(), 2u);
  for (size_t k = 0; k + 1 < path.size(); ++k) {
    absl::StatusOr<bool> free =
        IsMotionFeasible(robot, checker, path[k], path[k + 1], constraint, resolution);
    ASSERT_TRUE(free.ok()) << free.status();
    EXPECT_TRUE(*free) << "segment " << k << " of " << path.size() - 1;
  }
}

class PickPlaceConnect : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    scenario_ = new scene::Scenario(vrc::testing::PickPlaceScenario());
    robot_ = vrc::testing::PickPlaceRobot(*scenario_).release();
  }
  static void TearDownTestSuite() {
    delete robot_;
    delete scenario_;
  }
  void SetUp() override {
    auto checker = collision::FclCollisionChecker::Create(*robot_, scenario_->scene);
    ASSERT_TRUE(checker.ok()) << checker.status();
    checker_ = *std::move(checker);
    // The independent judge of the paths: a checker of its own.
    validator_ = checker_->Clone();
  }
  HorizontalConstraint Level() const {
    return HorizontalConstraint{scenario_->horizontal.tool_axis_E,
                                scenario_->horizontal.tolerance_rad};
  }

  static inline scene::Scenario* scenario_ = nullptr;
  static inline model::RobotModel* robot_ = nullptr;
  std::unique_ptr<collision::FclCollisionChecker> checker_;
  std::unique_ptr<collision::CollisionChecker> validator_;
};

TEST_F(PickPlaceConnect, SolvesWithAPathFreeAtTheResolutionEndingAtTheGoal) {
  ASSERT_FALSE(*checker_->IsMotionFree(scenario_->q_start, scenario_->q_goal, 0.01))
      << "the direct move must collide, or the search is not tested";
  for (const std::optional<HorizontalConstraint>& constraint :
       {std::optional<HorizontalConstraint>(), std::optional<HorizontalConstraint>(Level())}) {
    SCOPED_TRACE(constraint.has_value() ? "Con=1" : "Con=0");
    ConnectOptions options;
    options.seed = 3;
    absl::StatusOr<ConnectResult> r =
        PlanConnect(*robot_, *checker_, scenario_->q_start, scenario_->q_goal, constraint, options);
    ASSERT_TRUE(r.ok()) << r.status();
    ASSERT_TRUE(r->solved);
    EXPECT_EQ(r->path.front(), scenario_->q_start);
    EXPECT_EQ(r->path.back(), scenario_->q_goal);
    ExpectPathFeasible(*robot_, *validator_, r->path, constraint, options.motion_resolution);
    EXPECT_GT(r->cd_queries, 0u);
    EXPECT_LE(r->path.size(), static_cast<size_t>(r->start_tree_size + r->goal_tree_size));
  }
}

// Through Plan: shortcut, time-parameterised, checked; the trajectory ends at the goal.
TEST_F(PickPlaceConnect, PlanGivesACheckedTrajectoryToTheGoal) {
  PlanRequest request;
  request.type = PlanningType::kConnect;
  request.q_start = scenario_->q_start;
  request.q_goal = scenario_->q_goal;
  request.constraint = Level();
  request.seed = 5;
  absl::StatusOr<PlanResult> r = Plan(*robot_, *checker_, request);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_FALSE(r->trajectory.points.empty());
  EXPECT_EQ(r->trajectory.points.front().positions, scenario_->q_start);
  EXPECT_TRUE(r->trajectory.points.back().positions.isApprox(scenario_->q_goal, 1e-12))
      << r->trajectory.points.back().positions.transpose();
  EXPECT_EQ(r->waypoints.front(), scenario_->q_start);
  EXPECT_EQ(r->waypoints.back(), scenario_->q_goal);
  ExpectPathFeasible(*robot_, *validator_, r->waypoints, request.constraint,
                     request.check_resolution);
  EXPECT_GT(r->stats.tree_size, 2);
  EXPECT_GT(r->stats.rrt_cd_queries, 0u);
  EXPECT_LE(r->stats.waypoints, r->stats.raw_path_waypoints);
}

TEST_F(PickPlaceConnect, SameSeedSamePathOtherSeedOtherPath) {
  ConnectOptions options;
  options.seed = 7;
  auto a =
      PlanConnect(*robot_, *checker_, scenario_->q_start, scenario_->q_goal, std::nullopt, options);
  auto b = PlanConnect(*robot_, *validator_, scenario_->q_start, scenario_->q_goal, std::nullopt,
                       options);
  ASSERT_TRUE(a.ok() && b.ok());
  ASSERT_TRUE(a->solved && b->solved);
  ASSERT_EQ(a->path.size(), b->path.size());
  for (size_t k = 0; k < a->path.size(); ++k) {
    // Bit for bit, not approximately.
    EXPECT_EQ(0,
              std::memcmp(a->path[k].data(), b->path[k].data(), sizeof(double) * a->path[k].size()))
        << "waypoint " << k;
  }
  EXPECT_EQ(a->cd_queries, b->cd_queries);
  EXPECT_EQ(a->iterations, b->iterations);
  options.seed = 8;
  auto c =
      PlanConnect(*robot_, *checker_, scenario_->q_start, scenario_->q_goal, std::nullopt, options);
  ASSERT_TRUE(c.ok() && c->solved);
  EXPECT_NE(a->path, c->path);
}

TEST_F(PickPlaceConnect, StartEqualToGoalIsTheOneMotion) {
  absl::StatusOr<ConnectResult> r =
      PlanConnect(*robot_, *checker_, scenario_->q_start, scenario_->q_start, std::nullopt, {});
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_TRUE(r->solved);
  EXPECT_EQ(r->iterations, 0);
  EXPECT_EQ(r->path.size(), 2u);
  PlanRequest request;
  request.type = PlanningType::kConnect;
  request.q_start = scenario_->q_start;
  request.q_goal = scenario_->q_start;
  absl::StatusOr<PlanResult> plan = Plan(*robot_, *checker_, request);
  ASSERT_TRUE(plan.ok()) << plan.status();
  EXPECT_EQ(plan->trajectory.points.back().positions, scenario_->q_start);
}

TEST_F(PickPlaceConnect, BadOptionsAreRefusedNamingTheValue) {
  auto plan = [&](ConnectOptions options) {
    return PlanConnect(*robot_, *checker_, scenario_->q_start, scenario_->q_goal, std::nullopt,
                       options);
  };
  ConnectOptions options;
  options.range = -1;
  EXPECT_EQ(plan(options).status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(plan(options).status().message(), "connect range must be >= 0, got -1");
  options = {};
  options.max_iterations = 0;
  EXPECT_EQ(plan(options).status().message(),
            "connect iteration bound must be in 1..100000, got 0");
  options.max_iterations = kMaxConnectIterations + 1;
  EXPECT_EQ(plan(options).status().code(), absl::StatusCode::kInvalidArgument);
  options = {};
  options.motion_resolution = 0;
  EXPECT_EQ(plan(options).status().message(), "motion resolution must be > 0, got 0");
  options = {};
  options.on_progress = [](const RrtProgress&) {};
  options.progress_every = 0;
  EXPECT_EQ(plan(options).status().message(), "progress_every must be >= 1, got 0");
  EXPECT_EQ(PlanConnect(*robot_, *checker_, scenario_->q_start, Eigen::VectorXd::Zero(2),
                        std::nullopt, {})
                .status()
                .message(),
            "start and goal need 6 joints, got 6 and 2");
  // Through Plan as well.
  PlanRequest request;
  request.type = PlanningType::kConnect;
  request.q_start = scenario_->q_start;
  request.q_goal = scenario_->q_goal;
  request.connect.range = std::nan("");
  absl::StatusOr<PlanResult> r = Plan(*robot_, *checker_, request);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("connect range must be >= 0, got nan"));
}

// The turn-rate bound skips samples; the verdict must be the one looking at every sample gives.
TEST_F(PickPlaceConnect, MotionKeepsConstraintAgreesWithEverySampleLooked) {
  // A tight tolerance, so that motions between two level ends often tilt too far on the way.
  HorizontalConstraint level = Level();
  level.tolerance_rad = 3 * M_PI / 180;
  Rng rng(17);
  int kept = 0, broken = 0;
  for (int trial = 0; trial < 400; ++trial) {
    // Both ends keep the constraint (so the end-first look cannot decide) and the motion is long
    // enough to leave it on the way.
    Eigen::VectorXd q0 = scenario_->q_start, q1;
    for (int j = 0; j < q0.size(); ++j) q0[j] += rng.Uniform(-0.05, 0.05);
    do {
      q1 = q0;
      for (int j = 0; j < q1.size(); ++j) q1[j] += rng.Uniform(-0.5, 0.5);
    } while (!level.IsSatisfied(robot_->CalcEndEffectorPose(q1)));
    const double resolution = trial % 2 == 0 ? 0.01 : 0.05;
    bool every = true;
    const int steps = collision::MotionSteps(q0, q1, resolution);
    Eigen::VectorXd q;
    for (int i = 1; i <= steps && every; ++i) {
      collision::MotionConfiguration(q0, q1, i, steps, &q);
      every = level.IsSatisfied(robot_->CalcEndEffectorPose(q));
    }
    EXPECT_EQ(MotionKeepsConstraint(*robot_, q0, q1, level, resolution), every)
        << "trial " << trial;
    (every ? kept : broken)++;
  }
  // Both answers occur, or the comparison says little.
  EXPECT_GT(kept, 20) << broken;
  EXPECT_GT(broken, 20) << kept;
}

TEST_F(PickPlaceConnect, ToolAxisWorldZAgreesWithTheFullForwardKinematics) {
  Rng rng(5);
  const Eigen::Vector3d axis_E = Eigen::Vector3d(0.2, -0.3, 1).normalized();
  for (int trial = 0; trial < 200; ++trial) {
    Eigen::VectorXd q(robot_->num_positions());
    for (int j = 0; j < q.size(); ++j) {
      q[j] = rng.Uniform(robot_->limits()[j].lower, robot_->limits()[j].upper);
    }
    Eigen::Vector3d p, axis;
    CalcTipPositionAndAxis(*robot_, q, axis_E, &p, &axis);
    EXPECT_NEAR(CalcToolAxisWorldZ(*robot_, q, axis_E), axis.z(), 1e-13) << q.transpose();
  }
}

TEST(ConnectType, ParsesAndNames) {
  EXPECT_EQ(*ParsePlanningType("connect"), PlanningType::kConnect);
  EXPECT_EQ(*ParsePlanningType("CONNECT"), PlanningType::kConnect);
  EXPECT_STREQ(PlanningTypeName(PlanningType::kConnect), "connect");
  EXPECT_THAT(ParsePlanningType("rrtconnect").status().message(),
              HasSubstr("expected ptp, lin, circ, rrt or connect"));
}

// The two-link arm with a thin post beside its base that link_1 hits at j1 = pi/2 whatever j2
// is: the goal (j1 = 2.5) is cut off from the start (j1 = 0) within the limits [-3, 3].
class EnclosedGoal : public ::testing::Test {
 protected:
  void SetUp() override {
    robot_ = std::make_unique<model::RobotModel>(vrc::testing::TwoLinkArm());
    scene_.objects.push_back(scene::Object{
        "post", geometry::Geometry{geometry::Box{Eigen::Vector3d(0.04, 0.04, 1.0)},
                                   Eigen::Isometry3d(Eigen::Translation3d(0, 0.2, 0))}});
    checker_ = *collision::FclCollisionChecker::Create(*robot_, scene_);
    start_ = Eigen::Vector2d(0, 0);
    goal_ = Eigen::Vector2d(2.5, 0);
    ASSERT_TRUE(*checker_->IsConfigurationFree(start_));
    ASSERT_TRUE(*checker_->IsConfigurationFree(goal_));
    for (double j2 : {-3.0, -1.0, 0.0, 1.0, 3.0}) {
      ASSERT_FALSE(*checker_->IsConfigurationFree(Eigen::Vector2d(M_PI / 2, j2))) << j2;
    }
  }

  std::unique_ptr<model::RobotModel> robot_;
  scene::Scene scene_;
  std::unique_ptr<collision::FclCollisionChecker> checker_;
  Eigen::VectorXd start_, goal_;
};

TEST_F(EnclosedGoal, EndsAtTheIterationBoundWithNotFoundNamingIt) {
  PlanRequest request;
  request.type = PlanningType::kConnect;
  request.q_start = start_;
  request.q_goal = goal_;
  request.connect.max_iterations = 200;
  absl::StatusOr<PlanResult> r = Plan(*robot_, *checker_, request);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(r.status().message(), HasSubstr("CONNECT found no path within 200 iterations"));
  absl::StatusOr<ConnectResult> raw =
      PlanConnect(*robot_, *checker_, start_, goal_, std::nullopt, request.connect);
  ASSERT_TRUE(raw.ok()) << raw.status();
  EXPECT_FALSE(raw->solved);
  EXPECT_EQ(raw->iterations, 200);
  EXPECT_GT(raw->start_tree_size, 1);
  EXPECT_GT(raw->goal_tree_size, 1);
}

TEST_F(EnclosedGoal, ShouldStopCancelsWithTheIterationsDone) {
  ConnectOptions options;
  int polls = 0;
  options.should_stop = [&] { return ++polls > 25; };
  int progress_calls = 0;
  options.progress_every = 10;
  options.on_progress = [&](const RrtProgress& p) {
    ++progress_calls;
    EXPECT_EQ(p.iteration % 10, 0);
    EXPECT_GE(p.tree_size, 2);
  };
  absl::StatusOr<ConnectResult> r =
      PlanConnect(*robot_, *checker_, start_, goal_, std::nullopt, options);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kCancelled);
  EXPECT_THAT(r.status().message(), HasSubstr("connect stopped after 25 iterations"));
  EXPECT_EQ(progress_calls, 2);
  // Through Plan: the RRT options' should_stop serves CONNECT too.
  PlanRequest request;
  request.type = PlanningType::kConnect;
  request.q_start = start_;
  request.q_goal = goal_;
  request.rrt.should_stop = [] { return true; };
  EXPECT_EQ(Plan(*robot_, *checker_, request).status().code(), absl::StatusCode::kCancelled);
}

// A goal outside the joint limits is refused by name, before any check.
TEST_F(EnclosedGoal, LimitsAreChecked) {
  absl::StatusOr<ConnectResult> r =
      PlanConnect(*robot_, *checker_, start_, Eigen::Vector2d(3.5, 0), std::nullopt, {});
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(r.status().message(), HasSubstr("goal"));
}

}  // namespace
}  // namespace vrc::planning
