#include "internal/metrics/metrics.h"

#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <string>

#include "prometheus/counter.h"

namespace vrc::metrics {
namespace {

using ::testing::HasSubstr;

std::string HttpGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    close(fd);
    return "";
  }
  const std::string request = "GET " + path + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
  (void)!write(fd, request.data(), request.size());
  std::string response;
  char buffer[4096];
  ssize_t n;
  while ((n = read(fd, buffer, sizeof(buffer))) > 0) response.append(buffer, n);
  close(fd);
  return response;
}

TEST(MetricsTest, LatencyBucketsSpanOneMicrosecondToTenSeconds) {
  const auto b = LatencyBucketsSeconds();
  ASSERT_EQ(b.size(), 22u);
  EXPECT_DOUBLE_EQ(b.front(), 1e-6);
  EXPECT_DOUBLE_EQ(b[1], 2e-6);
  EXPECT_DOUBLE_EQ(b[2], 5e-6);
  EXPECT_DOUBLE_EQ(b[18], 1.0);
  EXPECT_DOUBLE_EQ(b.back(), 10.0);
  for (size_t i = 1; i < b.size(); ++i) EXPECT_LT(b[i - 1], b[i]);
}

TEST(MetricsTest, BatchBucketsArePowersOfTwo) {
  const auto b = BatchSizeBuckets();
  ASSERT_EQ(b.size(), 17u);
  EXPECT_EQ(b.front(), 1);
  EXPECT_EQ(b[4], 16);
  EXPECT_EQ(b.back(), 65536);
}

TEST(MetricsTest, ParseHostPort) {
  std::string host;
  int port = -1;
  ASSERT_TRUE(ParseHostPort("127.0.0.1:0", "--x", &host, &port).ok());
  EXPECT_EQ(host, "127.0.0.1");
  EXPECT_EQ(port, 0);
  ASSERT_TRUE(ParseHostPort("[::]:9151", "--x", &host, &port).ok());
  EXPECT_EQ(host, "[::]");
  EXPECT_EQ(port, 9151);
  EXPECT_THAT(std::string(ParseHostPort("localhost", "--metrics-listen", &host, &port).message()),
              HasSubstr("--metrics-listen: 'localhost' is not HOST:PORT"));
  EXPECT_THAT(std::string(ParseHostPort(":80", "--listen", &host, &port).message()),
              HasSubstr("--listen: ':80' is not HOST:PORT"));
  EXPECT_THAT(std::string(ParseHostPort("h:99999", "--listen", &host, &port).message()),
              HasSubstr("port '99999' of 'h:99999' is not in 0..65535"));
  EXPECT_THAT(std::string(ParseHostPort("h:x", "--listen", &host, &port).message()),
              HasSubstr("port 'x'"));
}

TEST(MetricsTest, NoneDisablesTheExposer) {
  auto exposer = MetricsExposer::Start("none", std::make_shared<prometheus::Registry>());
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  EXPECT_FALSE((*exposer)->enabled());
  EXPECT_EQ((*exposer)->port(), 0);
  EXPECT_EQ((*exposer)->address(), "none");
}

TEST(MetricsTest, MalformedAddressIsRefused) {
  auto exposer = MetricsExposer::Start("nowhere", std::make_shared<prometheus::Registry>());
  EXPECT_EQ(exposer.status().code(), absl::StatusCode::kInvalidArgument);
}

// One exposer that serves a scrape (destroying it takes ~2 s): port 0, a counter, the text.
TEST(MetricsTest, ServesTheRegistryOnAPickedPort) {
  auto registry = std::make_shared<prometheus::Registry>();
  auto& family =
      prometheus::BuildCounter().Name("vrc_test_things_total").Help("things").Register(*registry);
  family.Add({{"method", "Check"}}).Increment(3);
  auto exposer = MetricsExposer::Start("127.0.0.1:0", registry);
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  ASSERT_TRUE((*exposer)->enabled());
  EXPECT_GT((*exposer)->port(), 0);
  EXPECT_EQ((*exposer)->address(), "127.0.0.1:" + std::to_string((*exposer)->port()));
  const std::string body = HttpGet((*exposer)->port(), "/metrics");
  EXPECT_THAT(body, HasSubstr("200 OK"));
  EXPECT_THAT(body, HasSubstr("vrc_test_things_total{method=\"Check\"} 3"));

  // The same port again cannot be bound.
  auto second = MetricsExposer::Start((*exposer)->address(), registry);
  EXPECT_EQ(second.status().code(), absl::StatusCode::kUnavailable);
  EXPECT_THAT(std::string(second.status().message()), HasSubstr("cannot listen on 127.0.0.1:"));
}

}  // namespace
}  // namespace vrc::metrics
