#include "internal/rpc/convert.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "internal/common/rng.h"
#include "internal/scene/scene.h"
#include "internal/testing/test_robots.h"

namespace vrc::rpc {
namespace {

using ::testing::HasSubstr;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The status's message when it is INVALID_ARGUMENT, else a marker that fails the comparison.
template <typename T>
std::string InvalidMessage(const absl::StatusOr<T>& s) {
  if (s.ok()) return "<ok>";
  if (s.status().code() != absl::StatusCode::kInvalidArgument) {
    return "<" + s.status().ToString() + ">";
  }
  return std::string(s.status().message());
}

DoubleList Doubles(std::initializer_list<double> values) {
  DoubleList out;
  for (double v : values) out.Add(v);
  return out;
}

Eigen::Isometry3d RandomPose(Rng& rng) {
  Eigen::Quaterniond q(rng.Uniform(-1, 1), rng.Uniform(-1, 1), rng.Uniform(-1, 1),
                       rng.Uniform(-1, 1));
  q.normalize();
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = q.toRotationMatrix();
  X.translation() = Eigen::Vector3d(rng.Uniform(-2, 2), rng.Uniform(-2, 2), rng.Uniform(-2, 2));
  return X;
}

// --- joints and batches ---

TEST(ConvertTest, JointsRoundTripExactly) {
  Rng rng(1);
  Eigen::VectorXd q(6);
  for (int i = 0; i < 6; ++i) q[i] = rng.Uniform(-M_PI, M_PI);
  q[3] = 1e-300;  // subnormal-adjacent and signed zero survive too
  q[4] = -0.0;
  DoubleList values;
  JointsToProto(q, &values);
  absl::StatusOr<Eigen::VectorXd> back = JointsFromProto(values, 6, "q");
  ASSERT_TRUE(back.ok()) << back.status();
  ASSERT_EQ(back->size(), 6);
  for (int i = 0; i < 6; ++i) EXPECT_EQ((*back)[i], q[i]) << i;
  EXPECT_TRUE(std::signbit((*back)[4]));
  // expected_size < 0: any non-empty size.
  EXPECT_EQ(JointsFromProto(values, -1, "q")->size(), 6);
}

TEST(ConvertTest, JointErrorsNameTheField) {
  EXPECT_EQ(InvalidMessage(JointsFromProto(Doubles({1, 2}), 3, "start.values")),
            "start.values has 2 joint values, the robot has 3");
  EXPECT_EQ(InvalidMessage(JointsFromProto(Doubles({}), -1, "goal")), "goal is empty");
  EXPECT_EQ(InvalidMessage(JointsFromProto(Doubles({0, 0, kNaN}), 3, "start.values")),
            "start.values[2] is NaN");
  EXPECT_EQ(InvalidMessage(JointsFromProto(Doubles({0, -kInf, 0}), 3, "q")), "q[1] is infinite");
}

TEST(ConvertTest, BatchesRoundTripColumnByColumn) {
  Rng rng(2);
  Eigen::MatrixXd q(6, 9);
  for (Eigen::Index i = 0; i < q.size(); ++i) q.data()[i] = rng.Uniform(-3, 3);
  DoubleList values;
  BatchToProto(q, &values);
  ASSERT_EQ(values.size(), 54);
  // Configuration i is values[6i, 6i+6).
  for (int c = 0; c < 9; ++c) {
    for (int j = 0; j < 6; ++j) EXPECT_EQ(values[6 * c + j], q(j, c));
  }
  absl::StatusOr<Eigen::MatrixXd> back = BatchFromProto(values, 6, 9, "positions");
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, q);
}

TEST(ConvertTest, BatchErrorsNameTheFieldAndConfiguration) {
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({}), 6, 10, "positions")),
            "positions is empty: a batch needs at least one configuration");
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({1, 2, 3, 4, 5, 6, 7}), 6, 10, "positions")),
            "positions has 7 values, not a multiple of the 6 joints of the robot");
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({1, 2, 3, 4, 5, 6}), 2, 2, "positions")),
            "positions has 3 configurations, more than the 2 a call may carry");
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({1, 2, 3, kInf}), 2, 10, "batch")),
            "batch: configuration 1 joint 1 is infinite");
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({kNaN, 2}), 2, 10, "batch")),
            "batch: configuration 0 joint 0 is NaN");
  EXPECT_EQ(InvalidMessage(BatchFromProto(Doubles({1, 2}), 0, 10, "batch")),
            "batch has 2 values, not a multiple of the 0 joints of the robot");
}

// --- poses ---

TEST(ConvertTest, PosesRoundTripBitForBitAsMatrices) {
  Rng rng(3);
  for (int k = 0; k < 100; ++k) {
    const Eigen::Isometry3d X = RandomPose(rng);
    v1::Pose pose;
    PoseToProto(X, &pose);
    ASSERT_EQ(pose.rotation_case(), v1::Pose::kMatrix);
    absl::StatusOr<Eigen::Isometry3d> back = PoseFromProto(pose, "pose");
    ASSERT_TRUE(back.ok()) << back.status();
    EXPECT_EQ(back->matrix(), X.matrix()) << k;  // exact, not approximately
  }
}

TEST(ConvertTest, RpyAndQuaternionPosesGiveTheSameRotation) {
  const Eigen::Isometry3d expected =
      geometry::PoseFromXyzRpy(Eigen::Vector3d(0.1, -0.2, 0.3), Eigen::Vector3d(0.4, -0.5, 2.0));
  v1::Pose rpy;
  rpy.mutable_position_m()->set_x(0.1);
  rpy.mutable_position_m()->set_y(-0.2);
  rpy.mutable_position_m()->set_z(0.3);
  rpy.mutable_rpy_rad()->set_roll(0.4);
  rpy.mutable_rpy_rad()->set_pitch(-0.5);
  rpy.mutable_rpy_rad()->set_yaw(2.0);
  absl::StatusOr<Eigen::Isometry3d> from_rpy = PoseFromProto(rpy, "pose");
  ASSERT_TRUE(from_rpy.ok()) << from_rpy.status();
  EXPECT_EQ(from_rpy->matrix(), expected.matrix());

  // A quaternion of any length is normalised.
  const Eigen::Quaterniond q(expected.linear());
  v1::Pose quaternion;
  *quaternion.mutable_position_m() = rpy.position_m();
  quaternion.mutable_quaternion()->set_w(3 * q.w());
  quaternion.mutable_quaternion()->set_x(3 * q.x());
  quaternion.mutable_quaternion()->set_y(3 * q.y());
  quaternion.mutable_quaternion()->set_z(3 * q.z());
  absl::StatusOr<Eigen::Isometry3d> from_quaternion = PoseFromProto(quaternion, "pose");
  ASSERT_TRUE(from_quaternion.ok()) << from_quaternion.status();
  EXPECT_TRUE(from_quaternion->matrix().isApprox(expected.matrix(), 1e-12));

  // No rotation: identity.
  v1::Pose position_only;
  position_only.mutable_position_m()->set_z(1.5);
  absl::StatusOr<Eigen::Isometry3d> X = PoseFromProto(position_only, "pose");
  ASSERT_TRUE(X.ok());
  EXPECT_EQ(X->linear(), Eigen::Matrix3d::Identity());
  EXPECT_EQ(X->translation(), Eigen::Vector3d(0, 0, 1.5));
}

TEST(ConvertTest, PoseErrorsNameTheField) {
  v1::Pose pose;
  pose.mutable_position_m()->set_z(kNaN);
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "poses[3]")), "poses[3].position_m.z is NaN");

  pose.Clear();
  for (int i = 0; i < 8; ++i) pose.mutable_matrix()->add_row_major(0);
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "pose")),
            "pose.matrix.row_major has 8 values, a rotation matrix has 9");

  pose.Clear();
  PoseToProto(Eigen::Isometry3d::Identity(), &pose);
  pose.mutable_matrix()->set_row_major(4, kInf);
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "pose")), "pose.matrix.row_major[4] is infinite");

  pose.mutable_matrix()->set_row_major(4, 2.0);  // a scaling, not a rotation
  EXPECT_THAT(InvalidMessage(PoseFromProto(pose, "pose")),
              HasSubstr("pose.matrix is not a rotation (|R R^T - I| = 3"));
  pose.mutable_matrix()->set_row_major(4, -1.0);  // orthonormal but a reflection
  EXPECT_THAT(InvalidMessage(PoseFromProto(pose, "pose")),
              HasSubstr("pose.matrix is not a rotation (|R R^T - I| = 0, det = -1)"));

  pose.Clear();
  pose.mutable_rpy_rad()->set_pitch(kNaN);
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "pose")), "pose.rpy_rad.pitch is NaN");

  pose.Clear();
  pose.mutable_quaternion();
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "pose")), "pose.quaternion is zero");
  pose.mutable_quaternion()->set_w(1);
  pose.mutable_quaternion()->set_y(kNaN);
  EXPECT_EQ(InvalidMessage(PoseFromProto(pose, "pose")), "pose.quaternion.y is NaN");
}

// --- scenes ---

scene::Scene EveryShapeScene() {
  Rng rng(4);
  scene::Scene s;
  s.objects.push_back({"table", geometry::Geometry{geometry::Box{Eigen::Vector3d(1.2, 0.8, 0.05)},
                                                   RandomPose(rng)}});
  s.objects.push_back({"ball", geometry::Geometry{geometry::Sphere{0.1}, RandomPose(rng)}});
  s.objects.push_back({"post", geometry::Geometry{geometry::Cylinder{0.05, 0.4}, RandomPose(rng)}});
  auto mesh = std::make_shared<geometry::TriangleMesh>();
  mesh->vertices = {{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0, 0, 0.1 + 1e-17}};
  mesh->triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  s.objects.push_back(
      {"part", geometry::Geometry{geometry::Mesh{"part.stl", mesh}, RandomPose(rng)}});
  s.attached.push_back(
      {"carried",
       "tool",
       geometry::Geometry{geometry::Box{Eigen::Vector3d(0.08, 0.08, 0.08)}, RandomPose(rng)},
       {"tool", "link_6"}});
  return s;
}

TEST(ConvertTest, ScenesRoundTripWithTheSameContentHash) {
  const scene::Scene s = EveryShapeScene();
  v1::Scene proto;
  SceneToProto(s, &proto);
  ASSERT_EQ(proto.objects_size(), 4);
  ASSERT_EQ(proto.attached_size(), 1);
  absl::StatusOr<scene::Scene> back = SceneFromProto(proto);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(scene::SceneHash(*back), scene::SceneHash(s));

  ASSERT_EQ(back->objects.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(back->objects[i].name, s.objects[i].name);
    EXPECT_EQ(back->objects[i].geometry.X_FG.matrix(), s.objects[i].geometry.X_FG.matrix());
    EXPECT_EQ(back->objects[i].geometry.shape.index(), s.objects[i].geometry.shape.index());
  }
  EXPECT_EQ(std::get<geometry::Box>(back->objects[0].geometry.shape).size,
            Eigen::Vector3d(1.2, 0.8, 0.05));
  EXPECT_EQ(std::get<geometry::Sphere>(back->objects[1].geometry.shape).radius, 0.1);
  EXPECT_EQ(std::get<geometry::Cylinder>(back->objects[2].geometry.shape).length, 0.4);
  const auto& mesh = *std::get<geometry::Mesh>(back->objects[3].geometry.shape).mesh;
  const auto& original = *std::get<geometry::Mesh>(s.objects[3].geometry.shape).mesh;
  EXPECT_EQ(mesh.vertices, original.vertices);
  EXPECT_EQ(mesh.triangles, original.triangles);
  const scene::AttachedObject& a = back->attached[0];
  EXPECT_EQ(a.name, "carried");
  EXPECT_EQ(a.link, "tool");
  EXPECT_EQ(a.touch_links, (std::vector<std::string>{"tool", "link_6"}));
  EXPECT_EQ(a.geometry.X_FG.matrix(), s.attached[0].geometry.X_FG.matrix());

  // The bundled workspace too.
  absl::StatusOr<scene::Scene> bundled =
      scene::LoadSceneFile(std::string(VRC_BINARY_DIR) + "/share/vrc/scenes/pick-place.yaml");
  ASSERT_TRUE(bundled.ok()) << bundled.status();
  SceneToProto(*bundled, &proto);
  back = SceneFromProto(proto);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(scene::SceneHash(*back), scene::SceneHash(*bundled));
  EXPECT_GT(back->objects.size(), 5u);

  // SceneToProto replaces what was there.
  SceneToProto(scene::Scene{}, &proto);
  EXPECT_EQ(proto.objects_size(), 0);
  EXPECT_EQ(proto.attached_size(), 0);
}

TEST(ConvertTest, SceneErrorsNameTheObjectAndField) {
  const scene::Scene good = EveryShapeScene();
  v1::Scene proto;
  auto edited = [&](auto edit) {
    SceneToProto(good, &proto);
    edit(proto);
    return InvalidMessage(SceneFromProto(proto));
  };
  EXPECT_EQ(edited([](v1::Scene& p) { p.mutable_objects(0)->clear_name(); }),
            "scene.objects[0].name is empty");
  EXPECT_EQ(edited([](v1::Scene& p) { p.mutable_attached(0)->set_name("ball"); }),
            "scene.attached[0].name 'ball' is used twice");
  EXPECT_EQ(edited([](v1::Scene& p) { p.mutable_objects(2)->clear_shape(); }),
            "scene.objects[2] ('post') has no shape (set box, sphere, cylinder or mesh)");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(0)->mutable_shape()->mutable_box()->mutable_size_m()->set_y(-1);
            }),
            "scene.objects[0] ('table').box.size_m.y must be > 0, got -1");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(1)->mutable_shape()->mutable_sphere()->set_radius_m(kNaN);
            }),
            "scene.objects[1] ('ball').sphere.radius_m is NaN");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(2)->mutable_shape()->mutable_cylinder()->set_length_m(0);
            }),
            "scene.objects[2] ('post').cylinder.length_m must be > 0, got 0");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(3)->mutable_shape()->mutable_mesh()->add_vertices_m(1);
            }),
            "scene.objects[3] ('part').mesh needs 3 values per vertex and 3 indices per "
            "triangle (at least one), got 13 values and 12 indices");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(3)->mutable_shape()->mutable_mesh()->set_triangles(5, 4);
            }),
            "scene.objects[3] ('part').mesh.triangles[5] = 4 outside [0, 4)");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(3)->mutable_shape()->mutable_mesh()->set_vertices_m(7, kInf);
            }),
            "scene.objects[3] ('part').mesh.vertices_m[7] is infinite");
  EXPECT_EQ(edited([](v1::Scene& p) {
              p.mutable_objects(1)->mutable_pose()->mutable_position_m()->set_x(kNaN);
            }),
            "scene.objects[1] ('ball').pose.position_m.x is NaN");
  EXPECT_EQ(edited([](v1::Scene& p) { p.mutable_attached(0)->clear_link(); }),
            "scene.attached[0] ('carried').link is empty");
  EXPECT_EQ(
      edited([](v1::Scene& p) { p.mutable_attached(0)->mutable_pose()->mutable_quaternion(); }),
      "scene.attached[0] ('carried').pose.quaternion is zero");
}

// --- limits and trajectories ---

TEST(ConvertTest, JointLimitsFollowTheRobotsJointOrder) {
  absl::StatusOr<model::RobotModel> robot =
      model::RobotModel::LoadUrdfString(testing::PlanarArmUrdf(3), "/");
  ASSERT_TRUE(robot.ok()) << robot.status();
  google::protobuf::RepeatedPtrField<v1::JointLimits> limits;
  limits.Add()->set_name("stale");  // replaced
  JointLimitsToProto(*robot, &limits);
  ASSERT_EQ(limits.size(), 3);
  for (int j = 0; j < 3; ++j) {
    EXPECT_EQ(limits[j].name(), robot->joint_names()[j]);
    EXPECT_EQ(limits[j].lower(), -3);
    EXPECT_EQ(limits[j].upper(), 3);
    EXPECT_EQ(limits[j].max_velocity(), robot->limits()[j].max_velocity);
    EXPECT_EQ(limits[j].max_acceleration(), robot->limits()[j].max_acceleration);
  }
}

interpolation::Trajectory TwoJointTrajectory() {
  Rng rng(5);
  interpolation::Trajectory t;
  t.joint_names = {"j1", "j2"};
  for (int k = 0; k < 5; ++k) {
    interpolation::TrajectoryPoint p;
    p.time_from_start_s = 0.025 * k + (k == 4 ? -0.01 : 0.0);
    p.positions = Eigen::Vector2d(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    p.velocities = Eigen::Vector2d(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    p.accelerations = Eigen::Vector2d(rng.Uniform(-1, 1), rng.Uniform(-1, 1));
    t.points.push_back(p);
  }
  return t;
}

TEST(ConvertTest, TrajectoriesRoundTripExactly) {
  const interpolation::Trajectory t = TwoJointTrajectory();
  v1::Trajectory proto;
  TrajectoryToProto(t, 0.025, &proto);
  EXPECT_EQ(proto.cycle_s(), 0.025);
  absl::StatusOr<interpolation::Trajectory> back = TrajectoryFromProto(proto);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->joint_names, t.joint_names);
  ASSERT_EQ(back->points.size(), t.points.size());
  for (size_t k = 0; k < t.points.size(); ++k) {
    EXPECT_EQ(back->points[k].time_from_start_s, t.points[k].time_from_start_s);
    EXPECT_EQ(back->points[k].positions, t.points[k].positions);
    EXPECT_EQ(back->points[k].velocities, t.points[k].velocities);
    EXPECT_EQ(back->points[k].accelerations, t.points[k].accelerations);
  }
  // A position-only trajectory reads with zero velocities and accelerations.
  for (auto& p : *proto.mutable_points()) {
    p.clear_velocities();
    p.clear_accelerations();
  }
  back = TrajectoryFromProto(proto);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->points[2].velocities, Eigen::Vector2d::Zero());
  EXPECT_EQ(back->points[2].accelerations, Eigen::Vector2d::Zero());
}

TEST(ConvertTest, TrajectoryErrorsNameThePointAndField) {
  const interpolation::Trajectory t = TwoJointTrajectory();
  v1::Trajectory proto;
  auto edited = [&](auto edit) {
    TrajectoryToProto(t, 0.025, &proto);
    edit(proto);
    return InvalidMessage(TrajectoryFromProto(proto));
  };
  EXPECT_EQ(edited([](v1::Trajectory& p) { p.clear_joint_names(); }),
            "trajectory.joint_names is empty");
  EXPECT_EQ(edited([](v1::Trajectory& p) { p.mutable_points(2)->set_time_from_start_s(0.025); }),
            "trajectory.points[2].time_from_start_s = 0.025 does not increase (previous 0.025)");
  EXPECT_EQ(edited([](v1::Trajectory& p) { p.mutable_points(1)->set_time_from_start_s(kNaN); }),
            "trajectory.points[1].time_from_start_s is NaN");
  EXPECT_EQ(edited([](v1::Trajectory& p) { p.mutable_points(3)->mutable_positions()->Add(0); }),
            "trajectory.points[3].positions has 3 joint values, the robot has 2");
  EXPECT_EQ(edited([](v1::Trajectory& p) { p.mutable_points(0)->set_velocities(1, kInf); }),
            "trajectory.points[0].velocities[1] is infinite");
  EXPECT_EQ(
      edited([](v1::Trajectory& p) { p.mutable_points(4)->mutable_accelerations()->RemoveLast(); }),
      "trajectory.points[4].accelerations has 1 joint values, the robot has 2");
}

}  // namespace
}  // namespace vrc::rpc
