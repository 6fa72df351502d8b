// The bundled six-module PowerCube-style arm (like the AMTEC robot of the paper): its kinematics,
// limits and the shapes its links are made of, and the writer of its URDF, STL meshes and MoveIt
// joint limits. Everything is deterministic: the same program writes byte-identical files.
//
// Kinematics (zero configuration: the arm points straight up, every frame parallel to the world):
//   joint_1 z (shoulder yaw)   at z = 0.13 on base_link
//   joint_2 y (shoulder pitch) 0.22 above joint_1   -> shoulder at z = 0.35
//   joint_3 y (elbow pitch)    0.40 above joint_2   (upper arm)
//   joint_4 z (wrist roll)     0.20 above joint_3
//   joint_5 y (wrist pitch)    0.15 above joint_4   (forearm 0.35 from the elbow)
//   joint_6 z (flange roll)    0.13 above joint_5
//   tool (fixed)               0.03 above joint_6 (flange adapter), the gripper plate
// With q4 = 0 the three pitch axes are parallel, so the tool points straight down whenever
// q2 + q3 + q5 = pi.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "internal/geometry/geometry.h"

namespace vrc::robotgen {

// A solid the links are built from, in its link's frame.
struct Primitive {
  enum class Kind { kRoundedBox, kCylinder };
  Kind kind = Kind::kRoundedBox;
  std::string label;  // what it is ("module 2 housing"), for messages
  Eigen::Isometry3d X_LP = Eigen::Isometry3d::Identity();  // centre; a cylinder's axis is z
  Eigen::Vector3d size = Eigen::Vector3d::Zero();          // rounded box: full edge lengths
  double rounding = 0;  // rounded box: edge radius, below half the smallest edge
  double radius = 0;    // cylinder
  double length = 0;    // cylinder, along z
  // Tessellation: rounded box: segments per 45 degrees of each rounded edge (`arc`) and per flat
  // stretch (`flat`); cylinder: segments around (`arc`) and rings along the axis (`flat`).
  int arc = 1;
  int flat = 1;
};

struct LinkDesign {
  std::string name;
  std::vector<Primitive> primitives;
  double mass = 1;  // kg, for the URDF <inertial>
};

struct JointDesign {
  std::string name;
  std::string parent;
  std::string child;
  bool fixed = false;
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();  // origin in the parent frame (no rotation)
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();
  double lower = 0, upper = 0;  // rad
  double max_velocity = 0;      // rad/s
  double max_acceleration = 0;  // rad/s^2
  double effort = 0;            // N m
};

struct RobotDesign {
  std::string name;
  std::vector<LinkDesign> links;    // base_link, link_1..link_6, tool
  std::vector<JointDesign> joints;  // joint_1..joint_6, tool_joint; joints[i] has child links[i+1]
};

// The arm described at the top of this file.
RobotDesign PowerCube6();

// The closed triangle mesh of one primitive (in the link frame) and of a whole link.
geometry::TriangleMesh MeshPrimitive(const Primitive& primitive);
geometry::TriangleMesh MeshLink(const LinkDesign& link);

// Signed distance (m) from a point in the link frame to the primitive's surface; negative inside.
double SignedDistance(const Primitive& primitive, const Eigen::Vector3d& p_L);
// Minimum over the link's primitives.
double SignedDistance(const LinkDesign& link, const Eigen::Vector3d& p_L);

// Poses of every link in the world for the six joint angles, by the design's own kinematics (the
// tests compare it with the URDF loaded by vrc::model).
std::vector<Eigen::Isometry3d> LinkPoses(const RobotDesign& design, const Eigen::VectorXd& q);

// Writes `<dir>/<name>.urdf`, `<dir>/meshes/<link>.stl`, `<dir>/joint_limits.yaml` and
// `<dir>/package.xml` (so that package://<name>/ resolves to `dir`). Creates `dir`.
// Errors: INTERNAL when a file cannot be written.
absl::Status WriteRobot(const RobotDesign& design, const std::string& dir);

}  // namespace vrc::robotgen
