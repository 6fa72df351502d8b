// Allocation-free forward kinematics of the end effector alone (position and one tool axis), for
// the planners' inner loops. Agrees with RobotModel::CalcEndEffectorPose.
#pragma once

#include <Eigen/Geometry>

#include "internal/model/robot_model.h"

namespace vrc::planning {

// The motion of chain joint j at position q: X_{prev,J} followed by the joint's rotation about
// (or translation along) its axis.
Eigen::Isometry3d ChainJointTransform(const model::ChainJoint& joint, double q);

// p_WE and the tool axis in the world (axis_E given in E) for configuration q.
void CalcTipPositionAndAxis(const model::RobotModel& robot, const Eigen::VectorXd& q,
                            const Eigen::Vector3d& axis_E, Eigen::Vector3d* p_WE,
                            Eigen::Vector3d* axis_W);

// The world z component of the tool axis alone (axis_E given in E): the tool axis turned joint by
// joint from the tip back to the world, without the positions. About a third of the work of
// CalcTipPositionAndAxis; it agrees with that function's axis_W.z() to rounding (a few 1e-16),
// not bit for bit.
double CalcToolAxisWorldZ(const model::RobotModel& robot, const Eigen::VectorXd& q,
                          const Eigen::Vector3d& axis_E);

}  // namespace vrc::planning
