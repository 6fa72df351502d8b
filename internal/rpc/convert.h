// Conversion between the core's types and the vrc.v1 protos. Only internal/rpc and cmd/ use it.
//
// Every FromProto validates what it reads and answers INVALID_ARGUMENT naming the field (with the
// caller's `field` prefix, e.g. "start.values[2]") for a wrong size, a NaN or infinite number, a
// non-orthonormal rotation matrix, a zero quaternion, a non-positive shape size or a mesh index
// out of range. ToProto never fails. Poses are written as rotation matrices, so a round trip
// reproduces the transform bit for bit.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "absl/types/span.h"
#include "google/protobuf/repeated_field.h"
#include "internal/interpolation/trajectory.h"
#include "internal/model/robot_model.h"
#include "internal/model/robot_package.h"
#include "internal/scene/scene.h"
#include "vrc/v1/collision.pb.h"
#include "vrc/v1/common.pb.h"

namespace vrc::rpc {

using DoubleList = google::protobuf::RepeatedField<double>;

// A joint vector of exactly `expected_size` finite values (expected_size < 0: any size >= 1).
absl::StatusOr<Eigen::VectorXd> JointsFromProto(const DoubleList& values, int expected_size,
                                                absl::string_view field);
void JointsToProto(const Eigen::VectorXd& q, DoubleList* values);

// A batch packed as n values per configuration: one column per configuration. Errors: empty,
// not a multiple of n, non-finite (naming configuration and joint), more than max_columns.
absl::StatusOr<Eigen::MatrixXd> BatchFromProto(const DoubleList& values, int n, int max_columns,
                                               absl::string_view field);
void BatchToProto(const Eigen::MatrixXd& q_batch, DoubleList* values);

absl::StatusOr<Eigen::Vector3d> Vector3FromProto(const v1::Vector3& v, absl::string_view field);
void Vector3ToProto(const Eigen::Vector3d& v, v1::Vector3* out);

absl::StatusOr<Eigen::Isometry3d> PoseFromProto(const v1::Pose& pose, absl::string_view field);
void PoseToProto(const Eigen::Isometry3d& X, v1::Pose* out);

absl::StatusOr<scene::Scene> SceneFromProto(const v1::Scene& scene);
void SceneToProto(const scene::Scene& scene, v1::Scene* out);

// A robot package as it crosses the wire, its bytes as they are: what they hold is checked when
// the model is built (RobotModel::LoadPackage). Neither direction fails.
model::RobotPackage RobotPackageFromProto(const v1::RobotPackage& in);
void RobotPackageToProto(const model::RobotPackage& package, v1::RobotPackage* out);

void JointLimitsToProto(const model::RobotModel& robot,
                        google::protobuf::RepeatedPtrField<v1::JointLimits>* out);

absl::StatusOr<interpolation::Trajectory> TrajectoryFromProto(const v1::Trajectory& trajectory);
void TrajectoryToProto(const interpolation::Trajectory& trajectory, double cycle_s,
                       v1::Trajectory* out);

}  // namespace vrc::rpc
