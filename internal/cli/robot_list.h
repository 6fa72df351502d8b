// The planner's robot list (`planner --robots FILE.yaml`): several robots, each loaded the one way
// every program loads a robot (LoadRobot), each with its own name and machine box.
//
// YAML format, a list (paths relative to the file):
//   - name: arm_left                         # required, unique; letters, digits, '_', '-', '.'
//     urdf: ../robots/powercube6/powercube6.urdf   # required
//     srdf: panda.srdf                       # optional: MoveIt SRDF (RobotFlags::srdf)
//     group: panda_arm                       # optional, needs srdf
//     tip_link: tool                         # optional; "": the group's or the chain's end
//     tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}  # optional, X_TipE
//     package_path: ..                       # optional: a directory or a list of them
//     held_joints: {panda_finger_joint1: 0.035}   # optional (or "name=value,..." as the flag)
//     machinebox: 127.0.0.1:50071            # optional: the box that executes its plans
//     collision_target: ipv4:127.0.0.1:50061 # optional: its collisiond pods; default the
//                                            # planner's --collision-target (one pool for all)
//     base: {xyz: [0, -0.6, 0], rpy: [0, 0, 1.5707963267948966]}  # optional: X_WB, its root
//                                            # link in its cell's world (default identity)
//     cell: table                            # optional: robots naming the same cell share one
//                                            # workspace (planner::Cell: their motions are
//                                            # checked against each other); "": in none
//
// A robot plans in its own frame (its URDF root, B): its requests' scenes, starts and goals are
// in B. The base pose places it in the cell's world W only for the check between the cell's
// robots (a robot in no cell ignores its base pose, and robots in different cells ignore each
// other).
//
// Errors name the file, the entry (its name and 1-based position) and the field:
//   NOT_FOUND "robot list file 'F' not found", "robot list file 'F': robot 'arm' (entry 2):
//     field 'urdf' (line 4): file '/abs/arm.urdf' not found" (urdf, srdf, package_path);
//   INVALID_ARGUMENT malformed YAML (with line and column), not a non-empty list, an entry that
//     is not a map, an unknown field, a missing or malformed name or urdf, a name given twice
//     ("... is also entry 1's name"), a bad tcp or base, a cell name as a bad robot name ("field
//     'tcp.xyz' ... expected a list of 3 numbers"), group without srdf, a held joint that is not a
//     finite number;
//   LoadRobotList: LoadRobot's errors, same code, prefixed with the file and the entry.
//
// Thread-safe (reads files only).
#pragma once

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/cli/problem.h"

namespace vrc::cli {

// One entry as written: what LoadRobot needs, resolved to absolute paths.
struct RobotListEntry {
  std::string name;
  RobotFlags flags;              // urdf, srdf, group, tip_link, X_TipE, package_paths, held_*
  std::string machinebox;        // "" none
  std::string collision_target;  // "" the planner's
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();  // base: in its cell's world
  std::string cell;                                        // "" none
};

// One robot of the list, loaded.
struct ListedRobot {
  std::string name;
  LoadedRobot loaded;
  std::string machinebox;
  std::string collision_target;
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
  std::string cell;
};

// Parses the list and checks that its files exist (no robot is loaded).
absl::StatusOr<std::vector<RobotListEntry>> ReadRobotListFile(const std::string& path);

// ReadRobotListFile, then LoadRobot for every entry, in the file's order.
absl::StatusOr<std::vector<ListedRobot>> LoadRobotList(const std::string& path);

}  // namespace vrc::cli
