// The remote collision checkers against real collisiond processes on loopback: every variant
// (links, arm, angles, batch) gives the in-process checker's verdicts and counts on the bundled
// Pick & Place problem, the RRT grows the identical tree through any of them and any number of
// pods, a pod killed mid-plan does not change the plan, and a pod with another model is refused.
#include "internal/collision_service/remote_checker.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <chrono>
#include <fstream>
#include <memory>
#include <set>
#include <thread>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/common/rng.h"
#include "internal/planning/connect.h"
#include "internal/planning/rrt.h"
#include "internal/testing/service_process.h"
#include "tests/pick_place_pods.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

class RemoteCheckerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<std::unique_ptr<testing::PickPlacePods>> env = testing::PickPlacePods::Start();
    ASSERT_TRUE(env.ok()) << env.status();
    env_ = env->release();
    problem_ = &env_->problem;
    fcl_ = &env_->fcl;
    for (int i = 0; i < 2; ++i) pods_[i] = env_->pods[i].get();
    model_hash_ = new std::string(env_->collision_model_hash());
  }
  static void TearDownTestSuite() {
    delete env_;
    env_ = nullptr;
    problem_ = nullptr;
    fcl_ = nullptr;
    pods_[0] = pods_[1] = nullptr;
    delete model_hash_;
  }

  static std::string Target(int pods) { return env_->Target(pods); }

  static std::unique_ptr<collision::CollisionChecker> Remote(rpc::RemoteMode mode, int pods) {
    auto connected = rpc::CollisionPods::Connect(Target(pods), *model_hash_);
    EXPECT_TRUE(connected.ok()) << connected.status();
    if (!connected.ok()) return nullptr;
    rpc::RemoteOptions options;
    options.mode = mode;
    auto checker =
        rpc::MakeRemoteChecker(*connected, problem_->robot, problem_->scene, *fcl_, options);
    EXPECT_TRUE(checker.ok()) << checker.status();
    if (!checker.ok()) return nullptr;
    return *std::move(checker);
  }

  static std::unique_ptr<collision::CollisionChecker> Local() {
    auto checker = collision::FclCollisionChecker::Create(*problem_->robot, problem_->scene, *fcl_);
    EXPECT_TRUE(checker.ok()) << checker.status();
    return *std::move(checker);
  }

  // Configurations near the start and goal: a mix of free and colliding ones.
  static Eigen::MatrixXd Samples(int count, uint64_t seed) {
    Rng rng(seed);
    const int n = problem_->robot->num_positions();
    Eigen::MatrixXd q(n, count);
    for (int c = 0; c < count; ++c) {
      const Eigen::VectorXd& base = (c % 2 == 0) ? problem_->q_start : *problem_->q_goal;
      for (int j = 0; j < n; ++j) q(j, c) = base[j] + rng.Uniform(-0.6, 0.6);
    }
    return q;
  }

  static inline testing::PickPlacePods* env_ = nullptr;
  static inline cli::Problem* problem_ = nullptr;
  static inline collision::FclOptions* fcl_ = nullptr;
  static inline std::string* model_hash_ = nullptr;
  static inline testing::ServiceProcess* pods_[2] = {nullptr, nullptr};
};

constexpr rpc::RemoteMode kModes[] = {rpc::RemoteMode::kLinks, rpc::RemoteMode::kArm,
                                      rpc::RemoteMode::kAngles, rpc::RemoteMode::kBatch};

TEST_F(RemoteCheckerTest, EveryVariantGivesTheInProcessVerdictsAndCounts) {
  const Eigen::MatrixXd q = Samples(80, 7);
  auto local = Local();
  const std::vector<bool> expected = *local->AreConfigurationsFree(q);
  int free = 0;
  for (bool f : expected) free += f ? 1 : 0;
  ASSERT_GT(free, 5);
  ASSERT_LT(free, 75);
  const uint64_t q0 = local->stats().configurations;
  const int first = *local->FirstFreeConfiguration(q);
  const uint64_t first_count = local->stats().configurations - q0;
  std::vector<int> blocked;
  const int with_motion =
      *local->FirstFreeConfigurationWithMotion(problem_->q_start, q, 0.01, &blocked);
  const uint64_t motion_count = local->stats().configurations - q0 - first_count;
  const bool motion = *local->IsMotionFree(problem_->q_start, *problem_->q_goal, 0.01);
  for (rpc::RemoteMode mode : kModes) {
    SCOPED_TRACE(rpc::RemoteModeName(mode));
    for (int pods : {1, 2}) {
      SCOPED_TRACE(absl::StrCat(pods, " pods"));
      auto remote = Remote(mode, pods);
      ASSERT_NE(remote, nullptr);
      EXPECT_EQ(remote->checker_hash(), local->checker_hash());
      absl::StatusOr<std::vector<bool>> verdicts = remote->AreConfigurationsFree(q);
      ASSERT_TRUE(verdicts.ok()) << verdicts.status();
      EXPECT_EQ(*verdicts, expected);
      EXPECT_EQ(remote->stats().configurations, 80u);
      const uint64_t r0 = remote->stats().configurations;
      EXPECT_EQ(*remote->FirstFreeConfiguration(q), first);
      EXPECT_EQ(remote->stats().configurations - r0, first_count);
      std::vector<int> remote_blocked;
      EXPECT_EQ(
          *remote->FirstFreeConfigurationWithMotion(problem_->q_start, q, 0.01, &remote_blocked),
          with_motion);
      EXPECT_EQ(remote_blocked, blocked);
      EXPECT_EQ(remote->stats().configurations - r0 - first_count, motion_count);
      EXPECT_EQ(*remote->IsMotionFree(problem_->q_start, *problem_->q_goal, 0.01), motion);
      EXPECT_GT(remote->transport_stats().remote_calls, 0u);
      EXPECT_GT(remote->transport_stats().bytes_sent, 0u);
    }
  }
}

TEST_F(RemoteCheckerTest, ContactIsNamedByThePod) {
  auto local = Local();
  const Eigen::MatrixXd q = Samples(40, 3);
  auto remote = Remote(rpc::RemoteMode::kBatch, 2);
  ASSERT_NE(remote, nullptr);
  for (int c = 0; c < q.cols(); ++c) {
    const collision::Contact a = *local->FindContact(q.col(c));
    const collision::Contact b = *remote->FindContact(q.col(c));
    EXPECT_EQ(a.a, b.a);
    EXPECT_EQ(a.b, b.b);
  }
}

TEST_F(RemoteCheckerTest, BadInputIsRefusedBeforeAnyCall) {
  auto remote = Remote(rpc::RemoteMode::kBatch, 1);
  ASSERT_NE(remote, nullptr);
  absl::StatusOr<bool> wrong = remote->IsConfigurationFree(Eigen::VectorXd::Zero(2));
  EXPECT_EQ(wrong.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(wrong.status().message(), HasSubstr("has 2 joint values, the robot has 6"));
  Eigen::VectorXd nan = problem_->q_start;
  nan[3] = std::nan("");
  absl::StatusOr<bool> bad = remote->IsConfigurationFree(nan);
  EXPECT_THAT(bad.status().message(),
              HasSubstr("joint '" + problem_->robot->joint_names()[3] + "' is NaN"));
  absl::StatusOr<int> empty = remote->FirstFreeConfiguration(Eigen::MatrixXd(6, 0));
  EXPECT_THAT(empty.status().message(), HasSubstr("empty batch"));
  EXPECT_EQ(remote->transport_stats().remote_calls, 0u);
}

// The RRT through every variant and pod count grows the same tree as in-process: the first
// iterations of a search (a whole Pick & Place plan costs minutes through the one-call-per-query
// variants; the planner end-to-end test compares a whole plan through the batch variant).
TEST_F(RemoteCheckerTest, RrtIsIdenticalThroughEveryVariant) {
  planning::RrtOptions options;
  options.seed = 4;
  options.max_iterations = 150;
  auto local = Local();
  absl::StatusOr<planning::RrtResult> expected = planning::PlanRrt(
      *problem_->robot, *local, problem_->q_start, *problem_->q_goal, std::nullopt, options);
  ASSERT_TRUE(expected.ok()) << expected.status();
  ASSERT_GT(expected->tree_size, 50);
  for (rpc::RemoteMode mode : kModes) {
    for (int pods : {1, 2}) {
      SCOPED_TRACE(absl::StrCat(rpc::RemoteModeName(mode), " on ", pods, " pods"));
      auto remote = Remote(mode, pods);
      ASSERT_NE(remote, nullptr);
      absl::StatusOr<planning::RrtResult> got = planning::PlanRrt(
          *problem_->robot, *remote, problem_->q_start, *problem_->q_goal, std::nullopt, options);
      ASSERT_TRUE(got.ok()) << got.status();
      EXPECT_EQ(got->solved, expected->solved);
      EXPECT_EQ(got->tree_size, expected->tree_size);
      EXPECT_EQ(got->iterations, expected->iterations);
      EXPECT_EQ(got->cd_queries, expected->cd_queries);
      ASSERT_EQ(got->path.size(), expected->path.size());
      for (size_t k = 0; k < got->path.size(); ++k) {
        EXPECT_EQ(got->path[k], expected->path[k]) << "waypoint " << k;
      }
    }
  }
}

// The CONNECT planner through every variant and pod count finds the in-process path bit for bit,
// free and with the box kept level (a whole plan: a few hundred configurations). In the batch
// variant every planning step is one message.
TEST_F(RemoteCheckerTest, ConnectIsIdenticalThroughEveryVariant) {
  // The scenario's constraint: E's z within 10 degrees of the world's +z.
  const planning::HorizontalConstraint level{Eigen::Vector3d::UnitZ(), 10 * M_PI / 180};
  for (const std::optional<planning::HorizontalConstraint>& constraint :
       {std::optional<planning::HorizontalConstraint>(),
        std::optional<planning::HorizontalConstraint>(level)}) {
    planning::ConnectOptions options;
    options.seed = 4;
    auto local = Local();
    absl::StatusOr<planning::ConnectResult> expected = planning::PlanConnect(
        *problem_->robot, *local, problem_->q_start, *problem_->q_goal, constraint, options);
    ASSERT_TRUE(expected.ok()) << expected.status();
    ASSERT_TRUE(expected->solved);
    ASSERT_GT(expected->path.size(), 2u) << "the direct motion must not be the answer";
    for (rpc::RemoteMode mode : kModes) {
      for (int pods : {1, 2}) {
        SCOPED_TRACE(absl::StrCat(rpc::RemoteModeName(mode), " on ", pods, " pods, ",
                                  constraint.has_value() ? "Con=1" : "Con=0"));
        auto remote = Remote(mode, pods);
        ASSERT_NE(remote, nullptr);
        const uint64_t remote_before = remote->transport_stats().remote_calls;
        absl::StatusOr<planning::ConnectResult> got = planning::PlanConnect(
            *problem_->robot, *remote, problem_->q_start, *problem_->q_goal, constraint, options);
        ASSERT_TRUE(got.ok()) << got.status();
        EXPECT_EQ(got->solved, expected->solved);
        EXPECT_EQ(got->iterations, expected->iterations);
        EXPECT_EQ(got->start_tree_size, expected->start_tree_size);
        EXPECT_EQ(got->goal_tree_size, expected->goal_tree_size);
        EXPECT_EQ(got->cd_queries, expected->cd_queries);
        ASSERT_EQ(got->path.size(), expected->path.size());
        for (size_t k = 0; k < got->path.size(); ++k) {
          EXPECT_EQ(got->path[k], expected->path[k]) << "waypoint " << k;
        }
        if (mode == rpc::RemoteMode::kBatch && pods == 1) {
          EXPECT_EQ(remote->transport_stats().remote_calls - remote_before, got->checker_calls)
              << "one message per planning step";
        }
      }
    }
  }
}

// A third pod joins, serves a plan, and is killed in the middle of it: the checker goes on with
// the others and the plan is the one in-process planning gives.
TEST_F(RemoteCheckerTest, PodKilledMidPlanDoesNotChangeThePlan) {
  planning::RrtOptions options;
  options.seed = 4;
  options.max_iterations = 1500;
  auto local = Local();
  absl::StatusOr<planning::RrtResult> expected = planning::PlanRrt(
      *problem_->robot, *local, problem_->q_start, *problem_->q_goal, std::nullopt, options);
  ASSERT_TRUE(expected.ok()) << expected.status();

  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> doomed = testing::StartPod(*problem_, 1);
  ASSERT_TRUE(doomed.ok()) << doomed.status();
  const std::string target = absl::StrCat("ipv4:", (*doomed)->address(), ",", pods_[0]->address(),
                                          ",", pods_[1]->address());
  auto pods = rpc::CollisionPods::Connect(target, *model_hash_);
  ASSERT_TRUE(pods.ok()) << pods.status();
  rpc::RemoteOptions remote_options;
  remote_options.mode = rpc::RemoteMode::kBatch;
  // Every batch split across all three pods, so that the doomed one is in use when it dies.
  remote_options.split_streams = 3;
  remote_options.min_split_configurations = 1;
  auto remote =
      rpc::MakeRemoteChecker(*pods, problem_->robot, problem_->scene, *fcl_, remote_options);
  ASSERT_TRUE(remote.ok()) << remote.status();
  // Kill the pod once the plan has made some calls through it.
  int progress_calls = 0;
  options.progress_every = 20;
  options.on_progress = [&](const planning::RrtProgress&) {
    if (++progress_calls == 2) (*doomed)->Signal(SIGKILL);
  };
  absl::StatusOr<planning::RrtResult> got = planning::PlanRrt(
      *problem_->robot, **remote, problem_->q_start, *problem_->q_goal, std::nullopt, options);
  ASSERT_TRUE(got.ok()) << got.status();
  ASSERT_GE(progress_calls, 2) << "the plan ended before the pod was killed";
  // The pod is gone (round robin may have given the checker's streams to the other pods only, so
  // retries are not asserted; the split across three streams makes its use all but certain).
  absl::StatusOr<int> exit = (*doomed)->Wait(5);
  ASSERT_TRUE(exit.ok()) << exit.status();
  EXPECT_EQ(*exit, -SIGKILL);
  EXPECT_EQ(got->solved, expected->solved);
  EXPECT_EQ(got->tree_size, expected->tree_size);
  EXPECT_EQ(got->cd_queries, expected->cd_queries);
  EXPECT_EQ(got->path, expected->path);
}

// True once /proc/<pid>/stat reports the process stopped ('T'), within 5 s.
bool WaitUntilStopped(pid_t pid) {
  const std::string path = absl::StrCat("/proc/", pid, "/stat");
  for (int i = 0; i < 500; ++i) {
    std::ifstream stat(path);
    std::string line;
    std::getline(stat, line);
    // "pid (comm) S ...": the state follows the last ')'.
    const size_t paren = line.rfind(')');
    if (paren != std::string::npos && paren + 2 < line.size() && line[paren + 2] == 'T') {
      return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

// A pod that stops answering (SIGSTOP: its connection stays up) costs one call timeout; the
// message is then repeated on another pod and the answer is the in-process one.
TEST_F(RemoteCheckerTest, HungPodIsLeftAfterTheCallTimeout) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> hung = testing::StartPod(*problem_, 1);
  ASSERT_TRUE(hung.ok()) << hung.status();
  auto pods = rpc::CollisionPods::Connect(
      absl::StrCat("ipv4:", (*hung)->address(), ",", pods_[0]->address()), *model_hash_);
  ASSERT_TRUE(pods.ok()) << pods.status();
  // Both pods hold the scene first (building it can take seconds on a sanitizer build), so the
  // short call timeout below only measures the hang.
  for (const std::string& address : {(*hung)->address(), pods_[0]->address()}) {
    auto one = rpc::CollisionPods::Connect("ipv4:" + address, *model_hash_);
    ASSERT_TRUE(one.ok()) << one.status();
    rpc::RemoteOptions warm;
    warm.mode = rpc::RemoteMode::kAngles;
    auto checker = rpc::MakeRemoteChecker(*one, problem_->robot, problem_->scene, *fcl_, warm);
    ASSERT_TRUE(checker.ok()) << checker.status();
    ASSERT_TRUE((*checker)->IsConfigurationFree(problem_->q_start).ok());
  }
  rpc::RemoteOptions options;
  options.mode = rpc::RemoteMode::kBatch;
  options.call_timeout_ms = 2000;
  auto local = Local();
  const Eigen::MatrixXd q = Samples(20, 11);
  const std::vector<bool> expected = *local->AreConfigurationsFree(q);
  // Round robin gives each new stream the next pod, but other calls (the scene's registration)
  // take turns too: open checkers until one's stream is on the pod about to hang.
  std::unique_ptr<rpc::RemoteCollisionChecker> on_hung;
  for (int i = 0; i < 16 && on_hung == nullptr; ++i) {
    auto remote = rpc::MakeRemoteChecker(*pods, problem_->robot, problem_->scene, *fcl_, options);
    ASSERT_TRUE(remote.ok()) << remote.status();
    ASSERT_TRUE((*remote)->IsConfigurationFree(problem_->q_start).ok());
    const std::vector<std::string> peers = (*remote)->stream_peers();
    ASSERT_EQ(peers.size(), 1u);
    if (absl::EndsWith(peers[0], (*hung)->address())) on_hung = *std::move(remote);
  }
  ASSERT_NE(on_hung, nullptr) << "no stream opened on " << (*hung)->address() << " in 16 tries";
  (*hung)->Signal(SIGSTOP);
  // kill() only queues the stop: on a loaded machine the pod can still answer the next message
  // before the kernel has stopped all its threads. Wait until /proc says it is stopped.
  ASSERT_TRUE(WaitUntilStopped((*hung)->pid())) << "pod " << (*hung)->pid() << " did not stop";
  absl::StatusOr<std::vector<bool>> got = on_hung->AreConfigurationsFree(q);
  ASSERT_TRUE(got.ok()) << got.status();
  EXPECT_EQ(*got, expected);
  EXPECT_GE(on_hung->transport_stats().retries, 1u);
  const std::vector<std::string> peers = on_hung->stream_peers();
  ASSERT_EQ(peers.size(), 1u);
  EXPECT_TRUE(absl::EndsWith(peers[0], pods_[0]->address())) << peers[0];
  (*hung)->Signal(SIGCONT);
}

// Every plan opens its streams in the same order with the same number of round-robin picks, so
// without the StreamBalancer the first stream of each plan (the one its unsplit messages ride)
// lands on the same pod. Three sequential plans on three pods: their first streams are not all on
// one pod, and every stream closed and message sent is accounted for.
TEST_F(RemoteCheckerTest, SequentialPlansDoNotAllPutTheirFirstStreamOnOnePod) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> third = testing::StartPod(*problem_, 1);
  ASSERT_TRUE(third.ok()) << third.status();
  auto pods =
      rpc::CollisionPods::Connect(absl::StrCat(Target(2), ",", (*third)->address()), *model_hash_);
  ASSERT_TRUE(pods.ok()) << pods.status();
  ASSERT_EQ((*pods)->stream_balancer().known_pods(), 3);
  rpc::RemoteOptions options;
  options.mode = rpc::RemoteMode::kBatch;  // split over the 3 listed pods
  std::set<std::string> first_pods;
  for (int plan = 0; plan < 3; ++plan) {
    SCOPED_TRACE(absl::StrCat("plan ", plan));
    auto checker = rpc::MakeRemoteChecker(*pods, problem_->robot, problem_->scene, *fcl_, options);
    ASSERT_TRUE(checker.ok()) << checker.status();
    // A one-configuration message on the first stream, then a batch split over three streams.
    ASSERT_TRUE((*checker)->IsConfigurationFree(problem_->q_start).ok());
    ASSERT_TRUE((*checker)->AreConfigurationsFree(Samples(96, plan + 1)).ok());
    const std::vector<std::string> peers = (*checker)->stream_peers();
    ASSERT_EQ(peers.size(), 3u);
    first_pods.insert(peers[0]);
  }
  EXPECT_GE(first_pods.size(), 2u);
  const std::vector<rpc::StreamBalancer::Load> loads = (*pods)->stream_balancer().loads();
  ASSERT_EQ(loads.size(), 3u);
  uint64_t messages = 0;
  for (const rpc::StreamBalancer::Load& load : loads) {
    EXPECT_EQ(load.open_streams, 0) << load.peer;
    messages += load.messages;
  }
  // 4 per plan, plus one repeat with the scene inline per pod that lacked it.
  EXPECT_GE(messages, 12u);
  EXPECT_LE(messages, 15u);
}

TEST_F(RemoteCheckerTest, PodWithAnotherModelIsRefusedByNameAndHash) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> padded =
      testing::StartPod(*problem_, 1, {"--padding", "0.01"});
  ASSERT_TRUE(padded.ok()) << padded.status();
  auto pods = rpc::CollisionPods::Connect(
      absl::StrCat("ipv4:", pods_[0]->address(), ",", (*padded)->address()), *model_hash_);
  ASSERT_FALSE(pods.ok());
  EXPECT_EQ(pods.status().code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_THAT(pods.status().message(), HasSubstr((*padded)->address()));
  EXPECT_THAT(pods.status().message(), HasSubstr("powercube6"));
  EXPECT_THAT(pods.status().message(), HasSubstr(*model_hash_));
}

}  // namespace
}  // namespace vrc
