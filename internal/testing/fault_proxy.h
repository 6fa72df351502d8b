// A TCP proxy on loopback that injects network faults between two real processes, for tests:
// placed between a planner and its pods, or a client and the machine box, it forwards every byte
// unless told to delay it, cap the bandwidth, cut a connection after so many bytes, reset the
// connections (RST), or hold everything (a blackhole: connections stay open, nothing arrives).
//
//   auto proxy = FaultProxy::Start(pod_port);              // listens on 127.0.0.1:<free port>
//   planner --collision-target ipv4:<proxy->address()>
//   proxy->Set({.delay_ms = 5, .bytes_per_s = 0, .cut_after_bytes = -1, .blackhole = false});
//   proxy->ResetAll();                                     // RST every open connection now
//
// Faults apply to bytes read from then on, in both directions, on every connection (open or
// new). Each connection has one thread per direction that reads up to kChunkBytes, waits as the
// faults say (delay, then the bandwidth's time for the chunk), and writes it: a delay adds to
// every chunk's latency and, as chunks are forwarded one after another, limits the rate too.
// Not for production traffic (a thread pair per connection, no accept bound).
//
// Thread-safety: every method is thread-safe. The destructor closes every connection and joins
// its threads.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/common/mutex.h"

namespace vrc::testing {

// Faults{} forwards everything unchanged.
struct Faults {
  int delay_ms = 0;         // each chunk is forwarded this much later (>= 0)
  int64_t bytes_per_s = 0;  // per direction and connection; 0: no cap
  // A connection is closed on both sides once it has forwarded this many bytes (both directions
  // summed; the chunk that crosses the bound is forwarded up to it). -1: never. New connections
  // start from 0.
  int64_t cut_after_bytes = -1;
  // Forward nothing, close nothing: the proxy stops reading, so what is sent waits in the
  // sockets' buffers (and then the sender's), as on a partitioned network where TCP keeps
  // retransmitting. Lifted, the held bytes arrive in order, as when the partition heals. (A
  // proxy that dropped bytes would corrupt the stream, which TCP never does.)
  bool blackhole = false;
};

class FaultProxy {
 public:
  static constexpr int kChunkBytes = 16 * 1024;

  // Listens on 127.0.0.1 (a free port) and forwards each accepted connection to
  // 127.0.0.1:target_port. Errors: INTERNAL naming the call that failed (socket, bind, listen).
  // A connection to the target that fails closes the accepted one (counted in
  // connections_refused()).
  static absl::StatusOr<std::unique_ptr<FaultProxy>> Start(int target_port);
  ~FaultProxy();
  FaultProxy(const FaultProxy&) = delete;
  FaultProxy& operator=(const FaultProxy&) = delete;

  int port() const { return port_; }
  std::string address() const;  // "127.0.0.1:PORT"

  void Set(const Faults& faults);
  Faults faults() const;
  // Closes every open connection with a TCP reset (SO_LINGER 0) on both sides. Later
  // connections are forwarded as usual.
  void ResetAll();

  int64_t connections_accepted() const { return accepted_.load(); }
  int64_t connections_refused() const { return refused_.load(); }
  int64_t bytes_forwarded() const { return forwarded_.load(); }
  int open_connections() const;

 private:
  struct Connection;
  FaultProxy() = default;
  void AcceptLoop();
  void Pump(Connection* connection, int from, int to);

  int listen_fd_ = -1;
  int wake_[2] = {-1, -1};  // the destructor writes to wake_[1] to end the accept loop
  int port_ = 0;
  int target_port_ = 0;
  std::thread acceptor_;
  std::atomic<int64_t> accepted_{0};
  std::atomic<int64_t> refused_{0};
  std::atomic<int64_t> forwarded_{0};
  std::atomic<bool> stopping_{false};
  mutable Mutex mu_;
  Faults faults_ ABSL_GUARDED_BY(mu_);
  std::vector<std::unique_ptr<Connection>> connections_ ABSL_GUARDED_BY(mu_);
};

}  // namespace vrc::testing
