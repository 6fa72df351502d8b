#include "internal/planner_service/cell.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <memory>
#include <vector>

#include "internal/common/clock.h"
#include "internal/testing/test_robots.h"

namespace vrc::planner {
namespace {

using ::testing::HasSubstr;
using ::testing::StartsWith;

// A trajectory through (t, q) samples of a two-joint arm.
interpolation::Trajectory Through(const std::vector<std::pair<double, Eigen::Vector2d>>& samples) {
  interpolation::Trajectory trajectory;
  for (const auto& [t, q] : samples) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = t;
    p.positions = q;
    trajectory.points.push_back(p);
  }
  return trajectory;
}

// Sampled every 10 ms from q0 to q1 in `duration_s`, linearly.
interpolation::Trajectory Line(const Eigen::Vector2d& q0, const Eigen::Vector2d& q1,
                               double duration_s) {
  std::vector<std::pair<double, Eigen::Vector2d>> samples;
  const int n = static_cast<int>(std::lround(duration_s / 0.01));
  for (int i = 0; i <= n; ++i) {
    const double s = static_cast<double>(i) / n;
    samples.emplace_back(i * 0.01, q0 + s * (q1 - q0));
  }
  return Through(samples);
}

// Two planar two-link arms (0.8 m reach along their x at q = 0) facing each other 1.2 m apart:
// stretched out, they overlap by 0.4 m.
class CellTest : public ::testing::Test {
 protected:
  CellTest() : cell_("table", /*padding_m=*/0, &clock_) {
    auto robot = std::make_shared<const model::RobotModel>(vrc::testing::TwoLinkArm());
    left_ = CellMember{"arm_left", robot, Eigen::Isometry3d::Identity()};
    Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
    X_WB.translation() = Eigen::Vector3d(1.2, 0, 0);
    X_WB.linear() = Eigen::AngleAxisd(M_PI, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    right_ = CellMember{"arm_right", robot, X_WB};
  }

  FakeClock clock_;
  Cell cell_;
  CellMember left_;
  CellMember right_;
  const Eigen::Vector2d stretched_{0, 0};
  const Eigen::Vector2d up_{M_PI / 2, 0};  // the left arm along +y, the right one along -y
};

TEST_F(CellTest, LinkPosesAreTheBasePoseTimesThoseAtTheIdentity) {
  const Eigen::Vector2d q(0.3, -0.7);
  std::vector<Eigen::Isometry3d> X_WL, X_BL;
  CellLinkPoses(right_, q, &X_WL);
  right_.robot->CalcLinkPoses(q, &X_BL);
  ASSERT_EQ(X_WL.size(), X_BL.size());
  for (size_t i = 0; i < X_WL.size(); ++i) {
    EXPECT_TRUE(X_WL[i].isApprox(right_.X_WB * X_BL[i], 1e-12)) << i;
  }
}

TEST_F(CellTest, TrajectoryPositionIsInterpolatedAndHeldAtTheEnds) {
  const interpolation::Trajectory t = Line(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 2), 1.0);
  EXPECT_TRUE(TrajectoryPositionAt(t, -1).isApprox(Eigen::Vector2d(0, 0)));
  EXPECT_TRUE(TrajectoryPositionAt(t, 0.255).isApprox(Eigen::Vector2d(0.255, 0.51)));
  EXPECT_TRUE(TrajectoryPositionAt(t, 5).isApprox(Eigen::Vector2d(1, 2)));
}

TEST_F(CellTest, CrossingMotionIsRefusedNamingThePairTheTimeAndTheLinks) {
  ASSERT_TRUE(cell_.Begin(left_, Line(stretched_, stretched_, 2.0)).ok());
  const absl::Status status = cell_.Begin(right_, Line(up_, stretched_, 1.0));
  EXPECT_EQ(status.code(), absl::StatusCode::kFailedPrecondition) << status;
  EXPECT_THAT(std::string(status.message()),
              StartsWith("robot arm_right would touch arm_left at t="));
  // At t = 0.93 s the right arm is 0.11 rad from stretched: its link_1 reaches x = 0.80, the end
  // of the left arm's link_2.
  EXPECT_THAT(std::string(status.message()),
              HasSubstr("at t=0.930 s (link_1 / link_2); arm_left's motion ends in 2.000 s"));
  // Refused: not registered, so the left arm's next motion is not checked against it.
  EXPECT_TRUE(cell_.Begin(left_, Line(stretched_, stretched_, 1.0)).ok());
  EXPECT_DOUBLE_EQ(cell_.OthersBusyFor("arm_left"), 0);
}

TEST_F(CellTest, MotionsThatDoNotCrossBothRun) {
  ASSERT_TRUE(cell_.Begin(left_, Line(up_, up_, 2.0)).ok());
  EXPECT_TRUE(cell_.Begin(right_, Line(up_, stretched_, 1.0)).ok());
  EXPECT_DOUBLE_EQ(cell_.OthersBusyFor("arm_left"), 1.0);
  EXPECT_DOUBLE_EQ(cell_.OthersBusyFor("arm_right"), 2.0);
}

TEST_F(CellTest, BothAreSampledAtTheSameTimes) {
  // The left arm swings out of the way in its first second; the right arm reaches in at once.
  const interpolation::Trajectory left = Line(stretched_, up_, 1.0);
  const interpolation::Trajectory right =
      Through({{0.0, up_}, {0.01, stretched_}, {0.5, stretched_}});
  ASSERT_TRUE(cell_.Begin(left_, left).ok());
  const absl::Status early = cell_.Begin(right_, right);
  EXPECT_THAT(std::string(early.message()), HasSubstr("at t=0.010 s"));
  EXPECT_THAT(std::string(early.message()), HasSubstr("arm_left's motion ends in 1.000 s"));
  clock_.Advance(std::chrono::milliseconds(999));  // the left arm is almost up (and rests there)
  EXPECT_TRUE(cell_.Begin(right_, right).ok());
}

TEST_F(CellTest, AnEndedMotionRestsWhereItEndedAndIsCheckedThere) {
  ASSERT_TRUE(cell_.Begin(left_, Line(stretched_, stretched_, 2.0)).ok());
  cell_.End("arm_left");
  EXPECT_DOUBLE_EQ(cell_.OthersBusyFor("arm_right"), 0);
  const absl::Status refused = cell_.Begin(right_, Line(up_, stretched_, 1.0));
  EXPECT_THAT(std::string(refused.message()), HasSubstr("; arm_left is at rest there"));
  // Stopped half-way up (0.5 s into its 1 s swing): it rests there, out of the way.
  ASSERT_TRUE(cell_.Begin(left_, Line(stretched_, up_ + up_, 1.0)).ok());
  clock_.Advance(std::chrono::milliseconds(500));
  cell_.End("arm_left");
  EXPECT_TRUE(cell_.Begin(right_, Line(up_, stretched_, 1.0)).ok());
}

TEST_F(CellTest, ARobotThatHasNotMovedIsCheckedWhereItIsMeasured) {
  int asked = 0;
  Eigen::VectorXd left_at = stretched_;
  absl::Status box_state;
  cell_.Join(left_, [&]() -> absl::StatusOr<Eigen::VectorXd> {
    ++asked;
    if (!box_state.ok()) return box_state;
    return left_at;
  });
  const absl::Status refused = cell_.Begin(right_, Line(up_, stretched_, 1.0));
  EXPECT_THAT(std::string(refused.message()), HasSubstr("; arm_left is at rest there"));
  EXPECT_EQ(asked, 1);
  left_at = up_;  // measured again at the next Begin
  EXPECT_TRUE(cell_.Begin(right_, Line(up_, stretched_, 1.0)).ok());
  EXPECT_EQ(asked, 2);
  box_state = absl::UnavailableError("box down");  // unknown: not checked
  left_at = stretched_;
  EXPECT_TRUE(cell_.Begin(right_, Line(up_, stretched_, 1.0)).ok());
  // Once it moves through the cell, the cell knows where it is.
  box_state = absl::OkStatus();
  ASSERT_TRUE(cell_.Begin(left_, Line(up_, up_, 0.1)).ok());
  cell_.End("arm_left");
  EXPECT_TRUE(cell_.Begin(right_, Line(up_, stretched_, 1.0)).ok());
  EXPECT_EQ(asked, 3);
}

TEST_F(CellTest, BadTrajectoriesAreInvalid) {
  EXPECT_EQ(cell_.Begin(left_, interpolation::Trajectory{}).code(),
            absl::StatusCode::kInvalidArgument);
  interpolation::Trajectory wrong = Line(up_, up_, 0.1);
  wrong.points[1].positions = Eigen::VectorXd::Zero(3);
  EXPECT_EQ(cell_.Begin(left_, wrong).code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace vrc::planner
