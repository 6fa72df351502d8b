// The one contract every planner uses for collision queries. In-process FCL and each remote
// variant implement it, so a planner runs unchanged against any of them.
//
// Configurations are robot joint vectors q (see model/robot_model.h); a batch is a matrix with one
// configuration per column. "Free" means no contact between a robot link (or attached object) and
// the workspace, and none between link pairs that the allowed-collision matrix does not allow.
//
// Entry points follow the paper's service variants: one link pose (Service_links), all link poses
// (Service_arm), one configuration (Service_angles); plus a batch with one verdict per column, a
// first-free search in a given order, the whole RRT expansion step (first free column whose motion
// is free as well) and a motion check. Every configuration examined counts as one
// collision-detection (CD) query.
//
// The public entry points are not virtual: this class validates their input, counts the queries
// and runs the batch, first-free and motion loops, over a few protected hooks that an
// implementation overrides (as Drake's CollisionChecker does). An implementation must answer one
// configuration (DoIsConfigurationFree), a link pose, all link poses and a contact query; it may
// answer a batch, a first-free search, a motion or a whole expansion step itself where it can do
// better than the loop (a remote checker: one round trip). Hooks see validated input only, and
// their verdicts must equal the loop's.
//
// Errors: INVALID_ARGUMENT, naming the bad value, for a wrong joint count ("configuration has 2
// joint values, the robot has 6"), a non-finite joint ("batch column 3 joint 'a4' is NaN"), an
// empty batch, a link index out of range, a wrong number of link poses or a non-finite pose, and a
// motion max_step that is not finite and > 0. Implementations may add transport errors
// (UNAVAILABLE, DEADLINE_EXCEEDED) but never answer with a wrong verdict.
//
// Thread-safety: an instance is not thread-safe; make one per thread (Clone() where offered).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "internal/model/robot_model.h"

namespace vrc::collision {

// Cumulative counters of an instance, the same for every implementation given the same calls.
struct QueryStats {
  uint64_t configurations = 0;  // configurations examined (the paper's CD queries)
  uint64_t link_queries = 0;    // IsLinkPoseFree queries
  // Entry-point calls; FirstFreeConfigurationWithMotion counts one per first-free search and per
  // motion check it runs, or one in all when the implementation answers the step whole.
  uint64_t calls = 0;
};

// What a checker that asks collision services spent on the wire (all 0 in-process).
struct TransportStats {
  uint64_t remote_calls = 0;  // round trips to a collision service (stream messages included)
  // Configurations a batch split across pods checked beyond what the answer needed (not in
  // QueryStats::configurations: the algorithm did not ask about them).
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

// The hash CollisionChecker::checker_hash() returns: a collision model hash (robot,
// allowed-collision matrix, padding) and a scene hash (scene::SceneHash) combined, so that an
// in-process and a remote checker of the same model and scene report the same value.
std::string CheckerHash(const std::string& collision_model_hash, const std::string& scene_hash);

class CollisionChecker {
 public:
  using ConfigurationRef = Eigen::Ref<const Eigen::VectorXd>;
  using BatchRef = Eigen::Ref<const Eigen::MatrixXd>;

  virtual ~CollisionChecker() = default;
  CollisionChecker(const CollisionChecker&) = delete;
  CollisionChecker& operator=(const CollisionChecker&) = delete;

  // The robot whose configurations this checker takes.
  const model::RobotModel& robot() const { return *robot_; }
  int num_positions() const { return robot_->num_positions(); }
  int num_links() const { return robot_->num_links(); }

  // Service_links: link `link_index` at X_WL against the workspace only (no self-collision, no
  // attached objects of other links). Counts a link query, no configuration.
  absl::StatusOr<bool> IsLinkPoseFree(int link_index, const Eigen::Isometry3d& X_WL);
  // Service_arm: every link at its given pose (X_WL.size() == num_links()); workspace and self.
  absl::StatusOr<bool> AreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL);
  // Service_angles: one configuration.
  absl::StatusOr<bool> IsConfigurationFree(const ConfigurationRef& q);
  // One verdict per column of q_batch (num_positions() rows, >= 1 column, all finite).
  absl::StatusOr<std::vector<bool>> AreConfigurationsFree(const BatchRef& q_batch);
  // Index of the first free column, checking columns in order and stopping there; -1 when none
  // is free. Counts only the columns it examined. Every column is validated, examined or not.
  absl::StatusOr<int> FirstFreeConfiguration(const BatchRef& q_batch);
  // The whole expansion step of an RRT that checks its edges: the index of the first column c, in
  // order, that is free and whose motion q_from -> c (IsMotionFree at max_step) is free as well;
  // -1 when there is none. Equivalent to FirstFreeConfiguration, then IsMotionFree for the column
  // found, going on after it when its motion is not free, and counts the configurations those
  // examine (calls: see QueryStats). *blocked_motion (cleared; may be null) receives, ascending,
  // the columns before the answer that are free but whose motion is not; every other column
  // before the answer is in collision.
  absl::StatusOr<int> FirstFreeConfigurationWithMotion(const Eigen::VectorXd& q_from,
                                                       const BatchRef& q_batch, double max_step,
                                                       std::vector<int>* blocked_motion);
  // The straight motion q0 -> q1 sampled as MotionSteps says (max_step in rad or m, > 0). Stops at
  // the first configuration in collision.
  absl::StatusOr<bool> IsMotionFree(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                    double max_step);

  // The first contact at q, or an empty Contact when q is free. For error messages; not counted.
  absl::StatusOr<Contact> FindContact(const ConfigurationRef& q);

  // Hash of everything a verdict depends on: the collision model (robot, allowed-collision
  // matrix, padding) and the scene; CheckerHash of the two.
  virtual std::string checker_hash() const = 0;

  QueryStats stats() const { return stats_; }
  // The wire counters of a checker that asks collision services; all 0 by default.
  virtual TransportStats transport_stats() const { return {}; }

  // Preferred number of configurations per FirstFreeConfiguration call: planners order candidates
  // lazily and hand them over in chunks of this size. A remote checker says "all of them" (a large
  // number) since each call costs a round trip; in-process a small chunk saves ordering work. The
  // verdicts and counts do not depend on it.
  virtual int preferred_batch_size() const { return 16; }
  // Whether FirstFreeConfigurationWithMotion is answered whole by the implementation
  // (DoFirstFreeConfigurationWithMotion) rather than by the loop of first-free searches and
  // motion checks; it then counts one call.
  virtual bool answers_expansion_step_whole() const { return false; }

 protected:
  // `robot` must outlive the checker (an implementation passes the robot it holds).
  explicit CollisionChecker(const model::RobotModel* robot);

  // The hooks. Inputs are validated as the entry point says (sizes, finiteness, max_step); the
  // base counts the calls, configurations and link queries from the answers.

  // One configuration: the loops below call it for every configuration they examine.
  virtual absl::StatusOr<bool> DoIsConfigurationFree(const ConfigurationRef& q) = 0;
  virtual absl::StatusOr<bool> DoIsLinkPoseFree(int link_index, const Eigen::Isometry3d& X_WL) = 0;
  virtual absl::StatusOr<bool> DoAreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) = 0;
  virtual absl::StatusOr<Contact> DoFindContact(const ConfigurationRef& q) = 0;

  // Optional overrides; the defaults loop over DoIsConfigurationFree in column order.
  // *free has one entry per column.
  virtual absl::Status DoAreConfigurationsFree(const BatchRef& q_batch, std::vector<bool>* free);
  // The first free column, -1 when none; the base counts the columns up to it (all when -1).
  virtual absl::StatusOr<int> DoFirstFreeConfiguration(const BatchRef& q_batch);
  // The sample (1..steps, steps = MotionSteps(q0, q1, max_step)) of the first configuration in
  // collision on the motion, 0 when all are free; the base counts the samples up to it.
  virtual absl::StatusOr<int> DoFirstCollidingMotionSample(const Eigen::VectorXd& q0,
                                                           const Eigen::VectorXd& q1,
                                                           double max_step, int steps);
  // Called only when answers_expansion_step_whole(): the answer of
  // FirstFreeConfigurationWithMotion (blocked_motion cleared, may be null), and in
  // *configurations what the loop would have examined. The default is UNIMPLEMENTED.
  virtual absl::StatusOr<int> DoFirstFreeConfigurationWithMotion(const Eigen::VectorXd& q_from,
                                                                 const BatchRef& q_batch,
                                                                 double max_step,
                                                                 std::vector<int>* blocked_motion,
                                                                 uint64_t* configurations);

 private:
  absl::Status ValidateConfiguration(const ConfigurationRef& q, const char* what) const;
  absl::Status ValidateBatch(const BatchRef& q_batch) const;
  absl::Status ValidateMotion(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                              double max_step) const;
  // First-free search and motion check on validated input, counted.
  absl::StatusOr<int> CountedFirstFree(const BatchRef& q_batch);
  absl::StatusOr<bool> CountedMotion(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                     double max_step);

  const model::RobotModel* robot_;
  QueryStats stats_;
};

}  // namespace vrc::collision
