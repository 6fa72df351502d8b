#include "internal/rpc/accept_guard.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <vector>

#include "internal/process/child_process.h"

namespace vrc::rpc {
namespace {

constexpr int kTestLimit = 256;

// Every test of this binary runs with a soft limit of kTestLimit descriptors and the guard
// installed for it (the guard reads the limit once per process).
class GuardEnvironment : public ::testing::Environment {
 public:
  void SetUp() override {
    rlimit lim{};
    ASSERT_EQ(getrlimit(RLIMIT_NOFILE, &lim), 0);
    ASSERT_GE(lim.rlim_max, static_cast<rlim_t>(kTestLimit));
    lim.rlim_cur = kTestLimit;
    ASSERT_EQ(setrlimit(RLIMIT_NOFILE, &lim), 0) << std::strerror(errno);
    ASSERT_TRUE(InstallAcceptGuard({.min_headroom = 64, .raise_soft_limit = false}).ok());
  }
};
const auto* const kEnvironment = ::testing::AddGlobalTestEnvironment(new GuardEnvironment);

// A non-blocking listener on 127.0.0.1, as gRPC's are; its port in *port.
int Listen(int* port) {
  const int fd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0 || listen(fd, 512) != 0) {
    close(fd);
    return -1;
  }
  socklen_t len = sizeof(addr);
  getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  *port = ntohs(addr.sin_port);
  return fd;
}

int Connect(int port) { return process::ConnectLoopback(port); }

// True when the peer closed (or reset) the connection: a read returns 0 or ECONNRESET.
bool ClosedByPeer(int fd) {
  timeval timeout{/*tv_sec=*/2, /*tv_usec=*/0};
  setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  char byte;
  const ssize_t n = read(fd, &byte, 1);
  return n == 0 || (n < 0 && errno == ECONNRESET);
}

// A new client's connection is accepted on `listener` (then both ends are closed).
void ExpectAcceptsANewClient(int listener, int port) {
  const int client = Connect(port);
  ASSERT_GE(client, 0) << std::strerror(errno);
  usleep(1000);
  const int connection = accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  EXPECT_GE(connection, 0) << std::strerror(errno);
  close(connection);
  close(client);
}

void CloseAll(std::vector<int>& fds) {
  for (int fd : fds) close(fd);
  fds.clear();
}

TEST(AcceptGuardTest, ReportsTheLimitAndTheHeadroom) {
  const AcceptGuardStats stats = GetAcceptGuardStats();
  EXPECT_EQ(stats.descriptor_limit, kTestLimit);
  EXPECT_EQ(stats.headroom, 64);  // max(64, 256 / 16), at most 256 / 2
}

// Connections that would take a descriptor in the headroom are closed at accept and counted;
// the caller sees EAGAIN (nothing to accept) and, once descriptors are free again, accepts.
TEST(AcceptGuardTest, ConnectionsInTheHeadroomAreRefused) {
  int port = 0;
  const int listener = Listen(&port);
  ASSERT_GE(listener, 0);
  ASSERT_TRUE(BoundConnectionsOn(port).ok());
  const int first_refused = kTestLimit - GetAcceptGuardStats().headroom;
  const int64_t refused_before = GetAcceptGuardStats().refused_for_headroom;

  std::vector<int> clients, accepted;
  // Fill the descriptors below the headroom with accepted connections (two per connection: the
  // client's and the server's end live in this one process).
  for (;;) {
    const int client = Connect(port);
    ASSERT_GE(client, 0) << std::strerror(errno);
    clients.push_back(client);
    usleep(1000);
    const int connection = accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
    if (connection < 0) {
      EXPECT_EQ(errno, EAGAIN);
      break;
    }
    EXPECT_LT(connection, first_refused);
    accepted.push_back(connection);
    ASSERT_LT(accepted.size(), 200u) << "the headroom was never reached";
  }
  EXPECT_EQ(GetAcceptGuardStats().refused_for_headroom, refused_before + 1);
  EXPECT_TRUE(ClosedByPeer(clients.back())) << "the refused client's connection is closed";

  CloseAll(accepted);
  CloseAll(clients);
  ExpectAcceptsANewClient(listener, port);
  close(listener);
}

// With every descriptor taken (EMFILE), the waiting connections are taken off the backlog with
// the reserve descriptor and closed, and accept4 says EAGAIN rather than EMFILE, which gRPC's
// listener takes as fatal. Once descriptors are free the same listener accepts again.
TEST(AcceptGuardTest, OutOfDescriptorsTheBacklogIsDrainedAndTheListenerLives) {
  int port = 0;
  const int listener = Listen(&port);
  ASSERT_GE(listener, 0);
  std::vector<int> clients;
  for (int i = 0; i < 5; ++i) {
    const int client = Connect(port);
    ASSERT_GE(client, 0);
    clients.push_back(client);
  }
  std::vector<int> filler;
  for (;;) {
    const int fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    if (fd < 0) {
      ASSERT_EQ(errno, EMFILE);
      break;
    }
    filler.push_back(fd);
  }
  const int64_t dropped_before = GetAcceptGuardStats().refused_out_of_descriptors;
  errno = 0;
  EXPECT_EQ(accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC), -1);
  EXPECT_EQ(errno, EAGAIN) << std::strerror(errno);
  EXPECT_EQ(GetAcceptGuardStats().refused_out_of_descriptors, dropped_before + 5);
  // The reserve is held again: the process is still at its limit.
  EXPECT_LT(open("/dev/null", O_RDONLY | O_CLOEXEC), 0);
  for (int client : clients) EXPECT_TRUE(ClosedByPeer(client));

  CloseAll(filler);
  CloseAll(clients);
  ExpectAcceptsANewClient(listener, port);
  close(listener);
}

// A listener whose port was not given to BoundConnectionsOn (the metrics port) may use the
// headroom.
TEST(AcceptGuardTest, OtherListenersMayUseTheHeadroom) {
  int port = 0;
  const int listener = Listen(&port);
  ASSERT_GE(listener, 0);
  const int first_refused = kTestLimit - GetAcceptGuardStats().headroom;
  std::vector<int> filler;
  while (true) {
    const int fd = open("/dev/null", O_RDONLY | O_CLOEXEC);
    ASSERT_GE(fd, 0);
    filler.push_back(fd);
    if (fd >= first_refused + 2) break;
  }
  const int client = Connect(port);
  ASSERT_GE(client, 0);
  usleep(1000);
  const int connection = accept4(listener, nullptr, nullptr, SOCK_NONBLOCK | SOCK_CLOEXEC);
  EXPECT_GT(connection, first_refused) << std::strerror(errno);
  close(connection);
  close(client);
  CloseAll(filler);
  close(listener);
}

TEST(AcceptGuardTest, BoundPortsAreChecked) {
  EXPECT_EQ(BoundConnectionsOn(0).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(BoundConnectionsOn(70000).message(), "accept guard: port 70000 is not 1..65535");
}

// A blocking listener's EMFILE is its caller's to see (it has no "try again" to give).
TEST(AcceptGuardTest, ABlockingListenerSeesEmfile) {
  int port = 0;
  const int listener = Listen(&port);
  ASSERT_GE(listener, 0);
  ASSERT_EQ(fcntl(listener, F_SETFL, 0), 0);  // blocking
  const int client = Connect(port);
  ASSERT_GE(client, 0);
  std::vector<int> filler;
  for (int fd; (fd = open("/dev/null", O_RDONLY | O_CLOEXEC)) >= 0;) filler.push_back(fd);
  errno = 0;
  EXPECT_EQ(accept4(listener, nullptr, nullptr, SOCK_CLOEXEC), -1);
  EXPECT_EQ(errno, EMFILE);
  CloseAll(filler);
  close(client);
  close(listener);
}

}  // namespace
}  // namespace vrc::rpc
