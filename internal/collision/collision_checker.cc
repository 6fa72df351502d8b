#include "internal/collision/collision_checker.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "internal/common/sha256.h"

namespace vrc::collision {
namespace {

std::string NonFinite(double value) { return std::isnan(value) ? "NaN" : absl::StrCat(value); }

absl::Status ValidateMaxStep(double max_step) {
  if (!(max_step > 0.0) || !std::isfinite(max_step)) {
    return absl::InvalidArgumentError(
        absl::StrCat("motion max_step must be finite and > 0 (rad or m), got ", max_step));
  }
  return absl::OkStatus();
}

}  // namespace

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

CollisionChecker::CollisionChecker(const model::RobotModel* robot) : robot_(robot) {}

absl::Status CollisionChecker::ValidateConfiguration(const ConfigurationRef& q,
                                                     const char* what) const {
  if (q.size() != num_positions()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " has ", q.size(), " joint values, the robot has ", num_positions()));
  }
  for (Eigen::Index j = 0; j < q.size(); ++j) {
    if (!std::isfinite(q[j])) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " joint '", robot_->joint_names()[j], "' is ", NonFinite(q[j])));
    }
  }
  return absl::OkStatus();
}

absl::Status CollisionChecker::ValidateBatch(const BatchRef& q_batch) const {
  if (q_batch.cols() == 0) {
    return absl::InvalidArgumentError("empty batch: at least one configuration is needed");
  }
  if (q_batch.rows() != num_positions()) {
    return absl::InvalidArgumentError(
        absl::StrCat("batch has ", q_batch.rows(), " joint rows, the robot has ", num_positions()));
  }
  // Finite columns pass in one sweep; the message is worked out only for a bad one.
  if (q_batch.allFinite()) return absl::OkStatus();
  for (Eigen::Index c = 0; c < q_batch.cols(); ++c) {
    for (Eigen::Index j = 0; j < q_batch.rows(); ++j) {
      if (!std::isfinite(q_batch(j, c))) {
        return absl::InvalidArgumentError(absl::StrCat("batch column ", c, " joint '",
                                                       robot_->joint_names()[j], "' is ",
                                                       NonFinite(q_batch(j, c))));
      }
    }
  }
  return absl::OkStatus();
}

absl::Status CollisionChecker::ValidateMotion(const Eigen::VectorXd& q0, const Eigen::VectorXd& q1,
                                              double max_step) const {
  if (absl::Status s = ValidateConfiguration(q0, "motion start"); !s.ok()) return s;
  if (absl::Status s = ValidateConfiguration(q1, "motion end"); !s.ok()) return s;
  return ValidateMaxStep(max_step);
}

absl::StatusOr<bool> CollisionChecker::IsLinkPoseFree(int link_index,
                                                      const Eigen::Isometry3d& X_WL) {
  ++stats_.calls;
  if (link_index < 0 || link_index >= num_links()) {
    return absl::InvalidArgumentError(
        absl::StrCat("link index ", link_index, " outside [0, ", num_links(), ")"));
  }
  if (!X_WL.matrix().allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat("pose of link ", link_index, " is not finite"));
  }
  ++stats_.link_queries;
  return DoIsLinkPoseFree(link_index, X_WL);
}

absl::StatusOr<bool> CollisionChecker::AreLinkPosesFree(absl::Span<const Eigen::Isometry3d> X_WL) {
  ++stats_.calls;
  if (static_cast<int>(X_WL.size()) != num_links()) {
    return absl::InvalidArgumentError(
        absl::StrCat("got ", X_WL.size(), " link poses, the robot has ", num_links(), " links"));
  }
  for (size_t i = 0; i < X_WL.size(); ++i) {
    if (!X_WL[i].matrix().allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat("pose of link ", i, " is not finite"));
    }
  }
  ++stats_.configurations;
  return DoAreLinkPosesFree(X_WL);
}

absl::StatusOr<bool> CollisionChecker::IsConfigurationFree(const ConfigurationRef& q) {
  ++stats_.calls;
  if (absl::Status s = ValidateConfiguration(q, "configuration"); !s.ok()) return s;
  ++stats_.configurations;
  return DoIsConfigurationFree(q);
}

absl::StatusOr<std::vector<bool>> CollisionChecker::AreConfigurationsFree(const BatchRef& q_batch) {
  ++stats_.calls;
  if (absl::Status s = ValidateBatch(q_batch); !s.ok()) return s;
  std::vector<bool> free(q_batch.cols());
  if (absl::Status s = DoAreConfigurationsFree(q_batch, &free); !s.ok()) return s;
  stats_.configurations += q_batch.cols();
  return free;
}

absl::StatusOr<int> CollisionChecker::FirstFreeConfiguration(const BatchRef& q_batch) {
  ++stats_.calls;
  if (absl::Status s = ValidateBatch(q_batch); !s.ok()) return s;
  return CountedFirstFree(q_batch);
}

absl::StatusOr<bool> CollisionChecker::IsMotionFree(const Eigen::VectorXd& q0,
                                                    const Eigen::VectorXd& q1, double max_step) {
  ++stats_.calls;
  if (absl::Status s = ValidateMotion(q0, q1, max_step); !s.ok()) return s;
  return CountedMotion(q0, q1, max_step);
}

absl::StatusOr<int> CollisionChecker::FirstFreeConfigurationWithMotion(
    const Eigen::VectorXd& q_from, const BatchRef& q_batch, double max_step,
    std::vector<int>* blocked_motion) {
  if (blocked_motion != nullptr) blocked_motion->clear();
  absl::Status valid = ValidateBatch(q_batch);
  if (valid.ok()) valid = ValidateConfiguration(q_from, "motion start");
  if (valid.ok()) valid = ValidateMaxStep(max_step);
  if (!valid.ok() || answers_expansion_step_whole()) {
    ++stats_.calls;
    if (!valid.ok()) return valid;
    uint64_t configurations = 0;
    absl::StatusOr<int> answer = DoFirstFreeConfigurationWithMotion(
        q_from, q_batch, max_step, blocked_motion, &configurations);
    if (answer.ok()) stats_.configurations += configurations;
    return answer;
  }
  Eigen::Index offset = 0;
  while (offset < q_batch.cols()) {
    ++stats_.calls;
    absl::StatusOr<int> first = CountedFirstFree(q_batch.rightCols(q_batch.cols() - offset));
    if (!first.ok()) return first.status();
    if (*first < 0) return -1;
    const Eigen::Index found = offset + *first;
    ++stats_.calls;
    absl::StatusOr<bool> motion_free = CountedMotion(q_from, q_batch.col(found), max_step);
    if (!motion_free.ok()) return motion_free.status();
    if (*motion_free) return static_cast<int>(found);
    if (blocked_motion != nullptr) blocked_motion->push_back(static_cast<int>(found));
    offset = found + 1;
  }
  return -1;
}

absl::StatusOr<Contact> CollisionChecker::FindContact(const ConfigurationRef& q) {
  if (absl::Status s = ValidateConfiguration(q, "configuration"); !s.ok()) return s;
  return DoFindContact(q);
}

absl::StatusOr<int> CollisionChecker::CountedFirstFree(const BatchRef& q_batch) {
  absl::StatusOr<int> first = DoFirstFreeConfiguration(q_batch);
  if (first.ok()) stats_.configurations += *first < 0 ? q_batch.cols() : *first + 1;
  return first;
}

absl::StatusOr<bool> CollisionChecker::CountedMotion(const Eigen::VectorXd& q0,
                                                     const Eigen::VectorXd& q1, double max_step) {
  const int steps = MotionSteps(q0, q1, max_step);
  absl::StatusOr<int> blocked = DoFirstCollidingMotionSample(q0, q1, max_step, steps);
  if (!blocked.ok()) return blocked.status();
  stats_.configurations += *blocked == 0 ? steps : *blocked;
  return *blocked == 0;
}

absl::Status CollisionChecker::DoAreConfigurationsFree(const BatchRef& q_batch,
                                                       std::vector<bool>* free) {
  for (Eigen::Index c = 0; c < q_batch.cols(); ++c) {
    absl::StatusOr<bool> one = DoIsConfigurationFree(q_batch.col(c));
    if (!one.ok()) return one.status();
    (*free)[c] = *one;
  }
  return absl::OkStatus();
}

absl::StatusOr<int> CollisionChecker::DoFirstFreeConfiguration(const BatchRef& q_batch) {
  for (Eigen::Index c = 0; c < q_batch.cols(); ++c) {
    absl::StatusOr<bool> one = DoIsConfigurationFree(q_batch.col(c));
    if (!one.ok()) return one.status();
    if (*one) return static_cast<int>(c);
  }
  return -1;
}

absl::StatusOr<int> CollisionChecker::DoFirstCollidingMotionSample(const Eigen::VectorXd& q0,
                                                                   const Eigen::VectorXd& q1,
                                                                   double /*max_step*/, int steps) {
  Eigen::VectorXd q(q0.size());
  for (int i = 1; i <= steps; ++i) {
    MotionConfiguration(q0, q1, i, steps, &q);
    absl::StatusOr<bool> free = DoIsConfigurationFree(q);
    if (!free.ok()) return free.status();
    if (!*free) return i;
  }
  return 0;
}

absl::StatusOr<int> CollisionChecker::DoFirstFreeConfigurationWithMotion(
    const Eigen::VectorXd& /*q_from*/, const BatchRef& /*q_batch*/, double /*max_step*/,
    std::vector<int>* /*blocked_motion*/, uint64_t* /*configurations*/) {
  return absl::UnimplementedError(
      "this checker does not answer an expansion step whole (answers_expansion_step_whole)");
}

}  // namespace vrc::collision
