// The one interface every planner uses for collision queries. In-process FCL and (later) each
// remote variant implement it, so a planner runs unchanged against any of them.
//
// Configurations are robot joint vectors q (see model/robot_model.h); a batch is a matrix with one
// configuration per column. "Free" means no contact between a robot link (or attached object) and
// the workspace, and none between link pairs that the allowed-collision matrix does not allow.
//
// Entry points follow the paper's service variants: one link pose (Service_links), all link poses
// (Service_arm), one configuration (Service_angles); plus a batch with one verdict per column, a
// first-free search in a given order (the whole RRT expansion step in one call), and a motion
// check. Every configuration examined counts as one collision-detection (CD) query.
//
// Errors: INVALID_ARGUMENT for a wrong joint count, a non-finite value, a link index out of range
// or an empty batch, naming the bad value. Implementations may add transport errors (UNAVAILABLE,
// DEADLINE_EXCEEDED) but never answer with a wrong verdict.
//
// Thread-safety: an instance is not thread-safe; make one per thread (Clone() where offered).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"

namespace vrc::collision {

// Cumulative counters of an instance.
struct QueryStats {
  uint64_t configurations = 0;  // configurations examined (the paper's CD queries)
  uint64_t link_queries = 0;    // single-link pose queries
  uint64_t calls = 0;           // calls to any entry point
  // Remote checkers only (0 in-process):
  uint64_t remote_calls = 0;  // round trips to a collision service (stream messages included)
  // Configurations a batch split across pods checked beyond what the answer needed (not in
  // `configurations`: the algorithm did not ask about them).
  uint64_t speculative_configurations = 0;
  uint64_t bytes_sent = 0;      // serialized request bytes
  uint64_t bytes_received = 0;  // serialized response bytes
  uint64_t retries = 0;         // calls repeated after a pod failed or lacked the scene
};

// Names of the first contact found, for messages ("link_3 vs table").
struct Contact {
  std::string a;
  std::string b;
};

// How a straight joint-space motion from q0 to q1 is sampled: n = max(1, ceil(max_j |q1_j - q0_j|
// / max_step * (1 - 1e-9))) steps, configurations q0 + (q1 - q0) * i / n for i = 1..n (q0 itself
// is not checked). The 1e-9 lets a motion of exactly k * max_step take k steps whatever rounding
// did to its length; saturates at INT_MAX. Shared by checkers and planners so that both look at the
// same configurations.
int MotionSteps(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, double max_step);
// Configuration i of `steps` on that motion, q0 + (q1 - q0) * i / steps, into *q (sized here).
// Checkers and planners both call it, so they look at bit-identical configurations.
void MotionConfiguration(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, int i, int steps,
                         Eigen::VectorXd* q);

// The hash CollisionChecker::model_hash() returns: a collision model hash (robot, allowed-collision
// matrix, padding) and a scene hash (scene::SceneHash) combined, so that an in-process and a
// remote checker of the same model and scene report the same value.
std::string CheckerHash(const std::string& collision_model_hash, const std::string& scene_hash);

class CollisionChecker {
 public:
  virtual ~CollisionChecker() = default;

  virtual int num_positions() const = 0;
  virtual int num_links() const = 0;

  // Service_links: link `link_index` at X_WL against the workspace only (no self-collision, no
  // attached objects of other links).
  virtual absl::StatusOr<bool> IsLinkPoseFree(int link_index, const Eigen::Isometry3d& X_WL) = 0;
  // Service_arm: every link at its given pose (X_WL.size() == num_links()); workspace and self.
  virtual absl::StatusOr<bool> AreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) = 0;
  // Service_angles: one configuration.
  virtual absl::StatusOr<bool> IsConfigurationFree(const Eigen::VectorXd& q) = 0;
  // One verdict per column of q_batch (num_positions() rows, >= 1 column).
  virtual absl::StatusOr<std::vector<bool>> AreConfigurationsFree(
      const Eigen::MatrixXd& q_batch) = 0;
  // Index of the first free column, checking columns in order and stopping there; -1 when none
  // is free. Counts only the columns it examined.
  virtual absl::StatusOr<int> FirstFreeConfiguration(const Eigen::MatrixXd& q_batch) = 0;
  // The whole expansion step of an RRT that checks its edges: the index of the first column c, in
  // order, that is free and whose motion q_from -> c (IsMotionFree at max_step) is free as well;
  // -1 when there is none. Equivalent to FirstFreeConfiguration, then IsMotionFree for the column
  // found, going on after it when its motion is not free; counts what those calls examine. The
  // default does exactly that; a remote checker overrides it to answer in one round trip.
  // *blocked_motion (cleared; may be null) receives, ascending, the columns before the answer
  // that are free but whose motion is not; every other column before the answer is in collision.
  virtual absl::StatusOr<int> FirstFreeConfigurationWithMotion(const Eigen::VectorXd& q_from,
                                                               const Eigen::MatrixXd& q_batch,
                                                               double max_step,
                                                               std::vector<int>* blocked_motion);
  // The straight motion q0 -> q1 sampled as MotionSteps says (max_step in rad or m, > 0). Stops at
  // the first configuration in collision.
  virtual absl::StatusOr<bool> IsMotionFree(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                            double max_step) = 0;

  // The first contact at q, or an empty Contact when q is free. For error messages; not counted.
  virtual absl::StatusOr<Contact> FindContact(const Eigen::VectorXd& q) = 0;

  // Hash of everything a verdict depends on (robot, allowed-collision matrix, padding, scene).
  virtual std::string model_hash() const = 0;

  virtual QueryStats stats() const = 0;

  // Preferred number of configurations per FirstFreeConfiguration call: planners order candidates
  // lazily and hand them over in chunks of this size. A remote checker says "all of them" (a large
  // number) since each call costs a round trip; in-process a small chunk saves ordering work. The
  // verdicts and counts do not depend on it.
  virtual int preferred_batch_size() const { return 16; }
};

}  // namespace vrc::collision
