#include "internal/testing/fault_proxy.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>

#include "absl/strings/str_cat.h"

namespace vrc::testing {
namespace {

absl::Status Errno(const char* call) {
  return absl::InternalError(absl::StrCat("fault proxy: ", call, ": ", std::strerror(errno)));
}

void NoDelay(int fd) {
  const int one = 1;
  setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof(one));
}

// Writes all of data[0, n) (MSG_NOSIGNAL: a peer gone is an error, not a SIGPIPE).
bool WriteAll(int fd, const char* data, ssize_t n) {
  while (n > 0) {
    const ssize_t wrote = send(fd, data, static_cast<size_t>(n), MSG_NOSIGNAL);
    if (wrote < 0 && errno == EINTR) continue;
    if (wrote <= 0) return false;
    data += wrote;
    n -= wrote;
  }
  return true;
}

}  // namespace

struct FaultProxy::Connection {
  int client_fd = -1;
  int server_fd = -1;
  std::atomic<int64_t> forwarded{0};
  std::atomic<bool> closing{false};  // cut, reset or proxy stopping: both pumps end
  std::atomic<int> pumps{2};         // the last pump to end closes both descriptors
  std::thread up;                    // client -> server
  std::thread down;                  // server -> client

  // Wakes both pumps and ends them (shutdown, not close: the descriptors stay theirs until the
  // last one ends, so no other socket can reuse the numbers meanwhile).
  void Close(bool with_reset) ABSL_LOCKS_EXCLUDED(mu) {
    MutexLock lock(&mu);
    if (with_reset) reset = true;
    if (closing.exchange(true) || fds_closed) return;
    // SHUT_RD alone sends nothing to the peers: with a reset the RST must be the first they see.
    const int how = with_reset ? SHUT_RD : SHUT_RDWR;
    shutdown(client_fd, how);
    shutdown(server_fd, how);
  }
  // The last pump's end: closes both descriptors, with a reset when one was asked for.
  void CloseDescriptors() ABSL_LOCKS_EXCLUDED(mu) {
    MutexLock lock(&mu);
    if (reset) {
      const linger abort{1, 0};  // close() then sends RST, not FIN
      setsockopt(client_fd, SOL_SOCKET, SO_LINGER, &abort, sizeof(abort));
      setsockopt(server_fd, SOL_SOCKET, SO_LINGER, &abort, sizeof(abort));
    }
    close(client_fd);
    close(server_fd);
    fds_closed = true;
  }

  Mutex mu;
  bool reset ABSL_GUARDED_BY(mu) = false;       // close with SO_LINGER 0 (RST) instead of FIN
  bool fds_closed ABSL_GUARDED_BY(mu) = false;  // both descriptors closed: nothing to shut down
};

absl::StatusOr<std::unique_ptr<FaultProxy>> FaultProxy::Start(int target_port) {
  std::unique_ptr<FaultProxy> proxy(new FaultProxy());
  proxy->target_port_ = target_port;
  proxy->listen_fd_ = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (proxy->listen_fd_ < 0) return Errno("socket");
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  address.sin_port = 0;
  if (bind(proxy->listen_fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    return Errno("bind");
  }
  if (listen(proxy->listen_fd_, 128) != 0) return Errno("listen");
  socklen_t length = sizeof(address);
  if (getsockname(proxy->listen_fd_, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    return Errno("getsockname");
  }
  proxy->port_ = ntohs(address.sin_port);
  if (pipe2(proxy->wake_, O_CLOEXEC) != 0) return Errno("pipe2");
  proxy->acceptor_ = std::thread([p = proxy.get()] { p->AcceptLoop(); });
  return proxy;
}

FaultProxy::~FaultProxy() {
  stopping_.store(true);
  if (wake_[1] >= 0) {
    const char byte = 0;
    (void)!write(wake_[1], &byte, 1);
  }
  if (acceptor_.joinable()) acceptor_.join();
  std::vector<std::unique_ptr<Connection>> connections;
  {
    MutexLock lock(&mu_);
    connections.swap(connections_);
  }
  for (auto& c : connections) {
    c->Close(/*with_reset=*/false);
    c->up.join();
    c->down.join();
  }
  if (listen_fd_ >= 0) close(listen_fd_);
  for (int fd : wake_) {
    if (fd >= 0) close(fd);
  }
}

std::string FaultProxy::address() const { return absl::StrCat("127.0.0.1:", port_); }

void FaultProxy::Set(const Faults& faults) {
  MutexLock lock(&mu_);
  faults_ = faults;
}

Faults FaultProxy::faults() const {
  MutexLock lock(&mu_);
  return faults_;
}

void FaultProxy::ResetAll() {
  MutexLock lock(&mu_);
  for (auto& c : connections_) c->Close(/*with_reset=*/true);
}

int FaultProxy::open_connections() const {
  MutexLock lock(&mu_);
  int open = 0;
  for (const auto& c : connections_) open += c->pumps.load() > 0 ? 1 : 0;
  return open;
}

void FaultProxy::AcceptLoop() {
  while (!stopping_.load()) {
    pollfd fds[2] = {{listen_fd_, POLLIN, 0}, {wake_[0], POLLIN, 0}};
    if (poll(fds, 2, -1) < 0) {
      if (errno == EINTR) continue;
      return;
    }
    if (fds[1].revents != 0) return;
    const int client = accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
    if (client < 0) continue;
    accepted_.fetch_add(1);
    const int server = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    sockaddr_in target{};
    target.sin_family = AF_INET;
    target.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    target.sin_port = htons(static_cast<uint16_t>(target_port_));
    if (server < 0 || connect(server, reinterpret_cast<sockaddr*>(&target), sizeof(target)) != 0) {
      refused_.fetch_add(1);
      if (server >= 0) close(server);
      close(client);
      continue;
    }
    NoDelay(client);
    NoDelay(server);
    auto c = std::make_unique<Connection>();
    c->client_fd = client;
    c->server_fd = server;
    Connection* raw = c.get();
    // Listed before its first byte moves, so that a ResetAll after any traffic finds it.
    MutexLock lock(&mu_);
    raw->up = std::thread([this, raw] { Pump(raw, raw->client_fd, raw->server_fd); });
    raw->down = std::thread([this, raw] { Pump(raw, raw->server_fd, raw->client_fd); });
    connections_.push_back(std::move(c));
  }
}

void FaultProxy::Pump(Connection* c, int from, int to) {
  std::vector<char> buffer(kChunkBytes);
  while (!c->closing.load()) {
    if (faults().blackhole) {
      // Not read: the bytes stay in the kernel's buffers until the blackhole is lifted.
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      continue;
    }
    pollfd p{from, POLLIN, 0};
    const int ready = poll(&p, 1, 50);  // also sees `closing` within 50 ms
    if (ready == 0 || (ready < 0 && errno == EINTR)) continue;
    if (ready < 0) break;
    const ssize_t n = read(from, buffer.data(), buffer.size());
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) {
      // The sender closed its side (or failed): pass the end on, unless the connection is
      // being cut or reset, which ends both sides itself.
      if (n < 0) c->Close(/*with_reset=*/false);
      if (!c->closing.load()) shutdown(to, SHUT_WR);
      break;
    }
    // A blackhole set from here on holds the next reads; this chunk was read before it.
    const Faults f = faults();
    if (f.delay_ms > 0) std::this_thread::sleep_for(std::chrono::milliseconds(f.delay_ms));
    if (f.bytes_per_s > 0) {
      std::this_thread::sleep_for(std::chrono::microseconds(n * 1'000'000 / f.bytes_per_s));
    }
    ssize_t send_bytes = n;
    bool cut = false;
    if (f.cut_after_bytes >= 0) {
      const int64_t before = c->forwarded.fetch_add(n);
      if (before + n >= f.cut_after_bytes) {
        send_bytes = static_cast<ssize_t>(std::max<int64_t>(0, f.cut_after_bytes - before));
        cut = true;
      }
    } else {
      c->forwarded.fetch_add(n);
    }
    if (c->closing.load()) break;
    if (!WriteAll(to, buffer.data(), send_bytes)) {
      c->Close(/*with_reset=*/false);
      break;
    }
    forwarded_.fetch_add(send_bytes);
    if (cut) {
      c->Close(/*with_reset=*/false);
      break;
    }
  }
  if (c->pumps.fetch_sub(1) == 1) c->CloseDescriptors();
}

}  // namespace vrc::testing
