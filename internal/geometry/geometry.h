// Shapes and triangle meshes shared by the robot model and the workspace scene.
//
// Frames: a Geometry is placed in some frame F (a robot link, or the world) by X_FG. Lengths are
// metres. Poses written as six numbers use URDF's convention: x, y, z, then roll, pitch, yaw about
// the fixed x, y, z axes (R = Rz(yaw) * Ry(pitch) * Rx(roll)).
#pragma once

#include <Eigen/Geometry>
#include <memory>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/common/sha256.h"

namespace vrc::geometry {

// An indexed triangle mesh in its own frame. Immutable once loaded; share it by pointer.
struct TriangleMesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<Eigen::Vector3i> triangles;  // indices into `vertices`, counter-clockwise outward
};

struct Box {
  Eigen::Vector3d size;  // full edge lengths along x, y, z, centred on the frame origin
};
struct Sphere {
  double radius;
};
struct Cylinder {
  double radius;
  double length;  // along z, centred on the frame origin
};
struct Mesh {
  std::string source;  // the file it came from (for messages); not part of the content hash
  std::shared_ptr<const TriangleMesh> mesh;
};
using Shape = std::variant<Box, Sphere, Cylinder, Mesh>;

struct Geometry {
  Shape shape;
  Eigen::Isometry3d X_FG = Eigen::Isometry3d::Identity();
};

// Loads any mesh format assimp reads (STL, OBJ, DAE, PLY, ...), all its sub-meshes merged, node
// transforms applied, scaled per axis by `scale`. Collada's up-axis is honoured as written in the
// file. Errors: NOT_FOUND when the file does not exist, INVALID_ARGUMENT (naming the file) when it
// does not parse or holds no triangles.
absl::StatusOr<std::shared_ptr<const TriangleMesh>> LoadMesh(
    const std::string& path, const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());
// As LoadMesh, for a file's bytes in memory: the same importer settings, so the same bytes give the
// same mesh, bit for bit. `name` (the file name or URI it came from) names it in messages and its
// extension tells assimp the format (".stl", ".dae", ...). Errors: INVALID_ARGUMENT naming `name`
// when the bytes are empty, do not parse, or hold no triangles (assimp's exceptions are caught).
absl::StatusOr<std::shared_ptr<const TriangleMesh>> LoadMeshFromMemory(
    std::string_view bytes, const std::string& name,
    const Eigen::Vector3d& scale = Eigen::Vector3d::Ones());

// Writes a binary STL file. Errors: INTERNAL when the file cannot be written.
absl::Status WriteBinaryStl(const std::string& path, const TriangleMesh& mesh);

// The shape grown outwards by `padding_m` (>= 0): exact for box, sphere and cylinder; a mesh's
// vertices move along their area-weighted normals, as MoveIt's geometric_shapes pads meshes.
Shape Padded(const Shape& shape, double padding_m);

// Number of triangles the shape would have as a mesh (primitives count 0: they stay primitives).
int TriangleCount(const Shape& shape);

// Human-readable kind: "box", "sphere", "cylinder", "mesh".
const char* ShapeKind(const Shape& shape);

// Feeds the shape's content (kind, dimensions, mesh vertices and triangles, pose) to `hash`.
void HashGeometry(const Geometry& geometry, Sha256* hash);

// Pose from x, y, z, roll, pitch, yaw (URDF convention, see the top of this file).
Eigen::Isometry3d PoseFromXyzRpy(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy);
// Inverse of PoseFromXyzRpy: roll, pitch, yaw of a rotation (pitch in [-pi/2, pi/2]).
Eigen::Vector3d RpyFromRotation(const Eigen::Matrix3d& R);

}  // namespace vrc::geometry
