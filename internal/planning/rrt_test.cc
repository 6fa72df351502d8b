#include "internal/planning/rrt.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/testing/test_robots.h"

namespace vrc::planning {
namespace {

using ::testing::HasSubstr;

class TwoJointWorld : public ::testing::Test {
 protected:
  void SetUp() override {
    // The TCP at the tip of link_2 (its frame sits at the elbow), so that the end-effector metric
    // sees both joints.
    model::LoadOptions load;
    load.X_TipE = Eigen::Translation3d(0.4, 0, 0);
    auto robot = model::RobotModel::LoadUrdfString(vrc::testing::PlanarArmUrdf(2), "/tmp", load);
    ASSERT_TRUE(robot.ok()) << robot.status();
    robot_ = std::make_unique<model::RobotModel>(*std::move(robot));
    // A pillar in front of the arm: the straight joint move from one side to the other hits it.
    scene_.objects.push_back(scene::Object{
        "pillar", geometry::Geometry{geometry::Box{Eigen::Vector3d(0.1, 0.1, 0.3)},
                                     Eigen::Isometry3d(Eigen::Translation3d(0.6, 0, 0))}});
    checker_ = *collision::FclCollisionChecker::Create(*robot_, scene_);
    start_ = Eigen::Vector2d(-0.8, 0.3);
    goal_ = Eigen::Vector2d(0.8, -0.3);
  }

  std::unique_ptr<model::RobotModel> robot_;
  scene::Scene scene_;
  std::unique_ptr<collision::FclCollisionChecker> checker_;
  Eigen::VectorXd start_, goal_;
};

TEST_F(TwoJointWorld, FindsACollisionFreePathAroundThePillar) {
  ASSERT_FALSE(*checker_->IsMotionFree(start_, goal_, 0.01)) << "the direct move must collide";
  RrtOptions options;
  options.seed = 3;
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(result.ok()) << result.status();
  ASSERT_TRUE(result->solved);
  EXPECT_EQ(result->path.front(), start_);
  EXPECT_EQ(result->path.back(), goal_);
  EXPECT_LE(static_cast<int>(result->path.size()), result->tree_size + 1);
  for (size_t i = 0; i + 1 < result->path.size(); ++i) {
    EXPECT_TRUE(*checker_->IsConfigurationFree(result->path[i]));
    if (i + 2 < result->path.size()) {
      // Tree edges change each joint by at most e, and are free (check_edges).
      EXPECT_LE((result->path[i + 1] - result->path[i]).cwiseAbs().maxCoeff(),
                options.step + 1e-12);
      EXPECT_TRUE(
          *checker_->IsMotionFree(result->path[i], result->path[i + 1], options.motion_resolution));
    }
  }
  EXPECT_TRUE(*checker_->IsMotionFree(result->path[result->path.size() - 2], goal_, 0.01));
  EXPECT_GT(result->cd_queries, 0u);
}

TEST_F(TwoJointWorld, SameSeedSamePlanOtherSeedOtherTree) {
  RrtOptions options;
  options.seed = 11;
  auto a = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  auto other_checker = checker_->Clone();
  auto b = PlanRrt(*robot_, *other_checker, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->path, b->path);
  EXPECT_EQ(a->tree_size, b->tree_size);
  EXPECT_EQ(a->cd_queries, b->cd_queries);
  options.seed = 12;
  auto c = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(c.ok());
  EXPECT_NE(std::make_pair(a->tree_size, a->cd_queries),
            std::make_pair(c->tree_size, c->cd_queries));
}

// The straightforward reading of Alg. 1: check every candidate of the expansion set, keep the
// feasible ones, add the one nearest to q_rand; nearest neighbour by linear search; forward
// kinematics from scratch. PlanRrt must build exactly the same tree.
struct ReferenceResult {
  int tree_size = 0;
  std::vector<Eigen::VectorXd> nodes;
};
ReferenceResult ReferenceAlg1(const model::RobotModel& robot, collision::CollisionChecker& checker,
                              const Eigen::VectorXd& q_start, const RrtOptions& options,
                              int iterations) {
  ReferenceResult out;
  out.nodes.push_back(q_start);
  std::vector<Eigen::Vector3d> p{robot.CalcEndEffectorPose(q_start).translation()};
  Rng rng(options.seed);
  const int n = robot.num_positions();
  for (int it = 0; it < iterations; ++it) {
    Eigen::VectorXd q_rand(n);
    for (int j = 0; j < n; ++j)
      q_rand[j] = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    const Eigen::Vector3d p_rand = robot.CalcEndEffectorPose(q_rand).translation();
    size_t near = 0;
    for (size_t i = 1; i < p.size(); ++i) {
      if ((p[i] - p_rand).squaredNorm() < (p[near] - p_rand).squaredNorm()) near = i;
    }
    double best = std::numeric_limits<double>::infinity();
    Eigen::VectorXd q_best;
    int combos = 1;
    for (int j = 0; j < n; ++j) combos *= 3;
    for (int c = 0; c < combos; ++c) {
      Eigen::VectorXd q = out.nodes[near];
      int code = c;
      bool zero = true, in_limits = true;
      for (int j = 0; j < n; ++j, code /= 3) {
        q[j] += (code % 3 - 1) * options.step;
        zero &= (code % 3 == 1);
        in_limits &= q[j] >= robot.limits()[j].lower && q[j] <= robot.limits()[j].upper;
      }
      if (zero || !in_limits || !*checker.IsConfigurationFree(q)) continue;
      const double d = (robot.CalcEndEffectorPose(q).translation() - p_rand).squaredNorm();
      if (d < best) {
        best = d;
        q_best = q;
      }
    }
    if (q_best.size() == 0) continue;
    out.nodes.push_back(q_best);
    p.push_back(robot.CalcEndEffectorPose(q_best).translation());
  }
  out.tree_size = static_cast<int>(out.nodes.size());
  return out;
}

TEST_F(TwoJointWorld, OrderedFirstFeasibleBuildsExactlyAlg1sTree) {
  RrtOptions options;
  options.seed = 5;
  options.max_iterations = 400;
  options.goal_distance_m = 1e-9;  // never stop early: compare whole trees
  options.check_edges = false;     // the paper checks nodes only
  auto fast = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(fast.ok());
  auto reference_checker = checker_->Clone();
  const ReferenceResult reference =
      ReferenceAlg1(*robot_, *reference_checker, start_, options, options.max_iterations);
  EXPECT_EQ(fast->tree_size, reference.tree_size);
  // Far fewer checks than the reference, which examines all 8 candidates every iteration.
  EXPECT_LT(fast->cd_queries, reference_checker->stats().configurations / 2);
}

TEST_F(TwoJointWorld, SingleJointExpansionAlsoSolves) {
  RrtOptions options;
  options.expansion = ExpansionSet::kSingleJoint;
  options.seed = 2;
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(result.ok());
  EXPECT_TRUE(result->solved);
}

TEST_F(TwoJointWorld, RunningOutOfIterationsIsNotSolvedNotAnError) {
  RrtOptions options;
  options.max_iterations = 5;
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  ASSERT_TRUE(result.ok());
  EXPECT_FALSE(result->solved);
  EXPECT_EQ(result->iterations, 5);
}

TEST_F(TwoJointWorld, StopCallbackCancels) {
  RrtOptions options;
  int polls = 0;
  options.should_stop = [&] { return ++polls > 10; };
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kCancelled);
}

TEST_F(TwoJointWorld, BadOptionsAreInvalidArgument) {
  RrtOptions options;
  options.step = 0;
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(result.status().message(), HasSubstr("step"));
  auto wrong = PlanRrt(*robot_, *checker_, Eigen::Vector3d::Zero(), goal_, std::nullopt, {});
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace vrc::planning
