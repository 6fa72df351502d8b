#include "internal/geometry/geometry.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <numbers>
#include <string>

namespace vrc::geometry {
namespace {

using ::testing::HasSubstr;

std::string TempPath(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(::testing::TempDir()) /
                                    ("vrc_geometry_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  return (dir / name).string();
}

// A unit cube [0,1]^3 with outward counter-clockwise triangles.
TriangleMesh UnitCube() {
  TriangleMesh m;
  for (int i = 0; i < 8; ++i) m.vertices.emplace_back(i & 1, (i >> 1) & 1, (i >> 2) & 1);
  m.triangles = {{0, 2, 1}, {1, 2, 3}, {4, 5, 6}, {5, 7, 6}, {0, 1, 4}, {1, 5, 4},
                 {2, 6, 3}, {3, 6, 7}, {0, 4, 2}, {2, 4, 6}, {1, 3, 5}, {3, 7, 5}};
  return m;
}

double SignedVolume(const TriangleMesh& m) {
  double v = 0;
  for (const Eigen::Vector3i& t : m.triangles) {
    v += m.vertices[t[0]].dot(m.vertices[t[1]].cross(m.vertices[t[2]])) / 6;
  }
  return v;
}

Eigen::AlignedBox3d Bounds(const TriangleMesh& m) {
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& v : m.vertices) box.extend(v);
  return box;
}

TEST(GeometryTest, UnitCubeFixtureIsOutward) { EXPECT_NEAR(SignedVolume(UnitCube()), 1.0, 1e-12); }

TEST(GeometryTest, StlRoundTrip) {
  const std::string path = TempPath("cube.stl");
  ASSERT_TRUE(WriteBinaryStl(path, UnitCube()).ok());
  absl::StatusOr<std::shared_ptr<const TriangleMesh>> mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ((*mesh)->triangles.size(), 12u);
  EXPECT_EQ((*mesh)->vertices.size(), 8u);  // identical vertices joined
  EXPECT_NEAR(SignedVolume(**mesh), 1.0, 1e-6);
  const Eigen::AlignedBox3d box = Bounds(**mesh);
  EXPECT_TRUE(box.min().isApprox(Eigen::Vector3d::Zero(), 1e-6));
  EXPECT_TRUE(box.max().isApprox(Eigen::Vector3d::Ones(), 1e-6));
}

TEST(GeometryTest, LoadScalesPerAxis) {
  const std::string path = TempPath("cube_scaled.stl");
  ASSERT_TRUE(WriteBinaryStl(path, UnitCube()).ok());
  auto mesh = LoadMesh(path, Eigen::Vector3d(2, 3, 0.5));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  const Eigen::AlignedBox3d box = Bounds(**mesh);
  EXPECT_TRUE(box.max().isApprox(Eigen::Vector3d(2, 3, 0.5), 1e-6)) << box.max().transpose();
  EXPECT_NEAR(SignedVolume(**mesh), 3.0, 1e-6);
}

TEST(GeometryTest, MirroringScaleKeepsTrianglesOutward) {
  const std::string path = TempPath("cube_mirrored.stl");
  ASSERT_TRUE(WriteBinaryStl(path, UnitCube()).ok());
  auto mesh = LoadMesh(path, Eigen::Vector3d(-1, 1, 1));
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_NEAR(SignedVolume(**mesh), 1.0, 1e-6);
}

TEST(GeometryTest, ObjSubMeshesAreMerged) {
  const std::string path = TempPath("two.obj");
  {
    std::ofstream out(path);
    out << "o first\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"
        << "o second\nv 0 0 5\nv 1 0 5\nv 1 1 5\nv 0 1 5\nf 4 5 6 7\n";
  }
  auto mesh = LoadMesh(path);
  ASSERT_TRUE(mesh.ok()) << mesh.status();
  EXPECT_EQ((*mesh)->triangles.size(), 3u);  // the quad is triangulated
  EXPECT_NEAR(Bounds(**mesh).max().z(), 5.0, 1e-12);
}

TEST(GeometryTest, MissingFileIsNotFound) {
  auto mesh = LoadMesh("/nonexistent/dir/part.stl");
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(mesh.status().message(), HasSubstr("/nonexistent/dir/part.stl"));
}

TEST(GeometryTest, GarbageFileIsInvalidArgument) {
  const std::string path = TempPath("garbage.stl");
  {
    std::ofstream out(path, std::ios::binary);
    out << "this is not a mesh at all \x01\x02\x03";
  }
  auto mesh = LoadMesh(path);
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("garbage.stl"));
}

// The bytes of a file load as the file does, bit for bit (STL and OBJ, scaled and mirrored).
TEST(GeometryTest, MemoryLoadsAsTheFile) {
  const std::string stl = TempPath("cube_memory.stl");
  ASSERT_TRUE(WriteBinaryStl(stl, UnitCube()).ok());
  const std::string obj = TempPath("quad_memory.obj");
  {
    std::ofstream out(obj);
    out << "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n";
  }
  for (const std::string& path : {stl, obj}) {
    std::ifstream in(path, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    for (const Eigen::Vector3d& scale : {Eigen::Vector3d(1, 1, 1), Eigen::Vector3d(-0.5, 2, 3)}) {
      auto file = LoadMesh(path, scale);
      auto memory =
          LoadMeshFromMemory(bytes, "package://p/" + path.substr(path.rfind('/') + 1), scale);
      ASSERT_TRUE(file.ok()) << file.status();
      ASSERT_TRUE(memory.ok()) << memory.status();
      EXPECT_EQ((*memory)->vertices, (*file)->vertices) << path;
      EXPECT_EQ((*memory)->triangles, (*file)->triangles) << path;
    }
  }
}

TEST(GeometryTest, BadBytesAreInvalidArgumentNamingTheSource) {
  for (const std::string& bytes : {std::string(), std::string("this is not a mesh \x01\x02")}) {
    auto mesh = LoadMeshFromMemory(bytes, "package://p/meshes/part.stl");
    ASSERT_FALSE(mesh.ok());
    EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(mesh.status().message(), HasSubstr("mesh 'package://p/meshes/part.stl'"));
  }
}

TEST(GeometryTest, ZeroScaleIsInvalidArgument) {
  const std::string path = TempPath("cube_zero.stl");
  ASSERT_TRUE(WriteBinaryStl(path, UnitCube()).ok());
  auto mesh = LoadMesh(path, Eigen::Vector3d(1, 0, 1));
  ASSERT_FALSE(mesh.ok());
  EXPECT_EQ(mesh.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(mesh.status().message(), HasSubstr("scale"));
}

TEST(GeometryTest, WriteToBadPathIsInternal) {
  absl::Status status = WriteBinaryStl("/nonexistent/dir/out.stl", UnitCube());
  EXPECT_EQ(status.code(), absl::StatusCode::kInternal);
  EXPECT_THAT(status.message(), HasSubstr("/nonexistent/dir/out.stl"));
}

TEST(GeometryTest, PaddedBox) {
  const Shape padded = Padded(Box{Eigen::Vector3d(1, 2, 3)}, 0.1);
  ASSERT_TRUE(std::holds_alternative<Box>(padded));
  EXPECT_TRUE(std::get<Box>(padded).size.isApprox(Eigen::Vector3d(1.2, 2.2, 3.2)));
}

TEST(GeometryTest, PaddedSphere) {
  const Shape padded = Padded(Sphere{0.5}, 0.1);
  ASSERT_TRUE(std::holds_alternative<Sphere>(padded));
  EXPECT_DOUBLE_EQ(std::get<Sphere>(padded).radius, 0.6);
}

TEST(GeometryTest, PaddedCylinder) {
  const Shape padded = Padded(Cylinder{0.5, 2.0}, 0.1);
  ASSERT_TRUE(std::holds_alternative<Cylinder>(padded));
  EXPECT_DOUBLE_EQ(std::get<Cylinder>(padded).radius, 0.6);
  EXPECT_DOUBLE_EQ(std::get<Cylinder>(padded).length, 2.2);
}

TEST(GeometryTest, PaddedMeshMovesVerticesOutward) {
  auto cube = std::make_shared<TriangleMesh>(UnitCube());
  const Shape padded = Padded(Mesh{"cube", cube}, 0.1);
  ASSERT_TRUE(std::holds_alternative<Mesh>(padded));
  const TriangleMesh& out = *std::get<Mesh>(padded).mesh;
  ASSERT_EQ(out.vertices.size(), 8u);
  const Eigen::Vector3d centre(0.5, 0.5, 0.5);
  for (size_t i = 0; i < out.vertices.size(); ++i) {
    const Eigen::Vector3d moved = out.vertices[i] - cube->vertices[i];
    EXPECT_NEAR(moved.norm(), 0.1, 1e-12);
    // Every corner moves away from the centre (the area-weighted normal points outward).
    EXPECT_GT(moved.dot(cube->vertices[i] - centre), 0);
  }
  EXPECT_GT(SignedVolume(out), 1.0);
  // The input is shared and must stay untouched.
  EXPECT_EQ(cube->vertices[7], Eigen::Vector3d(1, 1, 1));
}

TEST(GeometryTest, ZeroPaddingIsIdentity) {
  const Shape padded = Padded(Sphere{0.5}, 0.0);
  EXPECT_DOUBLE_EQ(std::get<Sphere>(padded).radius, 0.5);
}

TEST(GeometryTest, KindAndTriangleCount) {
  auto cube = std::make_shared<TriangleMesh>(UnitCube());
  EXPECT_STREQ(ShapeKind(Box{Eigen::Vector3d::Ones()}), "box");
  EXPECT_STREQ(ShapeKind(Sphere{1}), "sphere");
  EXPECT_STREQ(ShapeKind(Cylinder{1, 1}), "cylinder");
  EXPECT_STREQ(ShapeKind(Mesh{"x", cube}), "mesh");
  EXPECT_EQ(TriangleCount(Mesh{"x", cube}), 12);
  EXPECT_EQ(TriangleCount(Box{Eigen::Vector3d::Ones()}), 0);
}

std::string HashOf(const Geometry& g) {
  Sha256 hash;
  HashGeometry(g, &hash);
  return hash.HexDigest();
}

TEST(GeometryTest, HashCoversContentNotSource) {
  auto cube = std::make_shared<TriangleMesh>(UnitCube());
  const Geometry a{Mesh{"a.stl", cube}};
  const Geometry b{Mesh{"elsewhere/b.stl", std::make_shared<TriangleMesh>(UnitCube())}};
  EXPECT_EQ(HashOf(a), HashOf(b));

  auto moved = std::make_shared<TriangleMesh>(UnitCube());
  moved->vertices[3].x() += 1e-9;
  EXPECT_NE(HashOf(a), HashOf(Geometry{Mesh{"a.stl", moved}}));

  Geometry shifted = a;
  shifted.X_FG.translation().z() = 0.01;
  EXPECT_NE(HashOf(a), HashOf(shifted));

  EXPECT_NE(HashOf(Geometry{Sphere{1}}), HashOf(Geometry{Sphere{1.001}}));
  EXPECT_NE(HashOf(Geometry{Cylinder{1, 2}}), HashOf(Geometry{Cylinder{2, 1}}));
  // Same numbers, different kind.
  EXPECT_NE(HashOf(Geometry{Box{Eigen::Vector3d(1, 1, 1)}}), HashOf(Geometry{Sphere{1}}));
}

TEST(GeometryTest, PoseFromXyzRpyFollowsUrdfConvention) {
  const double a = 0.3, b = -0.7, c = 1.1;
  const Eigen::Isometry3d X = PoseFromXyzRpy(Eigen::Vector3d(1, 2, 3), Eigen::Vector3d(a, b, c));
  const Eigen::Matrix3d Rx = Eigen::AngleAxisd(a, Eigen::Vector3d::UnitX()).toRotationMatrix();
  const Eigen::Matrix3d Ry = Eigen::AngleAxisd(b, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d Rz = Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  EXPECT_TRUE(X.linear().isApprox(Rz * Ry * Rx, 1e-14));
  EXPECT_EQ(X.translation(), Eigen::Vector3d(1, 2, 3));
  // Pure yaw of 90 degrees maps x onto y.
  const Eigen::Isometry3d Y =
      PoseFromXyzRpy(Eigen::Vector3d::Zero(), Eigen::Vector3d(0, 0, std::numbers::pi / 2));
  EXPECT_TRUE((Y.linear() * Eigen::Vector3d::UnitX()).isApprox(Eigen::Vector3d::UnitY(), 1e-14));
}

TEST(GeometryTest, RpyRoundTrip) {
  for (double roll : {-3.0, -1.0, 0.0, 0.4, 2.9}) {
    for (double pitch : {-1.5, -0.3, 0.0, 0.8, 1.5}) {
      for (double yaw : {-2.5, 0.0, 1.2, 3.1}) {
        const Eigen::Vector3d rpy(roll, pitch, yaw);
        const Eigen::Vector3d back =
            RpyFromRotation(PoseFromXyzRpy(Eigen::Vector3d::Zero(), rpy).linear());
        EXPECT_TRUE(back.isApprox(rpy, 1e-12)) << rpy.transpose() << " -> " << back.transpose();
      }
    }
  }
}

TEST(GeometryTest, RpyNearGimbalLockReproducesRotation) {
  const double pi = std::numbers::pi;
  for (double pitch : {pi / 2, -pi / 2, pi / 2 - 1e-9, -pi / 2 + 1e-9, pi / 2 - 1e-6}) {
    for (double roll : {0.0, 0.7, -2.0}) {
      for (double yaw : {0.0, 1.3, -0.4}) {
        const Eigen::Matrix3d R =
            PoseFromXyzRpy(Eigen::Vector3d::Zero(), Eigen::Vector3d(roll, pitch, yaw)).linear();
        const Eigen::Vector3d rpy = RpyFromRotation(R);
        EXPECT_TRUE(rpy.allFinite());
        EXPECT_LE(std::abs(rpy.y()), pi / 2);
        EXPECT_NEAR(rpy.y(), pitch, 1e-6);
        const Eigen::Matrix3d back = PoseFromXyzRpy(Eigen::Vector3d::Zero(), rpy).linear();
        EXPECT_LT((back - R).norm(), 1e-12)
            << "roll " << roll << " pitch " << pitch << " yaw " << yaw;
      }
    }
  }
}

}  // namespace
}  // namespace vrc::geometry
