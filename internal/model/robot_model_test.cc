#include "internal/model/robot_model.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <new>
#include <numbers>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_replace.h"
#include "internal/common/check.h"

// Counts heap allocations while `g_count_allocations` is set, to prove the planners' hot path
// (CalcLinkPoses into a sized vector) does not allocate.
namespace {
std::atomic<bool> g_count_allocations{false};
std::atomic<int> g_allocations{0};
}  // namespace

void* operator new(std::size_t size) {
  if (g_count_allocations.load(std::memory_order_relaxed)) g_allocations.fetch_add(1);
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}
// Out of line, or GCC sees free() paired with operator new at inlined call sites and warns.
[[gnu::noinline]] void operator delete(void* p) noexcept { std::free(p); }
[[gnu::noinline]] void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace vrc::model {
namespace {

using ::testing::HasSubstr;
constexpr double kPi = std::numbers::pi;

// ---------------------------------------------------------------------------------------------
// Helpers

std::filesystem::path TempDir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) /
                                    absl::StrCat("vrc_model_test_", ::getpid()) / name;
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

void WriteFile(const std::filesystem::path& path, const std::string& content) {
  std::filesystem::create_directories(path.parent_path());
  std::ofstream out(path, std::ios::binary);
  out << content;
  ASSERT_TRUE(out.good()) << path;
}

// A box mesh [0,sx]x[0,sy]x[0,sz] written as binary STL.
void WriteBoxStl(const std::filesystem::path& path, const Eigen::Vector3d& size) {
  geometry::TriangleMesh m;
  for (int i = 0; i < 8; ++i) {
    m.vertices.emplace_back((i & 1) * size.x(), ((i >> 1) & 1) * size.y(),
                            ((i >> 2) & 1) * size.z());
  }
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  std::filesystem::create_directories(path.parent_path());
  ASSERT_TRUE(geometry::WriteBinaryStl(path.string(), m).ok());
}

struct JointSpec {
  std::string xyz;
  std::string rpy;
  std::string axis;
  double lower;
  double upper;
};

// A serial arm: base_link -> joint1 -> link1 -> ... -> linkN -> (fixed) -> tool0.
std::string SerialArmUrdf(const std::vector<JointSpec>& joints, const std::string& tool_xyz,
                          const std::string& tool_rpy) {
  std::string xml = "<robot name=\"arm\">\n  <link name=\"base_link\"/>\n";
  for (size_t i = 0; i < joints.size(); ++i) {
    const JointSpec& j = joints[i];
    const std::string parent = i == 0 ? "base_link" : absl::StrCat("link", i);
    absl::StrAppend(&xml, "  <link name=\"link", i + 1, "\"/>\n", "  <joint name=\"joint", i + 1,
                    "\" type=\"revolute\"><parent link=\"", parent, "\"/><child link=\"link", i + 1,
                    "\"/><origin xyz=\"", j.xyz, "\" rpy=\"", j.rpy, "\"/><axis xyz=\"", j.axis,
                    "\"/><limit lower=\"", j.lower, "\" upper=\"", j.upper,
                    "\" effort=\"10\" velocity=\"2\"/></joint>\n");
  }
  absl::StrAppend(&xml, "  <link name=\"tool0\"/>\n",
                  "  <joint name=\"tool_joint\" type=\"fixed\"><parent link=\"link", joints.size(),
                  "\"/><child link=\"tool0\"/><origin xyz=\"", tool_xyz, "\" rpy=\"", tool_rpy,
                  "\"/></joint>\n</robot>\n");
  return xml;
}

// A UR5-like 6-dof arm.
std::string SixDofUrdf() {
  return SerialArmUrdf({{"0 0 0.089", "0 0 0", "0 0 1", -kPi, kPi},
                        {"0 0.136 0", "0 1.5707963267948966 0", "0 1 0", -kPi, kPi},
                        {"0 -0.12 0.425", "0 0 0", "0 1 0", -kPi, kPi},
                        {"0 0 0.392", "0 1.5707963267948966 0", "0 1 0", -kPi, kPi},
                        {"0 0.093 0", "0 0 0", "0 0 1", -kPi, kPi},
                        {"0 0 0.095", "0 0 0", "0 1 0", -kPi, kPi}},
                       "0 0.082 0", "-1.5707963267948966 0 0");
}

// A Panda-like 7-dof arm with its real joint ranges.
std::string SevenDofUrdf() {
  const std::string h = "1.5707963267948966";
  return SerialArmUrdf({{"0 0 0.333", "0 0 0", "0 0 1", -2.8973, 2.8973},
                        {"0 0 0", "-" + h + " 0 0", "0 0 1", -1.7628, 1.7628},
                        {"0 -0.316 0", h + " 0 0", "0 0 1", -2.8973, 2.8973},
                        {"0.0825 0 0", h + " 0 0", "0 0 1", -3.0718, -0.0698},
                        {"-0.0825 0.384 0", "-" + h + " 0 0", "0 0 1", -2.8973, 2.8973},
                        {"0 0 0", h + " 0 0", "0 0 1", -0.0175, 3.7525},
                        {"0.088 0 0", h + " 0 0", "0 0 1", -2.8973, 2.8973}},
                       "0 0 0.107", "0 0 0");
}

RobotModel LoadOrDie(const std::string& xml, const LoadOptions& options = {}) {
  absl::StatusOr<RobotModel> model = RobotModel::LoadUrdfString(xml, "/nonexistent", options);
  VRC_CHECK(model.ok()) << model.status();
  return *std::move(model);
}

Eigen::VectorXd RandomConfiguration(const RobotModel& robot, Rng* rng) {
  Eigen::VectorXd q(robot.num_positions());
  for (int k = 0; k < q.size(); ++k) {
    q[k] = rng->Uniform(robot.limits()[k].lower, robot.limits()[k].upper);
  }
  return q;
}

double RotationDistance(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return Eigen::AngleAxisd(a * b.transpose()).angle();
}

// The 2-link planar arm of the hand-computed tests:
//   base_link -(fixed, z=0.1)- mount -(shoulder: z, at origin)- upper -(elbow: z, x=1)- fore
//   -(fixed, x=0.5)- hand; camera hangs off `upper` by a fixed joint; a prismatic finger off
//   `fore` is movable but off the chain when tip=hand.
constexpr char kTwoLinkUrdf[] = R"(
<robot name="planar">
  <link name="base_link"/>
  <link name="mount"/>
  <link name="upper">
    <collision><origin xyz="0.5 0 0"/><geometry><box size="1 0.1 0.1"/></geometry></collision>
  </link>
  <link name="fore">
    <collision><origin xyz="0.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.5"/></geometry></collision>
  </link>
  <link name="hand"><collision><geometry><sphere radius="0.07"/></geometry></collision></link>
  <link name="camera"/>
  <link name="finger"/>
  <joint name="mount_joint" type="fixed">
    <parent link="base_link"/><child link="mount"/><origin xyz="0 0 0.1"/>
  </joint>
  <joint name="shoulder" type="revolute">
    <parent link="mount"/><child link="upper"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1.5"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper"/><child link="fore"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="1" velocity="2"/>
  </joint>
  <joint name="hand_joint" type="fixed">
    <parent link="fore"/><child link="hand"/><origin xyz="0.5 0 0"/>
  </joint>
  <joint name="camera_joint" type="fixed">
    <parent link="upper"/><child link="camera"/><origin xyz="0.5 0 0.2"/>
  </joint>
  <joint name="finger_joint" type="prismatic">
    <parent link="fore"/><child link="finger"/><origin xyz="0.4 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.01" upper="0.04" effort="1" velocity="0.1"/>
  </joint>
</robot>
)";

LoadOptions TipHand() {
  LoadOptions options;
  options.tip_link = "hand";
  return options;
}

// ---------------------------------------------------------------------------------------------
// Structure and forward kinematics

TEST(RobotModelTest, TwoLinkStructure) {
  const RobotModel robot = LoadOrDie(kTwoLinkUrdf, TipHand());
  EXPECT_EQ(robot.name(), "planar");
  EXPECT_EQ(robot.num_positions(), 2);
  EXPECT_EQ(robot.num_links(), 7);
  EXPECT_THAT(robot.joint_names(), ::testing::ElementsAre("shoulder", "elbow"));
  EXPECT_EQ(robot.link(0).name, "base_link");
  for (int i = 1; i < robot.num_links(); ++i) EXPECT_LT(robot.link(i).parent, i);
  EXPECT_EQ(robot.tip_link(), robot.FindLink("hand"));
  EXPECT_EQ(robot.FindLink("nope"), -1);
  const Link& finger = robot.link(robot.FindLink("finger"));
  EXPECT_EQ(finger.joint_type, JointType::kPrismatic);
  EXPECT_EQ(finger.q_index, -1);
  EXPECT_DOUBLE_EQ(finger.frozen_position, 0.01);  // 0 clamped into [0.01, 0.04]
  EXPECT_EQ(robot.link(robot.FindLink("fore")).q_index, 1);
  EXPECT_DOUBLE_EQ(robot.limits()[0].lower, -3);
  EXPECT_DOUBLE_EQ(robot.limits()[1].upper, 2.5);
  EXPECT_DOUBLE_EQ(robot.limits()[0].max_velocity, 1.5);
  EXPECT_DOUBLE_EQ(robot.limits()[0].max_acceleration, 3.0);  // default: 2 x velocity
}

TEST(RobotModelTest, TwoLinkForwardKinematicsMatchesHandComputation) {
  const RobotModel robot = LoadOrDie(kTwoLinkUrdf, TipHand());
  const double a = 0.3, b = -0.8;
  std::vector<Eigen::Isometry3d> X_WL;
  robot.CalcLinkPoses(Eigen::Vector2d(a, b), &X_WL);
  ASSERT_EQ(X_WL.size(), 7u);
  const auto at = [&](const char* name) { return X_WL[robot.FindLink(name)]; };

  const Eigen::Vector3d p_upper(0, 0, 0.1);
  const Eigen::Vector3d p_fore(std::cos(a), std::sin(a), 0.1);
  const Eigen::Vector3d p_hand =
      p_fore + 0.5 * Eigen::Vector3d(std::cos(a + b), std::sin(a + b), 0);
  const Eigen::Vector3d p_camera =
      p_upper + Eigen::Vector3d(0.5 * std::cos(a), 0.5 * std::sin(a), 0.2);
  const Eigen::Vector3d p_finger = p_fore +
                                   0.4 * Eigen::Vector3d(std::cos(a + b), std::sin(a + b), 0) +
                                   0.01 * Eigen::Vector3d(-std::sin(a + b), std::cos(a + b), 0);
  EXPECT_TRUE(at("base_link").isApprox(Eigen::Isometry3d::Identity()));
  EXPECT_TRUE(at("upper").translation().isApprox(p_upper, 1e-12));
  EXPECT_TRUE(at("fore").translation().isApprox(p_fore, 1e-12));
  EXPECT_TRUE(at("hand").translation().isApprox(p_hand, 1e-12));
  EXPECT_TRUE(at("camera").translation().isApprox(p_camera, 1e-12));
  EXPECT_TRUE(at("finger").translation().isApprox(p_finger, 1e-12));
  const Eigen::Matrix3d R_hand =
      Eigen::AngleAxisd(a + b, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_TRUE(at("hand").linear().isApprox(R_hand, 1e-12));
  EXPECT_TRUE(at("camera").linear().isApprox(
      Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ()).toRotationMatrix(), 1e-12));

  const Eigen::Isometry3d X_WE = robot.CalcEndEffectorPose(Eigen::Vector2d(a, b));
  EXPECT_TRUE(X_WE.translation().isApprox(p_hand, 1e-12));
  EXPECT_TRUE(X_WE.linear().isApprox(R_hand, 1e-12));
}

TEST(RobotModelTest, CollisionGeometryIsConverted) {
  const RobotModel robot = LoadOrDie(kTwoLinkUrdf, TipHand());
  const Link& upper = robot.link(robot.FindLink("upper"));
  ASSERT_EQ(upper.collision.size(), 1u);
  ASSERT_TRUE(std::holds_alternative<geometry::Box>(upper.collision[0].shape));
  EXPECT_TRUE(std::get<geometry::Box>(upper.collision[0].shape)
                  .size.isApprox(Eigen::Vector3d(1, 0.1, 0.1)));
  EXPECT_TRUE(upper.collision[0].X_FG.translation().isApprox(Eigen::Vector3d(0.5, 0, 0)));
  const Link& fore = robot.link(robot.FindLink("fore"));
  ASSERT_EQ(fore.collision.size(), 1u);
  ASSERT_TRUE(std::holds_alternative<geometry::Cylinder>(fore.collision[0].shape));
  EXPECT_DOUBLE_EQ(std::get<geometry::Cylinder>(fore.collision[0].shape).length, 0.5);
  // rpy pitch of pi/2 turns the cylinder's z onto the link's x.
  EXPECT_TRUE((fore.collision[0].X_FG.linear() * Eigen::Vector3d::UnitZ())
                  .isApprox(-Eigen::Vector3d::UnitX(), 1e-12) ||
              (fore.collision[0].X_FG.linear() * Eigen::Vector3d::UnitZ())
                  .isApprox(Eigen::Vector3d::UnitX(), 1e-12));
  const Link& hand = robot.link(robot.FindLink("hand"));
  ASSERT_EQ(hand.collision.size(), 1u);
  EXPECT_DOUBLE_EQ(std::get<geometry::Sphere>(hand.collision[0].shape).radius, 0.07);
}

// EE pose = world * prod_j(X_prev_J * Joint_j(q_j)) * X_LastE, and the link poses agree.
void ExpectChainProductMatches(const RobotModel& robot, Rng* rng) {
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::VectorXd q = RandomConfiguration(robot, rng);
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (int k = 0; k < robot.num_positions(); ++k) {
      const ChainJoint& joint = robot.chain()[k];
      X = X * joint.X_prev_J;
      Eigen::Isometry3d motion = Eigen::Isometry3d::Identity();
      if (joint.type == JointType::kPrismatic) {
        motion.translation() = q[k] * joint.axis_J;
      } else {
        motion.linear() = Eigen::AngleAxisd(q[k], joint.axis_J).toRotationMatrix();
      }
      X = X * motion;
      std::vector<Eigen::Isometry3d> X_WL;
      robot.CalcLinkPoses(q, &X_WL);
      EXPECT_TRUE(X.isApprox(X_WL[joint.link], 1e-12)) << "joint " << k;
    }
    X = X * robot.X_LastE();
    const Eigen::Isometry3d X_WE = robot.CalcEndEffectorPose(q);
    EXPECT_TRUE(X.isApprox(X_WE, 1e-12));
    std::vector<Eigen::Isometry3d> X_WL;
    robot.CalcLinkPoses(q, &X_WL);
    EXPECT_TRUE((X_WL[robot.tip_link()] * robot.X_TipE()).isApprox(X_WE, 1e-12));
  }
}

TEST(RobotModelTest, ChainProductEqualsEndEffectorPose) {
  LoadOptions options;
  options.X_TipE =
      geometry::PoseFromXyzRpy(Eigen::Vector3d(0.01, 0.02, 0.15), Eigen::Vector3d(0.1, -0.2, 0.3));
  Rng rng(7);
  ExpectChainProductMatches(LoadOrDie(SixDofUrdf(), options), &rng);
  ExpectChainProductMatches(LoadOrDie(SevenDofUrdf(), options), &rng);
  LoadOptions hand = TipHand();
  hand.X_TipE = options.X_TipE;
  ExpectChainProductMatches(LoadOrDie(kTwoLinkUrdf, hand), &rng);
}

TEST(RobotModelTest, RelativePoseDependsOnlyOnThePathBetweenTheLinks) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Rng rng(3);
  std::vector<Eigen::Isometry3d> X_WL;
  for (int trial = 0; trial < 20; ++trial) {
    Eigen::VectorXd q(robot.num_positions());
    for (int j = 0; j < q.size(); ++j) q[j] = rng.Uniform(-1.5, 1.5);
    robot.CalcLinkPoses(q, &X_WL);
    for (int a = 0; a < robot.num_links(); ++a) {
      for (int b = 0; b < robot.num_links(); ++b) {
        const Eigen::Isometry3d X_AB = robot.CalcRelativePose(a, b, q);
        EXPECT_TRUE(X_AB.isApprox(X_WL[a].inverse() * X_WL[b], 1e-12)) << a << " " << b;
        // Every joint off the path moved: the same pose, bit for bit.
        const std::vector<int> path = robot.PathPositions(a, b);
        Eigen::VectorXd q_other = q;
        for (int j = 0; j < q.size(); ++j) {
          if (std::find(path.begin(), path.end(), j) == path.end()) q_other[j] += 0.3;
        }
        EXPECT_EQ(robot.CalcRelativePose(a, b, q_other).matrix(), X_AB.matrix()) << a << " " << b;
      }
    }
  }
  // In a serial chain the path between two links holds the joints that move the lower one.
  const int l1 = robot.chain()[1].link;
  const int l4 = robot.chain()[4].link;
  EXPECT_EQ(robot.PathPositions(l1, l4), (std::vector<int>{2, 3, 4}));
  EXPECT_EQ(robot.PathPositions(l4, l1), (std::vector<int>{2, 3, 4}));
  EXPECT_TRUE(robot.PathPositions(l4, l4).empty());
}

TEST(RobotModelTest, RelativePoseAcrossABranch) {
  // Two fingers on one palm: the path between them goes up to the palm and down again.
  const std::string xml = R"(
<robot name="hand">
  <link name="base"/><link name="palm"/><link name="finger_a"/><link name="finger_b"/>
  <joint name="wrist" type="revolute"><parent link="base"/><child link="palm"/>
    <origin xyz="0 0 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="a" type="revolute"><parent link="palm"/><child link="finger_a"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="b" type="revolute"><parent link="palm"/><child link="finger_b"/>
    <origin xyz="-0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.5" upper="2" effort="1" velocity="1"/></joint>
</robot>)";
  LoadOptions options;
  options.tip_link = "finger_a";
  const RobotModel robot = LoadOrDie(xml, options);
  ASSERT_EQ(robot.num_positions(), 2);  // wrist, a; b is off the chain, frozen at 0.5
  const int a = robot.FindLink("finger_a"), b = robot.FindLink("finger_b");
  const Eigen::VectorXd q = Eigen::Vector2d(0.7, -0.4);
  std::vector<Eigen::Isometry3d> X_WL;
  robot.CalcLinkPoses(q, &X_WL);
  EXPECT_TRUE(robot.CalcRelativePose(a, b, q).isApprox(X_WL[a].inverse() * X_WL[b], 1e-12));
  EXPECT_EQ(robot.PathPositions(a, b), (std::vector<int>{1}));
}

TEST(RobotModelTest, PrismaticChainJoint) {
  const std::string xml = R"(
<robot name="gantry">
  <link name="world"/><link name="carriage"/><link name="head"/>
  <joint name="rail" type="prismatic">
    <parent link="world"/><child link="carriage"/><origin xyz="0 0 1"/><axis xyz="2 0 0"/>
    <limit lower="-1" upper="1" effort="1" velocity="0.3"/>
  </joint>
  <joint name="spin" type="continuous">
    <parent link="carriage"/><child link="head"/><origin xyz="0 0.5 0"/><axis xyz="0 0 1"/>
  </joint>
</robot>)";
  const RobotModel robot = LoadOrDie(xml);
  ASSERT_EQ(robot.num_positions(), 2);
  EXPECT_EQ(robot.chain()[0].type, JointType::kPrismatic);
  EXPECT_EQ(robot.chain()[1].type, JointType::kContinuous);
  EXPECT_DOUBLE_EQ(robot.limits()[1].lower, -kPi);
  EXPECT_DOUBLE_EQ(robot.limits()[1].upper, kPi);
  EXPECT_DOUBLE_EQ(robot.limits()[1].max_velocity, 1.0);  // default without <limit>
  EXPECT_DOUBLE_EQ(robot.limits()[1].max_acceleration, 2.0);
  const Eigen::Isometry3d X_WE = robot.CalcEndEffectorPose(Eigen::Vector2d(0.25, kPi / 2));
  EXPECT_TRUE(
      X_WE.translation().isApprox(Eigen::Vector3d(0.25, 0.5, 1), 1e-12));  // axis normalised
  EXPECT_TRUE((X_WE.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-12));
  const auto J = robot.CalcEndEffectorJacobian(Eigen::Vector2d(0.25, kPi / 2));
  EXPECT_TRUE(J.col(0).isApprox((Eigen::Matrix<double, 6, 1>() << 0, 0, 0, 1, 0, 0).finished()));
}

TEST(RobotModelTest, CalcLinkPosesDoesNotAllocateWhenSized) {
  const RobotModel robot = LoadOrDie(SevenDofUrdf());
  Rng rng(1);
  const Eigen::VectorXd q = RandomConfiguration(robot, &rng);
  std::vector<Eigen::Isometry3d> X_WL;
  robot.CalcLinkPoses(q, &X_WL);  // sizes the vector
  const Eigen::Isometry3d* data = X_WL.data();
  g_allocations = 0;
  g_count_allocations = true;
  for (int i = 0; i < 100; ++i) robot.CalcLinkPoses(q, &X_WL);
  const int allocations = g_allocations.load();
  // The counter itself works: a wrongly sized output must be resized, which allocates.
  std::vector<Eigen::Isometry3d> empty;
  robot.CalcLinkPoses(q, &empty);
  g_count_allocations = false;
  EXPECT_EQ(allocations, 0);
  EXPECT_GT(g_allocations.load(), 0);
  EXPECT_EQ(X_WL.data(), data);
}

TEST(RobotModelTest, TipIsAutoDetectedThroughFixedChildren) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  EXPECT_EQ(robot.num_positions(), 6);
  EXPECT_EQ(robot.link(robot.tip_link()).name, "tool0");
}

TEST(RobotModelTest, TipStopsWhereFixedChildrenBranch) {
  // link2 carries two fixed children: the tip is link2 itself.
  const std::string xml = R"(
<robot name="r">
  <link name="a"/><link name="b"/><link name="c1"/><link name="c2"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="f1" type="fixed"><parent link="b"/><child link="c1"/></joint>
  <joint name="f2" type="fixed"><parent link="b"/><child link="c2"/></joint>
</robot>)";
  EXPECT_EQ(LoadOrDie(xml).link(LoadOrDie(xml).tip_link()).name, "b");
}

TEST(RobotModelTest, BaseBelowRootFreezesJointsAbove) {
  // A movable joint above the chosen base stays frozen and still places the chain in the world.
  const std::string xml = R"(
<robot name="r">
  <link name="world"/><link name="rail"/><link name="base"/><link name="arm"/>
  <joint name="slide" type="prismatic"><parent link="world"/><child link="rail"/>
    <axis xyz="1 0 0"/><limit lower="0.5" upper="2" effort="1" velocity="1"/></joint>
  <joint name="mount" type="fixed"><parent link="rail"/><child link="base"/>
    <origin xyz="0 0 1"/></joint>
  <joint name="swing" type="revolute"><parent link="base"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>)";
  LoadOptions options;
  options.base_link = "base";
  const RobotModel robot = LoadOrDie(xml, options);
  ASSERT_EQ(robot.num_positions(), 1);
  EXPECT_EQ(robot.joint_names()[0], "swing");
  EXPECT_TRUE(robot.CalcEndEffectorPose(Eigen::VectorXd::Zero(1))
                  .translation()
                  .isApprox(Eigen::Vector3d(0.5, 0, 1), 1e-12));
}

// ---------------------------------------------------------------------------------------------
// Jacobian

TEST(RobotModelTest, JacobianMatchesFiniteDifferences) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Rng rng(3);
  const double h = 1e-6;
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::VectorXd q = RandomConfiguration(robot, &rng);
    const Eigen::Matrix<double, 6, Eigen::Dynamic> J = robot.CalcEndEffectorJacobian(q);
    ASSERT_EQ(J.cols(), 6);
    for (int k = 0; k < 6; ++k) {
      Eigen::VectorXd q_plus = q, q_minus = q;
      q_plus[k] += h;
      q_minus[k] -= h;
      const Eigen::Isometry3d X_plus = robot.CalcEndEffectorPose(q_plus);
      const Eigen::Isometry3d X_minus = robot.CalcEndEffectorPose(q_minus);
      const Eigen::AngleAxisd dR(X_plus.linear() * X_minus.linear().transpose());
      const Eigen::Vector3d w = dR.angle() * dR.axis() / (2 * h);
      const Eigen::Vector3d v = (X_plus.translation() - X_minus.translation()) / (2 * h);
      EXPECT_LT((J.col(k).head<3>() - w).norm(), 1e-6) << "trial " << trial << " joint " << k;
      EXPECT_LT((J.col(k).tail<3>() - v).norm(), 1e-6) << "trial " << trial << " joint " << k;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Inverse kinematics

void ExpectIkRoundTrips(const RobotModel& robot, uint64_t seed) {
  Rng rng(seed);
  IkOptions options;
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::VectorXd q_true = RandomConfiguration(robot, &rng);
    const Eigen::Isometry3d X_target = robot.CalcEndEffectorPose(q_true);
    const Eigen::VectorXd q_seed = RandomConfiguration(robot, &rng);
    absl::StatusOr<Eigen::VectorXd> q = robot.SolveIk(X_target, q_seed, options, &rng);
    ASSERT_TRUE(q.ok()) << "trial " << trial << ": " << q.status();
    EXPECT_TRUE(robot.CheckConfiguration(*q).ok()) << robot.CheckConfiguration(*q);
    const Eigen::Isometry3d X = robot.CalcEndEffectorPose(*q);
    EXPECT_LT((X.translation() - X_target.translation()).norm(), 1e-5) << "trial " << trial;
    EXPECT_LT(RotationDistance(X.linear(), X_target.linear()), 1e-4) << "trial " << trial;
  }
}

TEST(RobotModelTest, IkRoundTripSixDof) { ExpectIkRoundTrips(LoadOrDie(SixDofUrdf()), 11); }
TEST(RobotModelTest, IkRoundTripSevenDof) { ExpectIkRoundTrips(LoadOrDie(SevenDofUrdf()), 12); }

TEST(RobotModelTest, IkFromNearbySeedNeedsNoRestart) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Rng rng(5);
  const Eigen::VectorXd q_true = RandomConfiguration(robot, &rng);
  IkOptions options;
  options.num_random_restarts = 0;
  Eigen::VectorXd seed = q_true;
  seed.array() += 0.05;
  auto q = robot.SolveIk(robot.CalcEndEffectorPose(q_true), seed, options, nullptr);
  ASSERT_TRUE(q.ok()) << q.status();
  EXPECT_LT((*q - q_true).norm(), 1e-4);  // the nearby solution, not another branch
}

TEST(RobotModelTest, IkIsDeterministicGivenTheRng) {
  const RobotModel robot = LoadOrDie(SevenDofUrdf());
  Rng target_rng(9);
  const Eigen::Isometry3d X_target =
      robot.CalcEndEffectorPose(RandomConfiguration(robot, &target_rng));
  const Eigen::VectorXd seed = RandomConfiguration(robot, &target_rng);
  Rng rng_a(42), rng_b(42);
  auto a = robot.SolveIk(X_target, seed, IkOptions{}, &rng_a);
  auto b = robot.SolveIk(X_target, seed, IkOptions{}, &rng_b);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(RobotModelTest, IkPositionOnly) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Eigen::Isometry3d X_target = Eigen::Isometry3d::Identity();
  X_target.translation() = Eigen::Vector3d(0.3, 0.2, 0.4);
  IkOptions options;
  options.position_only = true;
  Rng rng(2);
  auto q = robot.SolveIk(X_target, Eigen::VectorXd::Zero(6), options, &rng);
  ASSERT_TRUE(q.ok()) << q.status();
  EXPECT_LT((robot.CalcEndEffectorPose(*q).translation() - X_target.translation()).norm(), 1e-5);
}

TEST(RobotModelTest, IkUnreachablePoseIsNotFound) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Eigen::Isometry3d X_target = Eigen::Isometry3d::Identity();
  X_target.translation() = Eigen::Vector3d(5, 0, 0);
  IkOptions options;
  options.num_random_restarts = 3;
  Rng rng(4);
  auto q = robot.SolveIk(X_target, Eigen::VectorXd::Zero(6), options, &rng);
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(q.status().message(), HasSubstr("pose unreachable"));
  EXPECT_THAT(q.status().message(), HasSubstr("best residual"));
}

TEST(RobotModelTest, IkRejectsBadSeedAndTarget) {
  const RobotModel robot = LoadOrDie(SixDofUrdf());
  Rng rng(4);
  auto q = robot.SolveIk(Eigen::Isometry3d::Identity(), Eigen::VectorXd::Zero(5), {}, &rng);
  EXPECT_EQ(q.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(q.status().message(), HasSubstr("seed"));
  Eigen::Isometry3d bad = Eigen::Isometry3d::Identity();
  bad.translation().x() = std::nan("");
  q = robot.SolveIk(bad, Eigen::VectorXd::Zero(6), {}, &rng);
  EXPECT_EQ(q.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(q.status().message(), HasSubstr("not finite"));
}

// ---------------------------------------------------------------------------------------------
// CheckConfiguration

TEST(RobotModelTest, CheckConfiguration) {
  const RobotModel robot = LoadOrDie(kTwoLinkUrdf, TipHand());
  EXPECT_TRUE(robot.CheckConfiguration(Eigen::Vector2d(0.1, -2.5)).ok());

  absl::Status s = robot.CheckConfiguration(Eigen::Vector3d(0, 0, 0), "goal");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("goal has 3 entries"));
  EXPECT_THAT(s.message(), HasSubstr("2 joints"));

  s = robot.CheckConfiguration(Eigen::Vector2d(0, std::nan("")), "start");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("start: joint 'elbow' = nan is not finite"));

  s = robot.CheckConfiguration(Eigen::Vector2d(0, 2.75), "goal");
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(s.message(), HasSubstr("goal: joint 'elbow' = 2.75 outside [-2.5, 2.5]"));
}

// ---------------------------------------------------------------------------------------------
// Files: meshes, package://, joint_limits.yaml

// A one-joint robot whose link carries a mesh at `mesh_uri`, scaled by `scale`.
std::string MeshRobotUrdf(const std::string& mesh_uri, const std::string& scale = "1 1 1",
                          double upper = 1.0) {
  return absl::StrCat(R"(<robot name="meshy">
  <link name="base_link"/>
  <link name="arm"><collision><origin xyz="0 0 0.1"/><geometry><mesh filename=")",
                      mesh_uri, R"(" scale=")", scale, R"("/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="arm"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper=")",
                      upper, R"(" effort="1" velocity="0.7"/></joint>
</robot>)");
}

const geometry::TriangleMesh& ArmMesh(const RobotModel& robot) {
  const Link& arm = robot.link(robot.FindLink("arm"));
  VRC_CHECK(arm.collision.size() == 1);
  return *std::get<geometry::Mesh>(arm.collision[0].shape).mesh;
}

Eigen::Vector3d MaxCorner(const geometry::TriangleMesh& mesh) {
  Eigen::Vector3d m = Eigen::Vector3d::Constant(-1e9);
  for (const Eigen::Vector3d& v : mesh.vertices) m = m.cwiseMax(v);
  return m;
}

TEST(RobotModelTest, RelativeMeshResolvesAgainstUrdfDirAndIsScaled) {
  const std::filesystem::path dir = TempDir("relative");
  WriteBoxStl(dir / "meshes" / "arm.stl", Eigen::Vector3d(1, 2, 3));
  WriteFile(dir / "urdf" / "robot.urdf", MeshRobotUrdf("../meshes/arm.stl", "0.5 0.5 2"));
  auto robot = RobotModel::LoadUrdfFile((dir / "urdf" / "robot.urdf").string());
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_TRUE(MaxCorner(ArmMesh(*robot)).isApprox(Eigen::Vector3d(0.5, 1, 6), 1e-6));
  EXPECT_EQ(geometry::TriangleCount(robot->link(robot->FindLink("arm")).collision[0].shape), 12);
  EXPECT_TRUE(robot->link(robot->FindLink("arm"))
                  .collision[0]
                  .X_FG.translation()
                  .isApprox(Eigen::Vector3d(0, 0, 0.1)));
}

TEST(RobotModelTest, PackageUriViaPackagePaths) {
  const std::filesystem::path ws = TempDir("ws_paths");
  WriteBoxStl(ws / "src" / "arm_description" / "meshes" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(ws / "elsewhere" / "robot.urdf",
            MeshRobotUrdf("package://arm_description/meshes/arm.stl"));
  LoadOptions options;
  options.package_paths = {(ws / "nothing_here").string(), (ws / "src").string()};
  auto robot = RobotModel::LoadUrdfFile((ws / "elsewhere" / "robot.urdf").string(), options);
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_EQ(ArmMesh(*robot).triangles.size(), 12u);

  // Without the search path the package is not found, and the error says which mesh and link.
  auto missing = RobotModel::LoadUrdfFile((ws / "elsewhere" / "robot.urdf").string());
  ASSERT_FALSE(missing.ok());
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(missing.status().message(), HasSubstr("package://arm_description/meshes/arm.stl"));
  EXPECT_THAT(missing.status().message(), HasSubstr("link 'arm'"));
}

TEST(RobotModelTest, PackageUriViaPackageXmlName) {
  // The directory is named differently from the package; package.xml tells.
  const std::filesystem::path ws = TempDir("ws_xml");
  const std::filesystem::path pkg = ws / "checkout-1234";
  WriteBoxStl(pkg / "meshes" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(pkg / "package.xml",
            "<?xml version=\"1.0\"?>\n<package format=\"3\">\n  <name> arm_description </name>\n"
            "  <version>1.0.0</version>\n</package>\n");
  LoadOptions options;
  options.package_paths = {pkg.string()};
  auto robot = RobotModel::LoadUrdfString(MeshRobotUrdf("package://arm_description/meshes/arm.stl"),
                                          "/nonexistent", options);
  ASSERT_TRUE(robot.ok()) << robot.status();
}

TEST(RobotModelTest, PackageUriViaRosPackagePath) {
  const std::filesystem::path ws = TempDir("ws_env");
  WriteBoxStl(ws / "share" / "arm_description" / "meshes" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  const char* old = std::getenv("ROS_PACKAGE_PATH");
  const std::string saved = old != nullptr ? old : "";
  ::setenv("ROS_PACKAGE_PATH", absl::StrCat("/nonexistent:", (ws / "share").string()).c_str(), 1);
  auto robot = RobotModel::LoadUrdfString(MeshRobotUrdf("package://arm_description/meshes/arm.stl"),
                                          "/nonexistent");
  if (old != nullptr) {
    ::setenv("ROS_PACKAGE_PATH", saved.c_str(), 1);
  } else {
    ::unsetenv("ROS_PACKAGE_PATH");
  }
  ASSERT_TRUE(robot.ok()) << robot.status();
}

TEST(RobotModelTest, PackageUriViaAncestorDirectory) {
  const std::filesystem::path ws = TempDir("ws_ancestor");
  const std::filesystem::path pkg = ws / "arm_description";
  WriteBoxStl(pkg / "meshes" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(pkg / "urdf" / "robot.urdf", MeshRobotUrdf("package://arm_description/meshes/arm.stl"));
  auto robot = RobotModel::LoadUrdfFile((pkg / "urdf" / "robot.urdf").string());
  ASSERT_TRUE(robot.ok()) << robot.status();
}

TEST(RobotModelTest, MissingMeshIsNotFoundNamingMeshAndLink) {
  const std::filesystem::path dir = TempDir("missing_mesh");
  WriteFile(dir / "robot.urdf", MeshRobotUrdf("meshes/gone.stl"));
  auto robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string());
  ASSERT_FALSE(robot.ok());
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(robot.status().message(), HasSubstr("meshes/gone.stl"));
  EXPECT_THAT(robot.status().message(), HasSubstr("link 'arm'"));
  EXPECT_THAT(robot.status().message(), HasSubstr("robot.urdf"));
}

TEST(RobotModelTest, GarbageMeshIsInvalidArgumentNamingLink) {
  const std::filesystem::path dir = TempDir("garbage_mesh");
  WriteFile(dir / "meshes" / "bad.stl", "not a mesh");
  WriteFile(dir / "robot.urdf", MeshRobotUrdf("meshes/bad.stl"));
  auto robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string());
  ASSERT_FALSE(robot.ok());
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(robot.status().message(), HasSubstr("link 'arm'"));
  EXPECT_THAT(robot.status().message(), HasSubstr("bad.stl"));
}

constexpr char kJointLimitsYaml[] = R"(
# MoveIt joint limits
default_velocity_scaling_factor: 0.1
joint_limits:
  j1:
    has_velocity_limits: true
    max_velocity: 0.25
    has_acceleration_limits: true
    max_acceleration: 0.75
  some_other_joint:
    has_velocity_limits: true
    max_velocity: 9
)";

TEST(RobotModelTest, JointLimitsYamlBesideUrdf) {
  const std::filesystem::path dir = TempDir("yaml_beside");
  WriteBoxStl(dir / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(dir / "robot.urdf", MeshRobotUrdf("arm.stl"));
  WriteFile(dir / "joint_limits.yaml", kJointLimitsYaml);
  auto robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string());
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_velocity, 0.25);
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_acceleration, 0.75);
}

TEST(RobotModelTest, JointLimitsYamlInConfigDirAndVelocityOnly) {
  const std::filesystem::path dir = TempDir("yaml_config");
  WriteBoxStl(dir / "urdf" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(dir / "urdf" / "robot.urdf", MeshRobotUrdf("arm.stl"));
  WriteFile(dir / "config" / "joint_limits.yaml",
            "joint_limits:\n  j1:\n    has_velocity_limits: true\n    max_velocity: 0.4\n"
            "    has_acceleration_limits: false\n    max_acceleration: 0\n");
  auto robot = RobotModel::LoadUrdfFile((dir / "urdf" / "robot.urdf").string());
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_velocity, 0.4);
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_acceleration, 0.8);  // 2 x velocity
}

TEST(RobotModelTest, JointLimitsDefaultWithoutYaml) {
  const std::filesystem::path dir = TempDir("yaml_absent");
  WriteBoxStl(dir / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(dir / "robot.urdf", MeshRobotUrdf("arm.stl"));
  auto robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string());
  ASSERT_TRUE(robot.ok()) << robot.status();
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_velocity, 0.7);  // URDF <limit velocity>
  EXPECT_DOUBLE_EQ(robot->limits()[0].max_acceleration, 1.4);
  EXPECT_DOUBLE_EQ(robot->limits()[0].lower, -1);
  EXPECT_DOUBLE_EQ(robot->limits()[0].upper, 1);
}

TEST(RobotModelTest, JointLimitsYamlErrors) {
  const std::filesystem::path dir = TempDir("yaml_errors");
  WriteBoxStl(dir / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(dir / "robot.urdf", MeshRobotUrdf("arm.stl"));
  LoadOptions options;
  options.joint_limits_yaml = (dir / "nope.yaml").string();
  auto robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string(), options);
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(robot.status().message(), HasSubstr("nope.yaml"));

  WriteFile(dir / "bad.yaml", "joint_limits: [unclosed\n");
  options.joint_limits_yaml = (dir / "bad.yaml").string();
  robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string(), options);
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(robot.status().message(), HasSubstr("bad.yaml"));

  WriteFile(dir / "negative.yaml",
            "joint_limits:\n  j1:\n    has_velocity_limits: true\n    max_velocity: -1\n");
  options.joint_limits_yaml = (dir / "negative.yaml").string();
  robot = RobotModel::LoadUrdfFile((dir / "robot.urdf").string(), options);
  EXPECT_EQ(robot.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(robot.status().message(), HasSubstr("joint 'j1' max_velocity = -1"));
}

// ---------------------------------------------------------------------------------------------
// Content hash

TEST(RobotModelTest, ContentHash) {
  const std::filesystem::path a = TempDir("hash_a");
  const std::filesystem::path b = TempDir("hash_b");
  WriteBoxStl(a / "m" / "arm.stl", Eigen::Vector3d(1, 1, 1));
  WriteBoxStl(b / "other_name.stl", Eigen::Vector3d(1, 1, 1));
  WriteFile(a / "robot.urdf", MeshRobotUrdf("m/arm.stl"));
  WriteFile(b / "copy.urdf", MeshRobotUrdf("other_name.stl"));
  auto ra = RobotModel::LoadUrdfFile((a / "robot.urdf").string());
  auto rb = RobotModel::LoadUrdfFile((b / "copy.urdf").string());
  ASSERT_TRUE(ra.ok() && rb.ok()) << ra.status() << rb.status();
  EXPECT_EQ(ra->content_hash().size(), 64u);
  EXPECT_EQ(ra->content_hash(), rb->content_hash());

  // Changed mesh geometry.
  WriteBoxStl(b / "other_name.stl", Eigen::Vector3d(1, 1, 1.001));
  auto changed_mesh = RobotModel::LoadUrdfFile((b / "copy.urdf").string());
  ASSERT_TRUE(changed_mesh.ok());
  EXPECT_NE(changed_mesh->content_hash(), ra->content_hash());

  // Changed position limit.
  WriteFile(a / "limit.urdf", MeshRobotUrdf("m/arm.stl", "1 1 1", 1.1));
  auto changed_limit = RobotModel::LoadUrdfFile((a / "limit.urdf").string());
  ASSERT_TRUE(changed_limit.ok());
  EXPECT_NE(changed_limit->content_hash(), ra->content_hash());

  // Changed velocity limit through joint_limits.yaml.
  WriteFile(a / "joint_limits.yaml", kJointLimitsYaml);
  auto changed_yaml = RobotModel::LoadUrdfFile((a / "robot.urdf").string());
  ASSERT_TRUE(changed_yaml.ok());
  EXPECT_NE(changed_yaml->content_hash(), ra->content_hash());

  // Changed kinematics (a different tool offset).
  LoadOptions tcp;
  tcp.X_TipE.translation().z() = 0.1;
  auto changed_tcp = RobotModel::LoadUrdfFile((b / "copy.urdf").string(), tcp);
  ASSERT_TRUE(changed_tcp.ok());
  EXPECT_NE(changed_tcp->content_hash(), changed_mesh->content_hash());
  // The TCP moves no link: collision verdicts cannot differ, so neither does the collision hash.
  auto same_links = RobotModel::LoadUrdfFile((b / "copy.urdf").string());
  ASSERT_TRUE(same_links.ok());
  EXPECT_NE(changed_tcp->content_hash(), same_links->content_hash());
  EXPECT_EQ(changed_tcp->collision_hash(), same_links->collision_hash());
  EXPECT_NE(changed_mesh->collision_hash(), ra->collision_hash());
}

// ---------------------------------------------------------------------------------------------
// Bad input

absl::Status LoadStatus(const std::string& xml, const LoadOptions& options = {}) {
  return RobotModel::LoadUrdfString(xml, "/nonexistent", options).status();
}

#define ExpectError(status_expr, expected_code, substr)                        \
  do {                                                                         \
    const absl::Status status_ = (status_expr);                                \
    EXPECT_EQ(status_.code(), expected_code) << status_;                       \
    EXPECT_THAT(std::string(status_.message()), ::testing::HasSubstr(substr)); \
  } while (0)

TEST(RobotModelTest, MalformedXmlNamesTheFile) {
  const std::filesystem::path dir = TempDir("malformed");
  WriteFile(dir / "broken.urdf", "<robot name=\"r\"><link name=\"a\"></robot");
  ExpectError(RobotModel::LoadUrdfFile((dir / "broken.urdf").string()).status(),
              absl::StatusCode::kInvalidArgument, "broken.urdf: malformed URDF");
  ExpectError(LoadStatus("not xml at all"), absl::StatusCode::kInvalidArgument, "malformed URDF");
}

TEST(RobotModelTest, MissingUrdfFileIsNotFound) {
  ExpectError(RobotModel::LoadUrdfFile("/nonexistent/robot.urdf").status(),
              absl::StatusCode::kNotFound, "/nonexistent/robot.urdf");
}

TEST(RobotModelTest, UnknownBaseOrTip) {
  LoadOptions options;
  options.base_link = "nowhere";
  ExpectError(LoadStatus(kTwoLinkUrdf, options), absl::StatusCode::kInvalidArgument,
              "base link 'nowhere' is not in the URDF");
  options = {};
  options.tip_link = "nothing";
  ExpectError(LoadStatus(kTwoLinkUrdf, options), absl::StatusCode::kInvalidArgument,
              "tip link 'nothing' is not in the URDF");
}

TEST(RobotModelTest, TipNotBelowBase) {
  LoadOptions options;
  options.base_link = "fore";
  options.tip_link = "camera";
  ExpectError(LoadStatus(kTwoLinkUrdf, options), absl::StatusCode::kInvalidArgument,
              "no path from base 'fore' to tip 'camera'");
}

TEST(RobotModelTest, BranchingMovableJointsNeedATip) {
  const std::string xml = absl::StrReplaceAll(
      kTwoLinkUrdf, {{R"(<joint name="camera_joint" type="fixed">)",
                      R"(<joint name="camera_joint" type="revolute"><axis xyz="1 0 0"/>
                         <limit lower="-1" upper="1" effort="1" velocity="1"/>)"}});
  ExpectError(LoadStatus(xml), absl::StatusCode::kInvalidArgument, "give a tip link");
  ExpectError(LoadStatus(xml), absl::StatusCode::kInvalidArgument, "camera_joint");
  EXPECT_TRUE(LoadStatus(xml, TipHand()).ok());  // with a tip, camera_joint is frozen
}

TEST(RobotModelTest, ChainWithoutMovableJoint) {
  LoadOptions options;
  options.base_link = "fore";
  options.tip_link = "hand";
  ExpectError(LoadStatus(kTwoLinkUrdf, options), absl::StatusCode::kInvalidArgument,
              "has no movable joint");
  ExpectError(LoadStatus(R"(<robot name="r"><link name="a"/><link name="b"/>
      <joint name="f" type="fixed"><parent link="a"/><child link="b"/></joint></robot>)"),
              absl::StatusCode::kInvalidArgument, "no movable joint");
}

TEST(RobotModelTest, NanInOriginOrLimit) {
  const std::string nan_origin = absl::StrReplaceAll(
      kTwoLinkUrdf, {{R"(<origin xyz="1 0 0"/>)", R"(<origin xyz="1 nan 0"/>)"}});
  ExpectError(LoadStatus(nan_origin, TipHand()), absl::StatusCode::kInvalidArgument, "elbow");
  ExpectError(LoadStatus(nan_origin, TipHand()), absl::StatusCode::kInvalidArgument, "nan");
  const std::string nan_limit =
      absl::StrReplaceAll(kTwoLinkUrdf, {{R"(lower="-2.5")", R"(lower="nan")"}});
  ExpectError(LoadStatus(nan_limit, TipHand()), absl::StatusCode::kInvalidArgument, "elbow");
  const std::string nan_box = absl::StrReplaceAll(
      kTwoLinkUrdf, {{R"(<box size="1 0.1 0.1"/>)", R"(<box size="1 nan 0.1"/>)"}});
  ExpectError(LoadStatus(nan_box, TipHand()), absl::StatusCode::kInvalidArgument, "upper");
}

TEST(RobotModelTest, LowerAboveUpper) {
  const std::string xml = absl::StrReplaceAll(
      kTwoLinkUrdf, {{R"(lower="-2.5" upper="2.5")", R"(lower="2.5" upper="-2.5")"}});
  ExpectError(LoadStatus(xml, TipHand()), absl::StatusCode::kInvalidArgument,
              "joint 'elbow': <limit> lower 2.5 > upper -2.5");
}

TEST(RobotModelTest, NonPositiveVelocity) {
  const std::string xml =
      absl::StrReplaceAll(kTwoLinkUrdf, {{R"(velocity="2")", R"(velocity="0")"}});
  ExpectError(LoadStatus(xml, TipHand()), absl::StatusCode::kInvalidArgument,
              "joint 'elbow': <limit> velocity 0 must be > 0");
}

TEST(RobotModelTest, BadTcp) {
  LoadOptions options = TipHand();
  options.X_TipE.translation().x() = std::nan("");
  ExpectError(LoadStatus(kTwoLinkUrdf, options), absl::StatusCode::kInvalidArgument, "X_TipE");
}

// Joints that form a loop are refused before urdfdom builds the loop (which it never freed:
// tests/fuzz/corpus/urdf/leak-joint-*.urdf); a link with two parents is urdfdom's to refuse.
TEST(RobotModelTest, JointLoopsAreRefused) {
  const std::string limit = R"(<limit lower="-1" upper="1" velocity="1" effort="1"/>)";
  const auto joint = [&](const char* name, const char* parent, const char* child) {
    return absl::StrCat("<joint name=\"", name, "\" type=\"revolute\"><parent link=\"", parent,
                        "\"/><child link=\"", child, "\"/>", limit, "</joint>");
  };
  const std::string links = R"(<link name="a"/><link name="b"/><link name="c"/>)";
  ExpectError(
      LoadStatus(absl::StrCat("<robot name=\"r\">", links, joint("j", "a", "a"), "</robot>")),
      absl::StatusCode::kInvalidArgument, "its joints form a loop (link 'a' is on it or below it)");
  ExpectError(LoadStatus(absl::StrCat("<robot name=\"r\">", links, joint("j", "b", "c"),
                                      joint("k", "c", "b"), "</robot>")),
              absl::StatusCode::kInvalidArgument, "its joints form a loop (link 'b'");
  ExpectError(LoadStatus(absl::StrCat("<robot name=\"r\">", links, joint("j", "a", "c"),
                                      joint("k", "b", "c"), "</robot>")),
              absl::StatusCode::kInvalidArgument, "malformed URDF");
}

// As SrdfTest.AUtf8LeadByteAtTheEndReadsNothingPastTheText, for urdfdom's TinyXML: the bytes
// after the NUL are not read (they would complete the robot). The declaration makes TinyXML read
// UTF-8 (without one it reads bytes, one at a time).
TEST(RobotModelTest, AUtf8LeadByteAtTheEndReadsNothingPastTheText) {
  const std::string xml =
      absl::StrCat("<?xml version=\"1.0\"?><robot name=\"a\xcc", std::string(1, '\0'),
                   "\"><link name=\"base\"/><link name=\"l\"/><joint name=\"j\" type=\"revolute\">"
                   "<parent link=\"base\"/><child link=\"l\"/>"
                   "<limit lower=\"-1\" upper=\"1\" velocity=\"1\" effort=\"1\"/></joint></robot>");
  ExpectError(LoadStatus(xml), absl::StatusCode::kInvalidArgument, "malformed URDF");
}

}  // namespace
}  // namespace vrc::model
