#include "internal/interpolation/ptp.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>
#include <vector>

#include "internal/common/rng.h"
#include "internal/interpolation/trajectory.h"

namespace vrc::interpolation {
namespace {

using ::testing::HasSubstr;

model::JointLimits Limits(double lower, double upper, double v, double a) {
  return model::JointLimits{lower, upper, v, a};
}

// Three joints with very different limits: slow and gentle, fast and stiff, medium.
std::vector<model::JointLimits> MixedLimits() {
  return {Limits(-3, 3, 0.2, 0.5), Limits(-3, 3, 5.0, 50.0), Limits(-2, 2, 1.0, 3.0)};
}

std::vector<std::string> Names(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back("j" + std::to_string(i + 1));
  return names;
}

Eigen::VectorXd Vec(std::initializer_list<double> values) {
  Eigen::VectorXd v(static_cast<Eigen::Index>(values.size()));
  Eigen::Index i = 0;
  for (double x : values) v[i++] = x;
  return v;
}

// Minimum time of one axis moving d within v, a (rest to rest).
double SingleAxisMinimumTime(double d, double v, double a) {
  d = std::abs(d);
  if (d * a <= v * v) return 2 * std::sqrt(d / a);
  return d / v + v / a;
}

double MaxAbs(const Eigen::VectorXd& v) { return v.cwiseAbs().maxCoeff(); }

void ExpectWholeCycles(const Trajectory& t, double cycle_s) {
  ASSERT_FALSE(t.points.empty());
  EXPECT_EQ(t.points.front().time_from_start_s, 0);
  for (size_t k = 0; k < t.points.size(); ++k) {
    EXPECT_NEAR(t.points[k].time_from_start_s, static_cast<double>(k) * cycle_s, 1e-12) << k;
  }
  const double cycles = t.duration_s() / cycle_s;
  EXPECT_NEAR(cycles, std::round(cycles), 1e-9);
}

TEST(TrapezoidProfileTest, FastestRespectsLimitsAndReachesOne) {
  for (const auto& [rate, accel] :
       std::vector<std::pair<double, double>>{{1.0, 1.0}, {0.5, 10.0}, {10.0, 0.5}, {2.0, 4.0}}) {
    const TrapezoidProfile p = FastestTrapezoid(rate, accel);
    EXPECT_LE(p.peak_rate(), rate * (1 + 1e-12));
    EXPECT_LE(p.peak_acceleration(), accel * (1 + 1e-12));
    EXPECT_LE(p.accel_time_s, p.duration_s / 2 + 1e-15);
    // One of the limits is active (minimum time).
    EXPECT_TRUE(std::abs(p.peak_rate() - rate) < 1e-9 * rate ||
                std::abs(p.accel_time_s - p.duration_s / 2) < 1e-12);
    EXPECT_NEAR(p.peak_acceleration(), accel, 1e-9 * accel);
    double s = 0, sd = 0, sdd = 0;
    p.Evaluate(p.duration_s, &s, &sd, &sdd);
    EXPECT_EQ(s, 1);
    // Continuity at the phase switches.
    for (double t : {p.accel_time_s, p.duration_s - p.accel_time_s}) {
      double s0, sd0, sdd0, s1, sd1, sdd1;
      p.Evaluate(t - 1e-9, &s0, &sd0, &sdd0);
      p.Evaluate(t + 1e-9, &s1, &sd1, &sdd1);
      EXPECT_NEAR(s0, s1, 1e-8);
      EXPECT_NEAR(sd0, sd1, 1e-7);
    }
  }
}

TEST(PtpTest, AllJointsSynchronised) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({-1.0, 2.0, 0.5});
  const Eigen::VectorXd q1 = Vec({0.5, -2.5, 0.4});
  auto traj = PlanPtp(limits, Names(3), q0, q1, TimingOptions{});
  ASSERT_TRUE(traj.ok()) << traj.status();
  const Eigen::VectorXd dq = q1 - q0;
  const auto& pts = traj->points;
  ASSERT_GT(pts.size(), 3u);
  for (size_t k = 0; k < pts.size(); ++k) {
    // Every joint is at the same fraction of its motion: a straight line in joint space.
    const Eigen::VectorXd fraction = (pts[k].positions - q0).cwiseQuotient(dq);
    EXPECT_NEAR(fraction.maxCoeff() - fraction.minCoeff(), 0, 1e-12) << "sample " << k;
    // Acceleration phases coincide: all joints accelerate, cruise and decelerate together.
    const Eigen::VectorXd a_normalised = pts[k].accelerations.cwiseQuotient(dq);
    EXPECT_NEAR(a_normalised.maxCoeff() - a_normalised.minCoeff(), 0,
                1e-9 * (1 + MaxAbs(a_normalised)))
        << "sample " << k;
  }
  // All joints reach the goal at the same (last) sample, not before.
  for (Eigen::Index i = 0; i < 3; ++i) {
    for (size_t k = 0; k + 1 < pts.size(); ++k) {
      EXPECT_GT(std::abs(pts[k].positions[i] - q1[i]), 1e-12) << "joint " << i << " sample " << k;
    }
  }
  // Phases: an acceleration phase, then (here) cruise, then deceleration, in that order.
  int phase = 0;  // 0 accelerating, 1 cruising, 2 decelerating
  for (size_t k = 0; k + 1 < pts.size(); ++k) {
    const double a = pts[k].accelerations[0] * dq[0];
    const int p = a > 1e-12 ? 0 : (a < -1e-12 ? 2 : 1);
    EXPECT_GE(p, phase) << "sample " << k;
    phase = p;
  }
  EXPECT_EQ(phase, 2);
}

TEST(PtpTest, ExactStartAndEndAtRest) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({0.1, 0.2, 0.3});
  const Eigen::VectorXd q1 = Vec({-0.7, 1.3, -1.1});
  auto traj = PlanPtp(limits, Names(3), q0, q1, TimingOptions{});
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_EQ(traj->points.front().positions, q0);
  EXPECT_EQ(traj->points.back().positions, q1);
  EXPECT_EQ(MaxAbs(traj->points.front().velocities), 0);
  EXPECT_EQ(MaxAbs(traj->points.back().velocities), 0);
  EXPECT_EQ(MaxAbs(traj->points.back().accelerations), 0);
  EXPECT_EQ(traj->joint_names, Names(3));
}

TEST(PtpTest, WholeNumberOfCycles) {
  const auto limits = MixedLimits();
  for (double cycle : {0.025, 0.004, 0.001, 0.05, 0.0173}) {
    TimingOptions options;
    options.cycle_s = cycle;
    auto traj = PlanPtp(limits, {}, Vec({0, 0, 0}), Vec({0.3, -1, 1.5}), options);
    ASSERT_TRUE(traj.ok()) << traj.status();
    ExpectWholeCycles(*traj, cycle);
  }
}

TEST(PtpTest, LimitsRespectedWithScaling) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({-2.5, 2.9, -1.9});
  const Eigen::VectorXd q1 = Vec({2.5, -2.9, 1.9});
  for (double vs : {1.0, 0.5, 0.1}) {
    for (double as : {1.0, 0.3, 0.05}) {
      TimingOptions options{0.025, vs, as};
      auto traj = PlanPtp(limits, Names(3), q0, q1, options);
      ASSERT_TRUE(traj.ok()) << traj.status();
      const auto scaled = ScaleLimits(limits, options);
      EXPECT_TRUE(CheckTrajectoryLimits(*traj, scaled).ok())
          << CheckTrajectoryLimits(*traj, scaled) << " vs=" << vs << " as=" << as;
      // Scaled limits are used, not just respected: the leading joint (0) gets close to its own.
      double v_peak = 0, a_peak = 0;
      for (const auto& p : traj->points) {
        v_peak = std::max(v_peak, std::abs(p.velocities[0]));
        a_peak = std::max(a_peak, std::abs(p.accelerations[0]));
      }
      EXPECT_GT(std::max(v_peak / scaled[0].max_velocity, a_peak / scaled[0].max_acceleration),
                0.9);
      // The fast joint 1 moves further but is nowhere near its limits.
      EXPECT_LT(v_peak * std::abs(q1[1] - q0[1]) / std::abs(q1[0] - q0[0]), scaled[1].max_velocity);
    }
  }
}

TEST(PtpTest, LeadingAxisMovesInItsMinimumTime) {
  const auto limits = MixedLimits();
  const double cycle = 0.025;
  // Long move: joint 0 is velocity limited (cruise); short move: triangular.
  for (double d : {2.0, 0.05, 0.5}) {
    const Eigen::VectorXd q0 = Vec({0, 0, 0});
    const Eigen::VectorXd q1 = Vec({d, 0.8 * d, -0.5 * d});
    for (double vs : {1.0, 0.5}) {
      TimingOptions options{cycle, vs, 1.0};
      auto traj = PlanPtp(limits, {}, q0, q1, options);
      ASSERT_TRUE(traj.ok()) << traj.status();
      const double t_lead =
          SingleAxisMinimumTime(d, limits[0].max_velocity * vs, limits[0].max_acceleration);
      EXPECT_GE(traj->duration_s(), t_lead - 1e-9) << "d=" << d;
      EXPECT_LE(traj->duration_s(), t_lead + cycle + 1e-9) << "d=" << d;
      // No joint can be faster than its own minimum time.
      for (Eigen::Index i = 0; i < 3; ++i) {
        EXPECT_GE(traj->duration_s(), SingleAxisMinimumTime(q1[i], limits[i].max_velocity * vs,
                                                            limits[i].max_acceleration) -
                                          1e-9);
      }
    }
  }
}

TEST(PtpTest, DifferentLeadingAxesForVelocityAndAcceleration) {
  // Joint 0 is slow (velocity leads), joint 1 has a weak drive (acceleration leads): the common
  // phases must respect both.
  const std::vector<model::JointLimits> limits = {Limits(-5, 5, 0.5, 100), Limits(-5, 5, 100, 0.5)};
  auto traj = PlanPtp(limits, {}, Vec({0, 0}), Vec({1, 1}), TimingOptions{0.01, 1, 1});
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, limits).ok()) << CheckTrajectoryLimits(*traj, limits);
  EXPECT_GE(traj->duration_s(), SingleAxisMinimumTime(1, 0.5, 100));
  EXPECT_GE(traj->duration_s(), SingleAxisMinimumTime(1, 100, 0.5));
  // c = 1/0.5 = 2 s, Ta = (1/0.5)/c = 1 s: T = 3 s.
  EXPECT_NEAR(traj->duration_s(), 3.0, 0.01 + 1e-9);
}

TEST(PtpTest, ZeroLengthMotionIsOnePoint) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q = Vec({0.1, 0.2, 0.3});
  auto traj = PlanPtp(limits, Names(3), q, q, TimingOptions{});
  ASSERT_TRUE(traj.ok()) << traj.status();
  ASSERT_EQ(traj->points.size(), 1u);
  EXPECT_EQ(traj->points[0].positions, q);
  EXPECT_EQ(traj->duration_s(), 0);
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, limits).ok());
}

TEST(PtpTest, TinyMotionTakesOneCycle) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({0.1, 0.2, 0.0});
  Eigen::VectorXd q1 = q0;
  q1[2] = std::numeric_limits<double>::denorm_min();
  auto traj = PlanPtp(limits, {}, q0, q1, TimingOptions{});
  ASSERT_TRUE(traj.ok()) << traj.status();
  ASSERT_EQ(traj->points.size(), 2u);
  EXPECT_EQ(traj->points.back().positions, q1);
}

TEST(PtpTest, BadInputs) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({0, 0, 0});
  const Eigen::VectorXd q1 = Vec({1, 1, 1});
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto expect_invalid = [](const absl::StatusOr<Trajectory>& r, const std::string& text) {
    EXPECT_EQ(r.status().code(), absl::StatusCode::kInvalidArgument) << r.status();
    EXPECT_THAT(std::string(r.status().message()), HasSubstr(text));
  };
  expect_invalid(PlanPtp(limits, {}, Vec({0, 0}), q1, {}), "start has 2 entries");
  expect_invalid(PlanPtp(limits, {}, q0, Vec({1, 1, 1, 1}), {}), "goal has 4 entries");
  expect_invalid(PlanPtp(limits, Names(2), q0, q1, {}), "2 joint names");
  expect_invalid(PlanPtp(limits, Names(3), Vec({0, nan, 0}), q1, {}), "joint 'j2' = nan");
  expect_invalid(PlanPtp(limits, Names(3), q0, Vec({0, 0, 2.5}), {}),
                 "goal: joint 'j3' = 2.5 outside [-2, 2]");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {0, 1, 1}), "cycle_s = 0");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {-0.01, 1, 1}), "cycle_s = -0.01");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {nan, 1, 1}), "cycle_s");
  // A cycle no drive takes: refused before any sample is made (1e-6 s made millions of points).
  expect_invalid(PlanPtp(limits, {}, q0, q1, {1e-6, 1, 1}),
                 "TimingOptions.cycle_s = 1e-06 s must be in [0.001, 1] s");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {2.0, 1, 1}), "cycle_s = 2 s");
  EXPECT_TRUE(PlanPtp(limits, {}, q0, q1, {kMinCycleS, 1, 1}).ok());
  expect_invalid(PlanPtp(limits, {}, q0, q1, {0.025, 0, 1}), "velocity_scaling = 0");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {0.025, 1.5, 1}), "velocity_scaling = 1.5");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {0.025, 1, nan}), "acceleration_scaling = nan");
  expect_invalid(PlanPtp(limits, {}, q0, q1, {0.025, 1, -1}), "acceleration_scaling = -1");
  auto bad_limits = limits;
  bad_limits[1].max_velocity = 0;
  expect_invalid(PlanPtp(bad_limits, Names(3), q0, q1, {}), "joint 'j2': max_velocity = 0");
  bad_limits = limits;
  bad_limits[0].lower = 4;
  expect_invalid(PlanPtp(bad_limits, {}, q0, q1, {}), "joint #0: position limits");
  expect_invalid(PlanPtp({}, {}, Eigen::VectorXd(), Eigen::VectorXd(), {}), "no joints");
  // Overflowing distances on joints with unbounded positions.
  const double inf = std::numeric_limits<double>::infinity();
  const std::vector<model::JointLimits> unbounded = {Limits(-inf, inf, 1, 1)};
  expect_invalid(PlanPtp(unbounded, {}, Vec({-1e308}), Vec({1e308}), {}), "not finite");
  expect_invalid(PlanPtp(unbounded, {}, Vec({-1e300}), Vec({1e300}), {}), "cycles");
  EXPECT_FALSE(TimeParameterizePath(unbounded, {}, {Vec({-1e308}), Vec({1e308})}, {}).ok());
  // A cycle that would make far too many samples is out of range before any is made.
  expect_invalid(PlanPtp(limits, {}, q0, q1, {1e-9, 1, 1}), "cycle_s = 1e-09 s must be in");
}

// ---- CheckTrajectoryLimits ---------------------------------------------------------------------

class CheckTrajectoryLimitsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    limits_ = MixedLimits();
    auto traj = PlanPtp(limits_, Names(3), Vec({0, 0, 0}), Vec({0.5, 1, -1}), TimingOptions{});
    ASSERT_TRUE(traj.ok()) << traj.status();
    traj_ = *traj;
    ASSERT_GT(traj_.points.size(), 10u);
    ASSERT_TRUE(CheckTrajectoryLimits(traj_, limits_).ok());
  }
  void ExpectViolation(const Trajectory& t, const std::string& text1, const std::string& text2) {
    const absl::Status status = CheckTrajectoryLimits(t, limits_);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
    EXPECT_THAT(std::string(status.message()), HasSubstr(text1));
    EXPECT_THAT(std::string(status.message()), HasSubstr(text2));
  }
  std::vector<model::JointLimits> limits_;
  Trajectory traj_;
};

TEST_F(CheckTrajectoryLimitsTest, StoredValues) {
  Trajectory t = traj_;
  t.points[5].positions[2] = 2.5;
  ExpectViolation(t, "point 5 ", "joint 'j3' position 2.5 outside [-2, 2]");
  t = traj_;
  t.points[5].positions[0] = -3.1;
  ExpectViolation(t, "point 5 ", "joint 'j1' position -3.1");
  t = traj_;
  t.points[5].velocities[0] = 0.3;
  ExpectViolation(t, "point 5 ", "joint 'j1' velocity 0.3 exceeds limit 0.2");
  t = traj_;
  t.points[3].accelerations[1] = -60;
  ExpectViolation(t, "point 3 ", "joint 'j2' acceleration -60 exceeds limit 50");
  t = traj_;
  t.points[6].accelerations[1] = std::numeric_limits<double>::quiet_NaN();
  ExpectViolation(t, "point 6", "joint 'j2' has a non-finite value");
}

// Three joints sampled every 25 ms whose stored derivatives claim rest; joint 1 at j1(k) at point
// k, the others at 0.
template <typename J1>
Trajectory ClaimingRest(int points, J1 j1) {
  Trajectory t;
  t.joint_names = Names(3);
  for (int k = 0; k < points; ++k) {
    TrajectoryPoint p;
    p.time_from_start_s = 0.025 * k;
    p.positions = Vec({j1(k), 0, 0});
    p.velocities = Eigen::VectorXd::Zero(3);
    p.accelerations = Eigen::VectorXd::Zero(3);
    t.points.push_back(p);
  }
  return t;
}

TEST_F(CheckTrajectoryLimitsTest, FiniteDifferences) {
  // Stored derivatives claim rest, but the positions move too fast.
  Trajectory t = ClaimingRest(3, [](int k) { return 0.01 * k; });
  ExpectViolation(t, "points 0-1", "joint 'j1' finite-difference velocity 0.4 exceeds limit 0.2");
  // Velocity fine (0.04 rad/s), acceleration 2 * 0.04 / 0.05 = 1.6 > 0.5.
  t.points[1].positions[0] = 0;
  t.points[2].positions[0] = 0.001;
  ExpectViolation(t, "point 1 ", "joint 'j1' finite-difference acceleration 1.6");
  // Within the limits: passes.
  t.points[2].positions[0] = 0.0001;
  EXPECT_TRUE(CheckTrajectoryLimits(t, limits_).ok()) << CheckTrajectoryLimits(t, limits_);
}

// A jump at point k is the velocity of points k-1..k, not the acceleration it also causes at
// point k-1 (reported first when the two checks ran point by point).
TEST_F(CheckTrajectoryLimitsTest, AJumpIsReportedAtItsPoint) {
  const Trajectory t = ClaimingRest(12, [](int k) { return k >= 10 ? 0.5 : 0.0; });
  ExpectViolation(t, "points 9-10", "joint 'j1' finite-difference velocity 20 exceeds limit 0.2");
}

TEST_F(CheckTrajectoryLimitsTest, Structure) {
  Trajectory t = traj_;
  t.points[4].time_from_start_s = t.points[3].time_from_start_s;
  ExpectViolation(t, "point 4: time", "not after");
  t = traj_;
  t.points[2].velocities.resize(2);
  ExpectViolation(t, "point 2: vectors have 3/2/3 entries", "expected 3");
  t = traj_;
  t.joint_names.pop_back();
  ExpectViolation(t, "trajectory names 2 joints", "3");
  t = traj_;
  t.points.clear();
  ExpectViolation(t, "no points", "");
  EXPECT_EQ(CheckTrajectoryLimits(traj_, limits_, -1).code(), absl::StatusCode::kInvalidArgument);
}

TEST_F(CheckTrajectoryLimitsTest, Tolerance) {
  Trajectory t = traj_;
  t.points[5].velocities[0] = 0.2 + 1e-8;
  EXPECT_TRUE(CheckTrajectoryLimits(t, limits_).ok());
  EXPECT_FALSE(CheckTrajectoryLimits(t, limits_, 0).ok());
}

// ---- SampleTrajectory --------------------------------------------------------------------------

TEST(SampleTrajectoryTest, InterpolatesAndHolds) {
  const auto limits = MixedLimits();
  const Eigen::VectorXd q0 = Vec({0, 0, 0});
  const Eigen::VectorXd q1 = Vec({0.5, 1, -1});
  auto traj = PlanPtp(limits, {}, q0, q1, TimingOptions{});
  ASSERT_TRUE(traj.ok());
  // At the samples: the stored state.
  auto at = SampleTrajectory(*traj, traj->points[7].time_from_start_s);
  ASSERT_TRUE(at.ok());
  EXPECT_EQ(at->positions, traj->points[7].positions);
  // Between samples: on the straight joint-space line, between neighbours.
  const double t = 0.5 * (traj->points[7].time_from_start_s + traj->points[8].time_from_start_s);
  auto mid = SampleTrajectory(*traj, t);
  ASSERT_TRUE(mid.ok());
  const Eigen::VectorXd fraction = (mid->positions - q0).cwiseQuotient(q1 - q0);
  EXPECT_NEAR(fraction.maxCoeff() - fraction.minCoeff(), 0, 1e-9);
  EXPECT_GT(fraction[0], (traj->points[7].positions[0] - q0[0]) / (q1[0] - q0[0]));
  EXPECT_LT(fraction[0], (traj->points[8].positions[0] - q0[0]) / (q1[0] - q0[0]));
  // Outside: hold the ends at rest.
  auto after = SampleTrajectory(*traj, 1e3);
  ASSERT_TRUE(after.ok());
  EXPECT_EQ(after->positions, q1);
  EXPECT_EQ(MaxAbs(after->velocities), 0);
  auto before = SampleTrajectory(*traj, -1);
  ASSERT_TRUE(before.ok());
  EXPECT_EQ(before->positions, q0);
  EXPECT_FALSE(SampleTrajectory(*traj, std::nan("")).ok());
  EXPECT_FALSE(SampleTrajectory(Trajectory{}, 0).ok());
}

// ---- TimeParameterizePath ----------------------------------------------------------------------

std::vector<model::JointLimits> SixAxisLimits() {
  return {Limits(-3, 3, 2.0, 4.0),  Limits(-2, 2, 1.5, 3.0),  Limits(-2.5, 2.5, 2.0, 5.0),
          Limits(-3, 3, 3.0, 10.0), Limits(-2, 2, 3.0, 10.0), Limits(-6, 6, 4.0, 20.0)};
}

std::vector<Eigen::VectorXd> RandomPath(const std::vector<model::JointLimits>& limits, int n,
                                        uint64_t seed) {
  Rng rng(seed);
  std::vector<Eigen::VectorXd> path;
  for (int j = 0; j < n; ++j) {
    Eigen::VectorXd q(static_cast<Eigen::Index>(limits.size()));
    for (size_t i = 0; i < limits.size(); ++i) {
      q[static_cast<Eigen::Index>(i)] = rng.Uniform(0.8 * limits[i].lower, 0.8 * limits[i].upper);
    }
    path.push_back(q);
  }
  return path;
}

// The smallest per-joint (max-norm) distance between `q` and any sample.
double ClosestApproach(const Trajectory& t, const Eigen::VectorXd& q) {
  double best = std::numeric_limits<double>::infinity();
  for (const auto& p : t.points) best = std::min(best, MaxAbs(p.positions - q));
  return best;
}

TEST(TimeParameterizePathTest, BlendedPathWithinLimitsAndNearWaypoints) {
  const auto limits = SixAxisLimits();
  for (uint64_t seed : {1u, 2u, 3u, 4u}) {
    const auto path = RandomPath(limits, 6, seed);
    for (double deviation : {0.01, 0.001, 0.1}) {
      TimingOptions options{0.001, 0.8, 0.5};
      auto traj = TimeParameterizePath(limits, Names(6), path, options, {deviation});
      ASSERT_TRUE(traj.ok()) << traj.status();
      const auto scaled = ScaleLimits(limits, options);
      EXPECT_TRUE(CheckTrajectoryLimits(*traj, scaled).ok())
          << CheckTrajectoryLimits(*traj, scaled);
      ExpectWholeCycles(*traj, options.cycle_s);
      EXPECT_EQ(traj->points.front().positions, path.front());
      EXPECT_EQ(traj->points.back().positions, path.back());
      EXPECT_EQ(MaxAbs(traj->points.back().velocities), 0);
      // Within the deviation of every waypoint, up to one cycle's motion between samples.
      double v_max = 0;
      for (const auto& l : scaled) v_max = std::max(v_max, l.max_velocity);
      for (size_t j = 0; j < path.size(); ++j) {
        EXPECT_LE(ClosestApproach(*traj, path[j]), deviation + v_max * options.cycle_s)
            << "seed " << seed << " waypoint " << j << " deviation " << deviation;
      }
    }
  }
}

TEST(TimeParameterizePathTest, RestModePassesThroughEveryWaypoint) {
  const auto limits = SixAxisLimits();
  const auto path = RandomPath(limits, 5, 7);
  TimingOptions options{0.025, 1.0, 1.0};
  auto traj = TimeParameterizePath(limits, Names(6), path, options, {0.0});
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, limits).ok()) << CheckTrajectoryLimits(*traj, limits);
  ExpectWholeCycles(*traj, options.cycle_s);
  for (const auto& w : path) EXPECT_EQ(ClosestApproach(*traj, w), 0);
  // Equals the sum of the segment PTPs.
  double total = 0;
  for (size_t j = 0; j + 1 < path.size(); ++j) {
    auto ptp = PlanPtp(limits, {}, path[j], path[j + 1], options);
    ASSERT_TRUE(ptp.ok());
    total += ptp->duration_s();
  }
  EXPECT_NEAR(traj->duration_s(), total, 1e-9);
}

TEST(TimeParameterizePathTest, BlendingIsFasterThanStopping) {
  const auto limits = SixAxisLimits();
  // A gentle zig-zag: blends save most of the stops.
  std::vector<Eigen::VectorXd> path;
  for (int j = 0; j < 6; ++j) {
    Eigen::VectorXd q = Eigen::VectorXd::Constant(6, 0.4 * j - 1.0);
    q[1] = (j % 2) * 0.1;
    path.push_back(q);
  }
  auto rest = TimeParameterizePath(limits, {}, path, {}, {0.0});
  auto blended = TimeParameterizePath(limits, {}, path, {}, {0.05});
  ASSERT_TRUE(rest.ok() && blended.ok());
  EXPECT_LT(blended->duration_s(), 0.8 * rest->duration_s());
  EXPECT_TRUE(CheckTrajectoryLimits(*blended, limits).ok());
}

TEST(TimeParameterizePathTest, TwoWaypointsEqualsPtp) {
  const auto limits = MixedLimits();
  const std::vector<Eigen::VectorXd> path = {Vec({0, 0, 0}), Vec({1, -1, 0.5})};
  auto ptp = PlanPtp(limits, {}, path[0], path[1], {});
  auto timed = TimeParameterizePath(limits, {}, path, {});
  ASSERT_TRUE(ptp.ok() && timed.ok());
  EXPECT_NEAR(timed->duration_s(), ptp->duration_s(), 1e-9);
  for (size_t k = 0; k < ptp->points.size(); ++k) {
    EXPECT_LT(MaxAbs(timed->points[k].positions - ptp->points[k].positions), 1e-9);
  }
}

TEST(TimeParameterizePathTest, CollinearAndDuplicateWaypoints) {
  const auto limits = MixedLimits();
  const std::vector<Eigen::VectorXd> path = {Vec({0, 0, 0}), Vec({0, 0, 0}), Vec({0.5, 0.5, 0.5}),
                                             Vec({1, 1, 1}), Vec({1, 1, 1})};
  auto traj = TimeParameterizePath(limits, {}, path, {});
  ASSERT_TRUE(traj.ok()) << traj.status();
  EXPECT_TRUE(CheckTrajectoryLimits(*traj, limits).ok());
  // Straight through: as fast as one PTP.
  auto ptp = PlanPtp(limits, {}, path.front(), path.back(), {});
  ASSERT_TRUE(ptp.ok());
  EXPECT_NEAR(traj->duration_s(), ptp->duration_s(), 1e-9);

  auto single = TimeParameterizePath(limits, {}, {Vec({0.1, 0.1, 0.1}), Vec({0.1, 0.1, 0.1})}, {});
  ASSERT_TRUE(single.ok());
  EXPECT_EQ(single->points.size(), 1u);
}

TEST(TimeParameterizePathTest, ShortSegmentsAndSharpCorners) {
  const auto limits = MixedLimits();
  // Hairpins and tiny segments: must still be within limits and near every waypoint.
  const std::vector<Eigen::VectorXd> path = {Vec({0, 0, 0}),       Vec({1, 1, 1}),
                                             Vec({0, 0, 0}),       Vec({0, 0, 1e-6}),
                                             Vec({1e-6, 0, 1e-6}), Vec({-1, 2, -1})};
  const TimingOptions options{0.002, 1, 1};
  for (double deviation : {0.0, 1e-4, 0.01, 0.5}) {
    auto traj = TimeParameterizePath(limits, {}, path, options, {deviation});
    ASSERT_TRUE(traj.ok()) << traj.status();
    EXPECT_TRUE(CheckTrajectoryLimits(*traj, limits).ok()) << CheckTrajectoryLimits(*traj, limits);
    for (const auto& w : path) {
      EXPECT_LE(ClosestApproach(*traj, w), deviation + 5.0 * options.cycle_s);
    }
  }
}

TEST(TimeParameterizePathTest, BadInputs) {
  const auto limits = MixedLimits();
  auto status = TimeParameterizePath(limits, {}, {}, {}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  status = TimeParameterizePath(limits, Names(3), {Vec({0, 0, 0}), Vec({0, 5, 0})}, {}).status();
  EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(status.message()), HasSubstr("waypoint 1: joint 'j2' = 5 outside"));
  status = TimeParameterizePath(limits, {}, {Vec({0, 0, 0}), Vec({0, 0})}, {}).status();
  EXPECT_THAT(std::string(status.message()), HasSubstr("waypoint 1 has 2 entries"));
  status = TimeParameterizePath(limits, {}, {Vec({0, 0, 0}), Vec({1, 1, 1})}, {}, {-1}).status();
  EXPECT_THAT(std::string(status.message()), HasSubstr("max_blend_deviation = -1"));
  status =
      TimeParameterizePath(limits, {}, {Vec({0, 0, 0}), Vec({1, 1, 1})}, {0.025, 2, 1}).status();
  EXPECT_THAT(std::string(status.message()), HasSubstr("velocity_scaling = 2"));
}

}  // namespace
}  // namespace vrc::interpolation
