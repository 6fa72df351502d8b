#include "internal/collision/collision_checker.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "internal/testing/test_robots.h"

namespace vrc::collision {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

// A checker whose only obstacle is a band of the first joint: q[0] in (0.2, 0.3) collides.
// It counts the configurations its hook saw, to compare with what the base counts.
class BandChecker : public CollisionChecker {
 public:
  explicit BandChecker(const model::RobotModel* robot) : CollisionChecker(robot) {}
  std::string checker_hash() const override { return "band"; }
  int hook_configurations = 0;
  int hook_calls = 0;

 protected:
  absl::StatusOr<bool> DoIsConfigurationFree(const ConfigurationRef& q) override {
    ++hook_configurations;
    return !(q[0] > 0.2 && q[0] < 0.3);
  }
  absl::StatusOr<bool> DoIsLinkPoseFree(int, const Eigen::Isometry3d&) override {
    ++hook_calls;
    return true;
  }
  absl::StatusOr<bool> DoAreLinkPosesFree(absl::Span<const Eigen::Isometry3d>) override {
    ++hook_calls;
    return true;
  }
  absl::StatusOr<Contact> DoFindContact(const ConfigurationRef& q) override {
    ++hook_calls;
    if (q[0] > 0.2 && q[0] < 0.3) return Contact{"link_1", "band"};
    return Contact{};
  }
};

// Answers an expansion step whole with a fixed answer and count.
class WholeStepChecker final : public BandChecker {
 public:
  using BandChecker::BandChecker;
  bool answers_expansion_step_whole() const override { return true; }

 protected:
  absl::StatusOr<int> DoFirstFreeConfigurationWithMotion(const Eigen::VectorXd&, const BatchRef&,
                                                         double, std::vector<int>* blocked,
                                                         uint64_t* configurations) override {
    if (blocked != nullptr) blocked->push_back(0);
    *configurations = 42;
    return 1;
  }
};

// The two-joint planar arm (links base_link, link_1, link_2; joints j1, j2) behind a BandChecker.
class CollisionCheckerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<model::RobotModel> arm =
        model::RobotModel::LoadUrdfString(vrc::testing::PlanarArmUrdf(2), "/tmp");
    ASSERT_TRUE(arm.ok()) << arm.status();
    robot_ = std::make_unique<model::RobotModel>(*std::move(arm));
    checker_ = std::make_unique<BandChecker>(robot_.get());
  }
  std::unique_ptr<model::RobotModel> robot_;
  std::unique_ptr<BandChecker> checker_;
};

Eigen::MatrixXd Columns(std::initializer_list<double> q0) {
  Eigen::MatrixXd batch = Eigen::MatrixXd::Zero(2, static_cast<Eigen::Index>(q0.size()));
  Eigen::Index c = 0;
  for (double v : q0) batch(0, c++) = v;
  return batch;
}

TEST_F(CollisionCheckerTest, BatchAndFirstFreeCountWhatTheyExamine) {
  EXPECT_THAT(*checker_->AreConfigurationsFree(Columns({0.25, 0.1, 0.29})),
              ElementsAre(false, true, false));
  EXPECT_EQ(checker_->stats().configurations, 3u);
  EXPECT_EQ(*checker_->FirstFreeConfiguration(Columns({0.25, 0.26, 0.5, 0.0})), 2);
  EXPECT_EQ(checker_->stats().configurations, 6u) << "stops at the first free column";
  EXPECT_EQ(*checker_->FirstFreeConfiguration(Columns({0.25, 0.26})), -1);
  EXPECT_EQ(checker_->stats().configurations, 8u);
  EXPECT_EQ(checker_->hook_configurations, 8);
  EXPECT_EQ(checker_->stats().calls, 3u);
}

TEST_F(CollisionCheckerTest, MotionCountsSamplesUpToTheFirstContact) {
  const Eigen::Vector2d a(0.0, 0.0), b(0.5, 0.0), c(-0.5, 0.0);
  // Ten samples 0.05, 0.1, ..., 0.5; 0.2 is free (the band is open), 0.25 the first in it.
  EXPECT_FALSE(*checker_->IsMotionFree(a, b, 0.05));
  EXPECT_EQ(checker_->stats().configurations, 5u);
  EXPECT_TRUE(*checker_->IsMotionFree(a, c, 0.05));
  EXPECT_EQ(checker_->stats().configurations, 15u);
  EXPECT_EQ(checker_->stats().calls, 2u);
}

TEST_F(CollisionCheckerTest, FirstFreeWithMotionLoopsSearchesAndMotions) {
  const Eigen::Vector2d from(0.0, 0.0);
  // Column 0 collides, column 1 is free behind the band, column 2 is free with a free motion.
  std::vector<int> blocked = {9};
  EXPECT_EQ(
      *checker_->FirstFreeConfigurationWithMotion(from, Columns({0.25, 0.5, -0.1}), 0.05, &blocked),
      2);
  EXPECT_EQ(blocked, std::vector<int>{1});
  // Columns 0 and 1, five samples to the band, column 2 and its two samples.
  EXPECT_EQ(checker_->stats().configurations, 2u + 5u + 1u + 2u);
  EXPECT_EQ(checker_->stats().calls, 4u) << "two searches, two motions";
  EXPECT_EQ(*checker_->FirstFreeConfigurationWithMotion(from, Columns({0.25, 0.5}), 0.05, &blocked),
            -1);
  EXPECT_EQ(blocked, std::vector<int>{1});
}

TEST_F(CollisionCheckerTest, AWholeStepCountsOneCallAndItsConfigurations) {
  WholeStepChecker whole(robot_.get());
  std::vector<int> blocked = {5, 6};
  EXPECT_EQ(*whole.FirstFreeConfigurationWithMotion(Eigen::Vector2d::Zero(), Columns({0.25, 0.5}),
                                                    0.05, &blocked),
            1);
  EXPECT_EQ(blocked, std::vector<int>{0}) << "cleared before the hook";
  EXPECT_EQ(whole.stats().calls, 1u);
  EXPECT_EQ(whole.stats().configurations, 42u);
  EXPECT_EQ(whole.hook_configurations, 0);
}

TEST_F(CollisionCheckerTest, LinkQueriesAndContactsAreCountedAsDocumented) {
  EXPECT_TRUE(*checker_->IsLinkPoseFree(1, Eigen::Isometry3d::Identity()));
  std::vector<Eigen::Isometry3d> poses(robot_->num_links(), Eigen::Isometry3d::Identity());
  EXPECT_TRUE(*checker_->AreLinkPosesFree(poses));
  EXPECT_EQ(checker_->FindContact(Eigen::Vector2d(0.25, 0))->b, "band");
  EXPECT_EQ(checker_->stats().link_queries, 1u);
  EXPECT_EQ(checker_->stats().configurations, 1u);
  EXPECT_EQ(checker_->stats().calls, 2u) << "FindContact is not counted";
  EXPECT_EQ(checker_->hook_calls, 3);
}

void ExpectInvalid(const absl::Status& s, const std::string& message) {
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << s;
  EXPECT_THAT(s.message(), HasSubstr(message));
}

TEST_F(CollisionCheckerTest, BadInputIsRefusedBeforeAnyHookNamingTheValue) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  const Eigen::Vector2d q(0.1, 0.0);
  ExpectInvalid(checker_->IsConfigurationFree(Eigen::VectorXd::Zero(3)).status(),
                "configuration has 3 joint values, the robot has 2");
  ExpectInvalid(checker_->IsConfigurationFree(Eigen::Vector2d(0, nan)).status(),
                "configuration joint 'j2' is NaN");
  ExpectInvalid(checker_->FindContact(Eigen::Vector2d(inf, 0)).status(),
                "configuration joint 'j1' is inf");
  Eigen::MatrixXd batch = Columns({0.1, 0.5, 0.6});
  batch(1, 2) = nan;
  ExpectInvalid(checker_->FirstFreeConfiguration(batch).status(),
                "batch column 2 joint 'j2' is NaN");
  ExpectInvalid(checker_->AreConfigurationsFree(Eigen::MatrixXd(2, 0)).status(),
                "empty batch: at least one configuration is needed");
  ExpectInvalid(checker_->AreConfigurationsFree(Eigen::MatrixXd::Zero(3, 1)).status(),
                "batch has 3 joint rows, the robot has 2");
  ExpectInvalid(
      checker_->IsLinkPoseFree(robot_->num_links(), Eigen::Isometry3d::Identity()).status(),
      "link index 3 outside [0, 3)");
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = nan;
  ExpectInvalid(checker_->IsLinkPoseFree(0, bad).status(), "pose of link 0 is not finite");
  ExpectInvalid(checker_->AreLinkPosesFree({}).status(), "got 0 link poses, the robot has 3 links");
  ExpectInvalid(checker_->IsMotionFree(q, q, 0.0).status(),
                "motion max_step must be finite and > 0 (rad or m), got 0");
  ExpectInvalid(checker_->IsMotionFree(q, q, -1.0).status(), "got -1");
  ExpectInvalid(checker_->IsMotionFree(q, q, inf).status(), "got inf");
  ExpectInvalid(checker_->IsMotionFree(Eigen::Vector2d(nan, 0), q, 0.1).status(),
                "motion start joint 'j1' is NaN");
  ExpectInvalid(checker_->IsMotionFree(q, Eigen::VectorXd::Zero(1), 0.1).status(),
                "motion end has 1 joint values, the robot has 2");
  ExpectInvalid(
      checker_->FirstFreeConfigurationWithMotion(q, Columns({0.1}), 0.0, nullptr).status(),
      "motion max_step must be finite and > 0");
  ExpectInvalid(
      checker_
          ->FirstFreeConfigurationWithMotion(Eigen::VectorXd::Zero(1), Columns({0.1}), 0.1, nullptr)
          .status(),
      "motion start has 1 joint values");
  EXPECT_EQ(checker_->hook_configurations, 0);
  EXPECT_EQ(checker_->hook_calls, 0);
  EXPECT_EQ(checker_->stats().configurations, 0u);
  EXPECT_EQ(checker_->stats().link_queries, 0u);
}

}  // namespace
}  // namespace vrc::collision
