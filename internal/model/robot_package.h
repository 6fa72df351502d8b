// RobotPackage: everything a robot model's load reads, as bytes and no paths, so that a process
// with none of the robot's files (a collision pod) builds the same RobotModel as the one that read
// them. ReadRobotPackage gathers it from files, resolving every path exactly as
// RobotModel::LoadUrdfFile does; RobotModel::LoadPackage (robot_model.h) builds the model from it.
// For the same files and options the two loads give the same model, bit for bit: the same link
// frames, limits, collision geometry (assimp reads a mesh's bytes from memory with the settings
// it reads the file with) and so the same content and collision hashes.
//
// Only collision meshes are carried: visual meshes are not part of a RobotModel. The TCP
// (LoadOptions::X_TipE) is not carried either: it moves no link and is not in the collision hash;
// a package loads with the TCP at the tip link's origin.
//
// Thread-safety: a plain value; the functions are reentrant.
#pragma once

#include <cstdint>
#include <map>
#include <string>

#include "absl/status/statusor.h"
#include "internal/model/robot_model.h"

namespace vrc::model {

struct RobotPackage {
  // For messages only (not part of any hash): the files the texts came from ("panda.urdf").
  std::string urdf_name;
  std::string srdf_name;
  std::string joint_limits_name;

  std::string urdf_xml;
  std::string srdf_xml;           // empty: no SRDF
  std::string joint_limits_yaml;  // MoveIt joint_limits.yaml text; empty: none
  // As LoadOptions's fields of the same names.
  std::string group;
  std::string base_link;
  std::string tip_link;
  std::map<std::string, double> held_positions;
  // Every collision mesh the URDF names: the URI exactly as the URDF writes it
  // ("package://panda/meshes/collision/link0.stl", "meshes/a.stl") -> the file's bytes.
  std::map<std::string, std::string> meshes;

  // Bytes of the texts and meshes (what the bounds of a pod count).
  uint64_t ByteSize() const;
};

// The package of the URDF at `urdf_path` loaded with `options`: the URDF's text, the SRDF's
// (options.srdf_path), the joint-limits YAML LoadUrdfFile would read (options.joint_limits_yaml,
// else the first one found where LoadUrdfFile looks), the group, base, tip and held positions, and
// the bytes of every collision mesh, found through package:// and relative paths as LoadUrdfFile
// finds them (LoadOptions::package_paths, ROS_PACKAGE_PATH, the URDF's ancestors). Errors:
// NOT_FOUND for a missing URDF, SRDF, YAML or mesh (naming the file, or the URI and the paths
// tried); INVALID_ARGUMENT for a URDF that does not parse (naming the file).
absl::StatusOr<RobotPackage> ReadRobotPackage(const std::string& urdf_path,
                                              const LoadOptions& options = {});

}  // namespace vrc::model
