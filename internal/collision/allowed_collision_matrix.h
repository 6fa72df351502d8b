// Which pairs of robot links are never checked against each other: a MoveIt SRDF's
// disable_collisions pairs when the robot was loaded with one, else built the way MoveIt's setup
// assistant builds them.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "internal/model/robot_model.h"

namespace vrc::collision {

class AllowedCollisionMatrix {
 public:
  // kUser: an SRDF pair whose reason is none of the others (MoveIt's "User", or none given).
  enum class Reason : uint8_t { kNone = 0, kAdjacent, kDefault, kAlways, kNever, kUser };

  AllowedCollisionMatrix() = default;
  explicit AllowedCollisionMatrix(int num_links);

  int num_links() const { return n_; }
  void Allow(int a, int b, Reason why);
  bool IsAllowed(int a, int b) const { return reason(a, b) != Reason::kNone; }
  Reason reason(int a, int b) const { return reasons_[static_cast<size_t>(a) * n_ + b]; }

 private:
  int n_ = 0;
  std::vector<Reason> reasons_;
};

struct AcmOptions {
  int num_samples = 2000;               // random configurations for the "always" and "never" tests
  uint64_t seed = 1;                    // fixed so that two processes build the same matrix
  bool disable_never_colliding = true;  // MoveIt's default; off: only adjacent/default/always
};

// Robot loaded with an SRDF (robot.has_srdf()): SrdfAllowedCollisionMatrix(robot), `options`
// unused. Otherwise allows: adjacent links (joined by a joint, through chains of fixed joints, and
// links without geometry); pairs in contact at the default configuration (0 clamped to the
// limits); pairs in contact in every sample; and pairs in contact in no sample. Deterministic for
// given options.
AllowedCollisionMatrix ComputeAllowedCollisionMatrix(const model::RobotModel& robot,
                                                     const AcmOptions& options = {});

// Exactly the SRDF's disable_collisions pairs (robot.srdf_disabled_collisions()), each with the
// reason the SRDF gives ("Adjacent", "Default", "Always", "Never"; anything else kUser), and
// nothing more: MoveIt builds its allowed-collision matrix from the SRDF alone, so adjacent links
// that the SRDF does not list are checked against each other, as MoveIt checks them. Empty
// (every pair checked) without an SRDF.
AllowedCollisionMatrix SrdfAllowedCollisionMatrix(const model::RobotModel& robot);

}  // namespace vrc::collision
