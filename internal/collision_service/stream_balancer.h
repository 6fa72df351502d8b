// StreamBalancer: where a process's CheckStreams go among the collision pods (gRPC-free; the
// remote checkers, remote_checker.h, consult it when a stream opens and report what they send).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "internal/common/mutex.h"

namespace vrc::rpc {

// Spreads one process's CheckStreams over the pods of a channel. Round robin picks a stream's pod
// when the stream opens, and every plan opens its streams in the same order with the same number
// of picks, so without this the first stream of every plan (the one its unsplit messages ride)
// would land on the same pod. A stream just opened stays on its pod when that pod has the fewest
// open streams of this process and, among those, the fewest messages sent so far; otherwise it is
// cancelled and opened again (round robin then picks the next pod), at most known_pods() times.
// A pod first seen starts at the fewest messages of the others (it does not take every new stream
// until it caught up); a pod whose stream failed is forgotten until it is seen again.
// Thread-safe.
class StreamBalancer {
 public:
  struct Load {
    std::string peer;  // gRPC peer, e.g. "ipv4:127.0.0.1:50061"
    int open_streams = 0;
    uint64_t messages = 0;
  };

  // `peers`: the pods known at start (CollisionPods::Connect: every pod it asked).
  explicit StreamBalancer(const std::vector<std::string>& peers);
  ~StreamBalancer();
  StreamBalancer(const StreamBalancer&) = delete;
  StreamBalancer& operator=(const StreamBalancer&) = delete;

  int known_pods() const;
  // Whether a stream just opened to `peer` should stay there (see the class comment).
  bool ShouldStay(const std::string& peer);
  void Opened(const std::string& peer);
  void Closed(const std::string& peer);
  void Sent(const std::string& peer);
  // The pod failed: not considered until a stream reaches it again.
  void Forget(const std::string& peer);
  // Every known pod, in peer order.
  std::vector<Load> loads() const;

 private:
  // The pod's load; a pod first seen starts level with the least-used known pod.
  Load& Find(const std::string& peer) ABSL_EXCLUSIVE_LOCKS_REQUIRED(mu_);

  mutable Mutex mu_;
  std::map<std::string, Load> pods_ ABSL_GUARDED_BY(mu_);  // by peer
};

}  // namespace vrc::rpc
