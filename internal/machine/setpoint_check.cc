#include "internal/machine/setpoint_check.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"

namespace vrc::machine {
namespace {

std::string JointLabel(absl::Span<const std::string> names, size_t i) {
  if (i < names.size() && !names[i].empty()) return absl::StrCat("joint '", names[i], "'");
  return absl::StrCat("joint #", i);
}

bool Within(double value, double limit, double tolerance) {
  return std::abs(value) <= limit * (1 + tolerance) + 1e-9;
}

}  // namespace

absl::Status CheckStep(const Eigen::VectorXd& q, const CommandHistory* history,
                       absl::Span<const model::JointLimits> limits,
                       absl::Span<const std::string> joint_names, const StepCheckOptions& options) {
  const auto n = static_cast<Eigen::Index>(limits.size());
  if (q.size() != n) {
    return absl::InvalidArgumentError(
        absl::StrCat("setpoint has ", q.size(), " joints, expected ", n));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const model::JointLimits& l = limits[static_cast<size_t>(i)];
    // Built only for a message: the cycle checks every setpoint and must not allocate.
    const auto joint = [&] { return JointLabel(joint_names, static_cast<size_t>(i)); };
    if (!std::isfinite(q[i])) {
      return absl::InvalidArgumentError(
          absl::StrCat(joint(), " position ", q[i], " is not finite"));
    }
    if (q[i] < l.lower - 1e-6 * std::max(1.0, std::abs(l.lower)) ||
        q[i] > l.upper + 1e-6 * std::max(1.0, std::abs(l.upper))) {
      return absl::InvalidArgumentError(absl::StrFormat("%s position %.9g outside [%.9g, %.9g]",
                                                        joint(), q[i], l.lower, l.upper));
    }
    if (history == nullptr) continue;
    const double step = q[i] - history->q[i];
    const double v = step / options.cycle_s;
    if (!Within(v, l.max_velocity, options.tolerance)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s velocity %.9g exceeds limit %.9g (step %.9g in %.9g s)", joint(), v,
                          l.max_velocity, step, options.cycle_s));
    }
    const double a = (v - history->v[i]) / options.cycle_s;
    if (!Within(a, l.max_acceleration, options.tolerance)) {
      return absl::InvalidArgumentError(
          absl::StrFormat("%s acceleration %.9g exceeds limit %.9g (velocity %.9g -> %.9g)",
                          joint(), a, l.max_acceleration, history->v[i], v));
    }
  }
  return absl::OkStatus();
}

CommandHistory Advance(const CommandHistory* history, const Eigen::VectorXd& q, double cycle_s) {
  CommandHistory next;
  if (history != nullptr) next = *history;
  AdvanceInPlace(q, cycle_s, history == nullptr, &next);
  return next;
}

void AdvanceInPlace(const Eigen::VectorXd& q, double cycle_s, bool from_rest,
                    CommandHistory* history) {
  // The velocity first: q may be history->q.
  if (from_rest) {
    history->v.setZero(q.size());
  } else {
    history->v = (q - history->q) / cycle_s;
  }
  history->q = q;
}

Eigen::VectorXd BrakeStep(const CommandHistory& history,
                          absl::Span<const model::JointLimits> limits, double cycle_s) {
  Eigen::VectorXd q;
  BrakeStepInto(history, limits, cycle_s, &q);
  return q;
}

void BrakeStepInto(const CommandHistory& history, absl::Span<const model::JointLimits> limits,
                   double cycle_s, Eigen::VectorXd* out) {
  // The largest velocity change any joint may make in one cycle, as a fraction of its velocity.
  double fraction = 1.0;
  for (Eigen::Index i = 0; i < history.v.size(); ++i) {
    const double speed = std::abs(history.v[i]);
    if (speed == 0) continue;
    fraction =
        std::min(fraction, limits[static_cast<size_t>(i)].max_acceleration * cycle_s / speed);
  }
  double keep = std::max(0.0, 1.0 - fraction);
  // The last braking cycle leaves a rounding residue of the velocity; stop instead of crawling.
  if (keep < 1e-9) keep = 0;
  *out = history.q + history.v * (keep * cycle_s);
}

bool AtRest(const CommandHistory& history) { return (history.v.array() == 0).all(); }

absl::Status CheckStartPosition(const Eigen::VectorXd& first, const Eigen::VectorXd& measured,
                                absl::Span<const std::string> joint_names, double start_tolerance,
                                absl::string_view what) {
  for (Eigen::Index j = 0; j < first.size(); ++j) {
    if (std::abs(first[j] - measured[j]) > start_tolerance) {
      return absl::FailedPreconditionError(absl::StrFormat(
          "joint '%s': %s starts at %.9g but the measured position is %.9g (start tolerance %.9g)",
          joint_names[static_cast<size_t>(j)], what, first[j], measured[j], start_tolerance));
    }
  }
  return absl::OkStatus();
}

}  // namespace vrc::machine
