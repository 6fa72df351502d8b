#include "internal/scene/moveit_scene.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <map>
#include <string>
#include <variant>

#include <unistd.h>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "internal/model/robot_model.h"

namespace vrc::scene {
namespace {

using ::testing::ElementsAre;
using ::testing::Pair;

// The MotionBenchMaker problems beside the repository (see its README).
const std::string kMbmDir =
    std::string(VRC_SOURCE_DIR) + "/../shared/benchmarks/motionbenchmaker/panda";
const std::string kRobotsDir = std::string(VRC_SOURCE_DIR) + "/../shared/robots";

// A hand-written scene in both of the spellings MoveIt files use (maps and lists), with keys in
// no particular order.
constexpr char kSmallScene[] = R"yaml(
name: small
robot_model_name: arm
world:
  collision_objects:
    - id: crate
      header: {frame_id: world}
      pose:                      # object pose: lifts everything by 1 m
        position: {x: 0, y: 0, z: 1}
        orientation: {x: 0, y: 0, z: 0, w: 1}
      primitives:
        - {type: box, dimensions: [0.1, 0.2, 0.3]}
      primitive_poses:           # 90 degrees about z, written unnormalised (x2)
        - {position: [1, 2, 3], orientation: [0, 0, 1.4142135623730951, 1.4142135623730951]}
    - primitive_poses:
        - orientation: [0, 0, 0, 1]
          position: [0.5, 0, 0]
        - {position: {x: -0.5}}
      primitives:
        - {dimensions: [0.4, 0.05], type: 3}
        - {type: sphere, dimensions: [0.1]}
      id: posts
    - id: wedge
      meshes:
        - vertices: [{x: 0, y: 0, z: 0}, [1, 0, 0], {x: 0, y: 1, z: 0}, [0, 0, 1]]
          triangles: [{vertex_indices: [0, 2, 1]}, [0, 1, 3]]
      mesh_poses: [{position: [0, 0, 2]}]
robot_state:
  joint_state: {name: [j1, j2, finger], position: [0.1, -0.2, 0.03]}
  multi_dof_joint_state:
    joint_names: [virtual_joint]
    transforms: [{translation: [1, 0, 0], rotation: [0, 0, 0, 1]}]
  attached_collision_objects:
    - link_name: link_2
      touch_links: [link_1]
      object:
        id: tool
        header: {frame_id: link_2}
        primitives: [{type: box, dimensions: [0.01, 0.02, 0.03]}]
        primitive_poses: [{position: [0, 0, 0.05]}]
allowed_collision_matrix:
  entry_names: [link_1, link_2, crate]
  entry_values:
    - {enabled: [false, true, false]}
    - {enabled: [true, false, true]}
    - {enabled: [false, true, false]}
  default_entry_names: [posts]
  default_entry_values: [true]
)yaml";

TEST(MoveItSceneTest, SmallSceneFieldByField) {
  absl::StatusOr<MoveItScene> parsed = ParseMoveItScene(kSmallScene, "small.yaml");
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->source, "small.yaml");
  EXPECT_EQ(parsed->name, "small");
  EXPECT_EQ(parsed->robot_model_name, "arm");
  const Scene& scene = parsed->scene;
  ASSERT_EQ(scene.objects.size(), 4u);

  // The box: X_WO = object pose (z + 1) * primitive pose (p = (1, 2, 3), Rz(90 deg)).
  const Object& crate = scene.objects[0];
  EXPECT_EQ(crate.name, "crate");
  ASSERT_TRUE(std::holds_alternative<geometry::Box>(crate.geometry.shape));
  EXPECT_TRUE(
      std::get<geometry::Box>(crate.geometry.shape).size.isApprox(Eigen::Vector3d(0.1, 0.2, 0.3)));
  EXPECT_TRUE(crate.geometry.X_FG.translation().isApprox(Eigen::Vector3d(1, 2, 4)));
  const Eigen::Matrix3d Rz90 = Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()).matrix();
  EXPECT_TRUE(crate.geometry.X_FG.linear().isApprox(Rz90, 1e-12)) << crate.geometry.X_FG.linear();
  // Its local x axis (0.1 m long) now points along world y.
  EXPECT_TRUE(
      (crate.geometry.X_FG * Eigen::Vector3d(0.05, 0, 0)).isApprox(Eigen::Vector3d(1, 2.05, 4)));

  // Two primitives: two objects "posts/0" and "posts/1". Cylinder [height, radius], type 3.
  EXPECT_EQ(scene.objects[1].name, "posts/0");
  ASSERT_TRUE(std::holds_alternative<geometry::Cylinder>(scene.objects[1].geometry.shape));
  EXPECT_EQ(std::get<geometry::Cylinder>(scene.objects[1].geometry.shape).radius, 0.05);
  EXPECT_EQ(std::get<geometry::Cylinder>(scene.objects[1].geometry.shape).length, 0.4);
  EXPECT_TRUE(
      scene.objects[1].geometry.X_FG.isApprox(Eigen::Isometry3d(Eigen::Translation3d(0.5, 0, 0))));
  EXPECT_EQ(scene.objects[2].name, "posts/1");
  ASSERT_TRUE(std::holds_alternative<geometry::Sphere>(scene.objects[2].geometry.shape));
  EXPECT_EQ(std::get<geometry::Sphere>(scene.objects[2].geometry.shape).radius, 0.1);
  // A pose with no orientation is the identity; absent coordinates are 0.
  EXPECT_TRUE(
      scene.objects[2].geometry.X_FG.isApprox(Eigen::Isometry3d(Eigen::Translation3d(-0.5, 0, 0))));

  // The mesh, vertices in both spellings.
  EXPECT_EQ(scene.objects[3].name, "wedge");
  ASSERT_TRUE(std::holds_alternative<geometry::Mesh>(scene.objects[3].geometry.shape));
  const geometry::TriangleMesh& mesh =
      *std::get<geometry::Mesh>(scene.objects[3].geometry.shape).mesh;
  ASSERT_EQ(mesh.vertices.size(), 4u);
  EXPECT_EQ(mesh.vertices[1], Eigen::Vector3d(1, 0, 0));
  EXPECT_EQ(mesh.vertices[2], Eigen::Vector3d(0, 1, 0));
  ASSERT_EQ(mesh.triangles.size(), 2u);
  EXPECT_EQ(mesh.triangles[0], Eigen::Vector3i(0, 2, 1));
  EXPECT_EQ(mesh.triangles[1], Eigen::Vector3i(0, 1, 3));
  EXPECT_EQ(scene.objects[3].geometry.X_FG.translation(), Eigen::Vector3d(0, 0, 2));

  // The attached tool, in its link's frame, touching its own link and link_1.
  ASSERT_EQ(scene.attached.size(), 1u);
  EXPECT_EQ(scene.attached[0].name, "tool");
  EXPECT_EQ(scene.attached[0].link, "link_2");
  EXPECT_THAT(scene.attached[0].touch_links, ElementsAre("link_1", "link_2"));
  EXPECT_EQ(scene.attached[0].geometry.X_FG.translation(), Eigen::Vector3d(0, 0, 0.05));

  ASSERT_EQ(parsed->objects.size(), 4u);
  EXPECT_EQ(parsed->objects[0].frame_id, "world");
  EXPECT_EQ(parsed->objects[1].frame_id, "");
  EXPECT_THAT(parsed->objects[1].shapes, ElementsAre("posts/0", "posts/1"));
  EXPECT_TRUE(parsed->objects[3].attached);
  EXPECT_EQ(parsed->objects[3].link, "link_2");

  EXPECT_THAT(parsed->joint_positions,
              ElementsAre(Pair("finger", 0.03), Pair("j1", 0.1), Pair("j2", -0.2)));
  ASSERT_EQ(parsed->multi_dof_joint_poses.count("virtual_joint"), 1u);
  EXPECT_EQ(parsed->multi_dof_joint_poses.at("virtual_joint").translation(),
            Eigen::Vector3d(1, 0, 0));

  const MoveItAllowedCollisions& acm = parsed->allowed_collisions;
  EXPECT_THAT(acm.entry_names, ElementsAre("link_1", "link_2", "crate"));
  EXPECT_THAT(acm.allowed, ElementsAre(Pair("crate", "link_2"), Pair("link_1", "link_2")));
  EXPECT_THAT(acm.disallowed, ElementsAre(Pair("crate", "link_1")));
  EXPECT_THAT(acm.default_entries, ElementsAre(Pair("posts", true)));
  EXPECT_TRUE(IsCollisionAllowed(acm, "link_2", "link_1"));
  EXPECT_TRUE(IsCollisionAllowed(acm, "link_2", "crate"));
  EXPECT_FALSE(IsCollisionAllowed(acm, "crate", "link_1"));
  EXPECT_TRUE(IsCollisionAllowed(acm, "posts", "link_1"));   // by posts' default
  EXPECT_FALSE(IsCollisionAllowed(acm, "wedge", "link_1"));  // no entry, no default
}

// The same content as kSmallScene's first two objects, keys and spellings reordered.
constexpr char kSceneA[] = R"yaml(
world:
  collision_objects:
    - id: crate
      primitives: [{type: box, dimensions: [0.1, 0.2, 0.3]}]
      primitive_poses: [{position: [1, 2, 3], orientation: [0, 0, 0.7071067811865476, 0.7071067811865476]}]
    - id: post
      primitives: [{type: cylinder, dimensions: [0.4, 0.05]}]
      primitive_poses: [{position: [0.5, 0, 0], orientation: [0, 0, 0, 1]}]
robot_state: {joint_state: {name: [j1], position: [0]}}
)yaml";
constexpr char kSceneB[] = R"yaml(
robot_state:
  joint_state:
    position: [0]
    name: [j1]
world:
  collision_objects:
    - primitive_poses:
        - orientation: {w: 0.7071067811865476, z: 0.7071067811865476, y: 0, x: 0}
          position: {z: 3, y: 2, x: 1}
      primitives:
        - dimensions: [0.1, 0.2, 0.3]
          type: box
      id: crate
    - primitive_poses: [{orientation: [0, 0, 0, 1], position: [0.5, 0, 0]}]
      id: post
      primitives: [{dimensions: [0.4, 0.05], type: cylinder}]
)yaml";

TEST(MoveItSceneTest, SceneHashDoesNotDependOnKeyOrder) {
  absl::StatusOr<MoveItScene> a = ParseMoveItScene(kSceneA, "a.yaml");
  absl::StatusOr<MoveItScene> b = ParseMoveItScene(kSceneB, "b.yaml");
  ASSERT_TRUE(a.ok()) << a.status();
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(a->scene.objects.size(), 2u);
  EXPECT_EQ(SceneHash(a->scene), SceneHash(b->scene));
  // And the hash does see the content: move the post by 1 mm.
  absl::StatusOr<MoveItScene> moved = ParseMoveItScene(
      absl::StrReplaceAll(kSceneA, {{"[0.5, 0, 0]", "[0.501, 0, 0]"}}), "moved.yaml");
  ASSERT_TRUE(moved.ok()) << moved.status();
  EXPECT_NE(SceneHash(a->scene), SceneHash(moved->scene));
}

// The message of parsing `yaml` as a scene, or "OK".
std::string SceneError(const std::string& yaml) {
  absl::StatusOr<MoveItScene> scene = ParseMoveItScene(yaml, "s.yaml");
  if (scene.ok()) return "OK";
  EXPECT_EQ(scene.status().code(), absl::StatusCode::kInvalidArgument) << scene.status();
  return std::string(scene.status().message());
}

// A scene of one object "obj" with the given primitive and pose.
std::string OneObject(const std::string& primitive, const std::string& pose) {
  return absl::StrCat("world:\n  collision_objects:\n    - id: obj\n      primitives: [", primitive,
                      "]\n      primitive_poses: [", pose, "]\n");
}

constexpr char kIdentity[] = "{position: [0, 0, 0], orientation: [0, 0, 0, 1]}";

TEST(MoveItSceneErrorsTest, EachNamesTheKeyAndTheValue) {
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, 0.2, 0.3]}", kIdentity)), "OK");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.7, 0.7]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].dimensions (line 4, "
            "object 'obj'): a box needs 3 dimensions [x, y, z], got 2: [0.7, 0.7]");
  EXPECT_EQ(SceneError(OneObject("{type: cylinder, dimensions: [0.1]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].dimensions (line 4, "
            "object 'obj'): a cylinder needs 2 dimensions [height, radius], got 1: [0.1]");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, -0.2, 0.3]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].dimensions[1] (line "
            "4, object 'obj'): must be > 0, got '-0.2'");
  EXPECT_EQ(SceneError(OneObject("{type: sphere, dimensions: [.nan]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].dimensions[0] (line "
            "4, object 'obj'): must be finite, got '.nan'");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, 0.2, 0.3]}",
                                 "{position: [0, .inf, 0], orientation: [0, 0, 0, 1]}")),
            "moveit scene 's.yaml': world.collision_objects[0].primitive_poses[0].position[1] "
            "(line 5, object 'obj'): must be finite, got '.inf'");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, 0.2, 0.3]}",
                                 "{position: [0, 0, 0], orientation: [0, 0, 0, 0]}")),
            "moveit scene 's.yaml': world.collision_objects[0].primitive_poses[0].orientation "
            "(line 5, object 'obj'): zero quaternion [0, 0, 0, 0] (expected [x, y, z, w] with a "
            "non-zero norm)");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, 0.2, 0.3]}",
                                 "{position: [0, 0], orientation: [0, 0, 0, 1]}")),
            "moveit scene 's.yaml': world.collision_objects[0].primitive_poses[0].position (line "
            "5, object 'obj'): expected 3 numbers [x, y, z], got [0, 0]");
  EXPECT_EQ(SceneError(OneObject("{type: cone, dimensions: [0.1, 0.2]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].type (line 4, object "
            "'obj'): primitive type 'cone' (cone) is not supported: vrc has no cone geometry; give "
            "the cone as a mesh");
  EXPECT_EQ(SceneError(OneObject("{type: 4, dimensions: [0.1, 0.2]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].type (line 4, object "
            "'obj'): primitive type '4' (cone) is not supported: vrc has no cone geometry; give "
            "the cone as a mesh");
  EXPECT_EQ(SceneError(OneObject("{type: pyramid, dimensions: [0.1]}", kIdentity)),
            "moveit scene 's.yaml': world.collision_objects[0].primitives[0].type (line 4, object "
            "'obj'): unknown primitive type 'pyramid' (box, sphere or cylinder)");
  EXPECT_EQ(SceneError(OneObject("{type: box, dimensions: [0.1, 0.2, 0.3]}",
                                 absl::StrCat(kIdentity, ", ", kIdentity))),
            "moveit scene 's.yaml': world.collision_objects[0].primitive_poses (line 5, object "
            "'obj'): 2 primitive_poses for 1 primitives (one pose per shape)");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n    - {id: a}\n"),
            "moveit scene 's.yaml': world.collision_objects[0] (line 3, object 'a'): an object "
            "needs at least one primitive or mesh");
  EXPECT_EQ(
      SceneError("world:\n  collision_objects:\n    - {id: a, primitives: [], planes: [{}]}\n"),
      "moveit scene 's.yaml': world.collision_objects[0].planes (line 3, object 'a'): plane "
      "shapes are not supported (no plane geometry)");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n"
                       "    - {id: a, primitives: [{type: sphere, dimensions: [1]}], "
                       "primitive_poses: [{}]}\n"
                       "    - {id: a, primitives: [{type: sphere, dimensions: [1]}], "
                       "primitive_poses: [{}]}\n"),
            "moveit scene 's.yaml': world.collision_objects[1].id (line 4, object 'a'): duplicate "
            "object id 'a'");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n"
                       "    - {primitives: [{type: sphere, dimensions: [1]}]}\n"),
            "moveit scene 's.yaml': world.collision_objects[0].id (line 3): missing (expected an "
            "object id)");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n    - id: m\n"
                       "      meshes: [{vertices: [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "
                       "triangles: [[0, 1, 3]]}]\n      mesh_poses: [{}]\n"),
            "moveit scene 's.yaml': world.collision_objects[0].meshes[0].triangles[0][2] (line 4, "
            "object 'm'): expected a vertex index in [0, 3), got '3'");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n"
                       "    - {id: a, operation: 1, primitives: [{type: sphere, dimensions: [1]}], "
                       "primitive_poses: [{}]}\n"),
            "moveit scene 's.yaml': world.collision_objects[0].operation (line 3, object 'a'): "
            "operation '1' is not supported in a scene file (only ADD, 0)");
  EXPECT_EQ(SceneError("robot_state:\n  joint_state: {name: [a, b], position: [0]}\n"),
            "moveit scene 's.yaml': robot_state.joint_state.position (line 2): 1 values for 2 "
            "names in 'name': [a, b]");
  EXPECT_EQ(SceneError("robot_state:\n  joint_state: {name: [a, a], position: [0, 1]}\n"),
            "moveit scene 's.yaml': robot_state.joint_state.name[1] (line 2): duplicate name 'a'");
  EXPECT_EQ(SceneError("robot_state:\n  joint_state: {name: [a], position: [zero]}\n"),
            "moveit scene 's.yaml': robot_state.joint_state.position[0] (line 2): expected a "
            "number, got 'zero'");
  EXPECT_EQ(SceneError("allowed_collision_matrix:\n  entry_names: [a, b]\n"
                       "  entry_values: [[false, true], [false, false]]\n"),
            "moveit scene 's.yaml': allowed_collision_matrix.entry_values (line 3): not "
            "symmetric: 'a' vs 'b' is true but 'b' vs 'a' is false");
  EXPECT_EQ(SceneError("allowed_collision_matrix:\n  entry_names: [a, b]\n"
                       "  entry_values: [[false, true], [true]]\n"),
            "moveit scene 's.yaml': allowed_collision_matrix.entry_values[1] (line 3): expected 2 "
            "values (one per entry name), got [true]");
  EXPECT_EQ(SceneError("allowed_collision_matrix:\n  entry_names: [a]\n"
                       "  entry_values: [[maybe]]\n"),
            "moveit scene 's.yaml': allowed_collision_matrix.entry_values[0][0] (line 3): expected "
            "true or false, got 'maybe'");
  EXPECT_EQ(SceneError("robot_state:\n  attached_collision_objects:\n    - link_name: hand\n"
                       "      object: {id: t, header: {frame_id: world}, primitives: [{type: "
                       "sphere, dimensions: [1]}], primitive_poses: [{}]}\n"),
            "moveit scene 's.yaml': robot_state.attached_collision_objects[0].object.header."
            "frame_id (line 4, object 't'): frame 'world' is not link_name 'hand': vrc needs "
            "attached objects posed in their link's frame");
  EXPECT_EQ(SceneError("allowed_collision_matrix:\n  default_entry_names: [a, b]\n"
                       "  default_entry_values: [true]\n"),
            "moveit scene 's.yaml': allowed_collision_matrix.default_entry_values (line 3): 1 "
            "values for 2 names in 'default_entry_names': [a, b]");
  EXPECT_EQ(SceneError("robot_state:\n  multi_dof_joint_state:\n    joint_names: [virtual_joint]\n"
                       "    transforms: [{translation: [0, 0, 0], rotation: [0, 0, 0, 0]}]\n"),
            "moveit scene 's.yaml': robot_state.multi_dof_joint_state.transforms[0].rotation (line "
            "4): zero quaternion [0, 0, 0, 0] (expected [x, y, z, w] with a non-zero norm)");
  EXPECT_EQ(SceneError("robot_state:\n  attached_collision_objects:\n    - {link_name: hand}\n"),
            "moveit scene 's.yaml': robot_state.attached_collision_objects[0].object (line 3): "
            "missing (the attached collision object)");
  EXPECT_EQ(SceneError("world:\n  collision_objects:\n    - id: m\n"
                       "      meshes: [{vertices: [[0, 0, 0]], triangles: []}]\n"
                       "      mesh_poses: [{}]\n"),
            "moveit scene 's.yaml': world.collision_objects[0].meshes[0].triangles (line 4, object "
            "'m'): a mesh needs at least one triangle");
  EXPECT_EQ(SceneError("world: [1, 2]\n"),
            "moveit scene 's.yaml': world (line 1): expected a map, got [1, 2]");
  EXPECT_EQ(SceneError("world:\n  collision_objects: [{id: a\n"),
            "moveit scene 's.yaml': malformed YAML at line 3, column 1: end of map flow not found");
}

TEST(MoveItSceneErrorsTest, ZeroObjectPoseIsTheIdentityAsInMoveIt) {
  // ROS1 writers leave CollisionObject.pose (new in Noetic) all zero; MoveIt reads it as identity.
  absl::StatusOr<MoveItScene> scene = ParseMoveItScene(
      "world:\n  collision_objects:\n    - id: a\n"
      "      pose: {position: {x: 0, y: 0, z: 0}, orientation: {x: 0, y: 0, z: 0, w: 0}}\n"
      "      primitives: [{type: sphere, dimensions: [1]}]\n"
      "      primitive_poses: [{position: [1, 0, 0]}]\n");
  ASSERT_TRUE(scene.ok()) << scene.status();
  EXPECT_TRUE(scene->scene.objects[0].geometry.X_FG.isApprox(
      Eigen::Isometry3d(Eigen::Translation3d(1, 0, 0))));
}

// A temporary file removed at the end of the test.
class TempFile {
 public:
  explicit TempFile(const std::string& text) {
    path_ = (std::filesystem::temp_directory_path() /
             absl::StrCat("vrc_moveit_scene_test_", ::getpid(), "_",
                          ::testing::UnitTest::GetInstance()->current_test_info()->name(), ".yaml"))
                .string();
    std::ofstream(path_) << text;
  }
  ~TempFile() { std::filesystem::remove(path_); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

TEST(MoveItSceneErrorsTest, FileMessagesNameTheFile) {
  TempFile file(OneObject("{type: box, dimensions: [0.7, 0.7, -1]}", kIdentity));
  absl::StatusOr<MoveItScene> scene = LoadMoveItSceneFile(file.path());
  ASSERT_FALSE(scene.ok());
  EXPECT_EQ(scene.status().message(),
            absl::StrCat("moveit scene file '", file.path(),
                         "': world.collision_objects[0].primitives[0].dimensions[2] (line 4, "
                         "object 'obj'): must be > 0, got '-1'"));
  absl::StatusOr<MoveItRequest> request = LoadMoveItRequestFile(file.path());
  ASSERT_FALSE(request.ok());
  EXPECT_EQ(request.status().message(),
            absl::StrCat("moveit request file '", file.path(),
                         "': group_name (line 1): missing (expected a group name)"));
  EXPECT_EQ(LoadMoveItSceneFile("/nonexistent/scene.yaml").status().code(),
            absl::StatusCode::kNotFound);
  EXPECT_EQ(LoadMoveItRequestFile("/nonexistent/request.yaml").status().code(),
            absl::StatusCode::kNotFound);
}

constexpr char kRequest[] = R"yaml(
planner_id: RRTConnect
allowed_planning_time: 5
max_velocity_scaling_factor: 0.5
start_state:
  is_diff: true
  joint_state: {name: [j1, j2, finger], position: [0.1, 0.2, 0.04]}
group_name: arm
goal_constraints:
  - name: reach
    joint_constraints:
      - {joint_name: j2, position: -0.5, tolerance_above: 0.01, tolerance_below: 0.02}
      - {position: 0.5, joint_name: j1}
    position_constraints:
      - link_name: link_2
        header: {frame_id: world}
        target_point_offset: {x: 0.4, y: 0, z: 0}
        constraint_region:
          primitives: [{type: sphere, dimensions: [0.001]}]
          primitive_poses: [{position: [0.3, 0.2, 0], orientation: [0, 0, 0, 1]}]
    orientation_constraints:
      - link_name: link_2
        orientation: {x: 0, y: 0, z: 1, w: 1}
        absolute_x_axis_tolerance: 0.1
        absolute_y_axis_tolerance: 0.2
        absolute_z_axis_tolerance: 0.3
        parameterization: 1
)yaml";

TEST(MoveItRequestTest, SmallRequestFieldByField) {
  absl::StatusOr<MoveItRequest> request = ParseMoveItRequest(kRequest, "r.yaml");
  ASSERT_TRUE(request.ok()) << request.status();
  EXPECT_EQ(request->group_name, "arm");
  EXPECT_THAT(request->start_joint_positions,
              ElementsAre(Pair("finger", 0.04), Pair("j1", 0.1), Pair("j2", 0.2)));
  EXPECT_TRUE(request->start_is_diff);
  EXPECT_EQ(request->max_velocity_scaling_factor, 0.5);
  EXPECT_EQ(request->max_acceleration_scaling_factor, 0);
  ASSERT_EQ(request->goals.size(), 1u);
  const MoveItGoal& goal = request->goals[0];
  EXPECT_EQ(goal.name, "reach");
  EXPECT_THAT(goal.joint_positions, ElementsAre(Pair("j1", 0.5), Pair("j2", -0.5)));
  EXPECT_EQ(goal.joint_tolerances.at("j2").above, 0.01);
  EXPECT_EQ(goal.joint_tolerances.at("j2").below, 0.02);
  EXPECT_EQ(goal.joint_tolerances.at("j1").above, 0);
  ASSERT_EQ(goal.position.size(), 1u);
  EXPECT_EQ(goal.position[0].link_name, "link_2");
  EXPECT_EQ(goal.position[0].frame_id, "world");
  EXPECT_EQ(goal.position[0].p_LT, Eigen::Vector3d(0.4, 0, 0));
  EXPECT_EQ(goal.position[0].target_F(), Eigen::Vector3d(0.3, 0.2, 0));
  ASSERT_EQ(goal.position[0].region.size(), 1u);
  EXPECT_EQ(std::get<geometry::Sphere>(goal.position[0].region[0].shape).radius, 0.001);
  ASSERT_EQ(goal.orientation.size(), 1u);
  EXPECT_EQ(goal.orientation[0].link_name, "link_2");
  EXPECT_EQ(goal.orientation[0].frame_id, "");
  EXPECT_TRUE(goal.orientation[0].R_FL.isApprox(
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()))));
  EXPECT_EQ(goal.orientation[0].tolerance_rad, Eigen::Vector3d(0.1, 0.2, 0.3));
  EXPECT_EQ(goal.orientation[0].parameterization, 1);

  MoveItScene scene;
  scene.joint_positions = {{"j1", 0}, {"j3", 7}};
  EXPECT_THAT(StartJointValues(scene, *request),
              ElementsAre(Pair("finger", 0.04), Pair("j1", 0.1), Pair("j2", 0.2), Pair("j3", 7)));
}

std::string RequestError(const std::string& yaml) {
  absl::StatusOr<MoveItRequest> request = ParseMoveItRequest(yaml, "r.yaml");
  if (request.ok()) return "OK";
  EXPECT_EQ(request.status().code(), absl::StatusCode::kInvalidArgument) << request.status();
  return std::string(request.status().message());
}

TEST(MoveItRequestErrorsTest, EachNamesTheKeyAndTheValue) {
  const std::string goal =
      "goal_constraints: [{joint_constraints: [{joint_name: j1, position: 1}]}]\n";
  EXPECT_EQ(RequestError("group_name: arm\n" + goal), "OK");
  EXPECT_EQ(RequestError(goal),
            "moveit request 'r.yaml': group_name (line 1): missing (expected a group name)");
  EXPECT_EQ(RequestError("group_name: arm\n"),
            "moveit request 'r.yaml': goal_constraints (line 1): missing or empty (at least one "
            "goal is needed)");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints: [{name: g}]\n"),
            "moveit request 'r.yaml': goal_constraints[0] (line 2): an empty goal (no joint, "
            "position or orientation constraint)");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - joint_constraints: [{joint_name: j1, position: .nan}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].joint_constraints[0].position (line "
            "3): must be finite, got '.nan'");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - joint_constraints: [{joint_name: j1}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].joint_constraints[0].position (line "
            "3): missing (expected a number)");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - joint_constraints: [{joint_name: j1, position: 1}, "
                         "{joint_name: j1, position: 2}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].joint_constraints[1].joint_name (line "
            "3): joint 'j1' is constrained twice");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - joint_constraints: [{joint_name: j1, position: 1, "
                         "tolerance_above: -0.1}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].joint_constraints[0].tolerance_above "
            "(line 3): must be >= 0, got '-0.1'");
  EXPECT_EQ(RequestError("group_name: arm\n" + goal +
                         "path_constraints: {orientation_constraints: [{link_name: l}]}\n"),
            "moveit request 'r.yaml': path_constraints.orientation_constraints (line 3): path "
            "constraints are not supported, got [{link_name: l}]");
  EXPECT_EQ(RequestError("group_name: arm\n" + goal + "max_velocity_scaling_factor: 2\n"),
            "moveit request 'r.yaml': max_velocity_scaling_factor (line 3): must be in [0, 1], "
            "got '2'");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - orientation_constraints: [{link_name: l, orientation: [0, 0, 0, "
                         "0]}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].orientation_constraints[0].orientation "
            "(line 3): zero quaternion [0, 0, 0, 0] (expected [x, y, z, w] with a non-zero norm)");
  EXPECT_EQ(RequestError("group_name: arm\ngoal_constraints:\n"
                         "  - position_constraints: [{link_name: l}]\n"),
            "moveit request 'r.yaml': goal_constraints[0].position_constraints[0]."
            "constraint_region (line 3): missing (the region the link's point must reach)");
  EXPECT_EQ(RequestError("group_name: arm\n" + goal +
                         "start_state: {joint_state: {name: [a], position: [1, 2]}}\n"),
            "moveit request 'r.yaml': start_state.joint_state.position (line 3): 2 values for "
            "1 names in 'name': [a]");
  EXPECT_EQ(RequestError(""), "moveit request 'r.yaml': document: expected a map, got null");
}

// Never a crash: every prefix of a real scene and request, and copies with one character
// replaced by YAML punctuation, either parse or give a message that names the text.
TEST(MoveItSceneErrorsTest, DamagedFilesGiveMessagesNotCrashes) {
  const std::string dir = kMbmDir + "/table_pick/";
  if (!std::filesystem::is_directory(dir))
    GTEST_SKIP() << "no MotionBenchMaker problems at " << dir;
  int refused = 0;
  for (const char* file : {"scene0001.yaml", "request0001.yaml"}) {
    std::ifstream in(dir + file);
    const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    ASSERT_FALSE(text.empty()) << file;
    const bool is_scene = std::string(file).starts_with("scene");
    auto check = [&](const std::string& damaged) {
      const absl::Status status = is_scene ? ParseMoveItScene(damaged, "d.yaml").status()
                                           : ParseMoveItRequest(damaged, "d.yaml").status();
      if (status.ok()) return;
      ++refused;
      EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << status;
      EXPECT_TRUE(absl::StartsWith(
          status.message(), is_scene ? "moveit scene 'd.yaml': " : "moveit request 'd.yaml': "))
          << status;
    };
    for (size_t length = 0; length < text.size(); length += 11) check(text.substr(0, length));
    const std::string punctuation = ":[]{}-,#&*!|>'\"%@`x0.";
    for (size_t i = 0; i < text.size(); i += 7) {
      std::string damaged = text;
      damaged[i] = punctuation[i % punctuation.size()];
      check(damaged);
    }
  }
  EXPECT_GT(refused, 100);
}

// An arm (j1, j2 on the chain to link_2) with a prismatic finger on link_1, off the chain.
constexpr char kArmWithFinger[] = R"xml(
<robot name="fingered">
  <link name="base_link"/>
  <link name="link_1"/>
  <link name="link_2"/>
  <link name="finger_link"/>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link_1"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link_1"/><child link="link_2"/><origin xyz="0.4 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" effort="1" velocity="1"/>
  </joint>
  <joint name="finger" type="prismatic">
    <parent link="link_1"/><child link="finger_link"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.04" effort="1" velocity="1"/>
  </joint>
  <joint name="bolted" type="fixed">
    <parent link="link_2"/><child link="tool"/>
  </joint>
  <link name="tool"/>
</robot>
)xml";

TEST(SplitJointValuesTest, PlannedInOrderHeldApartUnknownRefused) {
  model::LoadOptions options;
  options.tip_link = "link_2";
  absl::StatusOr<model::RobotModel> robot =
      model::RobotModel::LoadUrdfString(kArmWithFinger, "/tmp", options);
  ASSERT_TRUE(robot.ok()) << robot.status();
  ASSERT_EQ(robot->joint_names(), (std::vector<std::string>{"j1", "j2"}));

  absl::StatusOr<SplitJoints> split =
      SplitJointValues(*robot, {{"j2", 0.2}, {"finger", 0.065}, {"j1", 0.1}}, "start");
  ASSERT_TRUE(split.ok()) << split.status();
  EXPECT_EQ(split->q, Eigen::Vector2d(0.1, 0.2));
  EXPECT_THAT(split->held, ElementsAre(Pair("finger", 0.065)));  // beyond its limit: kept

  EXPECT_EQ(SplitJointValues(*robot, {{"j2", 0.2}, {"finger", 0}}, "start").status().message(),
            "start: no value for planned joint 'j1'");
  EXPECT_EQ(SplitJointValues(*robot, {{"finger", 0}}, "goal").status().message(),
            "goal: no value for planned joints 'j1', 'j2'");
  EXPECT_EQ(SplitJointValues(*robot, {{"j1", 0}, {"j2", 0}, {"bolted", 0}, {"j9", 1}}, "start")
                .status()
                .message(),
            "start: joints 'bolted', 'j9' are not a movable joint of robot 'fingered'");
  EXPECT_EQ(SplitJointValues(*robot, {{"j1", 0}, {"j2", 0}, {"j9", 1}}, "start").status().code(),
            absl::StatusCode::kInvalidArgument);
}

// What every problem of a family holds.
struct Family {
  const char* name;
  size_t objects;
};
constexpr Family kFamilies[] = {{"bookshelf_small", 7},
                                {"bookshelf_tall", 15},
                                {"bookshelf_thin", 21},
                                {"box", 7},
                                {"table_pick", 12}};
constexpr int kProblemsPerFamily = 100;

TEST(MotionBenchMakerTest, EveryProblemOfTheSharedFamiliesParses) {
  if (!std::filesystem::is_directory(kMbmDir)) {
    GTEST_SKIP() << "no MotionBenchMaker problems at " << kMbmDir;
  }
  const std::vector<std::string> arm = {"panda_joint1", "panda_joint2", "panda_joint3",
                                        "panda_joint4", "panda_joint5", "panda_joint6",
                                        "panda_joint7"};
  int parsed = 0;
  for (const Family& family : kFamilies) {
    for (int i = 1; i <= kProblemsPerFamily; ++i) {
      const std::string dir = absl::StrCat(kMbmDir, "/", family.name, "/");
      const std::string scene_path = absl::StrFormat("%sscene%04d.yaml", dir, i);
      const std::string request_path = absl::StrFormat("%srequest%04d.yaml", dir, i);
      SCOPED_TRACE(scene_path);
      absl::StatusOr<MoveItScene> scene = LoadMoveItSceneFile(scene_path);
      ASSERT_TRUE(scene.ok()) << scene.status();
      absl::StatusOr<MoveItRequest> request = LoadMoveItRequestFile(request_path);
      ASSERT_TRUE(request.ok()) << request.status();

      // One primitive per object, each in the planning frame, with a positive size.
      ASSERT_EQ(scene->scene.objects.size(), family.objects);
      ASSERT_EQ(scene->objects.size(), family.objects);
      EXPECT_TRUE(scene->scene.attached.empty());
      for (const MoveItObject& object : scene->objects) {
        EXPECT_EQ(object.frame_id, "");
        EXPECT_THAT(object.shapes, ElementsAre(object.id));
      }
      for (const Object& object : scene->scene.objects) {
        EXPECT_TRUE(std::holds_alternative<geometry::Box>(object.geometry.shape) ||
                    std::holds_alternative<geometry::Cylinder>(object.geometry.shape))
            << object.name;
        EXPECT_TRUE(object.geometry.X_FG.linear().isUnitary(1e-9)) << object.name;
        EXPECT_LT(object.geometry.X_FG.translation().norm(), 3.0) << object.name;
      }
      EXPECT_EQ(scene->robot_model_name, "panda");
      EXPECT_EQ(scene->joint_positions.size(), 9u);
      ASSERT_EQ(scene->multi_dof_joint_poses.count("virtual_joint"), 1u);
      EXPECT_TRUE(
          scene->multi_dof_joint_poses.at("virtual_joint").isApprox(Eigen::Isometry3d::Identity()));
      EXPECT_EQ(scene->allowed_collisions.entry_names.size(), 11u);
      EXPECT_TRUE(IsCollisionAllowed(scene->allowed_collisions, "panda_hand", "panda_leftfinger"));
      EXPECT_FALSE(IsCollisionAllowed(scene->allowed_collisions, "panda_link0", "panda_hand"));

      EXPECT_EQ(request->group_name, "panda_arm");
      EXPECT_FALSE(request->start_is_diff);
      EXPECT_EQ(request->start_joint_positions.at("panda_finger_joint1"), 0.065);
      EXPECT_EQ(request->start_joint_positions.at("panda_finger_joint2"), 0.065);
      EXPECT_EQ(request->start_joint_positions.size(), 9u);
      ASSERT_EQ(request->goals.size(), 1u);
      ASSERT_EQ(request->goals[0].joint_positions.size(), 7u);
      for (const std::string& joint : arm) {
        EXPECT_EQ(request->goals[0].joint_positions.count(joint), 1u) << joint;
      }
      EXPECT_TRUE(request->goals[0].position.empty());
      ++parsed;
    }
  }
  EXPECT_EQ(parsed, 500);
}

TEST(MotionBenchMakerTest, PandaStartAndGoalSplitIntoArmAndHeldFingers) {
  const std::string urdf = kRobotsDir + "/moveit_resources_panda_description/urdf/panda.urdf";
  const std::string problem = kMbmDir + "/box/";
  if (!std::filesystem::exists(urdf) || !std::filesystem::is_directory(problem)) {
    GTEST_SKIP() << "no Panda at " << urdf << " or no problems at " << problem;
  }
  model::LoadOptions options;
  options.package_paths = {kRobotsDir};
  options.tip_link = "panda_link8";
  absl::StatusOr<model::RobotModel> panda = model::RobotModel::LoadUrdfFile(urdf, options);
  ASSERT_TRUE(panda.ok()) << panda.status();
  absl::StatusOr<MoveItScene> scene = LoadMoveItSceneFile(problem + "scene0001.yaml");
  absl::StatusOr<MoveItRequest> request = LoadMoveItRequestFile(problem + "request0001.yaml");
  ASSERT_TRUE(scene.ok()) << scene.status();
  ASSERT_TRUE(request.ok()) << request.status();

  absl::StatusOr<SplitJoints> start =
      SplitJointValues(*panda, StartJointValues(*scene, *request), "start");
  ASSERT_TRUE(start.ok()) << start.status();
  EXPECT_TRUE(
      start->q.isApprox((Eigen::VectorXd(7) << 0, -0.785, 0, -2.356, 0, 1.571, 0.785).finished()));
  EXPECT_THAT(start->held,
              ElementsAre(Pair("panda_finger_joint1", 0.065), Pair("panda_finger_joint2", 0.065)));

  absl::StatusOr<SplitJoints> goal =
      SplitJointValues(*panda, request->goals[0].joint_positions, "goal");
  ASSERT_TRUE(goal.ok()) << goal.status();
  EXPECT_EQ(goal->q[0], 0.4534448383669427);
  EXPECT_EQ(goal->q[6], -0.1898611792470702);
  EXPECT_TRUE(goal->held.empty());
}

}  // namespace
}  // namespace vrc::scene
