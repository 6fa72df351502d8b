#include "internal/cli/robot_list.h"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <map>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "internal/common/file.h"
#include "internal/common/status_macros.h"
#include "internal/scene/yaml_fields.h"

namespace vrc::cli {
namespace {

using scene::yaml::FieldError;
using scene::yaml::ReadString;

constexpr size_t kMaxNameLength = 64;

// The name is a metric label, a flag value (hmi --robot-name) and part of messages.
absl::Status CheckName(const std::string& name, const YAML::Node& node,
                       absl::string_view field = "name") {
  if (name.size() > kMaxNameLength) {
    return FieldError(field, node, absl::StrCat("longer than ", kMaxNameLength, " characters"));
  }
  for (char c : name) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-' && c != '.') {
      return FieldError(field, node,
                        absl::StrCat("'", name, "' may hold only letters, digits, '_', '-', '.'"));
    }
  }
  return absl::OkStatus();
}

// A path field: resolved against `base`, and it must exist (a file, or a directory when `dir`).
absl::StatusOr<std::string> ReadPath(absl::string_view field, const YAML::Node& node,
                                     const std::filesystem::path& base, bool dir) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadString(field, node));
  const std::string path = scene::yaml::Resolve(base, text);
  std::error_code ec;
  const bool exists =
      dir ? std::filesystem::is_directory(path, ec) : std::filesystem::is_regular_file(path, ec);
  if (!exists) {
    return absl::NotFoundError(absl::StrCat("field '", field, "'", scene::yaml::LineOf(node), ": ",
                                            dir ? "directory" : "file", " '", path, "' not found"));
  }
  return path;
}

absl::Status ParseEntryFields(const YAML::Node& node, const std::filesystem::path& base,
                              RobotListEntry* entry) {
  VRC_RETURN_IF_ERROR(
      scene::yaml::CheckKeys("", node,
                             {"name", "urdf", "srdf", "group", "tip_link", "tcp", "package_path",
                              "held_joints", "machinebox", "collision_target", "base", "cell"}));
  if (!node["urdf"]) return FieldError("urdf", node, "missing");
  VRC_ASSIGN_OR_RETURN(entry->flags.urdf, ReadPath("urdf", node["urdf"], base, false));
  if (const YAML::Node srdf = node["srdf"]) {
    VRC_ASSIGN_OR_RETURN(entry->flags.srdf, ReadPath("srdf", srdf, base, false));
  }
  if (const YAML::Node group = node["group"]) {
    if (!node["srdf"]) return FieldError("group", group, "needs srdf (the SRDF that defines it)");
    VRC_ASSIGN_OR_RETURN(entry->flags.group, ReadString("group", group));
  }
  if (const YAML::Node tip = node["tip_link"]) {
    VRC_ASSIGN_OR_RETURN(entry->flags.tip_link, ReadString("tip_link", tip));
  }
  if (const YAML::Node tcp = node["tcp"]) {
    VRC_ASSIGN_OR_RETURN(entry->flags.X_TipE, scene::yaml::ReadXyzRpyPose("tcp", tcp));
  }
  if (const YAML::Node base_pose = node["base"]) {
    VRC_ASSIGN_OR_RETURN(entry->X_WB, scene::yaml::ReadXyzRpyPose("base", base_pose));
  }
  if (const YAML::Node cell = node["cell"]) {
    VRC_ASSIGN_OR_RETURN(entry->cell, ReadString("cell", cell));
    VRC_RETURN_IF_ERROR(CheckName(entry->cell, cell, "cell"));
  }
  if (const YAML::Node paths = node["package_path"]) {
    if (paths.IsSequence()) {
      for (size_t i = 0; i < paths.size(); ++i) {
        VRC_ASSIGN_OR_RETURN(std::string dir,
                             ReadPath(absl::StrCat("package_path[", i, "]"), paths[i], base, true));
        entry->flags.package_paths.push_back(std::move(dir));
      }
    } else {
      VRC_ASSIGN_OR_RETURN(std::string dir, ReadPath("package_path", paths, base, true));
      entry->flags.package_paths.push_back(std::move(dir));
    }
  }
  if (const YAML::Node held = node["held_joints"]) {
    if (held.IsMap()) {
      for (const auto& item : held) {
        const std::string joint = item.first.as<std::string>();
        VRC_ASSIGN_OR_RETURN(
            const double value,
            scene::yaml::ReadNumber(absl::StrCat("held_joints.", joint), item.second));
        entry->flags.held_positions[joint] = value;
      }
    } else {
      // The flag's spelling; LoadRobot parses it (ParseHeldJoints) and names the item.
      VRC_ASSIGN_OR_RETURN(entry->flags.held_joints, ReadString("held_joints", held));
    }
  }
  if (const YAML::Node box = node["machinebox"]) {
    VRC_ASSIGN_OR_RETURN(entry->machinebox, ReadString("machinebox", box));
  }
  if (const YAML::Node target = node["collision_target"]) {
    VRC_ASSIGN_OR_RETURN(entry->collision_target, ReadString("collision_target", target));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<RobotListEntry>> ParseRobotList(const YAML::Node& root,
                                                           const std::filesystem::path& base,
                                                           const std::string& prefix) {
  auto fail = [&](const absl::Status& s, absl::string_view where) {
    return absl::Status(s.code(), absl::StrCat(prefix, where, s.message()));
  };
  if (!root.IsSequence() || root.size() == 0) {
    return fail(
        absl::InvalidArgumentError("expected a non-empty list of robots (- name: ..., urdf: ...)"),
        "");
  }
  std::vector<RobotListEntry> entries;
  std::map<std::string, size_t> index_of_name;
  for (size_t i = 0; i < root.size(); ++i) {
    const YAML::Node node = root[i];
    const std::string position = absl::StrCat("entry ", i + 1);
    if (!node.IsMap()) {
      return fail(absl::InvalidArgumentError(
                      absl::StrCat("expected a map of robot fields", scene::yaml::LineOf(node))),
                  absl::StrCat(position, ": "));
    }
    RobotListEntry entry;
    if (!node["name"]) {
      return fail(FieldError("name", node, "missing"), absl::StrCat(position, ": "));
    }
    absl::StatusOr<std::string> name = ReadString("name", node["name"]);
    if (!name.ok()) return fail(name.status(), absl::StrCat(position, ": "));
    entry.name = *std::move(name);
    const std::string where = absl::StrCat("robot '", entry.name, "' (", position, "): ");
    if (absl::Status s = CheckName(entry.name, node["name"]); !s.ok()) return fail(s, where);
    if (auto [it, inserted] = index_of_name.emplace(entry.name, i + 1); !inserted) {
      return fail(FieldError("name", node["name"],
                             absl::StrCat("'", entry.name, "' is also entry ", it->second,
                                          "'s name: names must be unique")),
                  where);
    }
    if (absl::Status s = ParseEntryFields(node, base, &entry); !s.ok()) return fail(s, where);
    entries.push_back(std::move(entry));
  }
  return entries;
}

std::string Prefix(const std::string& path) {
  return absl::StrCat("robot list file '", path, "': ");
}

}  // namespace

absl::StatusOr<std::vector<RobotListEntry>> ReadRobotListFile(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(const std::string text, ReadTextFile(path, "robot list"));
  std::error_code ec;
  const std::filesystem::path base =
      std::filesystem::absolute(std::filesystem::path(path), ec).parent_path();
  try {
    return ParseRobotList(YAML::Load(text), base, Prefix(path));
  } catch (const YAML::Exception& e) {
    const absl::Status s = scene::yaml::MalformedYaml(e);
    return absl::Status(s.code(), absl::StrCat(Prefix(path), s.message()));
  }
}

absl::StatusOr<std::vector<ListedRobot>> LoadRobotList(const std::string& path) {
  VRC_ASSIGN_OR_RETURN(std::vector<RobotListEntry> entries, ReadRobotListFile(path));
  std::vector<ListedRobot> robots;
  for (size_t i = 0; i < entries.size(); ++i) {
    RobotListEntry& entry = entries[i];
    absl::StatusOr<LoadedRobot> loaded = LoadRobot(entry.flags);
    if (!loaded.ok()) {
      return absl::Status(loaded.status().code(),
                          absl::StrCat(Prefix(path), "robot '", entry.name, "' (entry ", i + 1,
                                       "): ", loaded.status().message()));
    }
    robots.push_back(ListedRobot{.name = std::move(entry.name),
                                 .loaded = *std::move(loaded),
                                 .machinebox = std::move(entry.machinebox),
                                 .collision_target = std::move(entry.collision_target),
                                 .X_WB = entry.X_WB,
                                 .cell = std::move(entry.cell)});
  }
  return robots;
}

}  // namespace vrc::cli
