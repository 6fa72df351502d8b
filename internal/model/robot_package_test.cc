#include "internal/model/robot_package.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <variant>
#include <vector>

#include "internal/common/rng.h"
#include "internal/testing/test_robots.h"

namespace vrc::model {
namespace {

using ::testing::HasSubstr;

// Every field of the two models that a load sets, bit for bit, and their poses at random joints.
void ExpectSameModel(const RobotModel& a, const RobotModel& b) {
  EXPECT_EQ(a.name(), b.name());
  EXPECT_EQ(a.content_hash(), b.content_hash());
  EXPECT_EQ(a.collision_hash(), b.collision_hash());
  EXPECT_EQ(a.joint_names(), b.joint_names());
  ASSERT_EQ(a.num_links(), b.num_links());
  EXPECT_EQ(a.srdf_disabled_collisions().size(), b.srdf_disabled_collisions().size());
  EXPECT_EQ(a.NamedConfigurationNames(), b.NamedConfigurationNames());
  for (int i = 0; i < a.num_links(); ++i) {
    const Link& la = a.link(i);
    const Link& lb = b.link(i);
    EXPECT_EQ(la.name, lb.name);
    EXPECT_EQ(la.frozen_position, lb.frozen_position) << la.name;
    ASSERT_EQ(la.collision.size(), lb.collision.size()) << la.name;
    for (size_t g = 0; g < la.collision.size(); ++g) {
      const auto* ma = std::get_if<geometry::Mesh>(&la.collision[g].shape);
      const auto* mb = std::get_if<geometry::Mesh>(&lb.collision[g].shape);
      ASSERT_EQ(ma == nullptr, mb == nullptr) << la.name;
      if (ma == nullptr) continue;
      EXPECT_EQ(ma->source, mb->source);
      EXPECT_EQ(ma->mesh->vertices, mb->mesh->vertices) << la.name;
      EXPECT_EQ(ma->mesh->triangles, mb->mesh->triangles) << la.name;
    }
  }
  for (size_t k = 0; k < a.limits().size(); ++k) {
    EXPECT_EQ(a.limits()[k].max_velocity, b.limits()[k].max_velocity);
    EXPECT_EQ(a.limits()[k].max_acceleration, b.limits()[k].max_acceleration);
  }
  Rng rng(7);
  std::vector<Eigen::Isometry3d> X_a, X_b;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd q(a.num_positions());
    for (int k = 0; k < q.size(); ++k) q[k] = rng.Uniform(a.limits()[k].lower, a.limits()[k].upper);
    a.CalcLinkPoses(q, &X_a);
    b.CalcLinkPoses(q, &X_b);
    for (int i = 0; i < a.num_links(); ++i) {
      EXPECT_EQ(X_a[i].matrix(), X_b[i].matrix()) << a.link(i).name;
    }
    EXPECT_EQ(a.CalcEndEffectorPose(q).matrix(), b.CalcEndEffectorPose(q).matrix());
  }
}

TEST(RobotPackageTest, BundledArmLoadsFromBytesAsFromFiles) {
  const scene::Scenario scenario = testing::PickPlaceScenario();
  LoadOptions options;
  options.tip_link = scenario.tip_link;
  absl::StatusOr<RobotModel> from_files = RobotModel::LoadUrdfFile(scenario.robot_urdf, options);
  ASSERT_TRUE(from_files.ok()) << from_files.status();
  absl::StatusOr<RobotPackage> package = ReadRobotPackage(scenario.robot_urdf, options);
  ASSERT_TRUE(package.ok()) << package.status();
  EXPECT_EQ(package->urdf_name, "powercube6.urdf");
  EXPECT_FALSE(package->joint_limits_yaml.empty());  // found beside the URDF, as LoadUrdfFile does
  EXPECT_TRUE(package->srdf_xml.empty());
  EXPECT_EQ(package->meshes.count("package://powercube6/meshes/base_link.stl"), 1u);
  EXPECT_GT(package->ByteSize(), package->urdf_xml.size());
  absl::StatusOr<RobotModel> from_bytes = RobotModel::LoadPackage(*package);
  ASSERT_TRUE(from_bytes.ok()) << from_bytes.status();
  ExpectSameModel(*from_files, *from_bytes);
}

TEST(RobotPackageTest, PandaWithSrdfLoadsFromBytesAsFromFiles) {
  if (!testing::HavePanda()) GTEST_SKIP() << "no Panda at " << testing::PandaUrdfPath();
  LoadOptions options;
  options.package_paths = {testing::PandaRobotsDir()};
  options.srdf_path = testing::PandaSrdfPath();
  options.group = "panda_arm";
  options.held_positions = {{"panda_finger_joint1", 0.035}};
  absl::StatusOr<RobotModel> from_files =
      RobotModel::LoadUrdfFile(testing::PandaUrdfPath(), options);
  ASSERT_TRUE(from_files.ok()) << from_files.status();
  absl::StatusOr<RobotPackage> package = ReadRobotPackage(testing::PandaUrdfPath(), options);
  ASSERT_TRUE(package.ok()) << package.status();
  EXPECT_EQ(package->srdf_name, "panda.srdf");
  EXPECT_EQ(package->group, "panda_arm");
  EXPECT_EQ(package->meshes.size(), 10u);  // the collision STLs only, no visual DAE
  for (const auto& [uri, bytes] : package->meshes) EXPECT_THAT(uri, HasSubstr("collision/"));
  absl::StatusOr<RobotModel> from_bytes = RobotModel::LoadPackage(*package);
  ASSERT_TRUE(from_bytes.ok()) << from_bytes.status();
  EXPECT_TRUE(from_bytes->has_srdf());
  ExpectSameModel(*from_files, *from_bytes);
}

TEST(RobotPackageTest, MissingMeshIsNotFoundNamingTheUri) {
  const scene::Scenario scenario = testing::PickPlaceScenario();
  absl::StatusOr<RobotPackage> package = ReadRobotPackage(scenario.robot_urdf);
  ASSERT_TRUE(package.ok()) << package.status();
  package->meshes.erase("package://powercube6/meshes/link_1.stl");
  absl::StatusOr<RobotModel> model = RobotModel::LoadPackage(*package);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(model.status().message(),
              HasSubstr("mesh 'package://powercube6/meshes/link_1.stl' is not in the package"));
  EXPECT_THAT(model.status().message(), HasSubstr("powercube6.urdf: link 'link_1' collision"));
}

TEST(RobotPackageTest, BadBytesAreInvalidArgumentNamingTheFile) {
  const scene::Scenario scenario = testing::PickPlaceScenario();
  absl::StatusOr<RobotPackage> package = ReadRobotPackage(scenario.robot_urdf);
  ASSERT_TRUE(package.ok()) << package.status();

  RobotPackage bad_mesh = *package;
  bad_mesh.meshes["package://powercube6/meshes/link_1.stl"] = "solid nonsense\nthis is no stl";
  absl::StatusOr<RobotModel> model = RobotModel::LoadPackage(bad_mesh);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument) << model.status();
  EXPECT_THAT(model.status().message(), HasSubstr("package://powercube6/meshes/link_1.stl"));

  RobotPackage bad_urdf = *package;
  bad_urdf.urdf_xml = "<robot name='x'><link name='a'></robot>";
  model = RobotModel::LoadPackage(bad_urdf);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr("powercube6.urdf: malformed URDF"));

  RobotPackage bad_yaml = *package;
  bad_yaml.joint_limits_yaml = "joint_limits: [";
  model = RobotModel::LoadPackage(bad_yaml);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr("joint_limits.yaml: bad joint limits YAML"));

  RobotPackage bad_srdf = *package;
  bad_srdf.srdf_xml = "<robot><group name='g'><chain base_link='nowhere' tip_link='x'/></group>";
  bad_srdf.srdf_name = "arm.srdf";
  model = RobotModel::LoadPackage(bad_srdf);
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(model.status().message(), HasSubstr("arm.srdf"));
}

TEST(RobotPackageTest, ReadingAMissingMeshIsNotFoundListingThePathsTried) {
  const std::string dir = ::testing::TempDir() + "/robot_package_test";
  std::filesystem::create_directories(dir);
  const std::string urdf = dir + "/one.urdf";
  {
    std::ofstream out(urdf);
    out << "<robot name='one'><link name='base'/><link name='a'><collision><geometry>"
           "<mesh filename='meshes/gone.stl'/></geometry></collision></link>"
           "<joint name='j' type='revolute'><parent link='base'/><child link='a'/>"
           "<limit lower='-1' upper='1' velocity='1' effort='1'/></joint></robot>";
  }
  absl::StatusOr<RobotPackage> package = ReadRobotPackage(urdf);
  EXPECT_EQ(package.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(package.status().message(), HasSubstr("mesh 'meshes/gone.stl' not found (tried "));
  EXPECT_EQ(ReadRobotPackage(dir + "/none.urdf").status().code(), absl::StatusCode::kNotFound);
}

}  // namespace
}  // namespace vrc::model
