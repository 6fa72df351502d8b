#include "internal/interpolation/cartesian.h"

#include <algorithm>
#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/common/rng.h"
#include "internal/common/status_macros.h"
#include "internal/interpolation/ptp.h"

namespace vrc::interpolation {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kMaxRate = 1e300;
constexpr double kZeroMotion = 1e-12;        // m and rad: start and goal coincide
constexpr double kMinPointDistanceM = 1e-6;  // CIRC: distinct points
constexpr double kCollinearSine = 1e-6;      // CIRC: sine of the angle at the start
constexpr int kMaxSlowdownIterations = 40;
constexpr double kSlowdownMargin = 1.01;
constexpr int kMaxContinuityDepth = 12;   // bisections when examining one cycle for a jump
constexpr double kLimitTolerance = 1e-9;  // relative, as CheckTrajectoryLimits
constexpr uint64_t kIkSeed = 0x5eed;

// A TCP path parameterised by sigma in [0, 1].
struct CartesianPath {
  std::string name;                             // "LIN" or "CIRC", prefixes every message
  std::function<Eigen::Vector3d(double)> p_WE;  // TCP position on the path
  Eigen::Quaterniond quat_WE_start;
  Eigen::Quaterniond quat_WE_goal;
  Eigen::Isometry3d X_WE_start;
  Eigen::Isometry3d X_WE_goal;
  double length_m = 0;     // path length of the TCP origin
  double angle_rad = 0;    // rotation from start to goal orientation
  double radius_m = kInf;  // curvature radius (CIRC), for the centripetal acceleration

  Eigen::Isometry3d Pose(double sigma) const {
    if (sigma <= 0) return X_WE_start;
    if (sigma >= 1) return X_WE_goal;
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    X.linear() = quat_WE_start.slerp(sigma, quat_WE_goal).toRotationMatrix();
    X.translation() = p_WE(sigma);
    return X;
  }
};

std::string JointName(const model::RobotModel& model, Eigen::Index i) {
  const auto& names = model.joint_names();
  if (static_cast<size_t>(i) < names.size()) return absl::StrCat("'", names[i], "'");
  return absl::StrCat("#", i);
}

absl::Status ValidatePose(const Eigen::Isometry3d& X, absl::string_view what) {
  if (!X.matrix().allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " pose is not finite"));
  }
  const Eigen::Matrix3d R = X.linear();
  const double orthonormality = (R.transpose() * R - Eigen::Matrix3d::Identity()).norm();
  if (orthonormality > 1e-6 || R.determinant() <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " rotation is not a rotation matrix (|R^T R - I| = ", orthonormality,
                     ", det = ", R.determinant(), ")"));
  }
  if ((X.matrix().row(3) - Eigen::RowVector4d(0, 0, 0, 1)).norm() != 0) {
    return absl::InvalidArgumentError(absl::StrCat(what, " pose's last row is not [0 0 0 1]"));
  }
  return absl::OkStatus();
}

absl::Status ValidateInputs(const model::RobotModel& model, const Eigen::VectorXd& q_start,
                            const Eigen::Isometry3d& X_WE_goal, const TimingOptions& options,
                            const CartesianLimits& cartesian_limits, absl::string_view name) {
  VRC_RETURN_IF_ERROR(ValidateTimingOptions(options));
  VRC_RETURN_IF_ERROR(ValidateCartesianLimits(cartesian_limits));
  VRC_RETURN_IF_ERROR(ValidateJointLimits(model.limits(), model.joint_names()));
  if (model.num_positions() == 0) return absl::InvalidArgumentError("model has no joints");
  VRC_RETURN_IF_ERROR(ValidateJointVector(q_start, model.limits(), model.joint_names(),
                                          absl::StrCat(name, " start")));
  VRC_RETURN_IF_ERROR(ValidatePose(X_WE_goal, absl::StrCat(name, " goal")));
  return absl::OkStatus();
}

// Joint samples every dt -> trajectory with finite-difference derivatives (central inside,
// from rest at both ends).
Trajectory FromSamples(const model::RobotModel& model, const std::vector<Eigen::VectorXd>& q,
                       double dt) {
  Trajectory trajectory;
  trajectory.joint_names = model.joint_names();
  const size_t n = q.size() - 1;
  const Eigen::Index dof = q[0].size();
  trajectory.points.resize(q.size());
  for (size_t k = 0; k <= n; ++k) {
    TrajectoryPoint& p = trajectory.points[k];
    p.time_from_start_s = static_cast<double>(k) * dt;
    p.positions = q[k];
    if (k == 0 || k == n) {
      p.velocities = Eigen::VectorXd::Zero(dof);
      p.accelerations = k == 0 ? Eigen::VectorXd(2 * (q[1] - q[0]) / (dt * dt))
                               : Eigen::VectorXd(2 * (q[n - 1] - q[n]) / (dt * dt));
    } else {
      p.velocities = (q[k + 1] - q[k - 1]) / (2 * dt);
      p.accelerations = (q[k + 1] - 2 * q[k] + q[k - 1]) / (dt * dt);
    }
  }
  return trajectory;
}

// The largest |value| / limit over stored values and finite differences, for velocities and
// accelerations, and where it occurs.
struct LimitUse {
  double ratio = 0;
  size_t point = 0;
  Eigen::Index joint = 0;
  double value = 0;

  void Update(double v, double limit, size_t k, Eigen::Index i) {
    const double r = std::abs(v) / limit;
    if (r > ratio) *this = LimitUse{r, k, i, v};
  }
};

void MeasureLimits(const Trajectory& t, absl::Span<const model::JointLimits> limits,
                   LimitUse* velocity, LimitUse* acceleration) {
  *velocity = {};
  *acceleration = {};
  const auto& pts = t.points;
  for (size_t k = 0; k < pts.size(); ++k) {
    for (Eigen::Index i = 0; i < pts[k].positions.size(); ++i) {
      const model::JointLimits& l = limits[static_cast<size_t>(i)];
      velocity->Update(pts[k].velocities[i], l.max_velocity, k, i);
      acceleration->Update(pts[k].accelerations[i], l.max_acceleration, k, i);
      if (k == 0) continue;
      const double dt = pts[k].time_from_start_s - pts[k - 1].time_from_start_s;
      const double v = (pts[k].positions[i] - pts[k - 1].positions[i]) / dt;
      velocity->Update(v, l.max_velocity, k, i);
      if (k + 1 < pts.size()) {
        const double dt_next = pts[k + 1].time_from_start_s - pts[k].time_from_start_s;
        const double v_next = (pts[k + 1].positions[i] - pts[k].positions[i]) / dt_next;
        acceleration->Update(2 * (v_next - v) / (dt + dt_next), l.max_acceleration, k, i);
      }
    }
  }
}

class CartesianPlanner {
 public:
  CartesianPlanner(const model::RobotModel& model, const CartesianPath& path,
                   const TimingOptions& options)
      : model_(model),
        path_(path),
        options_(options),
        scaled_(ScaleLimits(model.limits(), options)),
        rng_(kIkSeed) {
    ik_.num_random_restarts = 0;
    ik_.max_iterations = 200;
    ik_.position_tolerance_m = 1e-9;
    ik_.orientation_tolerance_rad = 1e-9;
    ik_loose_.num_random_restarts = 0;
    ik_loose_.max_iterations = 500;
  }

  absl::StatusOr<Trajectory> Plan(const Eigen::VectorXd& q_start,
                                  const CartesianLimits& cartesian_limits) {
    VRC_ASSIGN_OR_RETURN(const TrapezoidProfile fastest, FastestProfile(cartesian_limits));
    double stretch = 1;
    for (int iteration = 0;; ++iteration) {
      const TrapezoidProfile unrounded = fastest.Stretched(stretch);
      VRC_ASSIGN_OR_RETURN(const int64_t cycles,
                           CyclesCovering(unrounded.duration_s, options_.cycle_s));
      const double duration_s = static_cast<double>(cycles) * options_.cycle_s;
      TrapezoidProfile profile = unrounded.Stretched(duration_s / unrounded.duration_s);
      profile.duration_s = duration_s;
      profile.accel_time_s = std::min(profile.accel_time_s, duration_s / 2);

      std::vector<double> sigma(static_cast<size_t>(cycles) + 1);
      for (int64_t k = 0; k <= cycles; ++k) {
        double s = 0, s_dot = 0, s_ddot = 0;
        profile.Evaluate(static_cast<double>(k) * options_.cycle_s, &s, &s_dot, &s_ddot);
        sigma[static_cast<size_t>(k)] = k == cycles ? 1.0 : s;
      }
      std::vector<Eigen::VectorXd> q(sigma.size());
      q[0] = q_start;
      for (size_t k = 1; k < sigma.size(); ++k) {
        absl::StatusOr<Eigen::VectorXd> solution = SolveIk(path_.Pose(sigma[k]), q[k - 1]);
        if (!solution.ok()) {
          return absl::NotFoundError(
              absl::StrFormat("%s: no IK solution at t=%.4f s (%.1f%% along the path): %s",
                              path_.name, static_cast<double>(k) * options_.cycle_s, 100 * sigma[k],
                              solution.status().message()));
        }
        q[k] = *std::move(solution);
      }
      VRC_RETURN_IF_ERROR(CheckBranchJumps(sigma, q));

      Trajectory trajectory = FromSamples(model_, q, options_.cycle_s);
      LimitUse velocity, acceleration;
      MeasureLimits(trajectory, scaled_, &velocity, &acceleration);
      if (velocity.ratio <= 1 + kLimitTolerance && acceleration.ratio <= 1 + kLimitTolerance) {
        const absl::Status check = CheckTrajectoryLimits(trajectory, scaled_, 1e-6);
        if (!check.ok()) {
          return absl::InternalError(absl::StrCat(
              path_.name, ": planned trajectory fails its own limit check: ", check.message()));
        }
        return trajectory;
      }
      const double needed =
          std::max(velocity.ratio, std::sqrt(acceleration.ratio)) * kSlowdownMargin;
      if (iteration + 1 >= kMaxSlowdownIterations || stretch * needed > kMaxCartesianSlowdown) {
        const bool v_worse = velocity.ratio >= std::sqrt(acceleration.ratio);
        const LimitUse& worst = v_worse ? velocity : acceleration;
        const double limit = v_worse ? scaled_[static_cast<size_t>(worst.joint)].max_velocity
                                     : scaled_[static_cast<size_t>(worst.joint)].max_acceleration;
        return absl::FailedPreconditionError(absl::StrFormat(
            "%s: joint limits cannot be met even slowed down %.3gx: joint %s %s %.6g at t=%.4f s "
            "exceeds %.6g (near a singularity?)",
            path_.name, stretch, JointName(model_, worst.joint),
            v_worse ? "velocity" : "acceleration", worst.value,
            trajectory.points[worst.point].time_from_start_s, limit));
      }
      stretch *= needed;
    }
  }

 private:
  // IK seeded from the previous sample, no restarts: tight tolerances first (finite differences
  // of the samples then carry almost no IK noise), the model's defaults when that fails (near a
  // singularity the damped iteration converges slowly).
  absl::StatusOr<Eigen::VectorXd> SolveIk(const Eigen::Isometry3d& X_WE,
                                          const Eigen::VectorXd& q_seed) {
    absl::StatusOr<Eigen::VectorXd> solution = model_.SolveIk(X_WE, q_seed, ik_, &rng_);
    if (solution.ok()) return solution;
    return model_.SolveIk(X_WE, q_seed, ik_loose_, &rng_);
  }

  absl::StatusOr<TrapezoidProfile> FastestProfile(const CartesianLimits& cl) const {
    if (!std::isfinite(path_.length_m) || !std::isfinite(path_.angle_rad)) {
      return absl::InvalidArgumentError(absl::StrCat(path_.name, ": path length overflows"));
    }
    double v_linear = cl.max_linear_velocity * options_.velocity_scaling;
    double a_linear = cl.max_linear_acceleration * options_.acceleration_scaling;
    const double v_angular = cl.max_angular_velocity * options_.velocity_scaling;
    const double a_angular = cl.max_angular_acceleration * options_.acceleration_scaling;
    if (std::isfinite(path_.radius_m)) {
      // Centripetal v^2/r <= a/2 and tangential <= sqrt(3)/2 a: the total stays within a.
      v_linear = std::min(v_linear, std::sqrt(0.5 * a_linear * path_.radius_m));
      a_linear *= std::sqrt(0.75);
    }
    double max_rate = kMaxRate;
    double max_acceleration = kMaxRate;
    if (path_.length_m > 0) {
      max_rate = std::min(max_rate, v_linear / path_.length_m);
      max_acceleration = std::min(max_acceleration, a_linear / path_.length_m);
    }
    if (path_.angle_rad > 0) {
      max_rate = std::min(max_rate, v_angular / path_.angle_rad);
      max_acceleration = std::min(max_acceleration, a_angular / path_.angle_rad);
    }
    if (!(max_rate > 0 && max_acceleration > 0)) {
      return absl::InvalidArgumentError(
          absl::StrCat(path_.name, ": path too long for the Cartesian limits"));
    }
    return FastestTrapezoid(max_rate, max_acceleration);
  }

  // True when every joint's step from qa to qb is within what its full velocity limit allows in
  // one cycle.
  bool WithinOneCycle(const Eigen::VectorXd& qa, const Eigen::VectorXd& qb,
                      Eigen::Index* worst_joint) const {
    bool ok = true;
    double worst = 0;
    for (Eigen::Index i = 0; i < qa.size(); ++i) {
      const double allowed =
          model_.limits()[static_cast<size_t>(i)].max_velocity * options_.cycle_s;
      const double r = std::abs(qb[i] - qa[i]) / allowed;
      if (r > worst) {
        worst = r;
        *worst_joint = i;
      }
      if (r > 1 + kLimitTolerance) ok = false;
    }
    return ok;
  }

  // Whether the IK solutions can be joined continuously from (sa, qa) to (sb, qb): bisects the
  // interval, solving the midpoint from qa, until every piece is within one cycle's allowance. A
  // jump between branches never shrinks, so it exhausts the depth.
  bool Continuous(double sa, const Eigen::VectorXd& qa, double sb, const Eigen::VectorXd& qb,
                  int depth) {
    Eigen::Index joint = 0;
    if (WithinOneCycle(qa, qb, &joint)) return true;
    if (depth == 0) return false;
    const double sm = 0.5 * (sa + sb);
    absl::StatusOr<Eigen::VectorXd> qm = SolveIk(path_.Pose(sm), qa);
    if (!qm.ok()) return false;
    return Continuous(sa, qa, sm, *qm, depth - 1) && Continuous(sm, *qm, sb, qb, depth - 1);
  }

  absl::Status CheckBranchJumps(const std::vector<double>& sigma,
                                const std::vector<Eigen::VectorXd>& q) {
    for (size_t k = 1; k < q.size(); ++k) {
      Eigen::Index joint = 0;
      if (WithinOneCycle(q[k - 1], q[k], &joint)) continue;
      if (Continuous(sigma[k - 1], q[k - 1], sigma[k], q[k], kMaxContinuityDepth)) continue;
      const double step = q[k][joint] - q[k - 1][joint];
      return absl::FailedPreconditionError(absl::StrFormat(
          "%s: IK branch jump at t=%.4f s (%.1f%% along the path): joint %s moves %.6g in one "
          "cycle, its velocity limit allows %.6g (a singularity, a joint limit or the +-pi seam of "
          "a continuous joint on the path)",
          path_.name, static_cast<double>(k) * options_.cycle_s, 100 * sigma[k],
          JointName(model_, joint), step,
          model_.limits()[static_cast<size_t>(joint)].max_velocity * options_.cycle_s));
    }
    return absl::OkStatus();
  }

  const model::RobotModel& model_;
  const CartesianPath& path_;
  const TimingOptions& options_;
  const std::vector<model::JointLimits> scaled_;
  model::IkOptions ik_;
  model::IkOptions ik_loose_;  // the model's default tolerances
  Rng rng_;
};

absl::StatusOr<Trajectory> PlanCartesian(const model::RobotModel& model,
                                         const Eigen::VectorXd& q_start, const CartesianPath& path,
                                         const TimingOptions& options,
                                         const CartesianLimits& cartesian_limits) {
  if (path.length_m < kZeroMotion && path.angle_rad < kZeroMotion) {
    Trajectory trajectory;
    trajectory.joint_names = model.joint_names();
    TrajectoryPoint p;
    p.positions = q_start;
    p.velocities = Eigen::VectorXd::Zero(q_start.size());
    p.accelerations = Eigen::VectorXd::Zero(q_start.size());
    trajectory.points.push_back(std::move(p));
    return trajectory;
  }
  CartesianPlanner planner(model, path, options);
  return planner.Plan(q_start, cartesian_limits);
}

void SetOrientations(const Eigen::Isometry3d& X_WE_start, const Eigen::Isometry3d& X_WE_goal,
                     CartesianPath* path) {
  path->X_WE_start = X_WE_start;
  path->X_WE_goal = X_WE_goal;
  path->quat_WE_start = Eigen::Quaterniond(X_WE_start.linear()).normalized();
  path->quat_WE_goal = Eigen::Quaterniond(X_WE_goal.linear()).normalized();
  path->angle_rad = path->quat_WE_start.angularDistance(path->quat_WE_goal);
}

}  // namespace

absl::Status ValidateCartesianLimits(const CartesianLimits& limits) {
  const std::pair<const char*, double> fields[] = {
      {"max_linear_velocity", limits.max_linear_velocity},
      {"max_linear_acceleration", limits.max_linear_acceleration},
      {"max_angular_velocity", limits.max_angular_velocity},
      {"max_angular_acceleration", limits.max_angular_acceleration},
  };
  for (const auto& [name, value] : fields) {
    if (!std::isfinite(value) || value <= 0) {
      return absl::InvalidArgumentError(
          absl::StrCat("CartesianLimits.", name, " = ", value, " must be finite and > 0"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Trajectory> PlanLin(const model::RobotModel& model, const Eigen::VectorXd& q_start,
                                   const Eigen::Isometry3d& X_WE_goal, const TimingOptions& options,
                                   const CartesianLimits& cartesian_limits) {
  VRC_RETURN_IF_ERROR(ValidateInputs(model, q_start, X_WE_goal, options, cartesian_limits, "LIN"));
  CartesianPath path;
  path.name = "LIN";
  SetOrientations(model.CalcEndEffectorPose(q_start), X_WE_goal, &path);
  const Eigen::Vector3d p_start = path.X_WE_start.translation();
  const Eigen::Vector3d p_goal = X_WE_goal.translation();
  path.length_m = (p_goal - p_start).norm();
  path.p_WE = [p_start, p_goal](double sigma) -> Eigen::Vector3d {
    return p_start + sigma * (p_goal - p_start);
  };
  return PlanCartesian(model, q_start, path, options, cartesian_limits);
}

absl::StatusOr<Trajectory> PlanCirc(const model::RobotModel& model, const Eigen::VectorXd& q_start,
                                    const Eigen::Vector3d& p_W_via,
                                    const Eigen::Isometry3d& X_WE_goal,
                                    const TimingOptions& options,
                                    const CartesianLimits& cartesian_limits) {
  VRC_RETURN_IF_ERROR(ValidateInputs(model, q_start, X_WE_goal, options, cartesian_limits, "CIRC"));
  if (!p_W_via.allFinite()) return absl::InvalidArgumentError("CIRC via point is not finite");
  CartesianPath path;
  path.name = "CIRC";
  SetOrientations(model.CalcEndEffectorPose(q_start), X_WE_goal, &path);
  const Eigen::Vector3d a = path.X_WE_start.translation();
  const Eigen::Vector3d b = p_W_via;
  const Eigen::Vector3d c = X_WE_goal.translation();
  const std::pair<const char*, double> distances[] = {
      {"via point coincides with the start", (b - a).norm()},
      {"via point coincides with the goal", (c - b).norm()},
      {"goal coincides with the start", (c - a).norm()},
  };
  for (const auto& [what, distance] : distances) {
    if (distance < kMinPointDistanceM) {
      return absl::InvalidArgumentError(absl::StrFormat(
          "CIRC: %s (%.3g m apart; start (%.6g, %.6g, %.6g), via (%.6g, %.6g, %.6g), goal "
          "(%.6g, %.6g, %.6g))",
          what, distance, a.x(), a.y(), a.z(), b.x(), b.y(), b.z(), c.x(), c.y(), c.z()));
    }
  }
  const Eigen::Vector3d normal = (b - a).cross(c - a);
  const double sine = normal.norm() / ((b - a).norm() * (c - a).norm());
  if (sine < kCollinearSine) {
    return absl::InvalidArgumentError(absl::StrFormat(
        "CIRC: start, via point and goal are collinear (sine of the angle at the start %.3g): no "
        "unique circle",
        sine));
  }
  // Circumcentre, from the goal: with u = a - c, v = b - c,
  // centre = c + (|u|^2 v - |v|^2 u) x (u x v) / (2 |u x v|^2).
  const Eigen::Vector3d u = a - c;
  const Eigen::Vector3d v = b - c;
  const Eigen::Vector3d uxv = u.cross(v);
  const Eigen::Vector3d p_W_centre =
      c + (u.squaredNorm() * v - v.squaredNorm() * u).cross(uxv) / (2 * uxv.squaredNorm());
  const double radius_m = (a - p_W_centre).norm();
  // In-plane basis: e1 towards the start, e2 = n x e1 with n along (b - a) x (c - a), so that the
  // angle grows from the start through the via point to the goal.
  const Eigen::Vector3d e1 = (a - p_W_centre) / radius_m;
  const Eigen::Vector3d e2 = normal.normalized().cross(e1);
  const auto angle_of = [&](const Eigen::Vector3d& p) {
    double phi = std::atan2(e2.dot(p - p_W_centre), e1.dot(p - p_W_centre));
    if (phi < 0) phi += 2 * M_PI;
    return phi;
  };
  const double phi_via = angle_of(b);
  const double phi_goal = angle_of(c);
  if (!(phi_via > 0 && phi_via < phi_goal)) {
    return absl::InternalError(absl::StrCat("CIRC: arc construction failed (via at ", phi_via,
                                            " rad, goal at ", phi_goal, " rad)"));
  }
  path.radius_m = radius_m;
  path.length_m = radius_m * phi_goal;
  path.p_WE = [p_W_centre, e1, e2, radius_m, phi_goal](double sigma) -> Eigen::Vector3d {
    const double phi = sigma * phi_goal;
    return p_W_centre + radius_m * (std::cos(phi) * e1 + std::sin(phi) * e2);
  };
  return PlanCartesian(model, q_start, path, options, cartesian_limits);
}

}  // namespace vrc::interpolation
