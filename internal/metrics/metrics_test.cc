#include "internal/metrics/metrics.h"

#include <arpa/inet.h>
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <string>
#include <vector>

#include "internal/metrics/http_get.h"
#include "internal/process/child_process.h"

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

// Clients that connect and send nothing, or half a request, hold no worker: with 40 of them
// open (a thread-per-connection server with a few workers waits for each to time out, 30 s in
// civetweb), a scrape is still answered within the client's 1 s timeout, three times over.
TEST(MetricsTest, IdleAndSlowClientsDoNotBlockAScrape) {
  auto registry = std::make_shared<prometheus::Registry>();
  prometheus::BuildCounter().Name("vrc_test_up_total").Help("up").Register(*registry).Add({});
  auto exposer = MetricsExposer::Start("127.0.0.1:0", registry);
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  std::vector<int> idle;
  for (int i = 0; i < 40; ++i) {
    const int fd = process::ConnectLoopback((*exposer)->port(), i % 4 == 0 ? "GET /metr" : "");
    ASSERT_GE(fd, 0) << "connection " << i;
    idle.push_back(fd);
  }
  for (int scrape = 0; scrape < 3; ++scrape) {
    absl::StatusOr<std::string> body =
        metrics::HttpGet((*exposer)->address(), "/metrics", /*timeout_s=*/1.0);
    ASSERT_TRUE(body.ok()) << "scrape " << scrape << ": " << body.status();
    EXPECT_THAT(*body, HasSubstr("vrc_test_up_total 0"));
  }
  for (int fd : idle) close(fd);
}

// More connections from one client than kMaxConnectionsPerClient: the extra ones are closed at
// once (read sees the close or a reset), and when the client lets its connections go a scrape
// is answered again.
TEST(MetricsTest, OneClientsConnectionsAreBounded) {
  auto exposer = MetricsExposer::Start("127.0.0.1:0", std::make_shared<prometheus::Registry>());
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  std::vector<int> held;
  for (unsigned i = 0; i < MetricsExposer::kMaxConnectionsPerClient; ++i) {
    const int fd = process::ConnectLoopback((*exposer)->port(), "");
    ASSERT_GE(fd, 0);
    held.push_back(fd);
  }
  const int extra = process::ConnectLoopback((*exposer)->port(), "GET /metrics HTTP/1.0\r\n\r\n");
  ASSERT_GE(extra, 0);  // the kernel completes the handshake; the server then closes it
  timeval timeout{/*tv_sec=*/2, /*tv_usec=*/0};
  setsockopt(extra, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  char byte;
  const ssize_t n = read(extra, &byte, 1);
  EXPECT_TRUE(n == 0 || (n < 0 && errno == ECONNRESET))
      << "the connection over the bound is closed unanswered; read gave " << n << " ("
      << std::strerror(errno) << ")";
  close(extra);
  for (int fd : held) close(fd);
  // The server sees the closes on its next poll; until then a new connection may still be over
  // the bound.
  absl::StatusOr<std::string> body = absl::UnavailableError("not scraped");
  for (int attempt = 0; attempt < 50 && !body.ok(); ++attempt) {
    if (attempt > 0) usleep(20'000);
    body = metrics::HttpGet((*exposer)->address(), "/metrics", /*timeout_s=*/2.0);
  }
  EXPECT_TRUE(body.ok()) << body.status();
}

TEST(MetricsTest, OtherPathsAreNotFound) {
  auto exposer = MetricsExposer::Start("127.0.0.1:0", std::make_shared<prometheus::Registry>());
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  EXPECT_THAT(HttpGet((*exposer)->port(), "/"), HasSubstr("404"));
}

TEST(MetricsTest, AnUnresolvableHostIsRefused) {
  auto exposer = MetricsExposer::Start("no-such-host.invalid:0", nullptr);
  EXPECT_EQ(exposer.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(exposer.status().message()),
              HasSubstr("host 'no-such-host.invalid' of 'no-such-host.invalid:0'"));
}

TEST(MetricsTest, ServesOnIpv6Loopback) {
  auto exposer = MetricsExposer::Start("[::1]:0", std::make_shared<prometheus::Registry>());
  if (!exposer.ok() && exposer.status().code() == absl::StatusCode::kUnavailable) {
    GTEST_SKIP() << "no IPv6 loopback here: " << exposer.status();
  }
  ASSERT_TRUE(exposer.ok()) << exposer.status();
  EXPECT_GT((*exposer)->port(), 0);
  EXPECT_EQ((*exposer)->address(), "[::1]:" + std::to_string((*exposer)->port()));
}

// One exposer that serves a scrape: port 0, a counter, the text.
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
