#include "internal/testing/fault_proxy.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include "internal/process/child_process.h"

namespace vrc::testing {
namespace {

// An echo server on 127.0.0.1 (a free port): every connection gets back what it sends.
class EchoServer {
 public:
  EchoServer() {
    fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    EXPECT_EQ(listen(fd_, 16), 0);
    socklen_t n = sizeof(a);
    getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n);
    port_ = ntohs(a.sin_port);
    thread_ = std::thread([this] {
      while (true) {
        const int c = accept4(fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (c < 0) return;
        echoes_.emplace_back([c] {
          char buffer[4096];
          ssize_t got;
          while ((got = read(c, buffer, sizeof(buffer))) > 0) {
            if (send(c, buffer, static_cast<size_t>(got), MSG_NOSIGNAL) != got) break;
          }
          close(c);
        });
      }
    });
  }
  ~EchoServer() {
    shutdown(fd_, SHUT_RDWR);
    close(fd_);
    thread_.join();
    for (auto& t : echoes_) t.join();
  }
  int port() const { return port_; }

 private:
  int fd_ = -1;
  int port_ = 0;
  std::thread thread_;
  std::vector<std::thread> echoes_;
};

// Reads until `want` bytes came, the peer closed, or timeout_ms passed with nothing new. Sets
// *error to the errno of a failed read (0 otherwise).
std::string ReadUpTo(int fd, size_t want, int timeout_ms, int* error = nullptr) {
  std::string got;
  if (error != nullptr) *error = 0;
  while (got.size() < want) {
    pollfd p{fd, POLLIN, 0};
    if (poll(&p, 1, timeout_ms) <= 0) break;
    char buffer[4096];
    const ssize_t n = read(fd, buffer, sizeof(buffer));
    if (n < 0 && error != nullptr) *error = errno;
    if (n <= 0) break;
    got.append(buffer, static_cast<size_t>(n));
  }
  return got;
}

void Send(int fd, const std::string& data) {
  ASSERT_EQ(send(fd, data.data(), data.size(), MSG_NOSIGNAL), static_cast<ssize_t>(data.size()));
}

class FaultProxyTest : public ::testing::Test {
 protected:
  void SetUp() override {
    absl::StatusOr<std::unique_ptr<FaultProxy>> p = FaultProxy::Start(echo_.port());
    ASSERT_TRUE(p.ok()) << p.status();
    proxy_ = *std::move(p);
  }
  int Connect() {
    const int fd = process::ConnectLoopback(proxy_->port());
    EXPECT_GE(fd, 0);
    return fd;
  }
  EchoServer echo_;
  std::unique_ptr<FaultProxy> proxy_;
};

TEST_F(FaultProxyTest, ForwardsEveryByteBothWays) {
  const int fd = Connect();
  std::string data(100'000, 'x');
  for (size_t i = 0; i < data.size(); ++i) data[i] = static_cast<char>(i * 7);
  std::thread writer([&] { Send(fd, data); });
  const std::string back = ReadUpTo(fd, data.size(), 5000);
  writer.join();
  EXPECT_EQ(back, data);
  EXPECT_EQ(proxy_->bytes_forwarded(), 200'000);  // there and back
  EXPECT_EQ(proxy_->connections_accepted(), 1);
  close(fd);
}

TEST_F(FaultProxyTest, DelayHoldsEachChunkBack) {
  proxy_->Set({.delay_ms = 100, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = false});
  const int fd = Connect();
  const auto start = std::chrono::steady_clock::now();
  Send(fd, "ping");
  EXPECT_EQ(ReadUpTo(fd, 4, 5000), "ping");
  // There and back: at least twice the delay (a lower bound; sleeps never end early).
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(200));
  close(fd);
}

TEST_F(FaultProxyTest, CutAfterBytesClosesTheConnectionAtThatByte) {
  proxy_->Set({.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = 10, .blackhole = false});
  const int fd = Connect();
  Send(fd, "0123456789abcdef");  // 16 bytes: 10 reach the echo, which returns them... or not
  // 10 bytes forwarded in all, then both sides closed: the client reads at most those 10 back
  // (here: none, since the cut spends them all on the way there) and then the end.
  const std::string back = ReadUpTo(fd, 100, 5000);
  EXPECT_LE(back.size(), 10u);
  EXPECT_EQ(proxy_->bytes_forwarded(), 10);
  char byte;
  EXPECT_EQ(read(fd, &byte, 1), 0) << "the connection is closed after the cut";
  close(fd);
  // A new connection starts a new budget.
  const int again = Connect();
  Send(again, "01234");
  EXPECT_EQ(ReadUpTo(again, 5, 5000), "01234");
  close(again);
}

TEST_F(FaultProxyTest, ResetAllSendsAReset) {
  const int fd = Connect();
  Send(fd, "hello");
  ASSERT_EQ(ReadUpTo(fd, 5, 5000), "hello");
  proxy_->ResetAll();
  int error = 0;
  ReadUpTo(fd, 1, 5000, &error);
  EXPECT_EQ(error, ECONNRESET);
  close(fd);
  const int again = Connect();
  Send(again, "after");
  EXPECT_EQ(ReadUpTo(again, 5, 5000), "after");
  close(again);
}

TEST_F(FaultProxyTest, BlackholeHoldsEverythingUntilLiftedAndKeepsTheConnection) {
  proxy_->Set({.delay_ms = 0, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = true});
  const int fd = Connect();
  Send(fd, "held");
  EXPECT_EQ(ReadUpTo(fd, 1, 300), "");
  // Still open: poll saw nothing, not an end.
  pollfd p{fd, POLLIN, 0};
  EXPECT_EQ(poll(&p, 1, 0), 0);
  EXPECT_EQ(proxy_->bytes_forwarded(), 0);
  EXPECT_EQ(proxy_->open_connections(), 1);
  // Lifted: what was held arrives first, in order, then what comes next.
  proxy_->Set(Faults{});
  Send(fd, "back");
  EXPECT_EQ(ReadUpTo(fd, 8, 5000), "heldback");
  close(fd);
}

TEST_F(FaultProxyTest, BandwidthCapSpreadsTheBytesOverTime) {
  proxy_->Set({.delay_ms = 0, .bytes_per_s = 100'000, .cut_after_bytes = -1, .blackhole = false});
  const int fd = Connect();
  const std::string data(20'000, 'b');
  const auto start = std::chrono::steady_clock::now();
  std::thread writer([&] { Send(fd, data); });
  EXPECT_EQ(ReadUpTo(fd, data.size(), 5000).size(), data.size());
  writer.join();
  // 20 kB each way at 100 kB/s: at least 0.2 s per direction, pipelined: >= 0.2 s (lower bound).
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(200));
  close(fd);
}

TEST_F(FaultProxyTest, AnUnreachableTargetClosesTheClient) {
  // Port 1 on loopback: nobody listens there, the connect is refused.
  absl::StatusOr<std::unique_ptr<FaultProxy>> dead = FaultProxy::Start(1);  // port 1: refused
  ASSERT_TRUE(dead.ok());
  const int fd = process::ConnectLoopback((*dead)->port());
  ASSERT_GE(fd, 0);
  char byte;
  EXPECT_LE(read(fd, &byte, 1), 0);
  EXPECT_EQ((*dead)->connections_refused(), 1);
  close(fd);
}

}  // namespace
}  // namespace vrc::testing
