#include "internal/rpc/accept_guard.h"

#include <dlfcn.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstdio>

#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "internal/common/log_rate.h"
#include "internal/common/mutex.h"
#include "prometheus/counter.h"

namespace vrc::rpc {
namespace {

using Accept4Fn = int (*)(int, sockaddr*, socklen_t*, int);

// libc's accept4 (or a sanitizer's interceptor of it): the next definition after this program's.
Accept4Fn RealAccept4() {
  static const auto real = reinterpret_cast<Accept4Fn>(dlsym(RTLD_NEXT, "accept4"));
  return real;
}

struct Guard {
  std::atomic<bool> installed{false};
  // The ports whose connections the headroom rule applies to (0: free slot).
  static constexpr int kMaxBoundPorts = 8;
  std::atomic<int> bound_ports[kMaxBoundPorts] = {};
  std::atomic<int> limit{0};
  std::atomic<int> headroom{0};  // a connection on descriptor >= limit - headroom is refused
  std::atomic<int64_t> refused_for_headroom{0};
  std::atomic<int64_t> refused_out_of_descriptors{0};
  std::atomic<prometheus::Counter*> headroom_counter{nullptr};
  std::atomic<prometheus::Counter*> exhausted_counter{nullptr};
  // The reserved descriptor, given up for a moment to take a connection off a full backlog.
  Mutex reserve_mu;
  int reserve_fd ABSL_GUARDED_BY(reserve_mu) = -1;
  // The "refusing" lines go to stderr once a second at most: clients cause them.
  LogRateLimiter log_limiter;
};

Guard& TheGuard() {
  static Guard* const guard = new Guard;  // never destroyed: listeners may accept during exit
  return *guard;
}

int OpenReserve() { return open("/dev/null", O_RDONLY | O_CLOEXEC); }

void Count(std::atomic<int64_t>& total, const std::atomic<prometheus::Counter*>& counter,
           const char* why, int fd) {
  Guard& g = TheGuard();
  total.fetch_add(1, std::memory_order_relaxed);
  if (prometheus::Counter* c = counter.load(std::memory_order_acquire)) c->Increment();
  int64_t left_out = 0;
  if (g.log_limiter.Allow(absl::GetCurrentTimeNanos(), &left_out)) {
    std::fprintf(stderr,
                 "accept guard: refusing connections (%s; descriptor %d, soft limit %d, "
                 "headroom %d; %lld more refusals since the last such line)\n",
                 why, fd, g.limit.load(), g.headroom.load(), static_cast<long long>(left_out));
  }
}

enum class Drop { kDropped, kBacklogEmpty, kNoReserve };

// Out of descriptors: frees the reserve, takes one waiting connection off `listen_fd`'s backlog
// into it and closes that, then takes the reserve back.
Drop DropOneConnection(int listen_fd, int flags) {
  Guard& g = TheGuard();
  MutexLock lock(&g.reserve_mu);
  if (g.reserve_fd < 0) g.reserve_fd = OpenReserve();
  if (g.reserve_fd < 0) return Drop::kNoReserve;
  close(g.reserve_fd);
  const int connection = RealAccept4()(listen_fd, nullptr, nullptr, flags | SOCK_CLOEXEC);
  const int accept_errno = errno;
  if (connection >= 0) close(connection);
  g.reserve_fd = OpenReserve();  // another thread may have taken the slot: retried next time
  errno = accept_errno;
  return connection >= 0 ? Drop::kDropped : Drop::kBacklogEmpty;
}

// The local port of listening socket `fd` is one given to BoundConnectionsOn.
bool IsBoundListener(int fd) {
  sockaddr_storage addr{};
  socklen_t len = sizeof(addr);
  if (getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len) != 0) return false;
  int port = 0;
  if (addr.ss_family == AF_INET) {
    port = ntohs(reinterpret_cast<const sockaddr_in&>(addr).sin_port);
  } else if (addr.ss_family == AF_INET6) {
    port = ntohs(reinterpret_cast<const sockaddr_in6&>(addr).sin6_port);
  } else {
    return false;
  }
  for (const std::atomic<int>& bound : TheGuard().bound_ports) {
    if (port != 0 && bound.load(std::memory_order_relaxed) == port) return true;
  }
  return false;
}

bool IsNonBlocking(int fd) {
  const int fl = fcntl(fd, F_GETFL);
  return fl >= 0 && (fl & O_NONBLOCK) != 0;
}

}  // namespace

absl::Status InstallAcceptGuard(const AcceptGuardOptions& options) {
  Guard& g = TheGuard();
  if (g.installed.load(std::memory_order_acquire)) return absl::OkStatus();
  if (RealAccept4() == nullptr) {
    return absl::InternalError(absl::StrCat("accept guard: dlsym(RTLD_NEXT, \"accept4\"): ",
                                            dlerror() != nullptr ? dlerror() : "not found"));
  }
  rlimit lim{};
  if (getrlimit(RLIMIT_NOFILE, &lim) != 0) {
    return absl::InternalError(
        absl::StrCat("accept guard: getrlimit(RLIMIT_NOFILE): errno ", errno));
  }
  if (options.raise_soft_limit && lim.rlim_cur < lim.rlim_max) {
    rlimit raised = lim;
    raised.rlim_cur = lim.rlim_max;
    // A hard limit of "unlimited" or in the millions is not a useful soft limit (and some code
    // sizes tables by it): 1 << 20 is plenty for any server here.
    raised.rlim_cur = std::min<rlim_t>(raised.rlim_cur, rlim_t{1} << 20);
    if (raised.rlim_cur > lim.rlim_cur && setrlimit(RLIMIT_NOFILE, &raised) == 0) lim = raised;
  }
  const int limit = static_cast<int>(std::min<rlim_t>(lim.rlim_cur, rlim_t{1} << 30));
  const int headroom = std::min(limit / 2, std::max(options.min_headroom, limit / 16));
  {
    MutexLock lock(&g.reserve_mu);
    if (g.reserve_fd < 0) g.reserve_fd = OpenReserve();
    if (g.reserve_fd < 0) {
      return absl::InternalError(absl::StrCat(
          "accept guard: cannot open the reserve descriptor (/dev/null): errno ", errno));
    }
  }
  g.limit.store(limit);
  g.headroom.store(headroom);
  g.installed.store(true, std::memory_order_release);
  return absl::OkStatus();
}

absl::Status BoundConnectionsOn(int port) {
  if (port <= 0 || port > 65535) {
    return absl::InvalidArgumentError(
        absl::StrCat("accept guard: port ", port, " is not 1..65535"));
  }
  for (std::atomic<int>& slot : TheGuard().bound_ports) {
    int expected = 0;
    if (slot.load() == port || slot.compare_exchange_strong(expected, port)) {
      return absl::OkStatus();
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat("accept guard: already ", Guard::kMaxBoundPorts, " bounded ports; not ", port));
}

void SetAcceptGuardCounters(prometheus::Counter* refused_for_headroom,
                            prometheus::Counter* refused_out_of_descriptors) {
  Guard& g = TheGuard();
  g.headroom_counter.store(refused_for_headroom, std::memory_order_release);
  g.exhausted_counter.store(refused_out_of_descriptors, std::memory_order_release);
}

void ClearAcceptGuardCounters(prometheus::Counter* refused_for_headroom,
                              prometheus::Counter* refused_out_of_descriptors) {
  Guard& g = TheGuard();
  g.headroom_counter.compare_exchange_strong(refused_for_headroom, nullptr);
  g.exhausted_counter.compare_exchange_strong(refused_out_of_descriptors, nullptr);
}

AcceptGuardStats GetAcceptGuardStats() {
  const Guard& g = TheGuard();
  return AcceptGuardStats{
      .refused_for_headroom = g.refused_for_headroom.load(),
      .refused_out_of_descriptors = g.refused_out_of_descriptors.load(),
      .descriptor_limit = g.limit.load(),
      .headroom = g.headroom.load(),
  };
}

}  // namespace vrc::rpc

// The process's accept4 (see accept_guard.h). Until InstallAcceptGuard it is libc's.
extern "C" int accept4(int fd, sockaddr* addr, socklen_t* addr_len, int flags) {
  using vrc::rpc::Drop;
  const vrc::rpc::Accept4Fn real = vrc::rpc::RealAccept4();
  vrc::rpc::Guard& g = vrc::rpc::TheGuard();
  if (!g.installed.load(std::memory_order_acquire)) return real(fd, addr, addr_len, flags);
  for (;;) {
    const int connection = real(fd, addr, addr_len, flags);
    if (connection >= 0) {
      if (connection < g.limit.load(std::memory_order_relaxed) -
                           g.headroom.load(std::memory_order_relaxed) ||
          !vrc::rpc::IsBoundListener(fd)) {
        return connection;
      }
      close(connection);
      vrc::rpc::Count(g.refused_for_headroom, g.headroom_counter, "descriptor headroom reached",
                      connection);
      continue;  // the next waiting connection, or EAGAIN
    }
    if ((errno != EMFILE && errno != ENFILE) || !vrc::rpc::IsNonBlocking(fd)) return -1;
    switch (vrc::rpc::DropOneConnection(fd, flags)) {
      case Drop::kDropped:
        vrc::rpc::Count(g.refused_out_of_descriptors, g.exhausted_counter, "out of descriptors",
                        -1);
        continue;
      case Drop::kBacklogEmpty:
        if (errno != EAGAIN && errno != EWOULDBLOCK && errno != EMFILE && errno != ENFILE) {
          return -1;  // a real error of the listener, for the caller to see
        }
        errno = EAGAIN;
        return -1;
      case Drop::kNoReserve:
        // Nothing to take the connection with: report "nothing now" so the listener stays; the
        // next arrival (or a freed descriptor) brings it back here.
        errno = EAGAIN;
        return -1;
    }
  }
}
