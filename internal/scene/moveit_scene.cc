#include "internal/scene/moveit_scene.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "internal/common/file.h"
#include "internal/common/status_macros.h"
#include "internal/scene/yaml_errors.h"

namespace vrc::scene {
namespace {

using internal::LineOf;

// A node and the key path that leads to it. `node` may be undefined (a missing key); `anchor` is
// then the nearest defined ancestor, whose line the messages give. `object` is the id of the
// collision object being read, named in messages.
struct At {
  YAML::Node node;
  YAML::Node anchor;
  std::string path;
  std::string object;

  bool present() const { return node.IsDefined() && !node.IsNull(); }
};

At Root(const YAML::Node& root) { return At{root, root, "", ""}; }

// The child `key` of a map; an undefined (but valid) node when `at` is not a map or has no such
// key. yaml-cpp returns an invalid "zombie" node for a missing key, on which most calls throw, and
// its Node::operator= rebinds the document's own nodes: nodes here are only ever copy-constructed.
YAML::Node Lookup(const YAML::Node& map, const char* key) {
  if (!map.IsDefined() || !map.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
  const YAML::Node child = map[key];
  if (!child.IsDefined()) return YAML::Node(YAML::NodeType::Undefined);
  return child;
}

At Child(const At& at, const char* key) {
  return At{Lookup(at.node, key), at.node.IsDefined() ? at.node : at.anchor,
            at.path.empty() ? key : absl::StrCat(at.path, ".", key), at.object};
}

At Element(const At& at, size_t i) {
  return At{at.node[i], at.node, absl::StrCat(at.path, "[", i, "]"), at.object};
}

// The node as it was written, on one line, for messages.
std::string Show(const YAML::Node& node) {
  if (!node.IsDefined()) return "nothing";
  if (node.IsNull()) return "null";
  if (node.IsScalar()) return absl::StrCat("'", node.Scalar(), "'");
  YAML::Emitter out;
  out.SetMapFormat(YAML::Flow);
  out.SetSeqFormat(YAML::Flow);
  out << node;
  std::string text = out.c_str();
  if (text.size() > 120) text = absl::StrCat(text.substr(0, 117), "...");
  return text;
}

absl::Status Fail(const At& at, absl::string_view problem) {
  const std::string line = LineOf(at.node.IsDefined() ? at.node : at.anchor);
  std::string where = at.path.empty() ? "document" : at.path;
  if (!at.object.empty()) {
    // " (line 7)" -> " (line 7, object 'Can1')"
    if (line.empty()) {
      absl::StrAppend(&where, " (object '", at.object, "')");
    } else {
      absl::StrAppend(&where, line.substr(0, line.size() - 1), ", object '", at.object, "')");
    }
  } else {
    absl::StrAppend(&where, line);
  }
  return absl::InvalidArgumentError(absl::StrCat(where, ": ", problem));
}

absl::Status ExpectMap(const At& at) {
  if (!at.node.IsMap()) return Fail(at, absl::StrCat("expected a map, got ", Show(at.node)));
  return absl::OkStatus();
}

// A list, or no list at all (an absent or null key: the ROS default, empty). Returns its size.
absl::StatusOr<size_t> ListSize(const At& at) {
  if (!at.present()) return 0;
  if (!at.node.IsSequence()) return Fail(at, absl::StrCat("expected a list, got ", Show(at.node)));
  return at.node.size();
}

// Calls `read` on each element of a list of maps (an absent list is empty).
template <typename Read>
absl::Status ForEachMap(const At& list, Read read) {
  VRC_ASSIGN_OR_RETURN(const size_t n, ListSize(list));
  for (size_t i = 0; i < n; ++i) {
    const At at = Element(list, i);
    VRC_RETURN_IF_ERROR(ExpectMap(at));
    VRC_RETURN_IF_ERROR(read(at));
  }
  return absl::OkStatus();
}

absl::StatusOr<double> Number(const At& at) {
  if (!at.node.IsDefined()) return Fail(at, "missing (expected a number)");
  if (!at.node.IsScalar()) return Fail(at, absl::StrCat("expected a number, got ", Show(at.node)));
  double value = 0;
  if (!YAML::convert<double>::decode(at.node, value)) {
    return Fail(at, absl::StrCat("expected a number, got ", Show(at.node)));
  }
  if (!std::isfinite(value)) {
    return Fail(at, absl::StrCat("must be finite, got ", Show(at.node)));
  }
  return value;
}

absl::StatusOr<double> NumberOr(const At& at, double fallback) {
  if (!at.present()) return fallback;
  return Number(at);
}

absl::StatusOr<double> NonNegativeOr(const At& at, double fallback) {
  VRC_ASSIGN_OR_RETURN(const double value, NumberOr(at, fallback));
  if (value < 0) return Fail(at, absl::StrCat("must be >= 0, got ", Show(at.node)));
  return value;
}

absl::StatusOr<int> IntegerOr(const At& at, int fallback) {
  if (!at.present()) return fallback;
  int value = 0;
  if (!at.node.IsScalar() || !YAML::convert<int>::decode(at.node, value)) {
    return Fail(at, absl::StrCat("expected an integer, got ", Show(at.node)));
  }
  return value;
}

absl::StatusOr<bool> Bool(const At& at) {
  bool value = false;
  if (!at.node.IsScalar() || !YAML::convert<bool>::decode(at.node, value)) {
    return Fail(at, absl::StrCat("expected true or false, got ", Show(at.node)));
  }
  return value;
}

// A string; "" when absent.
absl::StatusOr<std::string> StringOr(const At& at) {
  if (!at.present()) return std::string();
  if (!at.node.IsScalar()) return Fail(at, absl::StrCat("expected a string, got ", Show(at.node)));
  return at.node.Scalar();
}

absl::StatusOr<std::string> NonEmptyString(const At& at, absl::string_view what) {
  if (!at.present()) return Fail(at, absl::StrCat("missing (expected ", what, ")"));
  VRC_ASSIGN_OR_RETURN(std::string value, StringOr(at));
  if (value.empty()) return Fail(at, absl::StrCat("expected ", what, ", got ''"));
  return value;
}

// `n` numbers from a list [a, b, ...] or, when `keys` is given, also from a map {x: a, ...}
// (absent keys are 0, the ROS default).
absl::StatusOr<Eigen::VectorXd> Numbers(const At& at, int n, const char* const* keys) {
  Eigen::VectorXd v = Eigen::VectorXd::Zero(n);
  if (keys != nullptr && at.node.IsMap()) {
    for (int i = 0; i < n; ++i) {
      VRC_ASSIGN_OR_RETURN(v[i], NumberOr(Child(at, keys[i]), 0));
    }
    return v;
  }
  if (!at.node.IsSequence() || static_cast<int>(at.node.size()) != n) {
    const std::string layout =
        keys == nullptr ? "" : absl::StrCat(" [", absl::StrJoin(keys, keys + n, ", "), "]");
    return Fail(at, absl::StrCat("expected ", n, " numbers", layout, ", got ", Show(at.node)));
  }
  for (int i = 0; i < n; ++i) {
    VRC_ASSIGN_OR_RETURN(v[i], Number(Element(at, i)));
  }
  return v;
}

constexpr const char* kXyz[] = {"x", "y", "z"};
constexpr const char* kXyzw[] = {"x", "y", "z", "w"};

// geometry_msgs/Point or Vector3; absent: zero.
absl::StatusOr<Eigen::Vector3d> Point(const At& at) {
  if (!at.present()) return Eigen::Vector3d::Zero();
  VRC_ASSIGN_OR_RETURN(const Eigen::VectorXd v, Numbers(at, 3, kXyz));
  return Eigen::Vector3d(v[0], v[1], v[2]);
}

// geometry_msgs/Quaternion, normalised. Absent: identity. Zero: refused unless `zero_is_identity`.
absl::StatusOr<Eigen::Quaterniond> Quaternion(const At& at, bool zero_is_identity) {
  if (!at.present()) return Eigen::Quaterniond::Identity();
  VRC_ASSIGN_OR_RETURN(const Eigen::VectorXd v, Numbers(at, 4, kXyzw));
  Eigen::Quaterniond q(v[3], v[0], v[1], v[2]);
  if (q.norm() == 0) {
    if (zero_is_identity) return Eigen::Quaterniond::Identity();
    return Fail(at, absl::StrCat("zero quaternion ", Show(at.node),
                                 " (expected [x, y, z, w] with a non-zero norm)"));
  }
  q.normalize();
  return q;
}

// A pose from its point and quaternion keys (`position` and `orientation` of a
// geometry_msgs/Pose, `translation` and `rotation` of a geometry_msgs/Transform).
absl::StatusOr<Eigen::Isometry3d> PoseFromKeys(const At& at, const char* point_key,
                                               const char* quaternion_key, bool zero_is_identity) {
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  VRC_ASSIGN_OR_RETURN(const Eigen::Vector3d p, Point(Child(at, point_key)));
  VRC_ASSIGN_OR_RETURN(const Eigen::Quaterniond q,
                       Quaternion(Child(at, quaternion_key), zero_is_identity));
  return Eigen::Isometry3d(Eigen::Translation3d(p) * q);
}

// geometry_msgs/Pose. Absent: identity.
absl::StatusOr<Eigen::Isometry3d> Pose(const At& at, bool zero_is_identity = false) {
  if (!at.present()) return Eigen::Isometry3d::Identity();
  return PoseFromKeys(at, "position", "orientation", zero_is_identity);
}

// geometry_msgs/Transform.
absl::StatusOr<Eigen::Isometry3d> Transform(const At& at) {
  return PoseFromKeys(at, "translation", "rotation", false);
}

// shape_msgs/SolidPrimitive -> a vrc shape. `type` is MoveIt's constant (1 box, 2 sphere,
// 3 cylinder, 4 cone) or its name.
absl::StatusOr<geometry::Shape> Primitive(const At& at) {
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  const At type_at = Child(at, "type");
  if (!type_at.node.IsDefined()) return Fail(type_at, "missing (box, sphere or cylinder)");
  if (!type_at.node.IsScalar()) {
    return Fail(type_at,
                absl::StrCat("expected box, sphere or cylinder, got ", Show(type_at.node)));
  }
  std::string type = absl::AsciiStrToLower(type_at.node.Scalar());
  if (type == "1") type = "box";
  if (type == "2") type = "sphere";
  if (type == "3") type = "cylinder";
  if (type == "4") type = "cone";
  if (type == "cone") {
    return Fail(type_at, absl::StrCat("primitive type ", Show(type_at.node),
                                      " (cone) is not supported: vrc has no cone geometry; give "
                                      "the cone as a mesh"));
  }
  int count = 0;
  const char* layout = "";
  if (type == "box") {
    count = 3;
    layout = "[x, y, z]";
  } else if (type == "sphere") {
    count = 1;
    layout = "[radius]";
  } else if (type == "cylinder") {
    count = 2;
    layout = "[height, radius]";
  } else {
    return Fail(type_at, absl::StrCat("unknown primitive type ", Show(type_at.node),
                                      " (box, sphere or cylinder)"));
  }
  const At dims_at = Child(at, "dimensions");
  if (!dims_at.node.IsSequence() || static_cast<int>(dims_at.node.size()) != count) {
    const std::string got = dims_at.node.IsSequence()
                                ? absl::StrCat(dims_at.node.size(), ": ", Show(dims_at.node))
                                : Show(dims_at.node);
    return Fail(dims_at,
                absl::StrCat("a ", type, " needs ", count, " dimensions ", layout, ", got ", got));
  }
  double d[3] = {0, 0, 0};
  for (int i = 0; i < count; ++i) {
    const At element = Element(dims_at, i);
    VRC_ASSIGN_OR_RETURN(d[i], Number(element));
    if (d[i] <= 0) return Fail(element, absl::StrCat("must be > 0, got ", Show(element.node)));
  }
  if (type == "box") return geometry::Box{Eigen::Vector3d(d[0], d[1], d[2])};
  if (type == "sphere") return geometry::Sphere{d[0]};
  return geometry::Cylinder{d[1], d[0]};  // radius, length (height)
}

// shape_msgs/Mesh: vertices (geometry_msgs/Point) and triangles ({vertex_indices: [a, b, c]}).
absl::StatusOr<geometry::Shape> MeshShape(const At& at, const std::string& source) {
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  auto mesh = std::make_shared<geometry::TriangleMesh>();
  const At vertices_at = Child(at, "vertices");
  VRC_ASSIGN_OR_RETURN(const size_t num_vertices, ListSize(vertices_at));
  for (size_t i = 0; i < num_vertices; ++i) {
    VRC_ASSIGN_OR_RETURN(const Eigen::VectorXd v, Numbers(Element(vertices_at, i), 3, kXyz));
    mesh->vertices.emplace_back(v[0], v[1], v[2]);
  }
  const At triangles_at = Child(at, "triangles");
  VRC_ASSIGN_OR_RETURN(const size_t num_triangles, ListSize(triangles_at));
  if (num_triangles == 0) return Fail(triangles_at, "a mesh needs at least one triangle");
  for (size_t i = 0; i < num_triangles; ++i) {
    const At element = Element(triangles_at, i);
    const At triangle = element.node.IsMap() ? Child(element, "vertex_indices") : element;
    if (!triangle.node.IsSequence() || triangle.node.size() != 3) {
      return Fail(triangle, absl::StrCat("expected 3 vertex indices, got ", Show(triangle.node)));
    }
    Eigen::Vector3i t;
    for (int k = 0; k < 3; ++k) {
      const At index = Element(triangle, k);
      long long value = -1;
      if (!index.node.IsScalar() || !YAML::convert<long long>::decode(index.node, value) ||
          value < 0 || value >= static_cast<long long>(num_vertices)) {
        return Fail(index, absl::StrCat("expected a vertex index in [0, ", num_vertices, "), got ",
                                        Show(index.node)));
      }
      t[k] = static_cast<int>(value);
    }
    mesh->triangles.push_back(t);
  }
  return geometry::Mesh{source, std::move(mesh)};
}

// `shapes` and `poses` lists of equal length (primitives/primitive_poses, meshes/mesh_poses),
// each shape placed at X_FO * pose.
absl::Status ShapeList(const At& parent, const char* shapes_key, const char* poses_key, bool meshes,
                       const Eigen::Isometry3d& X_FO, const std::string& source,
                       std::vector<geometry::Geometry>* out) {
  const At shapes_at = Child(parent, shapes_key);
  const At poses_at = Child(parent, poses_key);
  VRC_ASSIGN_OR_RETURN(const size_t num_shapes, ListSize(shapes_at));
  VRC_ASSIGN_OR_RETURN(const size_t num_poses, ListSize(poses_at));
  if (num_shapes != num_poses) {
    return Fail(poses_at, absl::StrCat(num_poses, " ", poses_key, " for ", num_shapes, " ",
                                       shapes_key, " (one pose per shape)"));
  }
  for (size_t i = 0; i < num_shapes; ++i) {
    const At shape_at = Element(shapes_at, i);
    geometry::Geometry g;
    if (meshes) {
      VRC_ASSIGN_OR_RETURN(g.shape, MeshShape(shape_at, absl::StrCat(source, ":", shape_at.path)));
    } else {
      VRC_ASSIGN_OR_RETURN(g.shape, Primitive(shape_at));
    }
    const At pose_at = Element(poses_at, i);
    if (!pose_at.node.IsMap()) {
      return Fail(pose_at, absl::StrCat("expected a pose {position, orientation}, got ",
                                        Show(pose_at.node)));
    }
    VRC_ASSIGN_OR_RETURN(const Eigen::Isometry3d X_OS, Pose(pose_at));
    g.X_FG = X_FO * X_OS;
    out->push_back(std::move(g));
  }
  return absl::OkStatus();
}

// Names already given to objects and to their shapes, across world and attached objects.
struct Names {
  std::set<std::string> ids;
  std::set<std::string> shapes;
};

// One moveit_msgs/CollisionObject: its info and its shapes (X_FG in its header frame).
absl::Status CollisionObject(At at, const std::string& source, Names* names, MoveItObject* info,
                             std::vector<geometry::Geometry>* shapes) {
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  VRC_ASSIGN_OR_RETURN(info->id, NonEmptyString(Child(at, "id"), "an object id"));
  at.object = info->id;
  if (!names->ids.insert(info->id).second) {
    return Fail(Child(at, "id"), absl::StrCat("duplicate object id '", info->id, "'"));
  }
  const At header = Child(at, "header");
  if (header.present()) VRC_RETURN_IF_ERROR(ExpectMap(header));
  VRC_ASSIGN_OR_RETURN(info->frame_id, StringOr(Child(header, "frame_id")));
  const At operation = Child(at, "operation");
  if (operation.present()) {
    std::string op =
        operation.node.IsScalar() ? absl::AsciiStrToUpper(operation.node.Scalar()) : "";
    if (op != "0" && op != "ADD") {
      return Fail(operation, absl::StrCat("operation ", Show(operation.node),
                                          " is not supported in a scene file (only ADD, 0)"));
    }
  }
  const At planes = Child(at, "planes");
  VRC_ASSIGN_OR_RETURN(const size_t num_planes, ListSize(planes));
  if (num_planes > 0) return Fail(planes, "plane shapes are not supported (no plane geometry)");
  VRC_ASSIGN_OR_RETURN(const Eigen::Isometry3d X_FO,
                       Pose(Child(at, "pose"), /*zero_is_identity=*/true));
  VRC_RETURN_IF_ERROR(ShapeList(at, "primitives", "primitive_poses", false, X_FO, source, shapes));
  VRC_RETURN_IF_ERROR(ShapeList(at, "meshes", "mesh_poses", true, X_FO, source, shapes));
  if (shapes->empty()) return Fail(at, "an object needs at least one primitive or mesh");
  for (size_t i = 0; i < shapes->size(); ++i) {
    std::string name = shapes->size() == 1 ? info->id : absl::StrCat(info->id, "/", i);
    if (!names->shapes.insert(name).second) {
      return Fail(at, absl::StrCat("shape name '", name, "' is already taken by another object"));
    }
    info->shapes.push_back(std::move(name));
  }
  return absl::OkStatus();
}

absl::Status WorldObjects(const At& world, const std::string& source, Names* names,
                          MoveItScene* out) {
  if (!world.present()) return absl::OkStatus();
  VRC_RETURN_IF_ERROR(ExpectMap(world));
  const At octomap_data = Child(Child(Child(world, "octomap"), "octomap"), "data");
  VRC_ASSIGN_OR_RETURN(const size_t octomap_size, ListSize(octomap_data));
  if (octomap_size > 0) return Fail(octomap_data, "octomaps are not supported");
  const At objects = Child(world, "collision_objects");
  VRC_ASSIGN_OR_RETURN(const size_t n, ListSize(objects));
  for (size_t i = 0; i < n; ++i) {
    MoveItObject info;
    std::vector<geometry::Geometry> shapes;
    VRC_RETURN_IF_ERROR(CollisionObject(Element(objects, i), source, names, &info, &shapes));
    for (size_t k = 0; k < shapes.size(); ++k) {
      out->scene.objects.push_back(Object{info.shapes[k], std::move(shapes[k])});
    }
    out->objects.push_back(std::move(info));
  }
  return absl::OkStatus();
}

// robot_state.attached_collision_objects. Poses must be in the link's frame.
absl::Status AttachedObjects(const At& list, const std::string& source, Names* names,
                             std::vector<AttachedObject>* attached,
                             std::vector<MoveItObject>* infos) {
  return ForEachMap(list, [&](const At& at) -> absl::Status {
    VRC_ASSIGN_OR_RETURN(const std::string link, NonEmptyString(Child(at, "link_name"), "a link"));
    MoveItObject info;
    std::vector<geometry::Geometry> shapes;
    const At object = Child(at, "object");
    if (!object.present()) return Fail(object, "missing (the attached collision object)");
    VRC_RETURN_IF_ERROR(CollisionObject(object, source, names, &info, &shapes));
    if (!info.frame_id.empty() && info.frame_id != link) {
      At frame = Child(Child(object, "header"), "frame_id");
      frame.object = info.id;
      return Fail(frame, absl::StrCat("frame ", Show(frame.node), " is not link_name '", link,
                                      "': vrc needs attached objects posed in their link's frame"));
    }
    info.attached = true;
    info.link = link;
    std::set<std::string> touch = {link};
    const At touch_at = Child(at, "touch_links");
    VRC_ASSIGN_OR_RETURN(const size_t num_touch, ListSize(touch_at));
    for (size_t k = 0; k < num_touch; ++k) {
      VRC_ASSIGN_OR_RETURN(std::string name, NonEmptyString(Element(touch_at, k), "a link name"));
      touch.insert(std::move(name));
    }
    for (size_t k = 0; k < shapes.size(); ++k) {
      AttachedObject a;
      a.name = info.shapes[k];
      a.link = link;
      a.geometry = std::move(shapes[k]);
      a.touch_links.assign(touch.begin(), touch.end());
      attached->push_back(std::move(a));
    }
    infos->push_back(std::move(info));
    return absl::OkStatus();
  });
}

// A list of unique, non-empty names.
absl::StatusOr<std::vector<std::string>> NameList(const At& at) {
  VRC_ASSIGN_OR_RETURN(const size_t n, ListSize(at));
  std::vector<std::string> names;
  std::set<std::string> seen;
  for (size_t i = 0; i < n; ++i) {
    const At element = Element(at, i);
    VRC_ASSIGN_OR_RETURN(std::string name, NonEmptyString(element, "a name"));
    if (!seen.insert(name).second) {
      return Fail(element, absl::StrCat("duplicate name '", name, "'"));
    }
    names.push_back(std::move(name));
  }
  return names;
}

// Two parallel lists of a map, names (unique) and values (each read by `read`), into `out`:
// sensor_msgs/JointState's name/position, the multi-DOF joint_names/transforms, the
// allowed-collision matrix's default_entry_names/default_entry_values.
template <typename T, typename Read>
absl::Status NamedValues(const At& at, const char* names_key, const char* values_key, Read read,
                         std::map<std::string, T>* out) {
  if (!at.present()) return absl::OkStatus();
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  const At names_at = Child(at, names_key);
  const At values_at = Child(at, values_key);
  VRC_ASSIGN_OR_RETURN(const std::vector<std::string> names, NameList(names_at));
  VRC_ASSIGN_OR_RETURN(const size_t n, ListSize(values_at));
  if (n != names.size()) {
    return Fail(values_at, absl::StrCat(n, " values for ", names.size(), " names in '", names_key,
                                        "': ", Show(names_at.node)));
  }
  for (size_t i = 0; i < n; ++i) {
    VRC_ASSIGN_OR_RETURN((*out)[names[i]], read(Element(values_at, i)));
  }
  return absl::OkStatus();
}

absl::Status RobotState(const At& at, const std::string& source, Names* names, JointValues* joints,
                        std::map<std::string, Eigen::Isometry3d>* multi_dof,
                        std::vector<AttachedObject>* attached, std::vector<MoveItObject>* infos) {
  if (!at.present()) return absl::OkStatus();
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  VRC_RETURN_IF_ERROR(NamedValues(Child(at, "joint_state"), "name", "position", Number, joints));
  VRC_RETURN_IF_ERROR(NamedValues(Child(at, "multi_dof_joint_state"), "joint_names", "transforms",
                                  Transform, multi_dof));
  return AttachedObjects(Child(at, "attached_collision_objects"), source, names, attached, infos);
}

std::pair<std::string, std::string> Ordered(const std::string& a, const std::string& b) {
  return a < b ? std::make_pair(a, b) : std::make_pair(b, a);
}

absl::Status AllowedCollisionMatrix(const At& at, MoveItAllowedCollisions* out) {
  if (!at.present()) return absl::OkStatus();
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  const At names_at = Child(at, "entry_names");
  const At values_at = Child(at, "entry_values");
  VRC_ASSIGN_OR_RETURN(out->entry_names, NameList(names_at));
  const size_t n = out->entry_names.size();
  VRC_ASSIGN_OR_RETURN(const size_t rows, ListSize(values_at));
  if (rows != n) {
    return Fail(values_at, absl::StrCat(rows, " rows for ", n, " entry_names"));
  }
  std::vector<std::vector<bool>> matrix(n, std::vector<bool>(n, false));
  for (size_t i = 0; i < n; ++i) {
    const At element = Element(values_at, i);
    // A list of booleans, or a moveit_msgs/AllowedCollisionEntry {enabled: [...]}.
    const At row = element.node.IsMap() ? Child(element, "enabled") : element;
    if (!row.node.IsSequence() || row.node.size() != n) {
      return Fail(
          row, absl::StrCat("expected ", n, " values (one per entry name), got ", Show(row.node)));
    }
    for (size_t j = 0; j < n; ++j) {
      VRC_ASSIGN_OR_RETURN(const bool value, Bool(Element(row, j)));
      matrix[i][j] = value;
    }
  }
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = i + 1; j < n; ++j) {
      if (matrix[i][j] != matrix[j][i]) {
        return Fail(
            values_at,
            absl::StrCat("not symmetric: '", out->entry_names[i], "' vs '", out->entry_names[j],
                         "' is ", matrix[i][j] ? "true" : "false", " but '", out->entry_names[j],
                         "' vs '", out->entry_names[i], "' is ", matrix[j][i] ? "true" : "false"));
      }
      auto pair = Ordered(out->entry_names[i], out->entry_names[j]);
      (matrix[i][j] ? out->allowed : out->disallowed).push_back(std::move(pair));
    }
  }
  std::sort(out->allowed.begin(), out->allowed.end());
  std::sort(out->disallowed.begin(), out->disallowed.end());
  return NamedValues(at, "default_entry_names", "default_entry_values", Bool,
                     &out->default_entries);
}

absl::StatusOr<MoveItScene> SceneFromRoot(const YAML::Node& root, const std::string& source) {
  MoveItScene out;
  out.source = source;
  const At at = Root(root);
  if (!at.present()) return out;  // An empty file is an empty scene.
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  VRC_ASSIGN_OR_RETURN(out.name, StringOr(Child(at, "name")));
  VRC_ASSIGN_OR_RETURN(out.robot_model_name, StringOr(Child(at, "robot_model_name")));
  Names names;
  VRC_RETURN_IF_ERROR(WorldObjects(Child(at, "world"), source, &names, &out));
  VRC_RETURN_IF_ERROR(RobotState(Child(at, "robot_state"), source, &names, &out.joint_positions,
                                 &out.multi_dof_joint_poses, &out.scene.attached, &out.objects));
  VRC_RETURN_IF_ERROR(
      AllowedCollisionMatrix(Child(at, "allowed_collision_matrix"), &out.allowed_collisions));
  return out;
}

absl::Status JointConstraints(const At& list, MoveItGoal* goal) {
  return ForEachMap(list, [&](const At& at) -> absl::Status {
    const At name_at = Child(at, "joint_name");
    VRC_ASSIGN_OR_RETURN(const std::string name, NonEmptyString(name_at, "a joint name"));
    if (goal->joint_positions.contains(name)) {
      return Fail(name_at, absl::StrCat("joint '", name, "' is constrained twice"));
    }
    VRC_ASSIGN_OR_RETURN(goal->joint_positions[name], Number(Child(at, "position")));
    MoveItJointTolerance& tolerance = goal->joint_tolerances[name];
    VRC_ASSIGN_OR_RETURN(tolerance.above, NonNegativeOr(Child(at, "tolerance_above"), 0));
    VRC_ASSIGN_OR_RETURN(tolerance.below, NonNegativeOr(Child(at, "tolerance_below"), 0));
    return absl::OkStatus();
  });
}

absl::Status PositionConstraints(const At& list, const std::string& source, MoveItGoal* goal) {
  return ForEachMap(list, [&](const At& at) -> absl::Status {
    MoveItPositionGoal g;
    VRC_ASSIGN_OR_RETURN(g.link_name, NonEmptyString(Child(at, "link_name"), "a link name"));
    VRC_ASSIGN_OR_RETURN(g.frame_id, StringOr(Child(Child(at, "header"), "frame_id")));
    VRC_ASSIGN_OR_RETURN(g.p_LT, Point(Child(at, "target_point_offset")));
    const At region = Child(at, "constraint_region");
    if (!region.present()) return Fail(region, "missing (the region the link's point must reach)");
    VRC_RETURN_IF_ERROR(ExpectMap(region));
    const Eigen::Isometry3d identity = Eigen::Isometry3d::Identity();
    VRC_RETURN_IF_ERROR(
        ShapeList(region, "primitives", "primitive_poses", false, identity, source, &g.region));
    VRC_RETURN_IF_ERROR(
        ShapeList(region, "meshes", "mesh_poses", true, identity, source, &g.region));
    if (g.region.empty()) return Fail(region, "the region has no primitive or mesh");
    goal->position.push_back(std::move(g));
    return absl::OkStatus();
  });
}

absl::Status OrientationConstraints(const At& list, MoveItGoal* goal) {
  return ForEachMap(list, [&](const At& at) -> absl::Status {
    MoveItOrientationGoal g;
    VRC_ASSIGN_OR_RETURN(g.link_name, NonEmptyString(Child(at, "link_name"), "a link name"));
    VRC_ASSIGN_OR_RETURN(g.frame_id, StringOr(Child(Child(at, "header"), "frame_id")));
    const At orientation = Child(at, "orientation");
    if (!orientation.present()) return Fail(orientation, "missing (quaternion [x, y, z, w])");
    VRC_ASSIGN_OR_RETURN(g.R_FL, Quaternion(orientation, false));
    const char* axes[] = {"absolute_x_axis_tolerance", "absolute_y_axis_tolerance",
                          "absolute_z_axis_tolerance"};
    for (int k = 0; k < 3; ++k) {
      VRC_ASSIGN_OR_RETURN(g.tolerance_rad[k], NonNegativeOr(Child(at, axes[k]), 0));
    }
    const At parameterization = Child(at, "parameterization");
    VRC_ASSIGN_OR_RETURN(g.parameterization, IntegerOr(parameterization, 0));
    if (g.parameterization != 0 && g.parameterization != 1) {
      return Fail(parameterization, absl::StrCat("expected 0 (XYZ Euler angles) or 1 (rotation "
                                                 "vector), got ",
                                                 Show(parameterization.node)));
    }
    goal->orientation.push_back(std::move(g));
    return absl::OkStatus();
  });
}

// Refuses a moveit_msgs/Constraints that holds anything (path constraints vrc cannot honour).
absl::Status RefuseConstraints(const At& at, absl::string_view why) {
  if (!at.present()) return absl::OkStatus();
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  for (const char* key : {"joint_constraints", "position_constraints", "orientation_constraints",
                          "visibility_constraints"}) {
    const At list = Child(at, key);
    VRC_ASSIGN_OR_RETURN(const size_t n, ListSize(list));
    if (n > 0) return Fail(list, absl::StrCat(why, ", got ", Show(list.node)));
  }
  return absl::OkStatus();
}

absl::StatusOr<double> ScalingFactor(const At& at) {
  VRC_ASSIGN_OR_RETURN(const double value, NumberOr(at, 0));
  if (value < 0 || value > 1)
    return Fail(at, absl::StrCat("must be in [0, 1], got ", Show(at.node)));
  return value;
}

absl::StatusOr<MoveItRequest> RequestFromRoot(const YAML::Node& root, const std::string& source) {
  MoveItRequest out;
  out.source = source;
  const At at = Root(root);
  VRC_RETURN_IF_ERROR(ExpectMap(at));
  VRC_ASSIGN_OR_RETURN(out.group_name, NonEmptyString(Child(at, "group_name"), "a group name"));
  Names names;
  const At is_diff = Child(Child(at, "start_state"), "is_diff");
  if (is_diff.present()) {
    VRC_ASSIGN_OR_RETURN(out.start_is_diff, Bool(is_diff));
  }
  VRC_RETURN_IF_ERROR(RobotState(Child(at, "start_state"), source, &names,
                                 &out.start_joint_positions, &out.start_multi_dof_joint_poses,
                                 &out.start_attached, &out.start_attached_objects));
  const At goals = Child(at, "goal_constraints");
  VRC_ASSIGN_OR_RETURN(const size_t num_goals, ListSize(goals));
  if (num_goals == 0) return Fail(goals, "missing or empty (at least one goal is needed)");
  for (size_t i = 0; i < num_goals; ++i) {
    const At goal_at = Element(goals, i);
    VRC_RETURN_IF_ERROR(ExpectMap(goal_at));
    MoveItGoal goal;
    VRC_ASSIGN_OR_RETURN(goal.name, StringOr(Child(goal_at, "name")));
    VRC_RETURN_IF_ERROR(JointConstraints(Child(goal_at, "joint_constraints"), &goal));
    VRC_RETURN_IF_ERROR(PositionConstraints(Child(goal_at, "position_constraints"), source, &goal));
    VRC_RETURN_IF_ERROR(OrientationConstraints(Child(goal_at, "orientation_constraints"), &goal));
    const At visibility = Child(goal_at, "visibility_constraints");
    VRC_ASSIGN_OR_RETURN(const size_t num_visibility, ListSize(visibility));
    if (num_visibility > 0) return Fail(visibility, "visibility constraints are not supported");
    if (goal.joint_positions.empty() && goal.position.empty() && goal.orientation.empty()) {
      return Fail(goal_at, "an empty goal (no joint, position or orientation constraint)");
    }
    out.goals.push_back(std::move(goal));
  }
  VRC_RETURN_IF_ERROR(
      RefuseConstraints(Child(at, "path_constraints"), "path constraints are not supported"));
  const At trajectory = Child(Child(at, "trajectory_constraints"), "constraints");
  VRC_ASSIGN_OR_RETURN(const size_t num_trajectory, ListSize(trajectory));
  if (num_trajectory > 0) return Fail(trajectory, "trajectory constraints are not supported");
  VRC_ASSIGN_OR_RETURN(out.max_velocity_scaling_factor,
                       ScalingFactor(Child(at, "max_velocity_scaling_factor")));
  VRC_ASSIGN_OR_RETURN(out.max_acceleration_scaling_factor,
                       ScalingFactor(Child(at, "max_acceleration_scaling_factor")));
  return out;
}

absl::Status Prefixed(const absl::Status& status, const std::string& prefix) {
  return absl::Status(status.code(), absl::StrCat(prefix, status.message()));
}

// Parses `text` with `read` and prefixes every error; yaml-cpp's exceptions stop here.
template <typename T, typename Read>
absl::StatusOr<T> ParseWith(const std::string& text, const std::string& source,
                            const std::string& prefix, Read read) {
  absl::StatusOr<T> result;
  try {
    result = read(YAML::Load(text), source);
  } catch (const YAML::Exception& e) {
    result = internal::MalformedYaml(e);
  }
  if (!result.ok()) return Prefixed(result.status(), prefix);
  return result;
}

}  // namespace

absl::StatusOr<MoveItScene> ParseMoveItScene(const std::string& yaml_text,
                                             const std::string& source) {
  return ParseWith<MoveItScene>(yaml_text, source, absl::StrCat("moveit scene '", source, "': "),
                                SceneFromRoot);
}

absl::StatusOr<MoveItRequest> ParseMoveItRequest(const std::string& yaml_text,
                                                 const std::string& source) {
  return ParseWith<MoveItRequest>(yaml_text, source,
                                  absl::StrCat("moveit request '", source, "': "), RequestFromRoot);
}

absl::StatusOr<MoveItScene> LoadMoveItSceneFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path, "moveit scene"));
  return ParseWith<MoveItScene>(text, path, absl::StrCat("moveit scene file '", path, "': "),
                                SceneFromRoot);
}

absl::StatusOr<MoveItRequest> LoadMoveItRequestFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path, "moveit request"));
  return ParseWith<MoveItRequest>(text, path, absl::StrCat("moveit request file '", path, "': "),
                                  RequestFromRoot);
}

bool IsCollisionAllowed(const MoveItAllowedCollisions& acm, absl::string_view a,
                        absl::string_view b) {
  const auto pair = Ordered(std::string(a), std::string(b));
  if (std::binary_search(acm.allowed.begin(), acm.allowed.end(), pair)) return true;
  if (std::binary_search(acm.disallowed.begin(), acm.disallowed.end(), pair)) return false;
  const auto da = acm.default_entries.find(std::string(a));
  const auto db = acm.default_entries.find(std::string(b));
  if (da == acm.default_entries.end() && db == acm.default_entries.end()) return false;
  return (da == acm.default_entries.end() || da->second) &&
         (db == acm.default_entries.end() || db->second);
}

JointValues StartJointValues(const MoveItScene& scene, const MoveItRequest& request) {
  JointValues values = scene.joint_positions;
  for (const auto& [name, value] : request.start_joint_positions) values[name] = value;
  return values;
}

absl::StatusOr<SplitJoints> SplitJointValues(const model::RobotModel& model,
                                             const JointValues& values, absl::string_view what) {
  SplitJoints out;
  out.q.resize(model.num_positions());
  std::vector<std::string> missing;
  for (int i = 0; i < model.num_positions(); ++i) {
    const auto it = values.find(model.joint_names()[i]);
    if (it == values.end()) {
      missing.push_back(absl::StrCat("'", model.joint_names()[i], "'"));
    } else {
      out.q[i] = it->second;
    }
  }
  if (!missing.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": no value for planned joint",
                                                   missing.size() > 1 ? "s " : " ",
                                                   absl::StrJoin(missing, ", ")));
  }
  std::set<std::string> planned(model.joint_names().begin(), model.joint_names().end());
  std::set<std::string> movable;
  for (const model::Link& link : model.links()) {
    if (link.joint_type != model::JointType::kFixed) movable.insert(link.joint_name);
  }
  std::vector<std::string> unknown;
  for (const auto& [name, value] : values) {
    if (planned.contains(name)) continue;
    if (movable.contains(name)) {
      out.held[name] = value;
    } else {
      unknown.push_back(absl::StrCat("'", name, "'"));
    }
  }
  if (!unknown.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, ": ", unknown.size() > 1 ? "joints " : "joint ", absl::StrJoin(unknown, ", "),
        unknown.size() > 1 ? " are" : " is", " not a movable joint of robot '", model.name(), "'"));
  }
  return out;
}

}  // namespace vrc::scene
