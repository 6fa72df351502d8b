#include "internal/collision/allowed_collision_matrix.h"

#include "internal/common/check.h"

namespace vrc::collision {

AllowedCollisionMatrix::AllowedCollisionMatrix(int num_links)
    : n_(num_links), reasons_(static_cast<size_t>(num_links) * num_links, Reason::kNone) {
  for (int i = 0; i < n_; ++i) reasons_[static_cast<size_t>(i) * n_ + i] = Reason::kAdjacent;
}

void AllowedCollisionMatrix::Allow(int a, int b, Reason why) {
  VRC_CHECK(a >= 0 && a < n_ && b >= 0 && b < n_) << "link pair (" << a << ", " << b << ")";
  // The first reason found is kept: it is the one a user would look for ("adjacent" over "never").
  if (reasons_[static_cast<size_t>(a) * n_ + b] != Reason::kNone) return;
  reasons_[static_cast<size_t>(a) * n_ + b] = why;
  reasons_[static_cast<size_t>(b) * n_ + a] = why;
}

AllowedCollisionMatrix SrdfAllowedCollisionMatrix(const model::RobotModel& robot) {
  AllowedCollisionMatrix acm(robot.num_links());
  for (const model::SrdfCollisionPair& pair : robot.srdf_disabled_collisions()) {
    using Reason = AllowedCollisionMatrix::Reason;
    Reason why = Reason::kUser;
    if (pair.reason == "Adjacent") why = Reason::kAdjacent;
    if (pair.reason == "Default") why = Reason::kDefault;
    if (pair.reason == "Always") why = Reason::kAlways;
    if (pair.reason == "Never") why = Reason::kNever;
    acm.Allow(pair.link_a, pair.link_b, why);
  }
  return acm;
}

}  // namespace vrc::collision
