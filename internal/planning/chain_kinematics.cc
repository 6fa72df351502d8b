#include "internal/planning/chain_kinematics.h"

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

}  // namespace vrc::planning
