#include "internal/metrics/prometheus_server.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <stdlib.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "internal/metrics/metrics.h"
#include "prometheus/counter.h"
#include "prometheus/registry.h"

namespace vrc::metrics {
namespace {

using ::testing::HasSubstr;

// An answer of Prometheus 2.x to sum by (instance) (rate(...)).
constexpr char kTwoSeries[] = R"({"status":"success","data":{"resultType":"vector","result":[
  {"metric":{"instance":"127.0.0.1:9151","job":"collisiond"},"value":[1700000000.25,"1234.5"]},
  {"metric":{"instance":"127.0.0.1:9152"},"value":[1700000000.25,"NaN"]}]}})";

TEST(ParseInstantVectorTest, ReadsLabelsAndValues) {
  absl::StatusOr<std::vector<PrometheusServer::Sample>> v = ParseInstantVector(kTwoSeries, "e");
  ASSERT_TRUE(v.ok()) << v.status();
  ASSERT_EQ(v->size(), 2u);
  EXPECT_EQ((*v)[0].labels.at("instance"), "127.0.0.1:9151");
  EXPECT_EQ((*v)[0].labels.at("job"), "collisiond");
  EXPECT_EQ((*v)[0].value, 1234.5);
  EXPECT_EQ((*v)[1].labels.size(), 1u);
  EXPECT_TRUE(std::isnan((*v)[1].value));
}

TEST(ParseInstantVectorTest, AnEmptyVectorIsNoSeries) {
  absl::StatusOr<std::vector<PrometheusServer::Sample>> v =
      ParseInstantVector(R"({"status":"success","data":{"resultType":"vector","result":[]}})", "e");
  ASSERT_TRUE(v.ok()) << v.status();
  EXPECT_TRUE(v->empty());
}

TEST(ParseInstantVectorTest, RefusesErrorsAndOtherResultsNamingTheExpression) {
  for (const char* body :
       {R"({"status":"error","errorType":"bad_data","error":"parse error"})",
        R"({"status":"success","data":{"resultType":"matrix","result":[]}})", "not json",
        R"({"status":"success","data":{"resultType":"vector","result":[{"metric":{}}]}})",
        R"({"status":"success","data":{"resultType":"vector","result":[{"value":[1,"x1"]}]}})"}) {
    absl::StatusOr<std::vector<PrometheusServer::Sample>> v = ParseInstantVector(body, "up{a}");
    EXPECT_EQ(v.status().code(), absl::StatusCode::kInternal) << body;
    EXPECT_THAT(v.status().message(), HasSubstr("'up{a}'")) << body;
  }
}

TEST(PrometheusTimeTest, UnixSecondsWithMilliseconds) {
  EXPECT_EQ(PrometheusTime(absl::FromUnixMillis(1700000000250)), "1700000000.250");
}

TEST(PrometheusServerTest, RefusesABinaryThatIsNotExecutable) {
  char dir[] = "/tmp/prometheus-server-test-XXXXXX";
  ASSERT_NE(mkdtemp(dir), nullptr);
  absl::StatusOr<std::unique_ptr<PrometheusServer>> server =
      PrometheusServer::Start("/nonexistent/prometheus", dir, "global: {}\n");
  EXPECT_EQ(server.status().code(), absl::StatusCode::kInternal);
  EXPECT_THAT(server.status().message(),
              HasSubstr("prometheus binary '/nonexistent/prometheus' is not executable"));
  std::filesystem::remove_all(dir);
}

// A real Prometheus scraping a counter of this process: the scrape wait, then the value.
TEST(PrometheusServerTest, LiveServerScrapesACounterOfThisProcess) {
  const absl::StatusOr<std::string> binary = process::FindOnPath("prometheus");
  if (!binary.ok()) {
    GTEST_SKIP() << binary.status().message()
                 << " (Debian package prometheus, scripts/install-deps.sh)";
  }
  auto registry = std::make_shared<prometheus::Registry>();
  prometheus::Counter& counter = prometheus::BuildCounter()
                                     .Name("vrc_prometheus_server_test_total")
                                     .Help("a counter")
                                     .Register(*registry)
                                     .Add({});
  counter.Increment(41);
  absl::StatusOr<std::unique_ptr<MetricsExposer>> exposer =
      MetricsExposer::Start("127.0.0.1:0", registry);
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  char dir_template[] = "/tmp/prometheus-server-test-XXXXXX";
  ASSERT_NE(mkdtemp(dir_template), nullptr);
  const std::string dir = dir_template;
  {
    absl::StatusOr<std::unique_ptr<PrometheusServer>> server = PrometheusServer::Start(
        *binary, dir,
        absl::StrCat("global:\n  scrape_interval: 500ms\n  scrape_timeout: 500ms\n"
                     "scrape_configs:\n  - job_name: test\n    static_configs:\n"
                     "      - targets: ['",
                     (*exposer)->address(), "']\n"));
    ASSERT_TRUE(server.ok()) << server.status();
    EXPECT_GT((*server)->pid(), 0);
    const std::string selector = "vrc_prometheus_server_test_total{job=\"test\"}";
    counter.Increment(1);
    const absl::Time incremented = absl::Now();
    ASSERT_TRUE((*server)->WaitForScrapesAfter(selector, 1, incremented, 30).ok());
    absl::StatusOr<double> value = (*server)->QueryValue(absl::StrCat("sum(", selector, ")"));
    ASSERT_TRUE(value.ok()) << value.status();
    EXPECT_EQ(*value, 42);
    // Two series expected where there is one: the wait gives up naming what it saw.
    const absl::Status two = (*server)->WaitForScrapesAfter(selector, 2, incremented, 0.5);
    EXPECT_EQ(two.code(), absl::StatusCode::kDeadlineExceeded);
    EXPECT_THAT(two.message(), HasSubstr("saw 1 series"));
    absl::StatusOr<double> none = (*server)->QueryValue("sum(vrc_no_such_metric)");
    EXPECT_EQ(none.status().code(), absl::StatusCode::kNotFound);
    absl::StatusOr<double> bad = (*server)->QueryValue("sum(");
    EXPECT_EQ(bad.status().code(), absl::StatusCode::kUnavailable);
  }
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace vrc::metrics
