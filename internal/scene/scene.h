// The workspace: fixed objects in the world and objects attached to robot links (a carried box).
//
// YAML format (documented in the README):
//   objects:
//     - name: table                     # unique among objects and attached objects
//       type: box                       # box | cylinder | sphere | mesh
//       size: [1.2, 0.8, 0.05]          # box: full edge lengths (m)
//       pose: {xyz: [0.5, 0, -0.025], rpy: [0, 0, 0]}   # X_WO; optional, identity by default
//     - {name: post, type: cylinder, radius: 0.05, length: 0.4, pose: {xyz: [0.4, 0, 0.2]}}
//     - {name: ball, type: sphere, radius: 0.1}
//     - {name: part, type: mesh, file: part.stl, scale: [0.001, 0.001, 0.001]}  # relative to YAML
//   attached:                           # optional; carried objects, pose in the link frame
//     - {name: carried_box, link: tool, type: box, size: [0.1, 0.1, 0.1],
//        pose: {xyz: [0, 0, 0.05]}, touch_links: [tool]}  # links it may touch
#pragma once

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/geometry/geometry.h"

namespace vrc::scene {

struct Object {
  std::string name;
  geometry::Geometry geometry;  // X_FG is X_WO: the object in the world
};

struct AttachedObject {
  std::string name;
  std::string link;                      // robot link it moves with
  geometry::Geometry geometry;           // X_FG is X_LO: in that link's frame
  std::vector<std::string> touch_links;  // robot links allowed to touch it (its own link always)
};

struct Scene {
  std::vector<Object> objects;
  std::vector<AttachedObject> attached;
};

// Parses the YAML text; mesh files resolve against `base_dir`. Errors: INVALID_ARGUMENT naming the
// object (by index and name) and the bad field: unknown type, missing or non-positive size, NaN,
// duplicate name, malformed YAML (with line); NOT_FOUND for a missing mesh file.
absl::StatusOr<Scene> ParseScene(const std::string& yaml_text, const std::string& base_dir);
// Reads and parses a file; messages name the file.
absl::StatusOr<Scene> LoadSceneFile(const std::string& path);

// SHA-256 over the scene's content (names, shapes, poses, attachments), independent of file
// names and of YAML formatting.
std::string SceneHash(const Scene& scene);

// Total triangles of the scene's mesh objects.
int TriangleCount(const Scene& scene);

}  // namespace vrc::scene
