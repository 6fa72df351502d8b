// The collision-checker contract (internal/collision/collision_checker.h) that every
// CollisionChecker must keep: in-process FCL and each remote variant (links, arm, angles, batch) on
// one and on two real collisiond pods on loopback. Each checker is held against a fresh in-process
// reference on the bundled Pick & Place problem: verdicts, counts, first-free semantics, the
// expansion step with motions, motion sampling, contact names and the errors of bad input.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <memory>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/collision_checker.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/remote_checker.h"
#include "internal/common/rng.h"
#include "internal/testing/service_process.h"
#include "tests/pick_place_pods.h"

namespace vrc {
namespace {

using collision::CollisionChecker;

struct Variant {
  std::optional<rpc::RemoteMode> mode;  // unset: in-process FCL
  int pods = 0;
};

std::string Name(const Variant& v) {
  if (!v.mode.has_value()) return "fcl";
  return absl::StrCat(rpc::RemoteModeName(*v.mode), "_on_", v.pods, "_pods");
}
std::string VariantName(const ::testing::TestParamInfo<Variant>& info) { return Name(info.param); }
void PrintTo(const Variant& v, std::ostream* os) { *os << Name(v); }

class CheckerConformanceTest : public ::testing::TestWithParam<Variant> {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<std::unique_ptr<testing::PickPlacePods>> env = testing::PickPlacePods::Start();
    ASSERT_TRUE(env.ok()) << env.status();
    env_ = env->release();
    SampleConfigurations();
  }
  static void TearDownTestSuite() {
    delete env_;
    env_ = nullptr;
    delete samples_;
  }

  void SetUp() override {
    ASSERT_NE(env_, nullptr);
    reference_ = Fcl();
    checker_ = Make(GetParam());
    ASSERT_NE(checker_, nullptr);
  }

  static std::unique_ptr<CollisionChecker> Fcl() {
    auto checker = collision::FclCollisionChecker::Create(*env_->problem.robot, env_->problem.scene,
                                                          env_->fcl);
    EXPECT_TRUE(checker.ok()) << checker.status();
    if (!checker.ok()) return nullptr;
    return *std::move(checker);
  }

  static std::unique_ptr<CollisionChecker> Make(const Variant& variant) {
    if (!variant.mode.has_value()) return Fcl();
    auto pods =
        rpc::CollisionPods::Connect(env_->Target(variant.pods), env_->collision_model_hash());
    EXPECT_TRUE(pods.ok()) << pods.status();
    if (!pods.ok()) return nullptr;
    rpc::RemoteOptions options;
    options.mode = *variant.mode;
    // Two pods: split even short batches, so that both pods answer parts of one call.
    if (variant.pods > 1) options.min_split_configurations = 2;
    auto checker =
        rpc::MakeRemoteChecker(*pods, env_->problem.robot, env_->problem.scene, env_->fcl, options);
    EXPECT_TRUE(checker.ok()) << checker.status();
    if (!checker.ok()) return nullptr;
    return *std::move(checker);
  }

  // A fixed seeded set around the start and the goal, sorted by the reference into configurations
  // in collision, free ones whose motion from the start collides, and free ones whose motion from
  // the start is free.
  struct Samples {
    std::vector<Eigen::VectorXd> colliding, motion_blocked, motion_free;
  };
  static void SampleConfigurations() {
    auto reference = Fcl();
    ASSERT_NE(reference, nullptr);
    samples_ = new Samples();
    Rng rng(20261221);
    const int n = env_->problem.robot->num_positions();
    for (int c = 0; c < 200; ++c) {
      const Eigen::VectorXd& base = (c % 2 == 0) ? env_->problem.q_start : *env_->problem.q_goal;
      Eigen::VectorXd q(n);
      for (int j = 0; j < n; ++j) q[j] = base[j] + rng.Uniform(-0.6, 0.6);
      if (!*reference->IsConfigurationFree(q)) {
        samples_->colliding.push_back(q);
      } else if (!*reference->IsMotionFree(env_->problem.q_start, q, kStep)) {
        samples_->motion_blocked.push_back(q);
      } else {
        samples_->motion_free.push_back(q);
      }
    }
    ASSERT_GE(samples_->colliding.size(), 6u);
    ASSERT_GE(samples_->motion_blocked.size(), 3u);
    ASSERT_GE(samples_->motion_free.size(), 3u);
  }

  static Eigen::MatrixXd Batch(const std::vector<Eigen::VectorXd>& columns) {
    Eigen::MatrixXd batch(env_->problem.robot->num_positions(),
                          static_cast<Eigen::Index>(columns.size()));
    for (size_t c = 0; c < columns.size(); ++c)
      batch.col(static_cast<Eigen::Index>(c)) = columns[c];
    return batch;
  }
  static std::vector<Eigen::VectorXd> Take(const std::vector<Eigen::VectorXd>& from, size_t count) {
    return {from.begin(), from.begin() + static_cast<std::ptrdiff_t>(std::min(count, from.size()))};
  }
  static std::vector<Eigen::VectorXd> Concat(std::vector<std::vector<Eigen::VectorXd>> parts) {
    std::vector<Eigen::VectorXd> all;
    for (auto& part : parts) all.insert(all.end(), part.begin(), part.end());
    return all;
  }

  // The counters of the checker under test and of the reference agree.
  void ExpectSameCounts(const char* after) const {
    EXPECT_EQ(checker_->stats().configurations, reference_->stats().configurations) << after;
    EXPECT_EQ(checker_->stats().calls, reference_->stats().calls) << after;
    EXPECT_EQ(checker_->stats().link_queries, reference_->stats().link_queries) << after;
  }

  static constexpr double kStep = 0.01;  // rad, the planners' check resolution
  static inline testing::PickPlacePods* env_ = nullptr;
  static inline Samples* samples_ = nullptr;
  std::unique_ptr<CollisionChecker> reference_;
  std::unique_ptr<CollisionChecker> checker_;
};

TEST_P(CheckerConformanceTest, HashAndShapeAreTheReferences) {
  EXPECT_EQ(checker_->checker_hash(), reference_->checker_hash());
  EXPECT_EQ(checker_->num_positions(), env_->problem.robot->num_positions());
  EXPECT_EQ(checker_->num_links(), env_->problem.robot->num_links());
}

TEST_P(CheckerConformanceTest, VerdictsAndCountsOfSingleConfigurationsAndBatches) {
  const std::vector<Eigen::VectorXd> mixed =
      Concat({Take(samples_->colliding, 8), Take(samples_->motion_blocked, 4),
              Take(samples_->motion_free, 4)});
  for (size_t c = 0; c < mixed.size(); ++c) {
    absl::StatusOr<bool> got = checker_->IsConfigurationFree(mixed[c]);
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(*got, *reference_->IsConfigurationFree(mixed[c])) << "configuration " << c;
  }
  ExpectSameCounts("single configurations");
  // Interleaved, so that a batch split across pods has free and colliding columns in each part.
  std::vector<Eigen::VectorXd> interleaved;
  for (size_t c = 0; c < 8; ++c) {
    interleaved.push_back(mixed[c]);
    interleaved.push_back(mixed[8 + c]);
  }
  const Eigen::MatrixXd batch = Batch(interleaved);
  absl::StatusOr<std::vector<bool>> got = checker_->AreConfigurationsFree(batch);
  ASSERT_TRUE(got.ok()) << got.status();
  const std::vector<bool> expected = *reference_->AreConfigurationsFree(batch);
  EXPECT_EQ(*got, expected);
  EXPECT_EQ(std::count(expected.begin(), expected.end(), true), 8);
  ExpectSameCounts("a batch");
}

TEST_P(CheckerConformanceTest, FirstFreeStopsAtTheFirstFreeColumnAndCountsOnlyThoseExamined) {
  const std::vector<Eigen::VectorXd> colliding = Take(samples_->colliding, 5);
  struct Case {
    const char* name;
    std::vector<Eigen::VectorXd> columns;
    int index;
  };
  const Case cases[] = {
      {"free first", Concat({Take(samples_->motion_free, 1), colliding}), 0},
      {"free after five", Concat({colliding, Take(samples_->motion_blocked, 2)}), 5},
      {"none free", colliding, -1},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const Eigen::MatrixXd batch = Batch(c.columns);
    const uint64_t before = checker_->stats().configurations;
    absl::StatusOr<int> got = checker_->FirstFreeConfiguration(batch);
    ASSERT_TRUE(got.ok()) << got.status();
    EXPECT_EQ(*got, c.index);
    EXPECT_EQ(*reference_->FirstFreeConfiguration(batch), c.index);
    EXPECT_EQ(checker_->stats().configurations - before,
              static_cast<uint64_t>(c.index < 0 ? batch.cols() : c.index + 1));
    ExpectSameCounts(c.name);
  }
}

TEST_P(CheckerConformanceTest, FirstFreeWithMotionSkipsBlockedMotionsAndListsThem) {
  // Collides, free behind an obstacle, collides, free behind an obstacle, free with a free motion.
  const std::vector<Eigen::VectorXd> columns = {
      samples_->colliding[0],      samples_->motion_blocked[0], samples_->colliding[1],
      samples_->motion_blocked[1], samples_->motion_free[0],    samples_->colliding[2]};
  struct Case {
    const char* name;
    Eigen::MatrixXd batch;
    int index;
    std::vector<int> blocked;
    uint64_t loop_calls;  // first-free searches and motion checks the loop runs
  };
  const Case cases[] = {
      {"answered at column 4", Batch(columns), 4, {1, 3}, 6},
      {"no answer", Batch(Take(columns, 4)), -1, {1, 3}, 4},
      {"answered at once", Batch({samples_->motion_free[1], samples_->colliding[3]}), 0, {}, 2},
  };
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const collision::QueryStats checker_before = checker_->stats();
    const collision::QueryStats reference_before = reference_->stats();
    std::vector<int> blocked = {99};  // cleared by the call
    absl::StatusOr<int> got =
        checker_->FirstFreeConfigurationWithMotion(env_->problem.q_start, c.batch, kStep, &blocked);
    ASSERT_TRUE(got.ok()) << got.status();
    std::vector<int> reference_blocked;
    EXPECT_EQ(*reference_->FirstFreeConfigurationWithMotion(env_->problem.q_start, c.batch, kStep,
                                                            &reference_blocked),
              c.index);
    EXPECT_EQ(reference_blocked, c.blocked);
    EXPECT_EQ(*got, c.index);
    EXPECT_EQ(blocked, c.blocked);
    EXPECT_EQ(checker_->stats().configurations - checker_before.configurations,
              reference_->stats().configurations - reference_before.configurations);
    // One call when the implementation answers the step whole, else one per search and motion.
    EXPECT_EQ(reference_->stats().calls - reference_before.calls, c.loop_calls);
    EXPECT_EQ(checker_->stats().calls - checker_before.calls,
              checker_->answers_expansion_step_whole() ? 1u : c.loop_calls);
  }
  // Only the batch variant answers a step whole (in one round trip per stream).
  EXPECT_EQ(checker_->answers_expansion_step_whole(), GetParam().mode == rpc::RemoteMode::kBatch);
}

TEST_P(CheckerConformanceTest, MotionIsSampledAsMotionStepsSays) {
  const Eigen::VectorXd& start = env_->problem.q_start;
  const Eigen::VectorXd& blocked_end = samples_->motion_blocked[0];
  const Eigen::VectorXd& free_end = samples_->motion_free[0];
  const int steps = collision::MotionSteps(start, blocked_end, kStep);
  ASSERT_GT(steps, 2);

  // Both ends free, a sample between them in collision: blocked, counting up to that sample.
  uint64_t before = checker_->stats().configurations;
  absl::StatusOr<bool> got = checker_->IsMotionFree(start, blocked_end, kStep);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_FALSE(*got);
  EXPECT_FALSE(*reference_->IsMotionFree(start, blocked_end, kStep));
  const uint64_t examined = checker_->stats().configurations - before;
  EXPECT_GE(examined, 1u);
  EXPECT_LT(examined, static_cast<uint64_t>(steps)) << "the end itself is free";
  ExpectSameCounts("a blocked motion");

  // The same motion in one step checks its end alone, which is free.
  before = checker_->stats().configurations;
  const double one_step = (blocked_end - start).cwiseAbs().maxCoeff() * 2;
  EXPECT_TRUE(*checker_->IsMotionFree(start, blocked_end, one_step));
  EXPECT_TRUE(*reference_->IsMotionFree(start, blocked_end, one_step));
  EXPECT_EQ(checker_->stats().configurations - before, 1u);

  // A free motion checks every sample.
  before = checker_->stats().configurations;
  EXPECT_TRUE(*checker_->IsMotionFree(start, free_end, kStep));
  EXPECT_TRUE(*reference_->IsMotionFree(start, free_end, kStep));
  EXPECT_EQ(checker_->stats().configurations - before,
            static_cast<uint64_t>(collision::MotionSteps(start, free_end, kStep)));
  ExpectSameCounts("motions");
}

TEST_P(CheckerConformanceTest, ContactsAreNamedAsInProcessAndNotCounted) {
  for (const Eigen::VectorXd& q : Take(samples_->colliding, 6)) {
    absl::StatusOr<collision::Contact> got = checker_->FindContact(q);
    ASSERT_TRUE(got.ok()) << got.status();
    const collision::Contact expected = *reference_->FindContact(q);
    EXPECT_FALSE(expected.a.empty());
    EXPECT_EQ(got->a, expected.a);
    EXPECT_EQ(got->b, expected.b);
  }
  absl::StatusOr<collision::Contact> none = checker_->FindContact(samples_->motion_free[0]);
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->a.empty() && none->b.empty());
  EXPECT_EQ(checker_->stats().configurations, 0u);
  EXPECT_EQ(checker_->stats().calls, 0u);
}

TEST_P(CheckerConformanceTest, BadInputIsInvalidArgumentWithTheReferencesMessage) {
  const int n = env_->problem.robot->num_positions();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const Eigen::VectorXd& q = env_->problem.q_start;
  Eigen::VectorXd q_nan = q;
  q_nan[2] = nan;
  Eigen::MatrixXd batch_nan = Batch(Take(samples_->colliding, 3));
  batch_nan(4, 1) = nan;
  const Eigen::MatrixXd batch = Batch(Take(samples_->colliding, 2));
  const std::string joint_2 = env_->problem.robot->joint_names()[2];
  const std::string joint_4 = env_->problem.robot->joint_names()[4];
  Eigen::Isometry3d pose_nan = Eigen::Isometry3d::Identity();
  pose_nan(1, 3) = nan;

  // Each bad call on a checker, with the message it must give.
  struct Case {
    const char* name;
    std::function<absl::Status(CollisionChecker&)> call;
    std::string message;
  };
  const Case cases[] = {
      {"wrong joint count",
       [&](CollisionChecker& c) { return c.IsConfigurationFree(q.head(n - 1)).status(); },
       absl::StrCat("configuration has ", n - 1, " joint values, the robot has ", n)},
      {"NaN joint", [&](CollisionChecker& c) { return c.IsConfigurationFree(q_nan).status(); },
       "configuration joint '" + joint_2 + "' is NaN"},
      {"NaN batch column",
       [&](CollisionChecker& c) { return c.FirstFreeConfiguration(batch_nan).status(); },
       "batch column 1 joint '" + joint_4 + "' is NaN"},
      {"empty batch",
       [&](CollisionChecker& c) { return c.AreConfigurationsFree(Eigen::MatrixXd(n, 0)).status(); },
       "empty batch: at least one configuration is needed"},
      {"batch rows",
       [&](CollisionChecker& c) {
         return c.FirstFreeConfigurationWithMotion(q, batch.topRows(n - 1), kStep, nullptr)
             .status();
       },
       absl::StrCat("batch has ", n - 1, " joint rows, the robot has ", n)},
      {"link index",
       [&](CollisionChecker& c) {
         return c.IsLinkPoseFree(-1, Eigen::Isometry3d::Identity()).status();
       },
       absl::StrCat("link index -1 outside [0, ", env_->problem.robot->num_links(), ")")},
      {"link pose", [&](CollisionChecker& c) { return c.IsLinkPoseFree(2, pose_nan).status(); },
       "pose of link 2 is not finite"},
      {"max_step 0", [&](CollisionChecker& c) { return c.IsMotionFree(q, q, 0).status(); },
       "motion max_step must be finite and > 0 (rad or m), got 0"},
      {"max_step < 0",
       [&](CollisionChecker& c) {
         return c.FirstFreeConfigurationWithMotion(q, batch, -0.5, nullptr).status();
       },
       "motion max_step must be finite and > 0 (rad or m), got -0.5"},
      {"NaN motion end",
       [&](CollisionChecker& c) { return c.IsMotionFree(q, q_nan, kStep).status(); },
       "motion end joint '" + joint_2 + "' is NaN"},
      {"NaN contact", [&](CollisionChecker& c) { return c.FindContact(q_nan).status(); },
       "configuration joint '" + joint_2 + "' is NaN"},
  };
  const uint64_t remote_calls = checker_->transport_stats().remote_calls;
  for (const Case& c : cases) {
    SCOPED_TRACE(c.name);
    const absl::Status got = c.call(*checker_);
    const absl::Status expected = c.call(*reference_);
    EXPECT_EQ(got.code(), absl::StatusCode::kInvalidArgument) << got;
    EXPECT_EQ(got.message(), c.message);
    EXPECT_EQ(got, expected);
  }
  EXPECT_EQ(checker_->stats().configurations, 0u);
  EXPECT_EQ(checker_->stats().link_queries, 0u);
  EXPECT_EQ(checker_->transport_stats().remote_calls, remote_calls) << "refused before any call";
  ExpectSameCounts("bad input");
}

INSTANTIATE_TEST_SUITE_P(
    Checkers, CheckerConformanceTest,
    ::testing::Values(Variant{std::nullopt, 0}, Variant{rpc::RemoteMode::kLinks, 1},
                      Variant{rpc::RemoteMode::kLinks, 2}, Variant{rpc::RemoteMode::kArm, 1},
                      Variant{rpc::RemoteMode::kArm, 2}, Variant{rpc::RemoteMode::kAngles, 1},
                      Variant{rpc::RemoteMode::kAngles, 2}, Variant{rpc::RemoteMode::kBatch, 1},
                      Variant{rpc::RemoteMode::kBatch, 2}),
    VariantName);

}  // namespace
}  // namespace vrc
