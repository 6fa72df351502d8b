#include "internal/machine/trajectory_player.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "internal/interpolation/ptp.h"

namespace vrc::machine {
namespace {

using ::testing::HasSubstr;

const std::vector<model::JointLimits> kLimits = {{-2, 2, 1, 2}, {-1.5, 1.5, 0.8, 1.6}};
const std::vector<std::string> kNames = {"a1", "a2"};
constexpr double kCycle = 0.025;

interpolation::Trajectory Ptp(double cycle_s, Eigen::VectorXd from, Eigen::VectorXd to) {
  interpolation::TimingOptions options;
  options.cycle_s = cycle_s;
  absl::StatusOr<interpolation::Trajectory> t =
      interpolation::PlanPtp(kLimits, kNames, from, to, options);
  EXPECT_TRUE(t.ok()) << t.status();
  return *t;
}

// Largest |second difference| / dt^2 per joint over a sequence of setpoints, relative to the
// joint's acceleration limit, starting and ending at rest.
double MaxRelativeAcceleration(const std::vector<Eigen::VectorXd>& q, double dt) {
  double worst = 0;
  Eigen::VectorXd v_prev = Eigen::VectorXd::Zero(q[0].size());
  for (size_t k = 1; k <= q.size(); ++k) {
    const Eigen::VectorXd v =
        k < q.size() ? Eigen::VectorXd((q[k] - q[k - 1]) / dt) : Eigen::VectorXd::Zero(q[0].size());
    for (Eigen::Index i = 0; i < v.size(); ++i) {
      worst = std::max(worst, std::abs(v[i] - v_prev[i]) / dt /
                                  kLimits[static_cast<size_t>(i)].max_acceleration);
    }
    v_prev = v;
  }
  return worst;
}

TEST(ValidateForPlaybackTest, AcceptsAPtpAndAResampledOne) {
  EXPECT_TRUE(ValidateForPlayback(Ptp(kCycle, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1)),
                                  kLimits, kCycle)
                  .ok());
  // Sampled every 10 ms, played every 25 ms.
  const absl::Status s = ValidateForPlayback(
      Ptp(0.01, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1)), kLimits, kCycle);
  EXPECT_TRUE(s.ok()) << s;
}

TEST(ValidateForPlaybackTest, RefusesATrajectoryThatDoesNotEndAtRest) {
  interpolation::Trajectory t;
  t.joint_names = kNames;
  for (int k = 0; k < 4; ++k) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = k * kCycle;
    // Accelerates at 1.6 rad/s^2 and stops dead after 3 cycles.
    const double tt = k * kCycle;
    p.positions = Eigen::Vector2d(0.8 * tt * tt, 0);
    p.velocities = Eigen::Vector2d(1.6 * tt, 0);
    p.accelerations = Eigen::Vector2d(1.6, 0);
    t.points.push_back(p);
  }
  const absl::Status s = ValidateForPlayback(t, kLimits, kCycle);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(),
              HasSubstr("holding the last point (t=0.0750 s): joint 'a1' acceleration"));
  EXPECT_THAT(s.message(), HasSubstr("a trajectory must end at rest"));
}

TEST(TrajectoryPlayerTest, FullSpeedPlaysTheStoredPointsExactly) {
  const interpolation::Trajectory t =
      Ptp(kCycle, Eigen::Vector2d(0.1, 0.2), Eigen::Vector2d(1, -1));
  TrajectoryPlayer player(t, kLimits, kCycle, 1.0);
  for (size_t k = 0; k < t.points.size(); ++k) {
    const Eigen::VectorXd q = player.Next(1.0);
    EXPECT_EQ(q, t.points[k].positions) << k;
    EXPECT_EQ(player.at_end(), k + 1 == t.points.size()) << k;
  }
}

TEST(TrajectoryPlayerTest, ResampledPlaybackFollowsTheTrajectory) {
  const interpolation::Trajectory t = Ptp(0.01, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, -1));
  TrajectoryPlayer player(t, kLimits, kCycle, 1.0);
  std::vector<Eigen::VectorXd> q;
  while (!player.at_end()) {
    q.push_back(player.Next(1.0));
    const double time = kCycle * static_cast<double>(q.size() - 1);
    absl::StatusOr<interpolation::TrajectoryPoint> p =
        interpolation::SampleTrajectory(t, std::min(time, t.duration_s()));
    ASSERT_TRUE(p.ok());
    EXPECT_LT((q.back() - p->positions).cwiseAbs().maxCoeff(), 1e-12);
  }
  EXPECT_EQ(q.back(), t.points.back().positions);
}

TEST(TrajectoryPlayerTest, ScaleRampsStayWithinTheAccelerationLimits) {
  const interpolation::Trajectory t =
      Ptp(kCycle, Eigen::Vector2d(-1.5, 1), Eigen::Vector2d(1.5, -1));
  TrajectoryPlayer player(t, kLimits, kCycle, 1.0);
  std::vector<Eigen::VectorXd> q;
  // Full speed for 1.5 s (cruising), pause, hold 10 cycles, resume at 50 %, then 100 %.
  int held = 0;
  while (!player.at_end()) {
    const size_t k = q.size();
    double target = 1.0;
    if (k >= 60 && held < 10) target = 0.0;
    if (held >= 10) target = k < 250 ? 0.5 : 1.0;
    q.push_back(player.Next(target));
    if (player.at_rest() && target == 0.0) ++held;
    ASSERT_LT(q.size(), 5000u);
  }
  EXPECT_EQ(held, 10);
  EXPECT_EQ(q.back(), t.points.back().positions);
  EXPECT_LE(MaxRelativeAcceleration(q, kCycle), 1 + 1e-6);
}

}  // namespace
}  // namespace vrc::machine

namespace vrc::machine {
namespace {

// The player samples between stored points with its own allocation-free copy of
// interpolation::SampleTrajectory's quintic: the positions must be the same bit for bit, at
// stored times, between them, and at times a running sum of scaled steps reaches.
TEST(TrajectoryPlayerTest, SamplesExactlyAsSampleTrajectory) {
  // Sampled every 10 ms and played every 25 ms: most cycle times fall between stored points.
  const interpolation::Trajectory t = Ptp(0.01, Eigen::Vector2d(0.1, 0.2), Eigen::Vector2d(1, -1));
  TrajectoryPlayer player(t, kLimits, kCycle, 1.0);
  const double end = t.points.back().time_from_start_s;
  int compared = 0;
  for (double time = 0; time <= end; time += 0.0037) {
    absl::StatusOr<interpolation::TrajectoryPoint> expected =
        interpolation::SampleTrajectory(t, time);
    ASSERT_TRUE(expected.ok()) << expected.status();
    // Within 1e-9 s of a stored point the player sends that point as it is (see the player).
    for (const interpolation::TrajectoryPoint& p : t.points) {
      if (std::abs(p.time_from_start_s - time) <= 1e-9) expected->positions = p.positions;
    }
    Eigen::VectorXd q(2);
    player.PositionAt(time, &q);
    for (Eigen::Index j = 0; j < 2; ++j) {
      ASSERT_EQ(q[j], expected->positions[j]) << "t=" << time << " joint " << j;
    }
    ++compared;
  }
  EXPECT_GT(compared, 100);
}

}  // namespace
}  // namespace vrc::machine
