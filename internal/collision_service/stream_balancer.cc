#include "internal/collision_service/stream_balancer.h"

#include <utility>

namespace vrc::rpc {

StreamBalancer::Load& StreamBalancer::Find(const std::string& peer) {
  auto it = pods_.find(peer);
  if (it != pods_.end()) return it->second;
  uint64_t least = 0;
  bool first = true;
  for (const auto& [name, load] : pods_) {
    if (first || load.messages < least) least = load.messages;
    first = false;
  }
  Load& load = pods_[peer];
  load.peer = peer;
  load.messages = least;
  return load;
}

StreamBalancer::StreamBalancer(const std::vector<std::string>& peers) {
  MutexLock lock(&mu_);
  for (const std::string& peer : peers) Find(peer);
}
StreamBalancer::~StreamBalancer() = default;

int StreamBalancer::known_pods() const {
  MutexLock lock(&mu_);
  return static_cast<int>(pods_.size());
}

bool StreamBalancer::ShouldStay(const std::string& peer) {
  MutexLock lock(&mu_);
  const Load& mine = Find(peer);
  for (const auto& [name, load] : pods_) {
    if (std::make_pair(load.open_streams, load.messages) <
        std::make_pair(mine.open_streams, mine.messages)) {
      return false;
    }
  }
  return true;
}

void StreamBalancer::Opened(const std::string& peer) {
  MutexLock lock(&mu_);
  ++Find(peer).open_streams;
}

void StreamBalancer::Closed(const std::string& peer) {
  MutexLock lock(&mu_);
  auto it = pods_.find(peer);
  if (it != pods_.end() && it->second.open_streams > 0) --it->second.open_streams;
}

void StreamBalancer::Sent(const std::string& peer) {
  MutexLock lock(&mu_);
  auto it = pods_.find(peer);
  if (it != pods_.end()) ++it->second.messages;
}

void StreamBalancer::Forget(const std::string& peer) {
  MutexLock lock(&mu_);
  pods_.erase(peer);
}

std::vector<StreamBalancer::Load> StreamBalancer::loads() const {
  MutexLock lock(&mu_);
  std::vector<Load> out;
  for (const auto& [name, load] : pods_) out.push_back(load);
  return out;
}

}  // namespace vrc::rpc
