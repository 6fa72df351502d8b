#include "internal/planning/rrt.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "internal/collision/fcl_checker.h"
#include "internal/common/rng.h"
#include "internal/scene/scenario.h"
#include "internal/testing/test_robots.h"

namespace vrc::planning {
namespace {

using ::testing::HasSubstr;

class TwoJointWorld : public ::testing::Test {
 protected:
  void SetUp() override {
    robot_ = std::make_unique<model::RobotModel>(vrc::testing::TwoLinkArm());
    scene_ = vrc::testing::PillarInFront();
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

// Kmax bounds the tree's memory (one node per iteration at most): a larger one is refused up
// front, naming the bound.
TEST_F(TwoJointWorld, KmaxAboveTheMemoryBoundIsRefused) {
  RrtOptions options;
  options.max_iterations = 2'147'483'647;
  auto result = PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(result.status().message(),
            "RRT Kmax must be in 1..1000000 (the tree's memory bound), got 2147483647");
  options.max_iterations = 0;
  EXPECT_EQ(PlanRrt(*robot_, *checker_, start_, goal_, std::nullopt, options).status().code(),
            absl::StatusCode::kInvalidArgument);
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

// PlanRrt with the verdict memo and without it, each on its own clone of the checker. The memo may
// only save checker work: the same search (tree, path, iterations), and every configuration it
// answered is one the run without it sent to the checker.
void ExpectMemoChangesOnlyTheQueries(const model::RobotModel& robot,
                                     const collision::FclCollisionChecker& checker,
                                     const Eigen::VectorXd& start, const Eigen::VectorXd& goal,
                                     const std::optional<HorizontalConstraint>& constraint,
                                     RrtOptions options) {
  options.memoize_verdicts = true;
  auto on_checker = checker.Clone();
  absl::StatusOr<RrtResult> on = PlanRrt(robot, *on_checker, start, goal, constraint, options);
  options.memoize_verdicts = false;
  auto off_checker = checker.Clone();
  absl::StatusOr<RrtResult> off = PlanRrt(robot, *off_checker, start, goal, constraint, options);
  ASSERT_TRUE(on.ok()) << on.status();
  ASSERT_TRUE(off.ok()) << off.status();
  EXPECT_EQ(on->solved, off->solved);
  EXPECT_EQ(on->path, off->path);
  EXPECT_EQ(on->tree_size, off->tree_size);
  EXPECT_EQ(on->iterations, off->iterations);
  EXPECT_EQ(off->cd_memo_hits, 0u);
  EXPECT_EQ(off->edge_memo_hits, 0u);
  // Repeats happen in every one of these searches (a node is q_near more than once).
  EXPECT_GT(on->cd_memo_hits, 0u);
  EXPECT_LT(on->cd_queries, off->cd_queries);
  if (options.check_edges) {
    // Each edge answered by the memo saved at least one configuration more.
    EXPECT_GE(off->cd_queries - on->cd_queries - on->cd_memo_hits, on->edge_memo_hits);
    EXPECT_EQ(off->cd_queries - on->cd_queries - on->cd_memo_hits > 0, on->edge_memo_hits > 0);
  } else {
    EXPECT_EQ(on->cd_queries + on->cd_memo_hits, off->cd_queries);
    EXPECT_EQ(on->edge_memo_hits, 0u);
  }
}

TEST_F(TwoJointWorld, VerdictMemoBuildsTheSameTreeWithFewerQueries) {
  for (bool check_edges : {false, true}) {
    for (uint64_t seed : {3, 5}) {
      for (int max_candidates : {0, 3}) {
        SCOPED_TRACE(::testing::Message() << "check_edges " << check_edges << " seed " << seed
                                          << " max_candidates " << max_candidates);
        RrtOptions options;
        options.check_edges = check_edges;
        options.seed = seed;
        options.max_candidates = max_candidates;
        ExpectMemoChangesOnlyTheQueries(*robot_, *checker_, start_, goal_, std::nullopt, options);
        // Whole trees: never stop early.
        options.goal_distance_m = 1e-9;
        options.max_iterations = 400;
        ExpectMemoChangesOnlyTheQueries(*robot_, *checker_, start_, goal_, std::nullopt, options);
      }
    }
  }
}

// Three joints between two pillars, so that candidates of every kind (limits, collision, edges)
// are rejected and the lattice has room for repeats from different nodes.
TEST(ThreeJointWorld, VerdictMemoBuildsTheSameTreeWithFewerQueries) {
  model::LoadOptions load;
  load.X_TipE = Eigen::Translation3d(0.4, 0, 0);
  auto robot = model::RobotModel::LoadUrdfString(vrc::testing::PlanarArmUrdf(3), "/tmp", load);
  ASSERT_TRUE(robot.ok()) << robot.status();
  scene::Scene scene;
  for (const auto& [name, y] : {std::pair{"left", 0.45}, std::pair{"right", -0.45}}) {
    scene.objects.push_back(scene::Object{
        name, geometry::Geometry{geometry::Box{Eigen::Vector3d(0.15, 0.15, 0.3)},
                                 Eigen::Isometry3d(Eigen::Translation3d(0.7, y, 0))}});
  }
  auto checker = collision::FclCollisionChecker::Create(*robot, scene);
  ASSERT_TRUE(checker.ok()) << checker.status();
  const Eigen::Vector3d start(1.2, -0.3, -0.4), goal(-1.2, 0.3, 0.4);
  ASSERT_TRUE(*(*checker)->IsConfigurationFree(start));
  ASSERT_TRUE(*(*checker)->IsConfigurationFree(goal));
  ASSERT_FALSE(*(*checker)->IsMotionFree(start, goal, 0.01)) << "the direct move must collide";
  for (ExpansionSet expansion : {ExpansionSet::kAllCombinations, ExpansionSet::kSingleJoint}) {
    for (bool check_edges : {false, true}) {
      SCOPED_TRACE(::testing::Message()
                   << "single joint " << (expansion == ExpansionSet::kSingleJoint)
                   << " check_edges " << check_edges);
      RrtOptions options;
      options.expansion = expansion;
      options.check_edges = check_edges;
      options.seed = 7;
      options.max_iterations = 3000;
      ExpectMemoChangesOnlyTheQueries(*robot, **checker, start, goal, std::nullopt, options);
      options.goal_distance_m = 1e-9;
      options.max_iterations = 600;
      ExpectMemoChangesOnlyTheQueries(*robot, **checker, start, goal, std::nullopt, options);
    }
  }
}

// The bundled Pick & Place cell (6 joints, 104k-triangle meshes), free and with the box kept level
// (whose edges are checked against the constraint too).
TEST(PickPlace, VerdictMemoBuildsTheSameTreeWithFewerQueries) {
  const auto scenario = std::make_unique<scene::Scenario>(vrc::testing::PickPlaceScenario());
  const std::unique_ptr<model::RobotModel> robot = vrc::testing::PickPlaceRobot(*scenario);
  auto checker = collision::FclCollisionChecker::Create(*robot, scenario->scene);
  ASSERT_TRUE(checker.ok()) << checker.status();
  const HorizontalConstraint level{scenario->horizontal.tool_axis_E,
                                   scenario->horizontal.tolerance_rad};
  for (const std::optional<HorizontalConstraint>& constraint :
       {std::optional<HorizontalConstraint>(), std::optional<HorizontalConstraint>(level)}) {
    SCOPED_TRACE(constraint.has_value() ? "Con=1" : "Con=0");
    RrtOptions options;
    options.seed = 2;
    options.max_iterations = 300;
    ExpectMemoChangesOnlyTheQueries(*robot, **checker, scenario->q_start, scenario->q_goal,
                                    constraint, options);
  }
}

// CD queries after `iterations` iterations, from the progress callback (the search is then
// stopped, so it never needs to end by itself).
uint64_t QueriesAfter(const model::RobotModel& robot, collision::CollisionChecker& checker,
                      const Eigen::VectorXd& start, const Eigen::VectorXd& goal, RrtOptions options,
                      int iterations) {
  uint64_t queries = 0;
  options.progress_every = iterations;
  options.on_progress = [&](const RrtProgress& p) { queries = p.cd_queries; };
  int polls = 0;
  options.should_stop = [&] { return ++polls > iterations; };
  absl::StatusOr<RrtResult> result = PlanRrt(robot, checker, start, goal, std::nullopt, options);
  EXPECT_EQ(result.status().code(), absl::StatusCode::kCancelled);
  return queries;
}

// Seven joints with limits of +-1e6 rad: with the largest Kmax (1e6) their lattice coordinates
// need 21 bits each, which do not pack into a 128-bit key, so there is no memo. With a Kmax of
// 1000 (which bounds them to 11 bits) the same search has one.
TEST(SevenJointWorld, NoMemoWhenTheLatticeDoesNotPack) {
  std::string urdf = vrc::testing::PlanarArmUrdf(7);
  for (size_t at = urdf.find("lower=\"-3\" upper=\"3\""); at != std::string::npos;
       at = urdf.find("lower=\"-3\" upper=\"3\"")) {
    urdf.replace(at, 20, "lower=\"-1e6\" upper=\"1e6\"");
  }
  model::LoadOptions load;
  load.X_TipE = Eigen::Translation3d(0.4, 0, 0);
  auto robot = model::RobotModel::LoadUrdfString(urdf, "/tmp", load);
  ASSERT_TRUE(robot.ok()) << robot.status();
  ASSERT_EQ(robot->limits()[6].upper, 1e6);
  scene::Scene scene;
  scene.objects.push_back(scene::Object{
      "pillar", geometry::Geometry{geometry::Box{Eigen::Vector3d(0.2, 0.2, 0.3)},
                                   Eigen::Isometry3d(Eigen::Translation3d(1.2, -0.5, 0))}});
  auto checker = collision::FclCollisionChecker::Create(*robot, scene);
  ASSERT_TRUE(checker.ok()) << checker.status();
  const Eigen::VectorXd start = Eigen::VectorXd::Constant(7, 0.3);
  const Eigen::VectorXd goal = Eigen::VectorXd::Constant(7, -0.3);
  ASSERT_TRUE(*(*checker)->IsConfigurationFree(start));
  RrtOptions options;
  for (int max_iterations : {kMaxRrtIterations, 1000}) {
    SCOPED_TRACE(::testing::Message() << "Kmax " << max_iterations);
    options.max_iterations = max_iterations;
    options.memoize_verdicts = true;
    const uint64_t on = QueriesAfter(*robot, **checker, start, goal, options, 300);
    options.memoize_verdicts = false;
    const uint64_t off = QueriesAfter(*robot, **checker, start, goal, options, 300);
    EXPECT_GT(off, 0u);
    if (max_iterations > 1000) {
      EXPECT_EQ(on, off);
    } else {
      EXPECT_LT(on, off);
    }
  }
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
