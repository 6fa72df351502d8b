#include "internal/scene/scene.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/string_view.h"
#include "internal/common/file.h"
#include "internal/common/sha256.h"
#include "internal/common/status_macros.h"
#include "internal/scene/yaml_errors.h"

namespace vrc::scene {
namespace {

using internal::LineOf;

// Everything a field error needs to name: which list, which entry, which object.
struct Where {
  std::string list;  // "objects" or "attached"
  int index = 0;
  std::string name;  // may be empty while the name itself is being read

  std::string Describe() const {
    if (name.empty()) return absl::StrCat(list, "[", index, "]");
    return absl::StrCat(list, "[", index, "] '", name, "'");
  }
};

absl::Status FieldError(const Where& where, absl::string_view field, const YAML::Node& node,
                        absl::string_view problem) {
  return absl::InvalidArgumentError(
      absl::StrCat(where.Describe(), ": field '", field, "'", LineOf(node), ": ", problem));
}

// Reads a scalar number; rejects non-numbers and, unless `allow_nonfinite`, NaN and infinities.
absl::StatusOr<double> ReadNumber(const Where& where, absl::string_view field,
                                  const YAML::Node& node) {
  if (!node.IsScalar()) return FieldError(where, field, node, "expected a number");
  double value = 0;
  if (!YAML::convert<double>::decode(node, value)) {
    return FieldError(where, field, node, absl::StrCat("'", node.Scalar(), "' is not a number"));
  }
  if (std::isnan(value)) return FieldError(where, field, node, "is NaN");
  if (!std::isfinite(value)) return FieldError(where, field, node, "is infinite");
  return value;
}

absl::StatusOr<double> ReadPositive(const Where& where, absl::string_view field,
                                    const YAML::Node& parent) {
  const YAML::Node node = parent[std::string(field)];
  if (!node) return FieldError(where, field, parent, "missing");
  VRC_ASSIGN_OR_RETURN(const double value, ReadNumber(where, field, node));
  if (value <= 0) return FieldError(where, field, node, absl::StrCat("must be > 0, got ", value));
  return value;
}

absl::StatusOr<Eigen::Vector3d> ReadVector3(const Where& where, absl::string_view field,
                                            const YAML::Node& node) {
  if (!node.IsSequence() || node.size() != 3) {
    return FieldError(where, field, node, "expected a list of 3 numbers");
  }
  Eigen::Vector3d v;
  for (int i = 0; i < 3; ++i) {
    VRC_ASSIGN_OR_RETURN(v[i], ReadNumber(where, absl::StrCat(field, "[", i, "]"), node[i]));
  }
  return v;
}

absl::StatusOr<Eigen::Vector3d> ReadPositiveVector3(const Where& where, absl::string_view field,
                                                    const YAML::Node& parent) {
  const YAML::Node node = parent[std::string(field)];
  if (!node) return FieldError(where, field, parent, "missing");
  VRC_ASSIGN_OR_RETURN(const Eigen::Vector3d v, ReadVector3(where, field, node));
  for (int i = 0; i < 3; ++i) {
    if (v[i] <= 0) {
      return FieldError(where, absl::StrCat(field, "[", i, "]"), node[i],
                        absl::StrCat("must be > 0, got ", v[i]));
    }
  }
  return v;
}

absl::Status CheckKeys(const Where& where, const YAML::Node& map,
                       const std::set<std::string>& allowed) {
  for (const auto& entry : map) {
    const std::string key = entry.first.as<std::string>();
    if (!allowed.contains(key)) {
      return FieldError(
          where, key, entry.first,
          absl::StrCat("unknown field (allowed: ", absl::StrJoin(allowed, ", "), ")"));
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::Isometry3d> ReadPose(const Where& where, const YAML::Node& object) {
  const YAML::Node pose = object["pose"];
  if (!pose) return Eigen::Isometry3d::Identity();
  if (!pose.IsMap()) return FieldError(where, "pose", pose, "expected {xyz: [..], rpy: [..]}");
  for (const auto& entry : pose) {
    const std::string key = entry.first.as<std::string>();
    if (key != "xyz" && key != "rpy") {
      return FieldError(where, absl::StrCat("pose.", key), entry.first,
                        "unknown field (allowed: xyz, rpy)");
    }
  }
  Eigen::Vector3d xyz = Eigen::Vector3d::Zero();
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();
  if (pose["xyz"]) {
    VRC_ASSIGN_OR_RETURN(xyz, ReadVector3(where, "pose.xyz", pose["xyz"]));
  }
  if (pose["rpy"]) {
    VRC_ASSIGN_OR_RETURN(rpy, ReadVector3(where, "pose.rpy", pose["rpy"]));
  }
  return geometry::PoseFromXyzRpy(xyz, rpy);
}

absl::StatusOr<geometry::Shape> ReadShape(const Where& where, const YAML::Node& object,
                                          const std::string& base_dir) {
  const YAML::Node type_node = object["type"];
  if (!type_node) return FieldError(where, "type", object, "missing");
  if (!type_node.IsScalar()) return FieldError(where, "type", type_node, "expected a string");
  const std::string type = type_node.Scalar();
  if (type == "box") {
    VRC_ASSIGN_OR_RETURN(const Eigen::Vector3d size, ReadPositiveVector3(where, "size", object));
    return geometry::Box{size};
  }
  if (type == "sphere") {
    VRC_ASSIGN_OR_RETURN(const double radius, ReadPositive(where, "radius", object));
    return geometry::Sphere{radius};
  }
  if (type == "cylinder") {
    VRC_ASSIGN_OR_RETURN(const double radius, ReadPositive(where, "radius", object));
    VRC_ASSIGN_OR_RETURN(const double length, ReadPositive(where, "length", object));
    return geometry::Cylinder{radius, length};
  }
  if (type == "mesh") {
    const YAML::Node file_node = object["file"];
    if (!file_node) return FieldError(where, "file", object, "missing");
    if (!file_node.IsScalar() || file_node.Scalar().empty()) {
      return FieldError(where, "file", file_node, "expected a file name");
    }
    Eigen::Vector3d scale = Eigen::Vector3d::Ones();
    if (const YAML::Node scale_node = object["scale"]; scale_node && scale_node.IsScalar()) {
      VRC_ASSIGN_OR_RETURN(const double s, ReadPositive(where, "scale", object));
      scale.setConstant(s);
    } else if (scale_node) {
      VRC_ASSIGN_OR_RETURN(scale, ReadPositiveVector3(where, "scale", object));
    }
    std::filesystem::path path(file_node.Scalar());
    if (path.is_relative() && !base_dir.empty()) path = std::filesystem::path(base_dir) / path;
    const std::string path_string = path.lexically_normal().string();
    std::error_code ec;
    if (!std::filesystem::is_regular_file(path, ec)) {
      return absl::NotFoundError(absl::StrCat(where.Describe(), ": field 'file'", LineOf(file_node),
                                              ": mesh file '", path_string, "' not found"));
    }
    absl::StatusOr<std::shared_ptr<const geometry::TriangleMesh>> mesh =
        geometry::LoadMesh(path_string, scale);
    if (!mesh.ok()) {
      return absl::Status(mesh.status().code(),
                          absl::StrCat(where.Describe(), ": field 'file'", LineOf(file_node), ": ",
                                       mesh.status().message()));
    }
    return geometry::Mesh{path_string, *std::move(mesh)};
  }
  return FieldError(where, "type", type_node,
                    absl::StrCat("unknown type '", type, "' (box, cylinder, sphere or mesh)"));
}

// The keys every object may have, plus those of its shape (checked loosely: a box with a stray
// `radius` is reported as an unknown field, which catches copy-paste mistakes).
std::set<std::string> AllowedKeys(const std::string& type, bool attached) {
  std::set<std::string> keys = {"name", "type", "pose"};
  if (attached) keys.insert({"link", "touch_links"});
  if (type == "box") keys.insert("size");
  if (type == "sphere") keys.insert("radius");
  if (type == "cylinder") keys.insert({"radius", "length"});
  if (type == "mesh") keys.insert({"file", "scale"});
  return keys;
}

absl::StatusOr<std::string> ReadName(const Where& where, const YAML::Node& object) {
  const YAML::Node node = object["name"];
  if (!node) return FieldError(where, "name", object, "missing");
  if (!node.IsScalar() || node.Scalar().empty()) {
    return FieldError(where, "name", node, "expected a non-empty string");
  }
  return node.Scalar();
}

absl::StatusOr<std::string> ReadLinkName(const Where& where, absl::string_view field,
                                         const YAML::Node& node) {
  if (!node.IsScalar() || node.Scalar().empty()) {
    return FieldError(where, field, node, "expected a link name");
  }
  return node.Scalar();
}

// Parses one entry of `objects` or `attached` into its name, geometry and (attached only) link
// and touch links.
absl::Status ParseEntry(const YAML::Node& node, const std::string& base_dir, Where* where,
                        std::set<std::string>* names, Scene* scene) {
  if (!node.IsMap()) {
    return absl::InvalidArgumentError(
        absl::StrCat(where->Describe(), LineOf(node), ": expected a map with name and type"));
  }
  const bool attached = where->list == "attached";
  VRC_ASSIGN_OR_RETURN(where->name, ReadName(*where, node));
  geometry::Geometry geometry;
  VRC_ASSIGN_OR_RETURN(geometry.shape, ReadShape(*where, node, base_dir));
  VRC_RETURN_IF_ERROR(CheckKeys(*where, node, AllowedKeys(node["type"].Scalar(), attached)));
  VRC_ASSIGN_OR_RETURN(geometry.X_FG, ReadPose(*where, node));
  if (!names->insert(where->name).second) {
    return FieldError(*where, "name", node["name"],
                      absl::StrCat("duplicate name '", where->name, "'"));
  }
  if (!attached) {
    scene->objects.push_back(Object{where->name, std::move(geometry)});
    return absl::OkStatus();
  }
  AttachedObject object;
  object.name = where->name;
  object.geometry = std::move(geometry);
  const YAML::Node link = node["link"];
  if (!link) return FieldError(*where, "link", node, "missing");
  VRC_ASSIGN_OR_RETURN(object.link, ReadLinkName(*where, "link", link));
  std::set<std::string> touch = {object.link};
  if (const YAML::Node touch_node = node["touch_links"]) {
    if (!touch_node.IsSequence()) {
      return FieldError(*where, "touch_links", touch_node, "expected a list of link names");
    }
    for (size_t i = 0; i < touch_node.size(); ++i) {
      VRC_ASSIGN_OR_RETURN(
          std::string name,
          ReadLinkName(*where, absl::StrCat("touch_links[", i, "]"), touch_node[i]));
      touch.insert(std::move(name));
    }
  }
  // Sorted and unique, so that the order written in the file does not change the hash.
  object.touch_links.assign(touch.begin(), touch.end());
  scene->attached.push_back(std::move(object));
  return absl::OkStatus();
}

absl::Status ParseList(const YAML::Node& root, const std::string& list, const std::string& base_dir,
                       std::set<std::string>* names, Scene* scene) {
  const YAML::Node node = root[list];
  if (!node || node.IsNull()) return absl::OkStatus();
  if (!node.IsSequence()) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", list, "'", LineOf(node), ": expected a list of objects"));
  }
  for (size_t i = 0; i < node.size(); ++i) {
    Where where{list, static_cast<int>(i), ""};
    VRC_RETURN_IF_ERROR(ParseEntry(node[i], base_dir, &where, names, scene));
  }
  return absl::OkStatus();
}

absl::StatusOr<Scene> ParseRoot(const YAML::Node& root, const std::string& base_dir) {
  Scene scene;
  if (!root || root.IsNull()) return scene;  // An empty file is an empty workspace.
  if (!root.IsMap()) {
    return absl::InvalidArgumentError(
        absl::StrCat("scene", LineOf(root), ": expected a map with 'objects' and 'attached'"));
  }
  for (const auto& entry : root) {
    const std::string key = entry.first.as<std::string>();
    if (key != "objects" && key != "attached") {
      return absl::InvalidArgumentError(absl::StrCat("scene: unknown top-level field '", key, "'",
                                                     LineOf(entry.first),
                                                     " (allowed: objects, attached)"));
    }
  }
  std::set<std::string> names;
  VRC_RETURN_IF_ERROR(ParseList(root, "objects", base_dir, &names, &scene));
  VRC_RETURN_IF_ERROR(ParseList(root, "attached", base_dir, &names, &scene));
  return scene;
}

absl::Status Prefixed(const absl::Status& status, absl::string_view prefix) {
  return absl::Status(status.code(), absl::StrCat(prefix, status.message()));
}

}  // namespace

absl::StatusOr<Scene> ParseScene(const std::string& yaml_text, const std::string& base_dir) {
  // yaml-cpp reports every problem by exception; this is the one place they are caught, so the
  // rest of vrc sees only absl::Status.
  try {
    const YAML::Node root = YAML::Load(yaml_text);
    return ParseRoot(root, base_dir);
  } catch (const YAML::Exception& e) {
    return internal::MalformedYaml(e);
  }
}

absl::StatusOr<Scene> LoadSceneFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path, "scene"));
  const std::string base_dir = std::filesystem::path(path).parent_path().string();
  absl::StatusOr<Scene> scene = ParseScene(text, base_dir);
  if (!scene.ok()) return Prefixed(scene.status(), absl::StrCat("scene file '", path, "': "));
  return scene;
}

std::string SceneHash(const Scene& scene) {
  Sha256 hash;
  hash.UpdateString("vrc.scene.v1");
  hash.UpdateInt(static_cast<int64_t>(scene.objects.size()));
  for (const Object& object : scene.objects) {
    hash.UpdateString(object.name);
    geometry::HashGeometry(object.geometry, &hash);
  }
  hash.UpdateInt(static_cast<int64_t>(scene.attached.size()));
  for (const AttachedObject& object : scene.attached) {
    hash.UpdateString(object.name);
    hash.UpdateString(object.link);
    geometry::HashGeometry(object.geometry, &hash);
    // Touch links are a set: hash them sorted and without repeats, whoever built the scene.
    std::set<std::string> touch(object.touch_links.begin(), object.touch_links.end());
    touch.insert(object.link);
    hash.UpdateInt(static_cast<int64_t>(touch.size()));
    for (const std::string& link : touch) hash.UpdateString(link);
  }
  return hash.HexDigest();
}

int TriangleCount(const Scene& scene) {
  int count = 0;
  for (const Object& object : scene.objects)
    count += geometry::TriangleCount(object.geometry.shape);
  for (const AttachedObject& object : scene.attached) {
    count += geometry::TriangleCount(object.geometry.shape);
  }
  return count;
}

}  // namespace vrc::scene
