// `vrcbench elasticity` end to end: the real bench starts a real Prometheus and real collisiond
// pods (1 and 2), drives its load briefly and prints one JSON object whose figures were read back
// from Prometheus. Checks the shape, that Prometheus's count of checked configurations agrees with
// the bench's own, the plot, and that bad flags are refused naming the value. No timing
// thresholds (the machine is shared).
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>

#include "internal/testing/service_process.h"

namespace vrc {
namespace {

using ::testing::HasSubstr;

std::string Vrcbench() { return std::string(VRC_BINARY_DIR) + "/bin/vrcbench"; }

// Prometheus on PATH, or "" (then the tests that need it skip).
std::string PrometheusOnPath() { return process::FindOnPath("prometheus").value_or(""); }

TEST(VrcbenchElasticity, OneAndTwoPodsReadBackFromPrometheusAgreeWithTheBench) {
  if (PrometheusOnPath().empty()) {
    GTEST_SKIP() << "no prometheus on PATH (Debian package prometheus, scripts/install-deps.sh)";
  }
  char dir_template[] = "/tmp/vrcbench-elasticity-test-XXXXXX";
  ASSERT_NE(mkdtemp(dir_template), nullptr);
  const std::string dir = dir_template;
  const std::string plot = dir + "/elasticity.svg";
  // 3 s of load per row at a 0.5 s scrape interval, one plan per row: about 20 s in all.
  const testing::ExecResult r = testing::Exec(
      Vrcbench() + " elasticity --pods 1,2 --threads 1 --seconds 3 --scrape-interval-s 0.5 " +
      "--plans 1 --json --plot " + plot);
  ASSERT_EQ(r.exit_code, 0) << r.out;
  const nlohmann::json j = nlohmann::json::parse(r.out, nullptr, /*allow_exceptions=*/false);
  ASSERT_FALSE(j.is_discarded()) << r.out;
  EXPECT_EQ(j["experiment"], "elasticity");
  EXPECT_EQ(j["threads"], 1);
  EXPECT_EQ(j["clients"], 4);  // 2 x the largest pod count
  ASSERT_TRUE(j["rows"].is_array());
  ASSERT_EQ(j["rows"].size(), 2u);
  for (int i = 0; i < 2; ++i) {
    const nlohmann::json& row = j["rows"][i];
    SCOPED_TRACE(row.dump());
    EXPECT_EQ(row["pods"], i + 1);
    for (const char* key : {"checks_per_s", "p50_ms", "p99_ms", "planning_s", "bench_checks_per_s",
                            "client_p50_ms", "client_p99_ms"}) {
      ASSERT_TRUE(row[key].is_number()) << key;
      EXPECT_GT(row[key].get<double>(), 0) << key;
    }
    EXPECT_LE(row["p50_ms"].get<double>(), row["p99_ms"].get<double>());
    EXPECT_LE(row["client_p50_ms"].get<double>(), row["client_p99_ms"].get<double>());
    // Prometheus's increase of the pods' counter is what the clients had answered: the bench
    // checks this within 1 % (and fails otherwise); here exactly, as nothing else used the pods.
    const double bench_checks = row["bench_checks"].get<double>();
    EXPECT_GT(bench_checks, 0);
    EXPECT_EQ(row["prometheus_checks"].get<double>(), bench_checks);
    EXPECT_EQ(row["pod_reported_checks"].get<double>(), bench_checks);
    EXPECT_TRUE(row["cross_check_errors"].empty());
    // rate() over the window within the bench's stated tolerance of its own count / wall time.
    const double bench_rate = row["bench_checks_per_s"].get<double>();
    EXPECT_LE(std::abs(row["checks_per_s"].get<double>() - bench_rate),
              j["rate_tolerance"].get<double>() * bench_rate);
    // Every pod was scraped and answered part of the load.
    ASSERT_TRUE(row["pod_checks_per_s"].is_object());
    EXPECT_EQ(row["pod_checks_per_s"].size(), static_cast<size_t>(i + 1));
    for (const auto& [instance, rate] : row["pod_checks_per_s"].items()) {
      EXPECT_GT(rate.get<double>(), 0) << instance;
    }
    EXPECT_EQ(row["plans"], 1);
  }
  std::ifstream in(plot);
  std::stringstream svg;
  svg << in.rdbuf();
  EXPECT_THAT(svg.str(), HasSubstr("<svg"));
  EXPECT_THAT(svg.str(), HasSubstr("checks per second (configurations/s)"));
  EXPECT_THAT(svg.str(), HasSubstr("collisiond pods (processes)"));
  EXPECT_THAT(svg.str(), HasSubstr("</svg>"));
  std::remove(plot.c_str());
  rmdir(dir.c_str());
}

TEST(VrcbenchElasticity, RefusesZeroPodsNamingIt) {
  const testing::ExecResult r = testing::Exec(Vrcbench() + " elasticity --pods 1,0 --json 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("--pods: '0' is not a pod count of 1..64"));
}

TEST(VrcbenchElasticity, RefusesAnUnknownFlagNamingIt) {
  const testing::ExecResult r =
      testing::Exec(Vrcbench() + " elasticity --no-such-flag 3 --json 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("unknown flag --no-such-flag"));
}

TEST(VrcbenchElasticity, RefusesTooFewClientsForThePods) {
  const testing::ExecResult r =
      testing::Exec(Vrcbench() + " elasticity --pods 1,2,4 --clients 6 --json 2>&1");
  EXPECT_EQ(r.exit_code, 2) << r.out;
  EXPECT_THAT(r.out, HasSubstr("--clients 6 is fewer than 2 x 4 pods"));
}

TEST(VrcbenchElasticity, RefusesAMissingPrometheusBinaryNamingIt) {
  const testing::ExecResult r = testing::Exec(
      Vrcbench() + " elasticity --pods 1 --prometheus /nonexistent/prometheus --json 2>&1");
  EXPECT_EQ(r.exit_code, 1) << r.out;
  EXPECT_THAT(r.out, HasSubstr("prometheus binary '/nonexistent/prometheus' is not executable"));
}

}  // namespace
}  // namespace vrc
