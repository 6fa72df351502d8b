// Collision checkers that ask collisiond pods, one per paper variant, behind the core's
// CollisionChecker interface so that every planner runs unchanged against any of them.
//
//   links   Service_links: forward kinematics here, then one CheckLinkPose call per link (its
//           attached objects included) against the workspace. A link pose alone says nothing
//           about the other links, so self-collision (link vs link, carried object vs links)
//           stays in the planner: an in-process FCL checker with the scene's attached objects
//           and no workspace objects.
//   arm     Service_arm: forward kinematics here, one CheckLinkPoses call with every link pose.
//   angles  Service_angles: one CheckAngles call with the joint vector; the pod runs forward
//           kinematics, which is why the pods' model hash must equal ours.
//   batch   Whole batches (an RRT expansion step, a motion) per message on a long-lived
//           CheckStream; a large batch is split across several streams (so several pods) and
//           answered concurrently.
// links, arm and angles make one unary call per configuration (per link for links), as the
// paper's services did; their batch and motion entry points loop over configurations.
//
// Poses cross the wire as rotation matrices (vrc.v1.Pose.matrix), so the pod places each link
// exactly where the planner's forward kinematics put it, and every variant gives the same
// verdicts, counts and plans as the in-process checker.
//
// Every check carries the collision-model hash and the scene hash. A pod that lacks the model
// answers NOT_FOUND ("model HASH not registered") and, when the checker has the robot's package
// (RemoteOptions::model_package), the call is repeated with the model and the scene inline (a pod
// without the model has no scene for it); a pod that lacks the scene answers NOT_FOUND and the
// call is repeated with the scene inline; a pod that fails (UNAVAILABLE, a broken stream) is
// replaced by the next one the round-robin channel picks and the call is repeated, up to
// RemoteOptions::max_attempts times. Each repeat counts in TransportStats::retries. Checks are
// pure functions of their input, so a repeated call gives the same answer and the plan does not
// change. A pod that lacks the model when there is no package to send is an error (NOT_FOUND
// naming the pod), never a verdict.
//
// Thread-safety: CollisionPods is thread-safe and meant to be shared by every checker of a
// process; a RemoteCollisionChecker is not thread-safe (one per plan).
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/collision/collision_checker.h"
#include "internal/collision/fcl_checker.h"
#include "internal/collision_service/stream_balancer.h"
#include "internal/model/robot_model.h"
#include "internal/model/robot_package.h"
#include "internal/scene/scene.h"

namespace grpc {
class Channel;
}

namespace vrc::rpc {

enum class RemoteMode { kLinks, kArm, kAngles, kBatch };

// "links", "arm", "angles", "batch"; INVALID_ARGUMENT naming the text otherwise.
absl::StatusOr<RemoteMode> ParseRemoteMode(absl::string_view text);
const char* RemoteModeName(RemoteMode mode);

struct RemoteOptions {
  RemoteMode mode = RemoteMode::kBatch;
  // Deadline of each unary call, and of each message on a stream.
  int call_timeout_ms = 10000;
  // Attempts per check before its error is returned (UNAVAILABLE, a broken stream, a pod that
  // lacked the scene).
  int max_attempts = 5;
  // batch: streams (so pods, with round-robin) a large first-free batch is split across. 0: the
  // number of addresses of an ipv4:/ipv6: target, else 1.
  int split_streams = 0;
  // batch: batches with fewer configurations than this go to one stream whole.
  int min_split_configurations = 64;
  // batch: the RRT hands over its candidates (nearest first) in chunks of this many per call
  // (preferred_batch_size): a first chunk that holds the answer costs one round trip with a
  // small message; a chunk with no feasible candidate costs another call for the next one
  // (smaller messages against more calls: the README has the measurements).
  int chunk_configurations = 64;
  // Called after every round trip with the method ("CheckAngles", "CheckStream", ...) and its
  // wall-clock duration (s), for a latency histogram. Empty: not timed.
  std::function<void(absl::string_view method, double seconds)> observe_call;
  // The robot's package (model::ReadRobotPackage of the files the robot was loaded from), sent
  // inline, with FclOptions::padding_m, to a pod that does not hold the model. Null: the pods
  // must hold it (started with that --robot). Shared, never copied per checker.
  std::shared_ptr<const model::RobotPackage> model_package;
};

// One gRPC channel to a set of pods (any target: "dns:///collisiond:50051",
// "ipv4:127.0.0.1:50061,127.0.0.1:50062", "127.0.0.1:50061"), balanced with round_robin.
class CollisionPods {
 public:
  // Connects and asks GetModelInfo for expected_model_hash within timeout_ms: of every address of
  // an ipv4:/ipv6: target (each on its own channel) when probes is 0, else `probes` times through
  // the balanced channel (a DNS target: whichever pods round robin picks). A pod that does not
  // hold the model (NOT_FOUND) is fine when `model_is_sent` (the checkers carry the package,
  // RemoteOptions::model_package: the pod gets it with the first check). Errors: UNAVAILABLE /
  // DEADLINE_EXCEEDED when no pod answers; FAILED_PRECONDITION, without model_is_sent, for a pod
  // that does not hold the model, naming the pod, the robot it was started with and both hashes
  // (or saying it was started with --robot none).
  static absl::StatusOr<std::shared_ptr<CollisionPods>> Connect(
      const std::string& target, const std::string& expected_model_hash, int probes = 0,
      int timeout_ms = 10000, bool model_is_sent = false);

  const std::string& target() const { return target_; }
  const std::string& model_hash() const { return model_hash_; }
  // "peer=hash" of every pod asked at Connect ("peer=none" for a pod that did not hold the model).
  const std::vector<std::string>& pod_model_hashes() const { return pod_model_hashes_; }
  // Addresses in the target when it lists them (ipv4:/ipv6:), else 0.
  int listed_addresses() const { return listed_addresses_; }
  const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }
  // Where this process's batch streams go (shared by every checker on these pods).
  StreamBalancer& stream_balancer() const { return *balancer_; }

 private:
  CollisionPods() = default;
  std::string target_;
  std::string model_hash_;
  std::vector<std::string> pod_model_hashes_;
  int listed_addresses_ = 0;
  std::shared_ptr<grpc::Channel> channel_;
  std::shared_ptr<StreamBalancer> balancer_;
};

class RemoteCollisionChecker;

// A checker for `scene` on the pods. `fcl` is the planner's collision set-up (padding and the
// allowed-collision matrix, which must be set): its hash must equal the pods' (checked here,
// FAILED_PRECONDITION otherwise), and links mode builds its self-collision checker from it.
// Errors: INVALID_ARGUMENT for options out of range or fcl.acm unset; those of
// FclCollisionChecker::Create for the self-collision checker.
absl::StatusOr<std::unique_ptr<RemoteCollisionChecker>> MakeRemoteChecker(
    std::shared_ptr<const CollisionPods> pods, std::shared_ptr<const model::RobotModel> robot,
    const scene::Scene& scene, const collision::FclOptions& fcl, const RemoteOptions& options);

class RemoteCollisionChecker final : public collision::CollisionChecker {
 public:
  ~RemoteCollisionChecker() override;

  std::string checker_hash() const override;
  collision::TransportStats transport_stats() const override;
  int preferred_batch_size() const override;
  // batch mode: an expansion step is one CheckBatch message (per stream it is split across).
  bool answers_expansion_step_whole() const override;

  // The pod (gRPC peer, e.g. "ipv4:127.0.0.1:50061") each batch stream is open to; empty for a
  // stream not opened yet or closed after a failure. For logs and tests: a stream stays on its pod
  // until it fails or reaches its lifetime (then it is opened again through the StreamBalancer).
  std::vector<std::string> stream_peers() const;

 protected:
  // Each mode's own call (see the file comment). batch mode answers a batch, a first-free search
  // and a motion in one message (per stream), the other modes loop over configurations.
  absl::StatusOr<bool> DoIsConfigurationFree(const ConfigurationRef& q) override;
  absl::StatusOr<bool> DoIsLinkPoseFree(int link_index, const Eigen::Isometry3d& X_WL) override;
  absl::StatusOr<bool> DoAreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) override;
  absl::StatusOr<collision::Contact> DoFindContact(const ConfigurationRef& q) override;
  absl::Status DoAreConfigurationsFree(const BatchRef& q_batch, std::vector<bool>* free) override;
  absl::StatusOr<int> DoFirstFreeConfiguration(const BatchRef& q_batch) override;
  absl::StatusOr<int> DoFirstCollidingMotionSample(const Eigen::VectorXd& q0,
                                                   const Eigen::VectorXd& q1, double max_step,
                                                   int steps) override;
  absl::StatusOr<int> DoFirstFreeConfigurationWithMotion(const Eigen::VectorXd& q_from,
                                                         const BatchRef& q_batch, double max_step,
                                                         std::vector<int>* blocked_motion,
                                                         uint64_t* configurations) override;

 private:
  struct Impl;
  friend absl::StatusOr<std::unique_ptr<RemoteCollisionChecker>> MakeRemoteChecker(
      std::shared_ptr<const CollisionPods>, std::shared_ptr<const model::RobotModel>,
      const scene::Scene&, const collision::FclOptions&, const RemoteOptions&);
  explicit RemoteCollisionChecker(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vrc::rpc
