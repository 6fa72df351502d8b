#include "internal/interpolation/cartesian.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>

#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"

namespace vrc::interpolation {
namespace {

using ::testing::HasSubstr;

// A 6-dof arm: waist (z), shoulder (y), elbow (y), forearm roll (x), wrist pitch (y), tool roll
// (x); upper arm 0.5 m up, forearm 0.4 m forward, tool 0.1 m beyond the wrist.
constexpr char kArmUrdf[] = R"(<?xml version="1.0"?>
<robot name="arm6">
  <link name="base_link"/>
  <link name="link1"/> <link name="link2"/> <link name="link3"/>
  <link name="link4"/> <link name="link5"/> <link name="link6"/>
  <joint name="a1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0 0 0.3" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2.0" effort="100"/>
  </joint>
  <joint name="a2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0 0.1" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="1.5" effort="100"/>
  </joint>
  <joint name="a3" type="revolute">
    <parent link="link2"/><child link="link3"/>
    <origin xyz="0 0 0.5" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.5" upper="2.5" velocity="2.0" effort="100"/>
  </joint>
  <joint name="a4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.3 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" velocity="3.0" effort="100"/>
  </joint>
  <joint name="a5" type="revolute">
    <parent link="link4"/><child link="link5"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" velocity="3.0" effort="100"/>
  </joint>
  <joint name="a6" type="revolute">
    <parent link="link5"/><child link="link6"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" velocity="4.0" effort="100"/>
  </joint>
</robot>
)";

Eigen::VectorXd Vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

double RotationError(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a.transpose() * b).angle();
}

class CartesianTest : public ::testing::Test {
 protected:
  void SetUp() override {
    auto model = model::RobotModel::LoadUrdfString(kArmUrdf, "/tmp");
    ASSERT_TRUE(model.ok()) << model.status();
    model_ = std::make_unique<model::RobotModel>(*std::move(model));
    ASSERT_EQ(model_->num_positions(), 6);
    q_start_ = Vec({0.1, 0.3, 0.6, 0.2, 0.8, 0.1});
    X_start_ = model_->CalcEndEffectorPose(q_start_);
  }

  // A goal reached from the start by a translation and a rotation about a fixed axis.
  Eigen::Isometry3d Goal(const Eigen::Vector3d& translation, double angle) const {
    Eigen::Isometry3d X = X_start_;
    X.translation() += translation;
    X.linear() = Eigen::AngleAxisd(angle, Eigen::Vector3d(1, 2, -1).normalized()) * X.linear();
    return X;
  }

  void ExpectEndsAt(const Trajectory& t, const Eigen::Isometry3d& X_WE_goal) const {
    const Eigen::Isometry3d X_end = model_->CalcEndEffectorPose(t.points.back().positions);
    EXPECT_LT((X_end.translation() - X_WE_goal.translation()).norm(), 1e-6);
    EXPECT_LT(RotationError(X_end.linear(), X_WE_goal.linear()), 1e-6);
    EXPECT_EQ(t.points.front().positions, q_start_);
  }

  void ExpectWholeCycles(const Trajectory& t, double cycle_s) const {
    for (size_t k = 0; k < t.points.size(); ++k) {
      EXPECT_NEAR(t.points[k].time_from_start_s, static_cast<double>(k) * cycle_s, 1e-12);
    }
  }

  // Largest TCP speed between consecutive samples.
  double MaxTcpSpeed(const Trajectory& t) const {
    double v = 0;
    for (size_t k = 1; k < t.points.size(); ++k) {
      const double dt = t.points[k].time_from_start_s - t.points[k - 1].time_from_start_s;
      const Eigen::Vector3d p1 = model_->CalcEndEffectorPose(t.points[k].positions).translation();
      const Eigen::Vector3d p0 =
          model_->CalcEndEffectorPose(t.points[k - 1].positions).translation();
      v = std::max(v, (p1 - p0).norm() / dt);
    }
    return v;
  }

  std::unique_ptr<model::RobotModel> model_;
  Eigen::VectorXd q_start_;
  Eigen::Isometry3d X_start_;
};

TEST_F(CartesianTest, LinStaysOnTheLineAndEndsAtTheGoal) {
  const Eigen::Isometry3d goal = Goal(Eigen::Vector3d(0.1, -0.15, 0.05), 0.3);
  const TimingOptions options{0.025, 1.0, 1.0};
  const CartesianLimits limits;
  auto traj = PlanLin(*model_, q_start_, goal, options, limits);
  ASSERT_TRUE(traj.ok()) << traj.status();
  ASSERT_GT(traj->points.size(), 10u);
  ExpectEndsAt(*traj, goal);
  ExpectWholeCycles(*traj, options.cycle_s);
  EXPECT_EQ(traj->joint_names, model_->joint_names());
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, model_->limits()).ok())
      << CheckTrajectoryLimits(*traj, model_->limits());

  const Eigen::Vector3d a = X_start_.translation();
  const Eigen::Vector3d direction = (goal.translation() - a).normalized();
  const double length = (goal.translation() - a).norm();
  double max_deviation = 0;
  double previous_along = -1;
  for (const auto& p : traj->points) {
    const Eigen::Vector3d tcp = model_->CalcEndEffectorPose(p.positions).translation();
    const double along = (tcp - a).dot(direction);
    max_deviation = std::max(max_deviation, (tcp - a - along * direction).norm());
    EXPECT_GE(along, previous_along - 1e-9);  // moves forward only
    EXPECT_LE(along, length + 1e-9);
    previous_along = along;
  }
  EXPECT_LT(max_deviation, 1e-4);
  EXPECT_LE(MaxTcpSpeed(*traj), limits.max_linear_velocity * (1 + 1e-6));
  // The translation (0.19 m at 0.25 m/s, 1 m/s^2) or rotation (0.3 rad at 1 rad/s, 4 rad/s^2)
  // decides; here translation: d/v + v/a = 0.7483 + 0.25 = 1.0 s, rounded up to cycles.
  EXPECT_NEAR(traj->duration_s(), length / 0.25 + 0.25, options.cycle_s + 1e-9);
}

TEST_F(CartesianTest, LinRotationOnlyAndScaling) {
  const Eigen::Isometry3d goal = Goal(Eigen::Vector3d::Zero(), 0.8);
  const TimingOptions options{0.01, 0.5, 0.5};
  auto traj = PlanLin(*model_, q_start_, goal, options);
  ASSERT_TRUE(traj.ok()) << traj.status();
  ExpectEndsAt(*traj, goal);
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, ScaleLimits(model_->limits(), options)).ok());
  // TCP stays put.
  for (const auto& p : traj->points) {
    EXPECT_LT(
        (model_->CalcEndEffectorPose(p.positions).translation() - X_start_.translation()).norm(),
        1e-4);
  }
  // Rotation decides: 0.8 rad at 0.5 rad/s and 2 rad/s^2 -> 1.6 + 0.25 s.
  EXPECT_NEAR(traj->duration_s(), 0.8 / 0.5 + 0.5 / 2.0, options.cycle_s + 1e-9);
}

TEST_F(CartesianTest, LinSlowsDownForJointLimits) {
  // Very generous Cartesian limits: the joints must set the pace.
  const CartesianLimits fast{3.0, 30.0, 10.0, 100.0};
  const Eigen::Isometry3d goal = Goal(Eigen::Vector3d(0.2, 0.25, -0.1), 0.5);
  const TimingOptions options{0.025, 0.5, 0.5};
  auto traj = PlanLin(*model_, q_start_, goal, options, fast);
  ASSERT_TRUE(traj.ok()) << traj.status();
  ExpectEndsAt(*traj, goal);
  const auto scaled = ScaleLimits(model_->limits(), options);
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, scaled).ok()) << CheckTrajectoryLimits(*traj, scaled);
  const double cartesian_only = 0.35 / 1.5 + 1.5 / 15.0;  // what the TCP limits alone allow
  EXPECT_GT(traj->duration_s(), 1.5 * cartesian_only);
}

TEST_F(CartesianTest, LinZeroMotionIsOnePoint) {
  auto traj = PlanLin(*model_, q_start_, X_start_, TimingOptions{});
  ASSERT_TRUE(traj.ok()) << traj.status();
  ASSERT_EQ(traj->points.size(), 1u);
  EXPECT_EQ(traj->points[0].positions, q_start_);
}

TEST_F(CartesianTest, LinUnreachableGoalIsRefused) {
  Eigen::Isometry3d goal = X_start_;
  goal.translation() += Eigen::Vector3d(2.0, 0, 0);
  auto traj = PlanLin(*model_, q_start_, goal, TimingOptions{});
  EXPECT_EQ(traj.status().code(), absl::StatusCode::kNotFound) << traj.status();
  EXPECT_THAT(std::string(traj.status().message()), HasSubstr("LIN: no IK solution at t="));
}

TEST_F(CartesianTest, LinBadInputs) {
  const Eigen::Isometry3d goal = Goal(Eigen::Vector3d(0.05, 0, 0), 0);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto code_and_text = [](const absl::StatusOr<Trajectory>& r, const std::string& text) {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(text));
  };
  code_and_text(PlanLin(*model_, Vec({0, 0, 0}), goal, {}), "LIN start has 3 entries");
  code_and_text(PlanLin(*model_, Vec({0, 0, nan, 0, 0, 0}), goal, {}), "'a3' = nan");
  code_and_text(PlanLin(*model_, Vec({0, 0, 0, 0, 2.5, 0}), goal, {}),
                "joint 'a5' = 2.5 outside [-2, 2]");
  Eigen::Isometry3d bad = goal;
  bad.translation().x() = nan;
  code_and_text(PlanLin(*model_, q_start_, bad, {}), "LIN goal pose is not finite");
  bad = goal;
  bad.linear() *= 2;
  code_and_text(PlanLin(*model_, q_start_, bad, {}), "not a rotation matrix");
  code_and_text(PlanLin(*model_, q_start_, goal, {0, 1, 1}), "cycle_s = 0");
  code_and_text(PlanLin(*model_, q_start_, goal, {0.025, 0, 1}), "velocity_scaling = 0");
  code_and_text(PlanLin(*model_, q_start_, goal, {}, {0.25, -1, 1, 4}),
                "CartesianLimits.max_linear_acceleration = -1");
  code_and_text(PlanLin(*model_, q_start_, goal, {}, {0.25, 1, nan, 4}),
                "CartesianLimits.max_angular_velocity = nan");
}

TEST_F(CartesianTest, CircStaysOnTheCircleAndPassesTheVia) {
  // An arc in a tilted plane: start, via and goal on a circle of radius 0.12 m.
  const Eigen::Vector3d p0 = X_start_.translation();
  const Eigen::Vector3d e1 = Eigen::Vector3d(1, 1, 0).normalized();
  const Eigen::Vector3d e2 = Eigen::Vector3d(0, 0.3, 1).normalized().cross(e1).normalized();
  const double r = 0.12;
  const Eigen::Vector3d centre = p0 - r * e1;
  auto on_circle = [&](double phi) {
    return centre + r * (std::cos(phi) * e1 + std::sin(phi) * e2);
  };
  const Eigen::Vector3d via = on_circle(0.9);
  Eigen::Isometry3d goal = X_start_;
  goal.translation() = on_circle(2.0);
  goal.linear() = Eigen::AngleAxisd(0.4, Eigen::Vector3d::UnitZ()) * goal.linear();

  const TimingOptions options{0.01, 1.0, 1.0};
  const CartesianLimits limits;
  auto traj = PlanCirc(*model_, q_start_, via, goal, options, limits);
  ASSERT_TRUE(traj.ok()) << traj.status();
  ExpectEndsAt(*traj, goal);
  ExpectWholeCycles(*traj, options.cycle_s);
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, model_->limits()).ok())
      << CheckTrajectoryLimits(*traj, model_->limits());
  const Eigen::Vector3d normal = e1.cross(e2);
  double max_deviation = 0, closest_to_via = 1e9, previous_phi = -1;
  for (const auto& p : traj->points) {
    const Eigen::Vector3d tcp = model_->CalcEndEffectorPose(p.positions).translation() - centre;
    const double out_of_plane = std::abs(tcp.dot(normal));
    const double radial = std::abs((tcp - tcp.dot(normal) * normal).norm() - r);
    max_deviation = std::max(max_deviation, std::hypot(out_of_plane, radial));
    closest_to_via = std::min(closest_to_via, (tcp + centre - via).norm());
    const double phi = std::atan2(tcp.dot(e2), tcp.dot(e1));
    EXPECT_GE(phi, previous_phi - 1e-6);  // from the start through the via to the goal
    previous_phi = phi;
  }
  EXPECT_LT(max_deviation, 1e-4);
  EXPECT_LT(closest_to_via, limits.max_linear_velocity * options.cycle_s);
  EXPECT_LE(MaxTcpSpeed(*traj), limits.max_linear_velocity * (1 + 1e-6));
  // Arc length 0.24 m at 0.25 m/s: about a second plus the ramps.
  EXPECT_GT(traj->duration_s(), 2 * r / 0.25);
}

TEST_F(CartesianTest, CircBadGeometry) {
  const Eigen::Vector3d p0 = X_start_.translation();
  Eigen::Isometry3d goal = X_start_;
  goal.translation() += Eigen::Vector3d(0.1, 0, 0);
  auto expect_invalid = [](const absl::StatusOr<Trajectory>& r, const std::string& text) {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(text));
  };
  expect_invalid(PlanCirc(*model_, q_start_, p0 + Eigen::Vector3d(0.05, 0, 0), goal, {}),
                 "collinear");
  expect_invalid(PlanCirc(*model_, q_start_, p0 + Eigen::Vector3d(0.2, 0, 0), goal, {}),
                 "collinear");
  expect_invalid(PlanCirc(*model_, q_start_, p0, goal, {}), "via point coincides with the start");
  expect_invalid(PlanCirc(*model_, q_start_, goal.translation(), goal, {}),
                 "via point coincides with the goal");
  expect_invalid(PlanCirc(*model_, q_start_, p0 + Eigen::Vector3d(0, 0.1, 0), X_start_, {}),
                 "goal coincides with the start");
  expect_invalid(PlanCirc(*model_, q_start_,
                          Eigen::Vector3d(std::numeric_limits<double>::infinity(), 0, 0), goal, {}),
                 "via point is not finite");
}

TEST_F(CartesianTest, LinNearWristSingularitySlowsDown) {
  // Wrist pitch a5 near 0: a small reorientation needs a large swing of a4 and a6.
  const Eigen::VectorXd q_start = Vec({0.1, 0.3, 0.6, -1.2, 0.05, 1.2});
  const Eigen::VectorXd q_goal = Vec({0.1, 0.3, 0.6, 1.2, 0.05, -1.2});
  const Eigen::Isometry3d goal = model_->CalcEndEffectorPose(q_goal);
  const TimingOptions options;
  auto traj = PlanLin(*model_, q_start, goal, options);
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, model_->limits()).ok())
      << CheckTrajectoryLimits(*traj, model_->limits());
  EXPECT_LT((traj->points.back().positions - q_goal).cwiseAbs().maxCoeff(), 1e-4);
  // The TCP limits alone would allow about 0.1 s; a4 must turn 2.4 rad at <= 3 rad/s.
  EXPECT_GT(traj->duration_s(), 2.4 / 3.0);
  const Eigen::Vector3d a = model_->CalcEndEffectorPose(q_start).translation();
  const Eigen::Vector3d b = goal.translation();
  for (const auto& p : traj->points) {
    const Eigen::Vector3d tcp = model_->CalcEndEffectorPose(p.positions).translation();
    const double along = std::clamp((tcp - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    EXPECT_LT((tcp - (a + along * (b - a))).norm(), 1e-4);
  }
}

TEST_F(CartesianTest, LinThroughWristSingularityIsValidOrRefused) {
  // Whatever the IK does here, the result is a trajectory within the limits or a clear error.
  const Eigen::VectorXd q_start = Vec({0.1, 0.3, 0.6, 0.0, 0.2, 0.0});
  const Eigen::VectorXd q_goal = Vec({0.1, 0.3, 0.6, 0.0, -0.2, 0.5});
  auto traj = PlanLin(*model_, q_start, model_->CalcEndEffectorPose(q_goal), TimingOptions{});
  if (traj.ok()) {
    EXPECT_TRUE(CheckTrajectoryLimits(*traj, model_->limits()).ok());
  } else {
    EXPECT_TRUE(absl::IsNotFound(traj.status()) || absl::IsFailedPrecondition(traj.status()))
        << traj.status();
    EXPECT_THAT(std::string(traj.status().message()), HasSubstr("LIN: "));
    EXPECT_THAT(std::string(traj.status().message()), HasSubstr(" at t="));
  }
}

TEST(CartesianBranchJumpTest, LinAcrossTheSeamOfAContinuousJointIsRefused) {
  // With a continuous waist the model's IK wraps a1 into [-pi, pi]: a LIN that turns the waist
  // through pi needs a1 to jump by 2 pi in one cycle.
  std::string urdf = kArmUrdf;
  const std::string revolute = R"(<joint name="a1" type="revolute">)";
  urdf.replace(urdf.find(revolute), revolute.size(), R"(<joint name="a1" type="continuous">)");
  auto model = model::RobotModel::LoadUrdfString(urdf, "/tmp");
  ASSERT_TRUE(model.ok()) << model.status();
  const Eigen::VectorXd q_start = Vec({2.9, 0.3, 0.6, 0.2, 0.8, 0.1});
  const Eigen::VectorXd q_goal = Vec({-2.9, 0.3, 0.6, 0.2, 0.8, 0.1});  // 0.48 rad further on
  auto traj = PlanLin(*model, q_start, model->CalcEndEffectorPose(q_goal), TimingOptions{});
  EXPECT_EQ(traj.status().code(), absl::StatusCode::kFailedPrecondition) << traj.status();
  EXPECT_THAT(std::string(traj.status().message()), HasSubstr("LIN: IK branch jump at t="));
  EXPECT_THAT(std::string(traj.status().message()), HasSubstr("joint 'a1'"));
  // Away from the seam the same motion is fine.
  const Eigen::VectorXd q_a = Vec({0.2, 0.3, 0.6, 0.2, 0.8, 0.1});
  const Eigen::VectorXd q_b = Vec({0.68, 0.3, 0.6, 0.2, 0.8, 0.1});
  auto ok = PlanLin(*model, q_a, model->CalcEndEffectorPose(q_b), TimingOptions{});
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_TRUE(CheckTrajectoryLimits(*ok, model->limits()).ok());
}

}  // namespace
}  // namespace vrc::interpolation
