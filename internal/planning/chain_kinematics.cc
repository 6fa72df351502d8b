#include "internal/planning/chain_kinematics.h"

#include <cmath>

namespace vrc::planning {

Eigen::Isometry3d ChainJointTransform(const model::ChainJoint& joint, double q) {
  Eigen::Isometry3d X = joint.X_prev_J;
  if (joint.type == model::JointType::kPrismatic) {
    X.translate(joint.axis_J * q);
  } else {
    X.rotate(Eigen::AngleAxisd(q, joint.axis_J));
  }
  return X;
}

void CalcTipPositionAndAxis(const model::RobotModel& robot, const Eigen::VectorXd& q,
                            const Eigen::Vector3d& axis_E, Eigen::Vector3d* p_WE,
                            Eigen::Vector3d* axis_W) {
  const auto& chain = robot.chain();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (size_t j = 0; j < chain.size(); ++j) X = X * ChainJointTransform(chain[j], q[j]);
  X = X * robot.X_LastE();
  *p_WE = X.translation();
  *axis_W = X.linear() * axis_E;
}

double CalcToolAxisWorldZ(const model::RobotModel& robot, const Eigen::VectorXd& q,
                          const Eigen::Vector3d& axis_E) {
  const auto& chain = robot.chain();
  Eigen::Vector3d v = robot.X_LastE().linear() * axis_E;
  for (int j = static_cast<int>(chain.size()) - 1; j >= 0; --j) {
    const model::ChainJoint& joint = chain[j];
    if (joint.type != model::JointType::kPrismatic) {
      // Rodrigues: v turned by q_j about the unit joint axis k.
      const Eigen::Vector3d& k = joint.axis_J;
      const double c = std::cos(q[j]), s = std::sin(q[j]);
      v = v * c + k.cross(v) * s + k * (k.dot(v) * (1 - c));
    }
    if (j == 0) return joint.X_prev_J.linear().row(2).dot(v);
    v = joint.X_prev_J.linear() * v;
  }
  return v.z();  // no joints
}

}  // namespace vrc::planning
