// Tests of the bundled robot (the design and the files the build generates from it) and of the
// Pick & Place scenario: meshes closed and outward, triangle counts, no contact between
// non-adjacent links at the zero configuration, A and B within limits, level and clear of the
// workspace, and the straight joint-space line A -> B blocked by the wall.
//
// Clearances here are measured by the design's own signed distances against sampled surface
// points (every mesh vertex and triangle centroid), an approximation good to millimetres on
// these finely tessellated meshes; the collision library checks the same scenario with FCL.
#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <variant>

#include "internal/geometry/geometry.h"
#include "internal/scene/scenario.h"
#include "tools/robotgen/powercube_design.h"

namespace vrc::robotgen {
namespace {

const std::filesystem::path kShare = std::filesystem::path(VRC_BINARY_DIR) / "share" / "vrc";
const std::filesystem::path kRobotDir = kShare / "robots" / "powercube6";
const std::filesystem::path kScenario = kShare / "scenarios" / "pick-place.yaml";

constexpr double kClearance = 0.01;  // m, required between bodies that must not touch

std::string ReadAll(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

// Surface samples of a mesh: its vertices and its triangles' centroids.
std::vector<Eigen::Vector3d> Samples(const geometry::TriangleMesh& mesh) {
  std::vector<Eigen::Vector3d> out = mesh.vertices;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    out.push_back((mesh.vertices[t[0]] + mesh.vertices[t[1]] + mesh.vertices[t[2]]) / 3);
  }
  return out;
}

// A sharp box as a design primitive (rounding 0), so that SignedDistance applies to it.
Primitive BoxPrimitive(const Eigen::Vector3d& size, const Eigen::Isometry3d& X) {
  Primitive p;
  p.kind = Primitive::Kind::kRoundedBox;
  p.size = size;
  p.rounding = 0;
  p.X_LP = X;
  return p;
}

// Points on a box's surface every ~1 cm (edges and faces), in the box's parent frame.
std::vector<Eigen::Vector3d> BoxSamples(const Primitive& box) {
  std::vector<Eigen::Vector3d> out;
  const Eigen::Vector3d h = box.size / 2;
  Eigen::Vector3i n;
  for (int a = 0; a < 3; ++a) n[a] = std::max(1, static_cast<int>(std::ceil(box.size[a] / 0.01)));
  for (int a = 0; a < 3; ++a) {
    const int b = (a + 1) % 3, c = (a + 2) % 3;
    for (int sign : {-1, 1}) {
      for (int i = 0; i <= n[b]; ++i) {
        for (int j = 0; j <= n[c]; ++j) {
          Eigen::Vector3d p;
          p[a] = sign * h[a];
          p[b] = -h[b] + box.size[b] * i / n[b];
          p[c] = -h[c] + box.size[c] * j / n[c];
          out.push_back(box.X_LP * p);
        }
      }
    }
  }
  return out;
}

class PickPlaceTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    design_ = new RobotDesign(PowerCube6());
    samples_ = new std::vector<std::vector<Eigen::Vector3d>>();
    for (const LinkDesign& link : design_->links) samples_->push_back(Samples(MeshLink(link)));
  }
  static void TearDownTestSuite() {
    delete design_;
    delete samples_;
  }

  int LinkIndex(const std::string& name) const {
    for (size_t i = 0; i < design_->links.size(); ++i) {
      if (design_->links[i].name == name) return static_cast<int>(i);
    }
    ADD_FAILURE() << "no link " << name;
    return 0;
  }

  // Smallest signed distance between links i and j (both ways) at the given poses.
  double LinkLinkClearance(int i, int j, const std::vector<Eigen::Isometry3d>& X_WL) const {
    double d = std::numeric_limits<double>::infinity();
    for (auto [a, b] : {std::pair{i, j}, std::pair{j, i}}) {
      const Eigen::Isometry3d X_BA = X_WL[b].inverse() * X_WL[a];
      for (const Eigen::Vector3d& p : (*samples_)[a]) {
        d = std::min(d, SignedDistance(design_->links[b], X_BA * p));
      }
    }
    return d;
  }

  // Smallest signed distance between link i and a box given in the world.
  double LinkBoxClearance(int i, const Primitive& box_W,
                          const std::vector<Eigen::Isometry3d>& X_WL) const {
    double d = std::numeric_limits<double>::infinity();
    for (const Eigen::Vector3d& p : (*samples_)[i]) {
      d = std::min(d, SignedDistance(box_W, X_WL[i] * p));
    }
    const Eigen::Isometry3d X_LW = X_WL[i].inverse();
    for (const Eigen::Vector3d& p : BoxSamples(box_W)) {
      d = std::min(d, SignedDistance(design_->links[i], X_LW * p));
    }
    return d;
  }

  static RobotDesign* design_;
  static std::vector<std::vector<Eigen::Vector3d>>* samples_;
};

RobotDesign* PickPlaceTest::design_ = nullptr;
std::vector<std::vector<Eigen::Vector3d>>* PickPlaceTest::samples_ = nullptr;

// The inner box grown by a sphere of the rounding radius (Steiner's formula).
double RoundedBoxVolume(const Eigen::Vector3d& size, double r) {
  const Eigen::Vector3d c = size - Eigen::Vector3d::Constant(2 * r);
  return c.prod() + 2 * r * (c.x() * c.y() + c.y() * c.z() + c.z() * c.x()) +
         M_PI * r * r * c.sum() + 4.0 / 3.0 * M_PI * r * r * r;
}

bool Adjacent(const RobotDesign& design, int i, int j) {
  for (const JointDesign& joint : design.joints) {
    if ((joint.parent == design.links[i].name && joint.child == design.links[j].name) ||
        (joint.parent == design.links[j].name && joint.child == design.links[i].name)) {
      return true;
    }
  }
  return false;
}

TEST(DesignTest, EveryPrimitiveMeshIsClosedAndOutward) {
  for (const LinkDesign& link : PowerCube6().links) {
    for (const Primitive& primitive : link.primitives) {
      const geometry::TriangleMesh mesh = MeshPrimitive(primitive);
      // Closed and consistently wound: every directed edge appears once, its reverse once.
      std::map<std::pair<int, int>, int> edges;
      for (const Eigen::Vector3i& t : mesh.triangles) {
        for (int k = 0; k < 3; ++k) ++edges[{t[k], t[(k + 1) % 3]}];
      }
      int bad = 0;
      for (const auto& [edge, count] : edges) {
        if (count != 1 || !edges.contains({edge.second, edge.first})) ++bad;
      }
      EXPECT_EQ(bad, 0) << primitive.label;
      // Outward: the signed volume is positive and close to the solid's.
      double volume = 0;
      for (const Eigen::Vector3i& t : mesh.triangles) {
        volume += mesh.vertices[t[0]].dot(mesh.vertices[t[1]].cross(mesh.vertices[t[2]])) / 6;
      }
      const double expected = primitive.kind == Primitive::Kind::kCylinder
                                  ? M_PI * primitive.radius * primitive.radius * primitive.length
                                  : RoundedBoxVolume(primitive.size, primitive.rounding);
      EXPECT_NEAR(volume, expected, 0.002 * expected) << primitive.label;
      // Every vertex lies on the primitive's surface.
      for (const Eigen::Vector3d& v : mesh.vertices) {
        ASSERT_NEAR(SignedDistance(primitive, v), 0, 1e-9) << primitive.label;
      }
    }
  }
}

TEST(DesignTest, KinematicsIsZYYZYZAndReachesAboutOneMetre) {
  const RobotDesign design = PowerCube6();
  ASSERT_EQ(design.joints.size(), 7u);
  const char axes[] = "zyyzyz";
  for (int i = 0; i < 6; ++i) {
    const JointDesign& joint = design.joints[i];
    EXPECT_FALSE(joint.fixed);
    EXPECT_EQ(joint.axis, (axes[i] == 'z' ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY()))
        << joint.name;
    // +-170 degrees, but the shoulder leans back at most 45 (forward 125) and the elbow and the
    // wrist pitch bend one way (-10 degrees the other): one arm posture per TCP pose.
    const double lower_deg[] = {-170, -45, -10, -170, -10, -170};
    const double upper_deg[] = {170, 125, 170, 170, 170, 170};
    EXPECT_NEAR(joint.upper, upper_deg[i] * M_PI / 180, 1e-12) << joint.name;
    EXPECT_NEAR(joint.lower, lower_deg[i] * M_PI / 180, 1e-12) << joint.name;
    EXPECT_GE(joint.max_velocity, 1.0);
    EXPECT_LE(joint.max_velocity, 1.5);
    EXPECT_GE(joint.max_acceleration, 2.0);
    EXPECT_LE(joint.max_acceleration, 3.0);
  }
  EXPECT_TRUE(design.joints[6].fixed);
  EXPECT_EQ(design.joints[6].child, "tool");
  // Reach: shoulder axis to the tool plate, arm stretched.
  const std::vector<Eigen::Isometry3d> X_WL = LinkPoses(design, Eigen::VectorXd::Zero(6));
  const double reach = (X_WL.back().translation() - X_WL[2].translation()).norm();
  EXPECT_GT(reach, 0.85);
  EXPECT_LT(reach, 1.0);
}

TEST_F(PickPlaceTest, NonAdjacentLinksAreApartAtZero) {
  const std::vector<Eigen::Isometry3d> X_WL = LinkPoses(*design_, Eigen::VectorXd::Zero(6));
  for (int i = 0; i < static_cast<int>(design_->links.size()); ++i) {
    for (int j = i + 1; j < static_cast<int>(design_->links.size()); ++j) {
      if (Adjacent(*design_, i, j)) continue;
      EXPECT_GT(LinkLinkClearance(i, j, X_WL), kClearance)
          << design_->links[i].name << " - " << design_->links[j].name;
    }
  }
}

TEST_F(PickPlaceTest, ClearanceCheckDetectsContact) {
  // The check itself must be able to fail: adjacent links overlap at their joints.
  const std::vector<Eigen::Isometry3d> X_WL = LinkPoses(*design_, Eigen::VectorXd::Zero(6));
  EXPECT_LT(LinkLinkClearance(LinkIndex("link_1"), LinkIndex("link_2"), X_WL), 0);
  const Primitive through_base = BoxPrimitive(Eigen::Vector3d(0.5, 0.02, 0.02),
                                              Eigen::Isometry3d(Eigen::Translation3d(0, 0, 0.05)));
  EXPECT_LT(LinkBoxClearance(LinkIndex("base_link"), through_base, X_WL), 0);
}

TEST(GeneratedFilesTest, MeshesTotalAbout105kTriangles) {
  const RobotDesign design = PowerCube6();
  size_t total = 0;
  for (const LinkDesign& link : design.links) {
    const std::string path = (kRobotDir / "meshes" / (link.name + ".stl")).string();
    absl::StatusOr<std::shared_ptr<const geometry::TriangleMesh>> mesh = geometry::LoadMesh(path);
    ASSERT_TRUE(mesh.ok()) << mesh.status();
    const size_t n = (*mesh)->triangles.size();
    EXPECT_EQ(n, MeshLink(link).triangles.size()) << link.name;
    if (link.name != "link_6") {
      EXPECT_GT(n, 5000u) << link.name << " is too coarse";
    }
    total += n;
  }
  EXPECT_GE(total, 100000u);
  EXPECT_LE(total, 110000u);
}

TEST(GeneratedFilesTest, GeneratorIsDeterministic) {
  const std::filesystem::path dir =
      std::filesystem::temp_directory_path() / ("vrc_robotgen_test_" + std::to_string(::getpid()));
  ASSERT_TRUE(WriteRobot(PowerCube6(), dir.string()).ok());
  for (const char* file :
       {"powercube6.urdf", "joint_limits.yaml", "package.xml", "meshes/link_2.stl"}) {
    const std::string built = ReadAll(kRobotDir / file);
    EXPECT_FALSE(built.empty()) << file;
    EXPECT_EQ(ReadAll(dir / file), built) << file << " differs from a fresh run";
  }
  std::filesystem::remove_all(dir);
}

TEST(GeneratedFilesTest, JointLimitsYamlIsMoveItFormat) {
  const std::string yaml = ReadAll(kRobotDir / "joint_limits.yaml");
  EXPECT_THAT(yaml, ::testing::HasSubstr("joint_limits:\n  joint_1:\n"
                                         "    has_velocity_limits: true\n    max_velocity: 1\n"
                                         "    has_acceleration_limits: true\n"
                                         "    max_acceleration: 2\n"));
  EXPECT_THAT(yaml, ::testing::HasSubstr("  joint_6:\n"));
  EXPECT_THAT(yaml, ::testing::Not(::testing::HasSubstr("tool_joint")));
}

class ScenarioTest : public PickPlaceTest {
 protected:
  void SetUp() override {
    absl::StatusOr<scene::Scenario> loaded = scene::LoadScenarioFile(kScenario.string());
    ASSERT_TRUE(loaded.ok()) << loaded.status();
    scenario_ = *std::move(loaded);
  }

  Eigen::Isometry3d EndEffector(const Eigen::VectorXd& q) const {
    return LinkPoses(*design_, q).back() * scenario_.X_TipE;
  }

  // Smallest clearance of the robot and the carried box to the workspace, and of the carried box
  // and non-adjacent links to each other; `what` names the closest pair.
  // With `only_object`, just the clearance of the robot and the carried box to that object.
  double Clearance(const Eigen::VectorXd& q, std::string* what,
                   const std::string& only_object = "") const {
    const std::vector<Eigen::Isometry3d> X_WL = LinkPoses(*design_, q);
    double best = std::numeric_limits<double>::infinity();
    auto consider = [&](double d, const std::string& pair) {
      if (d < best) {
        best = d;
        *what = pair;
      }
    };
    const int n = static_cast<int>(design_->links.size());
    for (const scene::Object& object : scenario_.scene.objects) {
      if (!only_object.empty() && object.name != only_object) continue;
      const auto& box = std::get<geometry::Box>(object.geometry.shape);
      const Primitive box_W = BoxPrimitive(box.size, object.geometry.X_FG);
      for (int i = 0; i < n; ++i) {
        consider(LinkBoxClearance(i, box_W, X_WL), design_->links[i].name + " - " + object.name);
      }
      for (const scene::AttachedObject& carried : scenario_.scene.attached) {
        const auto& carried_box = std::get<geometry::Box>(carried.geometry.shape);
        const Eigen::Isometry3d X_WC = X_WL[LinkIndex(carried.link)] * carried.geometry.X_FG;
        // Box against box: sample each against the other's distance.
        const Primitive carried_W = BoxPrimitive(carried_box.size, X_WC);
        double d = std::numeric_limits<double>::infinity();
        for (const Eigen::Vector3d& p : BoxSamples(carried_W))
          d = std::min(d, SignedDistance(box_W, p));
        for (const Eigen::Vector3d& p : BoxSamples(box_W))
          d = std::min(d, SignedDistance(carried_W, p));
        consider(d, carried.name + " - " + object.name);
      }
    }
    if (!only_object.empty()) return best;
    for (const scene::AttachedObject& carried : scenario_.scene.attached) {
      const auto& carried_box = std::get<geometry::Box>(carried.geometry.shape);
      const Primitive carried_W =
          BoxPrimitive(carried_box.size, X_WL[LinkIndex(carried.link)] * carried.geometry.X_FG);
      for (int i = 0; i < n; ++i) {
        const std::string& link = design_->links[i].name;
        if (std::find(carried.touch_links.begin(), carried.touch_links.end(), link) !=
            carried.touch_links.end()) {
          continue;
        }
        consider(LinkBoxClearance(i, carried_W, X_WL), carried.name + " - " + link);
      }
    }
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        if (Adjacent(*design_, i, j)) continue;
        consider(LinkLinkClearance(i, j, X_WL),
                 design_->links[i].name + " - " + design_->links[j].name);
      }
    }
    return best;
  }

  scene::Scenario scenario_;
};

TEST_F(ScenarioTest, NamesTheBundledRobotAndWorkspace) {
  EXPECT_EQ(scenario_.name, "pick-place");
  EXPECT_EQ(std::filesystem::path(scenario_.robot_urdf),
            (kRobotDir / "powercube6.urdf").lexically_normal());
  EXPECT_TRUE(std::filesystem::exists(scenario_.robot_urdf));
  EXPECT_EQ(scenario_.tip_link, "tool");
  EXPECT_GE(scenario_.scene.objects.size(), 10u);
  EXPECT_LE(scenario_.scene.objects.size(), 14u);
  for (const scene::Object& object : scenario_.scene.objects) {
    EXPECT_TRUE(std::holds_alternative<geometry::Box>(object.geometry.shape)) << object.name;
  }
  ASSERT_EQ(scenario_.scene.attached.size(), 1u);
  EXPECT_EQ(scenario_.scene.attached[0].link, "tool");
  // The TCP is the carried box's centre.
  EXPECT_TRUE(scenario_.X_TipE.translation().isApprox(
      scenario_.scene.attached[0].geometry.X_FG.translation()));
  EXPECT_TRUE(scenario_.horizontal.enabled);
  EXPECT_NEAR(scenario_.horizontal.tolerance_rad, 10 * M_PI / 180, 1e-12);
}

TEST_F(ScenarioTest, StartAndGoalAreWithinLimitsAndLevel) {
  for (const auto& [label, q] : {std::pair{"A", scenario_.q_start}, {"B", scenario_.q_goal}}) {
    ASSERT_EQ(q.size(), 6) << label;
    for (int i = 0; i < 6; ++i) {
      EXPECT_GE(q[i], design_->joints[i].lower) << label << " joint " << i + 1;
      EXPECT_LE(q[i], design_->joints[i].upper) << label << " joint " << i + 1;
    }
    const Eigen::Isometry3d X_WE = EndEffector(q);
    EXPECT_LT(scene::HorizontalDeviation(scenario_.horizontal, X_WE.linear()), 1e-9) << label;
  }
  // A above the pick conveyor on +y, B above the place table on -y.
  const Eigen::Vector3d a = EndEffector(scenario_.q_start).translation();
  const Eigen::Vector3d b = EndEffector(scenario_.q_goal).translation();
  EXPECT_GT(a.y(), 0.4) << a.transpose();
  EXPECT_LT(b.y(), -0.4) << b.transpose();
}

TEST_F(ScenarioTest, StartAndGoalAreCollisionFree) {
  for (const auto& [label, q] : {std::pair{"A", scenario_.q_start}, {"B", scenario_.q_goal}}) {
    std::string closest;
    EXPECT_GT(Clearance(q, &closest), kClearance) << label << ": " << closest;
  }
}

TEST_F(ScenarioTest, StraightLineFromAToBHitsTheWall) {
  bool hit_wall = false;
  for (int k = 0; k <= 100 && !hit_wall; ++k) {
    const Eigen::VectorXd q =
        scenario_.q_start + (scenario_.q_goal - scenario_.q_start) * k / 100.0;
    std::string closest;
    if (Clearance(q, &closest, "wall") < 0) hit_wall = true;
  }
  EXPECT_TRUE(hit_wall);
}

TEST_F(ScenarioTest, StraightLineKeepsTheBoxLevel) {
  // q2 + q3 is the same at A and B, so the constraint alone does not forbid the line: the wall
  // does. (A planner with Con=1 therefore has to go around the wall, not just re-orient.)
  for (int k = 0; k <= 20; ++k) {
    const Eigen::VectorXd q = scenario_.q_start + (scenario_.q_goal - scenario_.q_start) * k / 20.0;
    EXPECT_TRUE(scene::SatisfiesHorizontal(scenario_.horizontal, EndEffector(q).linear())) << k;
  }
}

}  // namespace
}  // namespace vrc::robotgen
