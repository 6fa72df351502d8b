// In-process collision checking with FCL (BVH meshes with OBBRSS bounding volumes, a dynamic AABB
// tree broad phase over the workspace, self-collision between pairs the allowed-collision matrix
// does not allow).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/types/span.h"
#include "internal/collision/allowed_collision_matrix.h"
#include "internal/collision/collision_checker.h"
#include "internal/collision/link_spheres.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scene.h"

namespace vrc::collision {

struct FclOptions {
  // Robot links (and attached objects) grow by this much (m, >= 0), see geometry::Padded.
  double padding_m = 0.0;
  // Pairs of robot links never checked against each other. Unset: computed by
  // ComputeAllowedCollisionMatrix with its defaults (deterministic; for a robot loaded with an
  // SRDF, the SRDF's pairs alone).
  std::optional<AllowedCollisionMatrix> acm;
  // Tests each pair against conservative bounding spheres first (link_spheres.h) and skips the
  // exact test when they prove it free. Changes no verdict, only the time (so not in the hash).
  bool sphere_prefilter = true;
};

// SHA-256 over what a verdict depends on apart from the scene: the robot's collision hash (its
// content without the TCP), the padding and the allowed-collision matrix. A collision pod reports
// it as its model hash.
std::string CollisionModelHash(const model::RobotModel& robot, double padding_m,
                               const AllowedCollisionMatrix& acm);

// What the workspace geometry of a checker built for a scene takes in memory, estimated from the
// scene's counts without building anything. Per mesh triangle: the two OBBRSS nodes FCL's BVH
// keeps for it (a tree over t triangles has 2t - 1), its index triple and its primitive index;
// per mesh vertex: its point; per object (fixed or attached, mesh or primitive): kFclObjectBytes
// for the FCL geometry, collision object and the checker's record of it. The robot's own
// geometry (shared by every scene) is not counted, nor the transient memory of a build (the
// request, its conversion, FCL's build buffers: freed for reuse by the next build). The README
// compares the estimate with a pod's measured memory.
struct FclFootprint {
  uint64_t triangles = 0;  // of the scene's meshes
  uint64_t vertices = 0;   // of the scene's meshes
  uint64_t objects = 0;    // fixed and attached objects
  uint64_t bytes = 0;      // the estimate
};
inline constexpr uint64_t kFclObjectBytes = 2048;
FclFootprint EstimateFclFootprint(const scene::Scene& scene);

// A pair of links of two different robots found in contact (link indices of each model).
struct RobotPairContact {
  int link_a = -1;
  int link_b = -1;
};

// Whether robot a with its links at X_WL_a (world poses, one per link of a) touches robot b with
// its links at X_WL_b, every link geometry grown by padding_m (>= 0); the first pair found in
// contact (a's links in order, then b's), or nullopt. Both robots' geometry is built once per
// robot and padding and shared (as the checkers'). Each pair is first rejected on the world AABBs
// of the two geometries; the exact test is the checkers' (MeshesOverlap, MeshOverlapsBox, FCL).
// Preconditions (checked): one pose per link of each robot. Thread-safe.
std::optional<RobotPairContact> FindRobotPairContact(const model::RobotModel& a,
                                                     absl::Span<const Eigen::Isometry3d> X_WL_a,
                                                     const model::RobotModel& b,
                                                     absl::Span<const Eigen::Isometry3d> X_WL_b,
                                                     double padding_m);

// History: a checker remembers the last pair it found in contact (tested first next time) and the
// verdicts of robot self pairs under the joint values they depend on (at most 32768, about 3 MB).
// Neither changes a verdict, only what it costs; a Clone() starts with none. Self pairs are tested
// in the frame of one of the two links with their relative pose composed along the chain between
// them; AreLinkPosesFree, which has no joint values, composes it from the two given poses instead,
// which agrees up to rounding (a verdict could differ only for a contact within about 1e-15 m).
// Not thread-safe: one checker per thread (Clone() is cheap).
class FclCollisionChecker final : public CollisionChecker {
 public:
  // Builds the BVHs. Errors: INVALID_ARGUMENT for a negative padding, an attached object on an
  // unknown link or with unknown touch links (named).
  static absl::StatusOr<std::unique_ptr<FclCollisionChecker>> Create(
      const model::RobotModel& robot, const scene::Scene& scene, const FclOptions& options = {});
  ~FclCollisionChecker() override;

  // A checker sharing this one's (immutable) geometry, for another thread. Cheap: no BVH rebuild.
  std::unique_ptr<FclCollisionChecker> Clone() const;

  std::string checker_hash() const override;

  const AllowedCollisionMatrix& acm() const;
  // The robot part of checker_hash(): CollisionModelHash of this checker's robot, padding and ACM.
  const std::string& collision_model_hash() const;
  // What the sphere prefilter decided since this checker was made (all 0 when it is off).
  SpherePrefilterStats sphere_prefilter_stats() const;

 protected:
  absl::StatusOr<bool> DoIsConfigurationFree(const ConfigurationRef& q) override;
  absl::StatusOr<bool> DoIsLinkPoseFree(int link_index, const Eigen::Isometry3d& X_WL) override;
  absl::StatusOr<bool> DoAreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) override;
  absl::StatusOr<Contact> DoFindContact(const ConfigurationRef& q) override;

 private:
  struct Shared;
  struct State;
  friend AllowedCollisionMatrix ComputeAllowedCollisionMatrix(const model::RobotModel&,
                                                              const AcmOptions&);
  explicit FclCollisionChecker(std::shared_ptr<const Shared> shared);
  // Places the links at q (finite, num_positions() values) and remembers q for the self pairs.
  void LoadConfiguration(const double* q);
  bool PosesFree(bool self, int only_link, Contact* contact);
  std::vector<std::pair<int, int>> LinkPairsInContact(const Eigen::VectorXd& q,
                                                      const std::vector<bool>& undecided);

  const std::shared_ptr<const Shared> shared_;
  std::unique_ptr<State> state_;
};

}  // namespace vrc::collision
