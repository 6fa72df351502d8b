// `vrcbench robots` end to end: two robots planning at once through one real planner on one real
// `collisiond --robot none` pod, briefly (2 s), figures read back from a real Prometheus: the
// JSON's fields, that every plan succeeded, that Prometheus counted exactly the clients' plans per
// robot; without Prometheus the bench says so and reports the clients' own figures. No timing
// thresholds (the machine is shared).
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include <string>

#include "internal/testing/service_process.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

std::string Vrcbench() { return std::string(VRC_BINARY_DIR) + "/bin/vrcbench"; }

// Every row's shape, and that each robot planned and none failed.
void ExpectRowsAllPlanned(const nlohmann::json& j, bool prometheus) {
  EXPECT_EQ(j["experiment"], "robots");
  EXPECT_EQ(j["scenario"], "pick-place");
  ASSERT_TRUE(j["rows"].is_array());
  ASSERT_EQ(j["rows"].size(), 1u);
  const nlohmann::json& row = j["rows"][0];
  SCOPED_TRACE(row.dump());
  EXPECT_EQ(row["robots"], 2);
  EXPECT_EQ(row["pods"], 1);
  EXPECT_EQ(row["prometheus"], prometheus);
  for (const char* key :
       {"plans", "plans_per_s", "p50_ms", "p99_ms", "client_p50_ms", "client_p99_ms", "wall_s"}) {
    ASSERT_TRUE(row[key].is_number()) << key;
    EXPECT_GT(row[key].get<double>(), 0) << key;
  }
  EXPECT_LE(row["p50_ms"].get<double>(), row["p99_ms"].get<double>());
  EXPECT_EQ(row["errors"], 0);
  EXPECT_TRUE(row["cross_check_errors"].empty());
  EXPECT_EQ(row["plans"].get<double>(), row["client_plans"].get<double>());
  ASSERT_EQ(row["per_robot"].size(), 2u);
  double sum = 0;
  for (int r = 0; r < 2; ++r) {
    const nlohmann::json& robot = row["per_robot"][r];
    EXPECT_EQ(robot["name"], "arm_" + std::to_string(r));
    EXPECT_EQ(robot["errors"], 0);
    EXPECT_EQ(robot["first_error"], "");
    EXPECT_GT(robot["client_plans"].get<int>(), 0);
    // Prometheus's exact count of the planner's ok plans for this robot is the client's.
    EXPECT_EQ(robot["plans"].get<double>(), robot["client_plans"].get<double>());
    ASSERT_TRUE(robot["p50_ms"].is_number());
    ASSERT_TRUE(robot["p99_ms"].is_number());
    sum += robot["plans"].get<double>();
  }
  EXPECT_EQ(sum, row["plans"].get<double>());
}

TEST(VrcbenchRobots, TwoRobotsOnOnePodAllPlanReadBackFromPrometheus) {
  if (!process::FindOnPath("prometheus").ok()) {
    GTEST_SKIP() << "no prometheus on PATH (Debian package prometheus, scripts/install-deps.sh)";
  }
  const testing::ExecResult r = testing::Exec(
      Vrcbench() + " robots --robots 2 --pods 1 --seconds 2 --scrape-interval-s 0.5 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_THAT(j["source"].get<std::string>(), HasSubstr("vrc_planner_plans_total"));
  ExpectRowsAllPlanned(j, true);
}

TEST(VrcbenchRobots, WithoutPrometheusSaysSoAndCountsOnTheClientSide) {
  // PATH without prometheus: the bench finds its pods and planner beside itself, not on PATH.
  const testing::ExecResult r = testing::Exec("env PATH=/nonexistent " + Vrcbench() +
                                              " robots --robots 2 --pods 1 --seconds 1 --json");
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_THAT(j["source"].get<std::string>(), HasSubstr("no Prometheus"));
  ExpectRowsAllPlanned(j, false);
}

TEST(VrcbenchRobots, RefusesZeroRobotsNamingIt) {
  const testing::ExecResult r = testing::Exec(Vrcbench() + " robots --robots 0 --json 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("--robots: '0' is not a count of 1..64"));
}

}  // namespace
}  // namespace vrc
