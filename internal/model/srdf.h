// MoveIt's Semantic Robot Description Format (SRDF): planning groups, named group states and the
// link pairs whose collisions are disabled. Parsed as srdfdom (MoveIt's parser) reads it, with
// TinyXML (the XML parser urdfdom already links). Only the text is checked here; whether the
// joints and links it names exist is for the robot model to say (RobotModel::LoadUrdfFile with
// LoadOptions::srdf_path).
//
// Read: <group> with <chain base_link tip_link>, <joint name>, <link name> and <group name>
// (subgroup) children; <group_state name group> with <joint name value> children (one value per
// joint: multi-DOF joints are not supported); <disable_collisions link1 link2 reason>;
// <passive_joint name> at the top level (srdfdom ignores it inside a <group>, and so do we).
// Ignored: <virtual_joint> (the URDF root stays the world frame), <end_effector>,
// <link_sphere_approximation> and anything else srdfdom does not need to plan.
//
// Thread-safety: the functions are reentrant; an Srdf is a plain value.
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"

namespace vrc::model {

struct SrdfChain {
  std::string base_link;
  std::string tip_link;
};

struct SrdfGroup {
  std::string name;
  std::vector<SrdfChain> chains;
  std::vector<std::string> joints;
  std::vector<std::string> links;      // each brings its parent joint (MoveIt's rule)
  std::vector<std::string> subgroups;  // names of other groups of the same file
};

// A named configuration of a group, joint values in the file's order (rad or m).
struct SrdfGroupState {
  std::string name;
  std::string group;
  std::vector<std::pair<std::string, double>> values;
};

struct SrdfDisabledCollision {
  std::string link1;
  std::string link2;
  std::string reason;  // "Adjacent", "Never", "Default", "Always", "User", ...; may be empty
};

struct Srdf {
  std::string origin;      // the file (or "SRDF string") it came from, for messages
  std::string robot_name;  // <robot name>
  std::vector<SrdfGroup> groups;
  std::vector<SrdfGroupState> group_states;
  std::vector<SrdfDisabledCollision> disabled_collisions;
  std::vector<std::string> passive_joints;

  // The named group, or nullptr.
  const SrdfGroup* FindGroup(std::string_view name) const;
  // The group names in file order, comma-separated (for messages).
  std::string GroupNames() const;
};

// Errors: NOT_FOUND when the file does not exist or cannot be read; INVALID_ARGUMENT, each naming
// the origin, the element and the bad value: malformed XML (with its row), a root element other
// than <robot>, a missing required attribute (<group name>, <chain base_link/tip_link>,
// <joint name>, <link name>, <group_state name/group>, <group_state><joint value>,
// <disable_collisions link1/link2>), a value that is not one finite number, two groups of the
// same name, a subgroup or group_state naming no group of the file, a cycle of subgroups.
absl::StatusOr<Srdf> ParseSrdfFile(const std::string& path);
// As ParseSrdfFile, for XML in memory; `origin` names it in messages.
absl::StatusOr<Srdf> ParseSrdfString(const std::string& xml, const std::string& origin);

}  // namespace vrc::model
