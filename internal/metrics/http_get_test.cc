#include "internal/metrics/http_get.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <memory>

#include "internal/metrics/metrics.h"
#include "internal/process/child_process.h"
#include "prometheus/counter.h"
#include "prometheus/registry.h"

namespace vrc::metrics {
namespace {

using ::testing::HasSubstr;

TEST(UrlEncodeTest, KeepsUnreservedAndEncodesTheRest) {
  EXPECT_EQ(UrlEncode("AZaz09-._~"), "AZaz09-._~");
  EXPECT_EQ(UrlEncode("sum(rate(x{a=\"b\"}[5s])) + 1"),
            "sum%28rate%28x%7Ba%3D%22b%22%7D%5B5s%5D%29%29%20%2B%201");
  EXPECT_EQ(UrlEncode("\xff"), "%FF");
}

TEST(HttpGetTest, RefusesAnAddressThatIsNotIpv4HostPort) {
  for (const char* address : {"localhost:80", "127.0.0.1", "127.0.0.1:0", "127.0.0.1:x"}) {
    absl::StatusOr<std::string> body = HttpGet(address, "/");
    EXPECT_EQ(body.status().code(), absl::StatusCode::kInvalidArgument) << address;
    EXPECT_THAT(body.status().message(), HasSubstr(address));
  }
}

// One exposer for the tests that read from it (destroying one takes about 2 s).
class HttpGetServerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    registry_ = new std::shared_ptr<prometheus::Registry>(std::make_shared<prometheus::Registry>());
    prometheus::BuildCounter()
        .Name("vrc_http_get_test_total")
        .Help("a counter")
        .Register(**registry_)
        .Add({})
        .Increment(3);
    absl::StatusOr<std::unique_ptr<MetricsExposer>> exposer =
        MetricsExposer::Start("127.0.0.1:0", *registry_);
    ASSERT_TRUE(exposer.ok()) << exposer.status();
    exposer_ = exposer->release();
  }
  static void TearDownTestSuite() {
    delete exposer_;
    delete registry_;
  }
  static std::string Address() { return exposer_->address(); }

  static inline std::shared_ptr<prometheus::Registry>* registry_ = nullptr;
  static inline MetricsExposer* exposer_ = nullptr;
};

TEST_F(HttpGetServerTest, GetsTheBodyWithoutHeaders) {
  absl::StatusOr<std::string> body = HttpGet(Address(), "/metrics");
  ASSERT_TRUE(body.ok()) << body.status();
  EXPECT_THAT(*body, HasSubstr("vrc_http_get_test_total 3"));
  EXPECT_THAT(*body, ::testing::Not(HasSubstr("HTTP/1.")));
}

TEST_F(HttpGetServerTest, ANon200AnswerIsUnavailableQuotingTheStatusLine) {
  absl::StatusOr<std::string> body = HttpGet(Address(), "/no-such-page");
  EXPECT_EQ(body.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(body.status().message(), HasSubstr("/no-such-page"));
  EXPECT_THAT(body.status().message(), HasSubstr("404"));
}

TEST(HttpGetTest, NothingListeningIsUnavailable) {
  absl::StatusOr<int> port = process::FreeLoopbackPort();
  ASSERT_TRUE(port.ok()) << port.status();
  const std::string address = "127.0.0.1:" + std::to_string(*port);
  absl::StatusOr<std::string> body = HttpGet(address, "/metrics", 1);
  EXPECT_EQ(body.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(body.status().message(), HasSubstr(address));
}

}  // namespace
}  // namespace vrc::metrics
