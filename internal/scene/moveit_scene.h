// MoveIt's own message formats read as YAML: a moveit_msgs/PlanningScene (the workspace, the
// robot state, the allowed-collision matrix) and a moveit_msgs/MotionPlanRequest (start state and
// goal constraints), as MoveIt writes them and as MotionBenchMaker ships its problems.
//
// Keys are read by name (their order varies from file to file). Unknown keys are ignored, because
// the messages gain fields from one ROS release to the next; fields whose meaning vrc cannot
// honour are refused rather than dropped (see each struct). Geometry messages are accepted in both
// spellings: ROS's maps (`position: {x: .., y: .., z: ..}`, `orientation: {x, y, z, w}`) and the
// lists MotionBenchMaker writes (`position: [x, y, z]`, `orientation: [x, y, z, w]`). A field
// that is absent takes the ROS message default (0, empty), except where noted.
//
// Frames: W is the planning frame (the robot's root, MoveIt's "world"). Object poses are taken as
// given in their `header.frame_id`; objects with no header (MotionBenchMaker's) are in W. The
// parser does not know the robot, so it reports each object's frame (MoveItObject::frame_id) and
// the caller refuses frames that are not W. Quaternions are normalised; a zero quaternion is
// refused (MoveIt would silently use the identity), except in CollisionObject.pose, the object
// pose added in ROS Noetic, which older writers leave all zero: there, as in MoveIt, an all-zero
// pose is the identity. A missing `orientation` is the identity. Lengths are metres, angles
// radians.
//
// Errors: INVALID_ARGUMENT whose message names the file, the key path
// (`world.collision_objects[3].primitives[0].dimensions`), its line, the object id where there is
// one, and the bad value: malformed YAML (line and column), a wrong type, NaN or infinity, lists
// of the wrong length or of mismatched lengths (primitives vs primitive_poses, names vs
// positions), non-positive sizes, a zero quaternion, duplicate names, out-of-range mesh indices,
// unsupported content (cone primitives, planes, octomaps, path constraints, operations other than
// ADD). NOT_FOUND for a missing file. Never throws: yaml-cpp's exceptions are caught here.
//
// Thread-safety: the functions share no state; call them from any thread.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "internal/geometry/geometry.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scene.h"

namespace vrc::scene {

// Joint name -> position (rad or m), as in sensor_msgs/JointState.
using JointValues = std::map<std::string, double>;

// One moveit_msgs/CollisionObject, world or attached. vrc's scene holds one Object (or
// AttachedObject) per shape: an object with a single shape is named by its id ("Can1"); an object
// with several is split into "<id>/0", "<id>/1", ... (primitives first, then meshes, in file
// order). `shapes` lists the names, so an allowed-collision entry naming the id can be mapped to
// all of them.
struct MoveItObject {
  std::string id;
  std::string frame_id;  // header.frame_id; "" when absent (then W)
  std::vector<std::string> shapes;
  bool attached = false;
  std::string link;  // the link an attached object moves with; "" for world objects
};

// moveit_msgs/AllowedCollisionMatrix, by name. MoveIt's rule (IsCollisionAllowed): an explicit
// entry for the pair decides; otherwise the default entries of the two names (a pair is allowed
// when every name that has a default allows it); a pair with neither is checked. Names are links
// or object ids; the caller maps them to its own links and objects.
struct MoveItAllowedCollisions {
  std::vector<std::string> entry_names;                         // file order
  std::vector<std::pair<std::string, std::string>> allowed;     // enabled: (a, b) with a < b
  std::vector<std::pair<std::string, std::string>> disallowed;  // explicit false: (a, b), a < b
  std::map<std::string, bool> default_entries;  // default_entry_names -> default_entry_values
};

struct MoveItScene {
  std::string source;  // the file (or the name given to ParseMoveItScene), for messages
  std::string name;    // PlanningScene.name
  std::string robot_model_name;
  // world.collision_objects as vrc objects (poses X_WO = object pose * shape pose), and
  // robot_state.attached_collision_objects as attached objects (X_LO in their link's frame;
  // touch_links always include the link).
  Scene scene;
  std::vector<MoveItObject> objects;  // world objects then attached ones, file order
  JointValues joint_positions;        // robot_state.joint_state
  // robot_state.multi_dof_joint_state: joint name -> transform (MotionBenchMaker: virtual_joint,
  // identity). The caller refuses what it cannot honour (a moved floating base).
  std::map<std::string, Eigen::Isometry3d> multi_dof_joint_poses;
  MoveItAllowedCollisions allowed_collisions;  // empty when the scene has none
  // Ignored: is_diff (the file is read as a whole scene, i.e. applied to an empty one),
  // fixed_frame_transforms, link_padding, link_scale, object_colors, world.octomap when empty
  // (refused when it holds data), robot_state.is_diff, joint velocities and efforts.
};

struct MoveItJointTolerance {
  double above = 0;  // tolerance_above, >= 0
  double below = 0;  // tolerance_below, >= 0
};

// moveit_msgs/PositionConstraint: the point p_LT (target_point_offset, in link `link_name`) must
// lie in `region` (constraint_region's primitives, X_FG in frame `frame_id`). MoveIt's goals from
// a pose put one sphere (radius = tolerance) centred on the target: target_F() is that centre.
struct MoveItPositionGoal {
  std::string link_name;
  std::string frame_id;  // "" when absent (W)
  Eigen::Vector3d p_LT = Eigen::Vector3d::Zero();
  std::vector<geometry::Geometry> region;  // at least one
  Eigen::Vector3d target_F() const { return region.front().X_FG.translation(); }
};

// moveit_msgs/OrientationConstraint: link `link_name` has orientation R_FL in frame `frame_id`
// within the absolute axis tolerances (rad; parameterization 0 = XYZ Euler angles, 1 = rotation
// vector, as in MoveIt).
struct MoveItOrientationGoal {
  std::string link_name;
  std::string frame_id;
  Eigen::Quaterniond R_FL = Eigen::Quaterniond::Identity();  // normalised
  Eigen::Vector3d tolerance_rad = Eigen::Vector3d::Zero();   // x, y, z, each >= 0
  int parameterization = 0;
};

// One moveit_msgs/Constraints of goal_constraints (MoveIt plans to any one of them). Every joint
// constraint is a goal value; joints the group does not move are held, so the caller checks that
// their held values meet these.
struct MoveItGoal {
  std::string name;
  JointValues joint_positions;                                   // joint_constraints[].position
  std::map<std::string, MoveItJointTolerance> joint_tolerances;  // same keys
  std::vector<MoveItPositionGoal> position;                      // position_constraints
  std::vector<MoveItOrientationGoal> orientation;                // orientation_constraints
};

struct MoveItRequest {
  std::string source;
  std::string group_name;  // required
  // start_state. MoveIt applies it on top of the scene's robot state: see StartJointValues.
  JointValues start_joint_positions;
  std::map<std::string, Eigen::Isometry3d> start_multi_dof_joint_poses;
  // start_state.attached_collision_objects, read as the scene's (names unique within the
  // request only). MoveIt: with start_state.is_diff false they replace the scene's attached
  // objects, with is_diff true they are added to them.
  std::vector<AttachedObject> start_attached;
  std::vector<MoveItObject> start_attached_objects;
  bool start_is_diff = false;     // start_state.is_diff
  std::vector<MoveItGoal> goals;  // goal_constraints; at least one, none empty
  // As written, in [0, 1]; MoveIt reads 0 (the default) as 1.
  double max_velocity_scaling_factor = 0;
  double max_acceleration_scaling_factor = 0;
  // Ignored: planner_id, pipeline_id, num_planning_attempts, allowed_planning_time,
  // workspace_parameters, reference_trajectories. Refused when not empty: path_constraints,
  // trajectory_constraints, visibility constraints of a goal.
};

// Parses YAML text. `source` names the text in messages ("moveit scene '<source>': ...").
absl::StatusOr<MoveItScene> ParseMoveItScene(const std::string& yaml_text,
                                             const std::string& source = "<string>");
absl::StatusOr<MoveItRequest> ParseMoveItRequest(const std::string& yaml_text,
                                                 const std::string& source = "<string>");
// Reads and parses a file; messages start "moveit scene file '<path>': ".
absl::StatusOr<MoveItScene> LoadMoveItSceneFile(const std::string& path);
absl::StatusOr<MoveItRequest> LoadMoveItRequestFile(const std::string& path);

// MoveIt's rule for a pair of names (see MoveItAllowedCollisions). Symmetric.
bool IsCollisionAllowed(const MoveItAllowedCollisions& acm, absl::string_view a,
                        absl::string_view b);

// The start state MoveIt plans from: the scene's joint positions, overridden by the request's
// start_state (MoveIt's setCurrentState applies the request's state to the scene's).
JointValues StartJointValues(const MoveItScene& scene, const MoveItRequest& request);

// Joint values split for a robot model: `q` holds the planned joints (model.joint_names(), in
// order), `held` every other value given for a movable joint of the model (the caller holds
// those joints there).
struct SplitJoints {
  Eigen::VectorXd q;
  JointValues held;
};
// Errors (INVALID_ARGUMENT, prefixed by `what`, e.g. "request file 'r.yaml' start_state"): a
// planned joint with no value (named); names that are not movable joints of the model (all of
// them named: MoveIt refuses them too, "Variable 'x' is not known to model"). Limits are not
// checked here (MotionBenchMaker's fingers start beyond theirs); see
// RobotModel::CheckConfiguration.
absl::StatusOr<SplitJoints> SplitJointValues(const model::RobotModel& model,
                                             const JointValues& values, absl::string_view what);

}  // namespace vrc::scene
