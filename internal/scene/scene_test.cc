#include "internal/scene/scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>
#include <variant>

#include <unistd.h>

#include "absl/status/status.h"

namespace vrc::scene {
namespace {

using ::testing::HasSubstr;

constexpr char kExample[] = R"yaml(
objects:
  - name: table
    type: box
    size: [1.2, 0.8, 0.05]
    pose: {xyz: [0.5, 0, -0.025], rpy: [0, 0, 0]}
  - {name: post, type: cylinder, radius: 0.05, length: 0.4, pose: {xyz: [0.4, 0, 0.2]}}
  - {name: ball, type: sphere, radius: 0.1}
attached:
  - {name: carried_box, link: tool, type: box, size: [0.1, 0.1, 0.1],
     pose: {xyz: [0, 0, 0.05]}, touch_links: [tool, link_6]}
)yaml";

// A temporary directory removed at the end of the test.
class TempDir {
 public:
  TempDir() {
    path_ = std::filesystem::temp_directory_path() /
            ("vrc_scene_test_" + std::to_string(::getpid()) + "_" +
             ::testing::UnitTest::GetInstance()->current_test_info()->name());
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

void WriteFile(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path);
  out << text;
}

// One tetrahedron, written with the geometry library's own STL writer.
geometry::TriangleMesh Tetrahedron() {
  geometry::TriangleMesh mesh;
  mesh.vertices = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
  mesh.triangles = {{0, 2, 1}, {0, 1, 3}, {0, 3, 2}, {1, 2, 3}};
  return mesh;
}

TEST(ParseSceneTest, ParsesTheDocumentedExample) {
  absl::StatusOr<Scene> scene = ParseScene(kExample, "");
  ASSERT_TRUE(scene.ok()) << scene.status();
  ASSERT_EQ(scene->objects.size(), 3u);
  ASSERT_EQ(scene->attached.size(), 1u);

  const Object& table = scene->objects[0];
  EXPECT_EQ(table.name, "table");
  ASSERT_TRUE(std::holds_alternative<geometry::Box>(table.geometry.shape));
  EXPECT_TRUE(
      std::get<geometry::Box>(table.geometry.shape).size.isApprox(Eigen::Vector3d(1.2, 0.8, 0.05)));
  EXPECT_TRUE(table.geometry.X_FG.translation().isApprox(Eigen::Vector3d(0.5, 0, -0.025)));

  const Object& post = scene->objects[1];
  ASSERT_TRUE(std::holds_alternative<geometry::Cylinder>(post.geometry.shape));
  EXPECT_DOUBLE_EQ(std::get<geometry::Cylinder>(post.geometry.shape).radius, 0.05);
  EXPECT_DOUBLE_EQ(std::get<geometry::Cylinder>(post.geometry.shape).length, 0.4);

  const Object& ball = scene->objects[2];
  ASSERT_TRUE(std::holds_alternative<geometry::Sphere>(ball.geometry.shape));
  EXPECT_DOUBLE_EQ(std::get<geometry::Sphere>(ball.geometry.shape).radius, 0.1);
  EXPECT_TRUE(ball.geometry.X_FG.isApprox(Eigen::Isometry3d::Identity()));

  const AttachedObject& carried = scene->attached[0];
  EXPECT_EQ(carried.name, "carried_box");
  EXPECT_EQ(carried.link, "tool");
  EXPECT_THAT(carried.touch_links, ::testing::ElementsAre("link_6", "tool"));
  EXPECT_TRUE(carried.geometry.X_FG.translation().isApprox(Eigen::Vector3d(0, 0, 0.05)));
}

TEST(ParseSceneTest, AppliesRollPitchYaw) {
  absl::StatusOr<Scene> scene = ParseScene(
      "objects: [{name: b, type: box, size: [1, 1, 1], pose: {rpy: [0, 0, 1.5707963267948966]}}]",
      "");
  ASSERT_TRUE(scene.ok()) << scene.status();
  // A yaw of 90 degrees turns x into y.
  const Eigen::Vector3d x_W = scene->objects[0].geometry.X_FG.linear() * Eigen::Vector3d::UnitX();
  EXPECT_TRUE(x_W.isApprox(Eigen::Vector3d::UnitY(), 1e-12)) << x_W.transpose();
}

TEST(ParseSceneTest, AttachedObjectAlwaysTouchesItsOwnLink) {
  absl::StatusOr<Scene> scene =
      ParseScene("attached: [{name: c, link: tool, type: sphere, radius: 0.1}]", "");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_THAT(scene->attached[0].touch_links, ::testing::ElementsAre("tool"));
}

TEST(ParseSceneTest, EmptyTextIsAnEmptyScene) {
  absl::StatusOr<Scene> scene = ParseScene("", "");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_TRUE(scene->objects.empty());
  EXPECT_TRUE(scene->attached.empty());
}

struct BadCase {
  std::string label;
  std::string yaml;
  absl::StatusCode code;
  std::vector<std::string> message_parts;
};

class BadSceneTest : public ::testing::TestWithParam<BadCase> {};

TEST_P(BadSceneTest, IsRejectedWithASpecificMessage) {
  const BadCase& c = GetParam();
  absl::StatusOr<Scene> scene = ParseScene(c.yaml, "/nonexistent-dir");
  ASSERT_FALSE(scene.ok()) << c.label;
  EXPECT_EQ(scene.status().code(), c.code) << scene.status();
  for (const std::string& part : c.message_parts) {
    EXPECT_THAT(scene.status().message(), HasSubstr(part)) << c.label;
  }
}

INSTANTIATE_TEST_SUITE_P(
    Errors, BadSceneTest,
    ::testing::Values(
        BadCase{"unknown type",
                "objects:\n  - {name: a, type: box, size: [1, 1, 1]}\n"
                "  - {name: cone, type: cone, radius: 1}\n",
                absl::StatusCode::kInvalidArgument,
                {"objects[1] 'cone'", "'type'", "unknown type 'cone'", "line 3"}},
        BadCase{"missing type",
                "objects: [{name: a, size: [1, 1, 1]}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'type'", "missing"}},
        BadCase{"missing size",
                "objects: [{name: a, type: box}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'size'", "missing"}},
        BadCase{"zero size",
                "objects: [{name: a, type: box, size: [1, 0, 1]}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'size[1]'", "must be > 0"}},
        BadCase{"negative radius",
                "objects: [{name: s, type: sphere, radius: -0.5}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 's'", "'radius'", "must be > 0"}},
        BadCase{"missing cylinder length",
                "objects: [{name: c, type: cylinder, radius: 0.5}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'c'", "'length'", "missing"}},
        BadCase{"size of two numbers",
                "objects: [{name: a, type: box, size: [1, 1]}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'size'", "3 numbers"}},
        BadCase{"NaN in size",
                "objects: [{name: a, type: box, size: [1, .nan, 1]}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'size[1]'", "NaN"}},
        BadCase{"NaN in pose",
                "objects:\n  - name: a\n    type: box\n    size: [1, 1, 1]\n"
                "    pose: {xyz: [0, 0, .NaN]}\n",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'pose.xyz[2]'", "NaN", "line 5"}},
        BadCase{"infinite rpy",
                "objects: [{name: a, type: box, size: [1, 1, 1], pose: {rpy: [.inf, 0, 0]}}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'pose.rpy[0]'", "infinite"}},
        BadCase{"not a number",
                "objects: [{name: a, type: sphere, radius: big}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'radius'", "'big' is not a number"}},
        BadCase{"duplicate name among objects",
                "objects:\n  - {name: a, type: sphere, radius: 1}\n"
                "  - {name: a, type: sphere, radius: 2}\n",
                absl::StatusCode::kInvalidArgument,
                {"objects[1] 'a'", "duplicate name 'a'"}},
        BadCase{"duplicate name across objects and attached",
                "objects: [{name: a, type: sphere, radius: 1}]\n"
                "attached: [{name: a, link: tool, type: sphere, radius: 1}]\n",
                absl::StatusCode::kInvalidArgument,
                {"attached[0] 'a'", "duplicate name 'a'"}},
        BadCase{"missing name",
                "objects: [{type: sphere, radius: 1}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0]", "'name'", "missing"}},
        BadCase{"attached without link",
                "attached: [{name: c, type: sphere, radius: 1}]",
                absl::StatusCode::kInvalidArgument,
                {"attached[0] 'c'", "'link'", "missing"}},
        BadCase{"touch_links not a list",
                "attached: [{name: c, link: tool, type: sphere, radius: 1, touch_links: tool}]",
                absl::StatusCode::kInvalidArgument,
                {"attached[0] 'c'", "'touch_links'"}},
        BadCase{"unknown field",
                "objects: [{name: a, type: box, size: [1, 1, 1], radius: 2}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'radius'", "unknown field"}},
        BadCase{"unknown pose field",
                "objects: [{name: a, type: box, size: [1, 1, 1], pose: {xyz: [0, 0, 0], "
                "rot: [0, 0, 0]}}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'a'", "'pose.rot'", "unknown field"}},
        BadCase{"unknown top-level field",
                "obstacles: []",
                absl::StatusCode::kInvalidArgument,
                {"unknown top-level field 'obstacles'"}},
        BadCase{"objects not a list",
                "objects: {name: a}",
                absl::StatusCode::kInvalidArgument,
                {"'objects'", "expected a list"}},
        BadCase{"malformed YAML",
                "objects:\n  - {name: a, type: box, size: [1, 1, 1]\n  - {name: b}\n",
                absl::StatusCode::kInvalidArgument,
                {"malformed YAML at line"}},
        BadCase{"missing mesh file",
                "objects: [{name: part, type: mesh, file: part.stl}]",
                absl::StatusCode::kNotFound,
                {"objects[0] 'part'", "'file'", "/nonexistent-dir/part.stl", "not found"}},
        BadCase{"non-positive mesh scale",
                "objects: [{name: part, type: mesh, file: part.stl, scale: [1, 0, 1]}]",
                absl::StatusCode::kInvalidArgument,
                {"objects[0] 'part'", "'scale[1]'", "must be > 0"}}),
    [](const ::testing::TestParamInfo<BadCase>& param_info) {
      std::string name;
      for (char ch : param_info.param.label)
        name += std::isalnum(static_cast<unsigned char>(ch)) ? ch : '_';
      return name;
    });

TEST(ParseSceneTest, MalformedYamlReportsTheLine) {
  absl::StatusOr<Scene> scene = ParseScene("objects:\n  - name: a\n    size: [1, 2\n", "");
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(scene.status().message(), HasSubstr("line 4")) << scene.status();
}

TEST(ParseSceneTest, LoadsMeshRelativeToBaseDirWithScale) {
  TempDir dir;
  ASSERT_TRUE(geometry::WriteBinaryStl((dir.path() / "tet.stl").string(), Tetrahedron()).ok());
  absl::StatusOr<Scene> scene = ParseScene(
      "objects: [{name: part, type: mesh, file: tet.stl, scale: [2, 3, 4]}]", dir.path().string());
  ASSERT_TRUE(scene.ok()) << scene.status();
  const auto& mesh = std::get<geometry::Mesh>(scene->objects[0].geometry.shape);
  ASSERT_NE(mesh.mesh, nullptr);
  EXPECT_EQ(mesh.mesh->triangles.size(), 4u);
  Eigen::Vector3d max = Eigen::Vector3d::Constant(-1e9);
  for (const Eigen::Vector3d& v : mesh.mesh->vertices) max = max.cwiseMax(v);
  EXPECT_TRUE(max.isApprox(Eigen::Vector3d(2, 3, 4), 1e-6)) << max.transpose();
  EXPECT_EQ(TriangleCount(*scene), 4);
}

TEST(ParseSceneTest, TriangleCountIgnoresPrimitives) {
  absl::StatusOr<Scene> scene = ParseScene(kExample, "");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_EQ(TriangleCount(*scene), 0);
}

TEST(LoadSceneFileTest, ResolvesMeshesBesideTheFile) {
  TempDir dir;
  std::filesystem::create_directories(dir.path() / "meshes");
  ASSERT_TRUE(
      geometry::WriteBinaryStl((dir.path() / "meshes" / "tet.stl").string(), Tetrahedron()).ok());
  WriteFile(dir.path() / "scene.yaml",
            "objects:\n  - {name: part, type: mesh, file: meshes/tet.stl}\n"
            "  - {name: floor, type: box, size: [2, 2, 0.1]}\n");
  absl::StatusOr<Scene> scene = LoadSceneFile((dir.path() / "scene.yaml").string());
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_EQ(scene->objects.size(), 2u);
  EXPECT_EQ(TriangleCount(*scene), 4);
}

TEST(LoadSceneFileTest, MissingFileIsNotFound) {
  absl::StatusOr<Scene> scene = LoadSceneFile("/nonexistent/scene.yaml");
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(scene.status().message(), HasSubstr("/nonexistent/scene.yaml"));
}

TEST(LoadSceneFileTest, ErrorsNameTheFile) {
  TempDir dir;
  const std::string path = (dir.path() / "bad.yaml").string();
  WriteFile(path, "objects: [{name: a, type: box}]\n");
  absl::StatusOr<Scene> scene = LoadSceneFile(path);
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(scene.status().message(), HasSubstr(path));
  EXPECT_THAT(scene.status().message(), HasSubstr("'size'"));
}

std::string HashOf(const std::string& yaml) {
  absl::StatusOr<Scene> scene = ParseScene(yaml, "");
  EXPECT_TRUE(scene.ok()) << scene.status();
  return scene.ok() ? SceneHash(*scene) : "";
}

TEST(SceneHashTest, IsIndependentOfFormatting) {
  const std::string flow = HashOf(kExample);
  const std::string block = HashOf(R"yaml(
# Same content, block style, default rpy spelled out, touch links reordered and repeated.
objects:
  - name: table
    type: box
    size: [1.20, 0.80, 5.0e-2]
    pose:
      rpy: [0, 0, 0]
      xyz: [0.5, 0, -0.025]
  - name: post
    type: cylinder
    length: 0.4
    radius: 0.05
    pose: {xyz: [0.4, 0.0, 0.2], rpy: [0, 0, 0]}
  - {name: ball, radius: 0.1, type: sphere}
attached:
  - name: carried_box
    link: tool
    type: box
    size: [0.1, 0.1, 0.1]
    pose: {xyz: [0, 0, 0.05]}
    touch_links: [link_6, tool, link_6]
)yaml");
  EXPECT_EQ(flow.size(), 64u);
  EXPECT_EQ(flow, block);
}

TEST(SceneHashTest, ChangesWithEveryPartOfTheContent) {
  const std::string base = HashOf(kExample);
  auto variant = [](const std::string& from, const std::string& to) {
    std::string yaml = kExample;
    const size_t at = yaml.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    yaml.replace(at, from.size(), to);
    return HashOf(yaml);
  };
  EXPECT_NE(base, variant("name: table", "name: desk"));
  EXPECT_NE(base, variant("[1.2, 0.8, 0.05]", "[1.2, 0.8, 0.06]"));
  EXPECT_NE(base, variant("[0.5, 0, -0.025]", "[0.5, 0.001, -0.025]"));
  EXPECT_NE(base, variant("rpy: [0, 0, 0]", "rpy: [0, 0, 0.1]"));
  EXPECT_NE(base, variant("radius: 0.05", "radius: 0.06"));
  EXPECT_NE(base, variant("type: sphere, radius: 0.1", "type: cylinder, radius: 0.1, length: 1"));
  EXPECT_NE(base, variant("link: tool", "link: link_6"));
  EXPECT_NE(base, variant("touch_links: [tool, link_6]", "touch_links: [tool]"));
}

TEST(SceneHashTest, DependsOnMeshContentNotFileName) {
  TempDir dir;
  geometry::TriangleMesh tet = Tetrahedron();
  ASSERT_TRUE(geometry::WriteBinaryStl((dir.path() / "a.stl").string(), tet).ok());
  ASSERT_TRUE(geometry::WriteBinaryStl((dir.path() / "b.stl").string(), tet).ok());
  tet.vertices[3].z() = 2;
  ASSERT_TRUE(geometry::WriteBinaryStl((dir.path() / "c.stl").string(), tet).ok());
  auto hash = [&](const std::string& file) {
    absl::StatusOr<Scene> scene =
        ParseScene("objects: [{name: part, type: mesh, file: " + file + "}]", dir.path().string());
    EXPECT_TRUE(scene.ok()) << scene.status();
    return scene.ok() ? SceneHash(*scene) : "";
  };
  EXPECT_EQ(hash("a.stl"), hash("b.stl"));
  EXPECT_NE(hash("a.stl"), hash("c.stl"));
}

TEST(SceneHashTest, MovingAnObjectBetweenListsChangesTheHash) {
  Scene scene;
  scene.objects.push_back(Object{"a", geometry::Geometry{geometry::Sphere{0.1}}});
  const std::string as_object = SceneHash(scene);
  Scene other;
  other.attached.push_back(
      AttachedObject{"a", "tool", geometry::Geometry{geometry::Sphere{0.1}}, {}});
  EXPECT_NE(as_object, SceneHash(other));
  EXPECT_NE(as_object, SceneHash(Scene{}));
}

}  // namespace
}  // namespace vrc::scene
