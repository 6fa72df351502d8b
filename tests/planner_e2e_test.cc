// End to end: the real planner binary (--collision none, a free port) driven by the real hmi:
// `hmi plan --planner` must give what `hmi plan --local` gives for the same flags (tree size, CD
// queries, every trajectory point), refuse the same plans with the same messages and exit codes,
// and `hmi status` must report the planner's health and model.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <array>
#include <cstdio>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "internal/cli/problem.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/fcl_checker.h"
#include "internal/testing/service_process.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using testing::ReadFile;

class PlannerEndToEnd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner =
        testing::ServiceProcess::Start(
            Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"});
    ASSERT_TRUE(planner.ok()) << planner.status();
    planner_ = planner->release();
  }
  static void TearDownTestSuite() {
    delete planner_;
    planner_ = nullptr;
  }
  void SetUp() override { ASSERT_NE(planner_, nullptr); }

  static std::string Hmi(const std::string& mode, const std::string& flags) {
    return Bin("hmi") + " plan " + mode + " --scenario pick-place " + flags;
  }
  static std::string Remote() { return "--planner " + planner_->address(); }

  static testing::ServiceProcess* planner_;
};
testing::ServiceProcess* PlannerEndToEnd::planner_ = nullptr;

TEST_F(PlannerEndToEnd, RrtOnThePlannerIsTheLocalPlan) {
  const std::string flags = "--type rrt --seed 4";
  const std::string out_file = ::testing::TempDir() + "/planner_e2e_rrt.json";
  const std::string err_file = ::testing::TempDir() + "/planner_e2e_rrt.err";
  // Remote: the summary on stdout, progress on stderr, the JSON object in --out.
  const ExecResult remote = Exec(Hmi(Remote(), flags) + " --out " + out_file + " 2> " + err_file);
  ASSERT_EQ(remote.exit_code, 0) << remote.out << ReadFile(err_file);
  EXPECT_THAT(remote.out, HasSubstr("RRT plan on pick-place (6 joints, seed 4)"));
  const ExecResult local = Exec(Hmi("--local", flags + " --json"));
  ASSERT_EQ(local.exit_code, 0) << local.out;

  const nlohmann::json r = nlohmann::json::parse(ReadFile(out_file));
  const nlohmann::json l = nlohmann::json::parse(local.out);
  ASSERT_TRUE(r["success"].get<bool>());
  EXPECT_EQ(r["tree_size"], l["tree_size"]);
  EXPECT_EQ(r["iterations"], l["iterations"]);
  EXPECT_EQ(r["collision_queries"], l["collision_queries"]);
  EXPECT_EQ(r["rrt_collision_queries"], l["rrt_collision_queries"]);
  EXPECT_EQ(r["waypoints"], l["waypoints"]);
  EXPECT_EQ(r["provenance"], l["provenance"]);
  EXPECT_EQ(r["trajectory"]["joint_names"], l["trajectory"]["joint_names"]);
  EXPECT_EQ(r["trajectory"]["cycle_s"], l["trajectory"]["cycle_s"]);
  const auto& rp = r["trajectory"]["points"];
  const auto& lp = l["trajectory"]["points"];
  ASSERT_EQ(rp.size(), lp.size());
  ASSERT_GE(rp.size(), 2u);
  for (size_t k = 0; k < rp.size(); ++k) {
    ASSERT_EQ(rp[k], lp[k]) << "trajectory point " << k << " (doubles printed round-trip exact)";
  }
  // The same keys as --local: no transport counters in-process.
  for (const auto& [key, value] : l.items()) EXPECT_TRUE(r.contains(key)) << key;
  for (const auto& [key, value] : r.items()) EXPECT_TRUE(l.contains(key)) << key;
  if (l["iterations"].get<int>() >= 5000) {
    EXPECT_THAT(ReadFile(err_file), HasSubstr("... iteration 5000: tree "));
  }
}

TEST_F(PlannerEndToEnd, RefusedPlansAreRefusedAlikeWithExitCode1) {
  // The straight PTP move from A to B hits the wall.
  const ExecResult remote = Exec(Hmi(Remote(), "--type ptp --json"));
  const ExecResult local = Exec(Hmi("--local", "--type ptp --json"));
  EXPECT_EQ(remote.exit_code, 1) << remote.out;
  EXPECT_EQ(local.exit_code, 1) << local.out;
  const nlohmann::json r = nlohmann::json::parse(remote.out);
  const nlohmann::json l = nlohmann::json::parse(local.out);
  EXPECT_FALSE(r["success"].get<bool>());
  EXPECT_THAT(r["error"].get<std::string>(), HasSubstr("FAILED_PRECONDITION: PTP trajectory "
                                                       "collides"));
  EXPECT_EQ(r, l);

  // A start outside the limits: INVALID_ARGUMENT from the planner, as in-process.
  const std::string bad_start = "--type ptp --start-joints 9,0,0,0,0,0 --json";
  const ExecResult remote_bad = Exec(Hmi(Remote(), bad_start));
  const ExecResult local_bad = Exec(Hmi("--local", bad_start));
  EXPECT_EQ(remote_bad.exit_code, 1);
  EXPECT_EQ(local_bad.exit_code, 1);
  EXPECT_THAT(remote_bad.out, HasSubstr("INVALID_ARGUMENT: start: joint"));
  EXPECT_EQ(nlohmann::json::parse(remote_bad.out), nlohmann::json::parse(local_bad.out));
}

TEST_F(PlannerEndToEnd, AnotherModelIsRefusedByHash) {
  // The planner runs without padding; an hmi problem with padding is another collision model.
  const ExecResult run = Exec(Hmi(Remote(), "--type ptp --padding 0.01 --json"));
  EXPECT_EQ(run.exit_code, 1) << run.out;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr("FAILED_PRECONDITION: model_hash "));
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr("does not match the planner's model"));
}

TEST(PlannerProcessTest, ARobotWithAnotherTcpIsRefusedByRobotHash) {
  // The bundled arm with the TCP at the tool flange, not at the carried box's centre: the same
  // links (a pod would not care) but other goal poses and another RRT metric.
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--tcp", "0,0,0,0,0,0"});
  ASSERT_TRUE(planner.ok()) << planner.status();
  const ExecResult run = Exec(Bin("hmi") + " plan --planner " + (*planner)->address() +
                              " --scenario pick-place --type ptp --json");
  EXPECT_EQ(run.exit_code, 1) << run.out;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr("FAILED_PRECONDITION: robot_hash "));
  EXPECT_THAT(j["error"].get<std::string>(),
              HasSubstr("kinematics, limits, geometry or TCP differ"));
}

TEST_F(PlannerEndToEnd, BadUsageIsExitCode2) {
  EXPECT_EQ(Exec(Hmi(Remote(), "--type ptp --seed 0") + " 2>&1").exit_code, 2)
      << "seed 0 cannot cross the wire (the proto reads it as 1)";
  EXPECT_EQ(Exec(Hmi(Remote(), "--local --type ptp") + " 2>&1").exit_code, 2);
  EXPECT_EQ(Exec(Bin("hmi") + " plan --scenario pick-place 2>&1").exit_code, 2);
  EXPECT_EQ(Exec(Hmi(Remote(), "--type warp") + " 2>&1").exit_code, 2);
}

TEST_F(PlannerEndToEnd, UnreachablePlannerIsExitCode1) {
  const ExecResult run =
      Exec(Hmi("--planner 127.0.0.1:1", "--type ptp --json --deadline-s 5") + " 2>/dev/null");
  EXPECT_EQ(run.exit_code, 1);
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_THAT(j["error"].get<std::string>(), HasSubstr("UNAVAILABLE: planner 127.0.0.1:1"));
}

TEST_F(PlannerEndToEnd, StatusShowsHealthAndModelHash) {
  const ExecResult run = Exec(Bin("hmi") + " status --planner " + planner_->address() + " --json");
  ASSERT_EQ(run.exit_code, 0) << run.out;
  const nlohmann::json j = nlohmann::json::parse(run.out);
  EXPECT_TRUE(j["ok"].get<bool>());
  ASSERT_EQ(j["services"].size(), 1u);
  const nlohmann::json& s = j["services"][0];
  EXPECT_EQ(s["kind"], "planner");
  EXPECT_EQ(s["health"], "SERVING");
  EXPECT_EQ(s["robot"], "powercube6");
  EXPECT_EQ(s["details"]["collision"], "none");
  // The model `hmi plan --scenario pick-place` plans with.
  setenv("VRC_DATA_DIR", (std::string(VRC_BINARY_DIR) + "/share/vrc").c_str(), 1);
  cli::ProblemFlags flags;
  flags.scenario = "pick-place";
  absl::StatusOr<cli::Problem> problem = cli::LoadProblem(flags);
  ASSERT_TRUE(problem.ok()) << problem.status();
  EXPECT_EQ(s["model_hash"].get<std::string>(),
            collision::CollisionModelHash(
                *problem->robot, 0.0, collision::ComputeAllowedCollisionMatrix(*problem->robot)));

  const ExecResult text = Exec(Bin("hmi") + " status --planner " + planner_->address());
  EXPECT_EQ(text.exit_code, 0);
  EXPECT_THAT(text.out, HasSubstr("SERVING  robot powercube6  model "));

  const ExecResult down = Exec(Bin("hmi") + " status --planner 127.0.0.1:1 --timeout-s 2");
  EXPECT_EQ(down.exit_code, 1) << down.out;
  EXPECT_THAT(down.out, HasSubstr("UNREACHABLE"));
}

// The whole chain: two collisiond pods, a planner checking on them (batch, round-robin), the hmi.
TEST(PlannerOnPodsTest, PlansAreTheLocalPlansAndStatusShowsEveryService) {
  std::vector<std::unique_ptr<testing::ServiceProcess>> pods;
  for (int i = 0; i < 2; ++i) {
    absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> pod = testing::ServiceProcess::Start(
        Bin("collisiond"),
        {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none", "--threads", "1"});
    ASSERT_TRUE(pod.ok()) << pod.status();
    pods.push_back(*std::move(pod));
  }
  const std::string target = "ipv4:" + pods[0]->address() + "," + pods[1]->address();
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--collision", "batch", "--collision-target", target});
  ASSERT_TRUE(planner.ok()) << planner.status();

  const ExecResult status =
      Exec(Bin("hmi") + " status --planner " + (*planner)->address() + " --collisiond " +
           pods[0]->address() + " --collisiond " + pods[1]->address() + " --json");
  ASSERT_EQ(status.exit_code, 0) << status.out;
  const nlohmann::json j = nlohmann::json::parse(status.out);
  ASSERT_EQ(j["services"].size(), 3u);
  EXPECT_EQ(j["services"][0]["details"]["collision"], "batch");
  EXPECT_EQ(j["services"][0]["details"]["collision_target"], target);
  for (const nlohmann::json& s : j["services"]) {
    EXPECT_EQ(s["health"], "SERVING") << s.dump();
    EXPECT_EQ(s["model_hash"], j["services"][0]["model_hash"]) << s.dump();
  }

  // A PTP move that is free, and the straight move through the wall (the pair named by a pod);
  // CONNECT (the default type) free and with the box level: the same path on 2 pods as
  // in-process.
  for (const std::string flags :
       {"--type ptp --constraint horizontal --goal-joints 1.0707963267948966,0.6226,1.2266,0,"
        "1.3923926535897935,0 --json",
        "--type ptp --json", "--seed 3 --json", "--type connect --constraint horizontal --json"}) {
    const ExecResult remote = Exec(Bin("hmi") + " plan --planner " + (*planner)->address() +
                                   " --scenario pick-place " + flags);
    const ExecResult local = Exec(Bin("hmi") + " plan --local --scenario pick-place " + flags);
    EXPECT_EQ(remote.exit_code, local.exit_code) << remote.out;
    nlohmann::json r = nlohmann::json::parse(remote.out);
    nlohmann::json l = nlohmann::json::parse(local.out);
    if (l["success"].get<bool>()) {
      EXPECT_GT(r["remote_calls"].get<int>(), 0);
      EXPECT_EQ(r["collision_queries"], l["collision_queries"]);
      EXPECT_EQ(r["trajectory"], l["trajectory"]);
      EXPECT_EQ(r["waypoints"], l["waypoints"]);
      EXPECT_EQ(r["tree_size"], l["tree_size"]);
    } else {
      EXPECT_EQ(r["error"], l["error"]);
      EXPECT_THAT(r["error"].get<std::string>(), HasSubstr("carried_box vs wall"));
    }
    EXPECT_EQ(r["provenance"], l["provenance"]);
  }
}

TEST(PlannerProcessTest, SigtermStopsItWithExitCode0) {
  absl::StatusOr<std::unique_ptr<testing::ServiceProcess>> planner = testing::ServiceProcess::Start(
      Bin("planner"),
      {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "127.0.0.1:0"});
  ASSERT_TRUE(planner.ok()) << planner.status();
  EXPECT_FALSE((*planner)->metrics_address().empty());
  (*planner)->Signal(SIGTERM);
  absl::StatusOr<int> code = (*planner)->Wait(20);
  ASSERT_TRUE(code.ok()) << code.status();
  EXPECT_EQ(*code, 0);
}

TEST(PlannerProcessTest, HelpListsEveryFlagAndBadFlagsAreExitCode2) {
  const ExecResult help = Exec(Bin("planner") + " --help");
  EXPECT_EQ(help.exit_code, 0);
  for (const char* flag :
       {"--plaintext", "--listen", "--metrics-listen", "--threads", "--robot", "--scenario",
        "--tip-link", "--tcp", "--scene", "--collision", "--collision-target", "--padding"}) {
    EXPECT_THAT(help.out, HasSubstr(std::string(flag) + "\n")) << flag;
  }
  EXPECT_EQ(Exec(Bin("planner") + " --plaintext --collision warp 2>&1").exit_code, 2);
  EXPECT_EQ(Exec(Bin("planner") + " --plaintext --collision batch 2>&1").exit_code, 2)
      << "a remote mode needs --collision-target";
  EXPECT_EQ(Exec(Bin("planner") + " --plaintext --robot /nonexistent.urdf 2>&1").exit_code, 2);
}

}  // namespace
}  // namespace vrc
