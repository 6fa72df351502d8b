#include "internal/collision/collision_checker.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "internal/common/sha256.h"

namespace vrc::collision {

std::string CheckerHash(const std::string& collision_model_hash, const std::string& scene_hash) {
  Sha256 hash;
  hash.UpdateString("vrc.checker.v1");
  hash.UpdateString(collision_model_hash);
  hash.UpdateString(scene_hash);
  return hash.HexDigest();
}

int MotionSteps(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, double max_step) {
  const double longest = (q1 - q0).cwiseAbs().maxCoeff();
  // The relative slack absorbs rounding in q1 - q0: two lattice points e apart differ by e only
  // to within an ulp, and an exact ceil would then sample an edge of e = 5 * max_step in 5 or 6
  // steps depending on the bits.
  const double steps = std::ceil(longest / max_step * (1 - 1e-9));
  // Saturates: a caller that bounds the work (a service's batch limit) compares against it.
  if (!(steps < static_cast<double>(std::numeric_limits<int>::max()))) {
    return std::numeric_limits<int>::max();
  }
  return std::max(1, static_cast<int>(steps));
}

void MotionConfiguration(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1, int i, int steps,
                         Eigen::VectorXd* q) {
  *q = q0 + (q1 - q0) * (static_cast<double>(i) / steps);
}

absl::StatusOr<int> CollisionChecker::FirstFreeConfigurationWithMotion(
    const Eigen::VectorXd& q_from, const Eigen::MatrixXd& q_batch, double max_step,
    std::vector<int>* blocked_motion) {
  if (blocked_motion != nullptr) blocked_motion->clear();
  Eigen::Index offset = 0;
  while (offset < q_batch.cols()) {
    absl::StatusOr<int> first =
        offset == 0 ? FirstFreeConfiguration(q_batch)
                    : FirstFreeConfiguration(q_batch.rightCols(q_batch.cols() - offset));
    if (!first.ok()) return first.status();
    if (*first < 0) return -1;
    const Eigen::Index found = offset + *first;
    absl::StatusOr<bool> motion_free = IsMotionFree(q_from, q_batch.col(found), max_step);
    if (!motion_free.ok()) return motion_free.status();
    if (*motion_free) return static_cast<int>(found);
    if (blocked_motion != nullptr) blocked_motion->push_back(static_cast<int>(found));
    offset = found + 1;
  }
  return -1;
}

}  // namespace vrc::collision
