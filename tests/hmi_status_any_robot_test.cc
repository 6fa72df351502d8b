// `hmi status` against the deployments' shape (issue 15): a pool of `collisiond --robot none`
// pods (no model of their own) behind a planner of two robots. The pod is SERVING and reported
// as serving any robot, not as a problem; so is a pod started with another model (the planner sends
// its own with its first check).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "internal/testing/service_process.h"

namespace vrc {
namespace {

using testing::Bin;
using testing::Exec;
using testing::ExecResult;
using ::testing::HasSubstr;

std::string ShareDir() { return std::string(VRC_BINARY_DIR) + "/share/vrc"; }

TEST(HmiStatusAnyRobot, APodOfNoRobotBehindAPlannerOfTwoIsHealthy) {
  auto pod = testing::ServiceProcess::Start(
      Bin("collisiond"),
      {"--robot", "none", "--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"});
  ASSERT_TRUE(pod.ok()) << pod.status();
  auto planner = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--robots", ShareDir() + "/cells/two-arms.yaml", "--collision", "batch",
                       "--collision-target", "ipv4:" + (*pod)->address()});
  ASSERT_TRUE(planner.ok()) << planner.status();
  const std::string status = Bin("hmi") + " status --plaintext --planner " + (*planner)->address() +
                             " --collisiond ipv4:" + (*pod)->address();
  const ExecResult json = Exec(status + " --json");
  ASSERT_EQ(json.exit_code, 0) << json.out;
  const nlohmann::json j = nlohmann::json::parse(json.out);
  EXPECT_TRUE(j["ok"].get<bool>());
  EXPECT_TRUE(j["problems"].empty()) << json.out;
  ASSERT_EQ(j["services"].size(), 2u);
  const nlohmann::json& collisiond = j["services"][1];
  EXPECT_EQ(collisiond["kind"], "collisiond");
  EXPECT_EQ(collisiond["health"], "SERVING");
  EXPECT_EQ(collisiond["model_hash"], "");
  EXPECT_EQ(collisiond["robot"], "none");
  EXPECT_TRUE(collisiond["details"]["planner_models_held"].empty()) << json.out;
  const ExecResult text = Exec(status);
  EXPECT_EQ(text.exit_code, 0) << text.out;
  // The two arms are one model: the planner has one distinct model, which the pod gets inline.
  EXPECT_THAT(text.out, HasSubstr("robot none (serves the models clients send)  holds 0 of the 1 "
                                  "planner models"));
}

// A pod started with another model still serves the planner's robots (the planner sends their
// models with its first check): healthy, and it says it holds none of them yet.
TEST(HmiStatusAnyRobot, APodStartedWithAnotherModelIsNoProblem) {
  // The bundled arm with padding: another model hash than the planner's robots.
  auto pod = testing::ServiceProcess::Start(
      Bin("collisiond"),
      {"--padding", "0.01", "--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none"});
  ASSERT_TRUE(pod.ok()) << pod.status();
  auto planner = testing::ServiceProcess::Start(
      Bin("planner"), {"--plaintext", "--listen", "127.0.0.1:0", "--metrics-listen", "none",
                       "--robots", ShareDir() + "/cells/two-arms.yaml"});
  ASSERT_TRUE(planner.ok()) << planner.status();
  const ExecResult r = Exec(Bin("hmi") + " status --plaintext --planner " + (*planner)->address() +
                            " --collisiond ipv4:" + (*pod)->address() + " 2>&1");
  EXPECT_EQ(r.exit_code, 0) << r.out;
  EXPECT_THAT(r.out, HasSubstr("SERVING  robot powercube6  model "));
  EXPECT_THAT(r.out, HasSubstr("holds 0 of the 1 planner models"));
  EXPECT_THAT(r.out, ::testing::Not(HasSubstr("problem:")));
}

}  // namespace
}  // namespace vrc
