// A robot loaded from URDF (its links may form a tree), planned along one serial chain of its
// movable joints: kinematics (forward, Jacobian, inverse), joint limits and the collision geometry
// of every link. Knows nothing of collision checking or the network.
//
// Frames: W is the world, which is the URDF root link's frame. L_i is link i's frame, E the end
// effector (the tip link's frame, moved by an optional TCP offset). q is the vector of the chain's
// movable joints from base to tip: radians for revolute/continuous, metres for prismatic. Every
// other movable joint (a MoveIt robot's fingers, say) is held at one position for the model's
// lifetime (Link::frozen_position); its links move with their parents and collide like the rest.
//
// MoveIt robots: with an SRDF (LoadOptions::srdf_path, see srdf.h) a planning group names the
// planned joints, its group_states are named configurations (NamedConfiguration) and its
// disable_collisions pairs are kept for the allowed-collision matrix
// (collision::ComputeAllowedCollisionMatrix uses them alone, as MoveIt does).
//
// Thread-safety: a RobotModel is immutable after loading; every const method may be called from
// many threads at once.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <map>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "internal/common/rng.h"
#include "internal/geometry/geometry.h"

namespace vrc::model {

struct RobotPackage;  // robot_package.h

enum class JointType { kFixed, kRevolute, kContinuous, kPrismatic };

struct JointLimits {
  // Position (rad or m). Continuous joints get [-pi, pi]: one full turn, so that planners sampling
  // uniformly within the limits cover every orientation exactly once (IK wraps them into it).
  double lower = 0;
  double upper = 0;
  double max_velocity = 0;      // > 0, rad/s or m/s
  double max_acceleration = 0;  // > 0, rad/s^2 or m/s^2
  // joint_limits.yaml's max_jerk (rad/s^3 or m/s^3) where it sets has_jerk_limits; 0: none.
  // Parsed and kept, but no planner or interpolator uses it yet (and it is not in the hashes).
  double max_jerk = 0;
};

// One link and the joint that connects it to its parent.
struct Link {
  std::string name;
  int parent = -1;         // parent link index; -1 for the root
  std::string joint_name;  // empty for the root
  JointType joint_type = JointType::kFixed;
  Eigen::Isometry3d X_PJ = Eigen::Isometry3d::Identity();  // parent frame -> joint frame (<origin>)
  Eigen::Vector3d axis_J = Eigen::Vector3d::UnitZ();       // unit axis in the joint frame
  // Index into q when this is a movable joint of the chain; -1 for fixed joints and for movable
  // joints off the base-to-tip path, which are held at `frozen_position`.
  int q_index = -1;
  double frozen_position = 0;
  std::vector<geometry::Geometry> collision;  // in this link's frame
};

// One movable joint of the chain, for planners that propagate kinematics incrementally.
// X_{prev,J}: from the previous chain joint's moving frame (for the first joint: the world) to
// this joint's frame; the joint then moves about/along axis_J by q.
struct ChainJoint {
  int link = -1;  // the link this joint moves
  JointType type = JointType::kRevolute;
  Eigen::Isometry3d X_prev_J = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis_J = Eigen::Vector3d::UnitZ();
};

struct LoadOptions {
  // Directories searched for package://NAME/...: each is tried as DIR/NAME and, when DIR's own
  // name (or its package.xml <name>) is NAME, as DIR. ROS_PACKAGE_PATH is appended when set. When
  // nothing matches, an ancestor directory of the URDF named NAME is used.
  std::vector<std::string> package_paths;
  std::string base_link;  // empty: the URDF root
  std::string tip_link;   // empty: the end of the movable chain (see LoadUrdfFile)
  // Tool centre point in the tip frame (E relative to the tip link). Identity: the tip origin.
  Eigen::Isometry3d X_TipE = Eigen::Isometry3d::Identity();
  // Joint limits in MoveIt's joint_limits.yaml format. Empty: the first "joint_limits.yaml"
  // present beside the SRDF (when one is given; then in config/ below it), beside the URDF, or in
  // ../config/ of the URDF. Velocity: the YAML's max_velocity, else URDF's <limit velocity>, else
  // 1 rad/s (0.5 m/s prismatic). Acceleration: the YAML's max_acceleration, else 2 x max_velocity
  // per second (full speed in 0.5 s). Jerk: the YAML's max_jerk (see JointLimits::max_jerk).
  std::string joint_limits_yaml;

  // MoveIt SRDF file (see srdf.h); empty: none. With it, `group` (empty: the SRDF's only group)
  // gives the planned joints: those of its chains (the movable joints from base_link to tip_link),
  // its <joint>s, the parent joints of its <link>s and those of its subgroups, minus fixed,
  // passive and mimic joints. They must form one serial path (the chain from the parent link of
  // the first to the child link of the last, with no other movable joint between). base_link and
  // tip_link default to the group's (a group of one chain: that chain's; otherwise the ends of
  // that path); given, they must span exactly the group's joints (a tip further out along fixed
  // joints, e.g. a flange, is fine).
  std::string srdf_path;
  std::string group;  // needs srdf_path
  // Positions (rad or m) at which movable joints off the planned chain are held. Not clamped to
  // their limits (a MoveIt start state may open the fingers beyond the URDF's limit; the caller's
  // value is what the robot is in). A joint given no value is held at 0 clamped to its limits, or,
  // when it mimics (URDF <mimic>) a joint given a value here, at multiplier * value + offset.
  // Entries for planned joints and fixed joints are ignored (so a MoveIt robot state, which lists
  // every joint, can be passed whole); a name that is no joint of the URDF, or a non-finite value,
  // is INVALID_ARGUMENT.
  std::map<std::string, double> held_positions;
};

// One SRDF disable_collisions pair, as link indices of the model.
struct SrdfCollisionPair {
  int link_a = -1;
  int link_b = -1;
  std::string reason;  // as the SRDF gives it ("Adjacent", "Never", ...; may be empty)
};

struct IkOptions {
  int max_iterations = 200;
  int num_random_restarts = 16;  // tries after the seed, each from a uniform sample in the limits
  double position_tolerance_m = 1e-6;
  double orientation_tolerance_rad = 1e-5;
  double damping = 1e-2;       // initial lambda of damped least squares, adapted per step
  bool position_only = false;  // ignore orientation
};

class RobotModel {
 public:
  // Loads a URDF file (urdfdom), its meshes (assimp) and joint limits. The chain runs from the
  // base link to the tip link; when no tip is given the movable joints must form one path, and the
  // tip is its last link followed through a unique chain of fixed children. Links hanging off the
  // chain by fixed joints move with their parent; movable joints off the chain are held at 0
  // (clamped to their limits). Errors (INVALID_ARGUMENT, NOT_FOUND for missing files), each naming
  // the file and element: malformed XML, a missing mesh, an unknown link, a tip with no path from
  // the base, movable joints that branch with no tip given, a chain with no movable joint,
  // inconsistent limits (lower > upper, non-positive velocity), NaN in any number. With an SRDF
  // (see LoadOptions::srdf_path), also INVALID_ARGUMENT for: a group without an SRDF; an unknown
  // group, or none given when the SRDF has several (the message lists them); a group whose joints
  // do not form one serial path, that has no joint to plan, or plans a joint another one mimics
  // (each naming the group); a chain, joint or link of the group, a disable_collisions pair
  // (naming the pair and the SRDF) or a group_state joint that names nothing in the URDF; a
  // group_state of the group that misses one of its joints; and ParseSrdfFile's errors.
  static absl::StatusOr<RobotModel> LoadUrdfFile(const std::string& urdf_path,
                                                 const LoadOptions& options = {});
  // As LoadUrdfFile, for XML in memory; relative mesh paths resolve against `base_dir`.
  static absl::StatusOr<RobotModel> LoadUrdfString(const std::string& urdf_xml,
                                                   const std::string& base_dir,
                                                   const LoadOptions& options = {});
  // As LoadUrdfFile, from a package's bytes (robot_package.h): no file is read. The model equals,
  // bit for bit, LoadUrdfFile's of the files the package was read from (the TCP excepted: a
  // package has none). Errors: LoadUrdfFile's, naming the package's file names (urdf_name,
  // srdf_name, joint_limits_name) where it names files; NOT_FOUND naming the URI for a mesh the
  // URDF names that is not in package.meshes; INVALID_ARGUMENT naming the URI for mesh bytes that
  // do not parse. urdfdom's and assimp's exceptions are caught.
  static absl::StatusOr<RobotModel> LoadPackage(const RobotPackage& package);

  const std::string& name() const { return name_; }
  int num_positions() const { return static_cast<int>(chain_.size()); }
  int num_links() const { return static_cast<int>(links_.size()); }
  const std::vector<Link>& links() const { return links_; }
  const Link& link(int i) const { return links_[i]; }
  // Index of the named link, or -1.
  int FindLink(std::string_view name) const;
  const std::vector<ChainJoint>& chain() const { return chain_; }
  const std::vector<std::string>& joint_names() const { return joint_names_; }
  const std::vector<JointLimits>& limits() const { return limits_; }
  int tip_link() const { return tip_link_; }

  // The SRDF planning group the model was loaded with; "" without an SRDF.
  const std::string& group() const { return group_; }
  // Whether an SRDF was given; then srdf_disabled_collisions() is the whole allowed-collision
  // list (possibly empty), in the file's order.
  bool has_srdf() const { return has_srdf_; }
  const std::vector<SrdfCollisionPair>& srdf_disabled_collisions() const {
    return srdf_disabled_collisions_;
  }
  // The SRDF group_state `name` of the loaded group as q (its values for the planned joints; values
  // it gives other joints are ignored). Not checked against the limits (CheckConfiguration is).
  // NOT_FOUND naming the state and listing the group's states (or saying there is no SRDF).
  absl::StatusOr<Eigen::VectorXd> NamedConfiguration(std::string_view name) const;
  // The group's state names, in the SRDF's order.
  std::vector<std::string> NamedConfigurationNames() const;
  // Tip link frame -> E, and, for incremental kinematics, the last chain joint's moving frame -> E.
  const Eigen::Isometry3d& X_TipE() const { return X_TipE_; }
  const Eigen::Isometry3d& X_LastE() const { return X_LastE_; }

  // OK when q has num_positions() finite entries within the limits. INVALID_ARGUMENT otherwise,
  // naming the joint and value ("joint 'a3' = 2.5 outside [-2.1, 2.1]"). `what` prefixes the
  // message ("goal").
  absl::Status CheckConfiguration(const Eigen::VectorXd& q, std::string_view what = "q") const;

  // Poses of every link in the world for q. Precondition: q.size() == num_positions() (checked).
  void CalcLinkPoses(const Eigen::VectorXd& q, std::vector<Eigen::Isometry3d>* X_WL) const;
  Eigen::Isometry3d CalcEndEffectorPose(const Eigen::VectorXd& q) const;
  // Pose of link b in the frame of link a, X_AB, composed along the path between them only (up
  // from a and from b to their nearest common ancestor). It therefore depends, bit for bit, on
  // nothing but the entries of q listed by PathPositions(a, b): a caller may cache anything it
  // computes from X_AB under those entries. Precondition: q.size() == num_positions(), a and b
  // valid link indices (checked).
  Eigen::Isometry3d CalcRelativePose(int a, int b, const Eigen::VectorXd& q) const;
  // The indices into q of the movable chain joints on the path between links a and b, ascending.
  std::vector<int> PathPositions(int a, int b) const;
  // Geometric Jacobian of E in the world: rows 0-2 angular velocity, rows 3-5 the velocity of E's
  // origin; one column per entry of q.
  Eigen::Matrix<double, 6, Eigen::Dynamic> CalcEndEffectorJacobian(const Eigen::VectorXd& q) const;

  // Numerical IK by damped least squares with joints clamped to their limits, from q_seed first
  // and then from random restarts drawn from `rng`; returns the first solution within tolerance.
  // Errors: INVALID_ARGUMENT for a bad seed or a non-finite target; NOT_FOUND ("pose unreachable")
  // when no try converges, with the best residual in the message.
  absl::StatusOr<Eigen::VectorXd> SolveIk(const Eigen::Isometry3d& X_WE_target,
                                          const Eigen::VectorXd& q_seed, const IkOptions& options,
                                          Rng* rng) const;

  // SHA-256 over the kinematics, limits, every link's collision geometry (mesh content, not file
  // names), which joints are planned and where the others are held, and the SRDF's
  // disable_collisions pairs when an SRDF was given (robots loaded without one hash as before).
  // Collision checkers extend it with their own settings (allowed-collision matrix, padding) for
  // the full collision-model hash.
  const std::string& content_hash() const { return content_hash_; }
  // content_hash() without the TCP (X_TipE): what collision verdicts and link poses depend on.
  // Two processes with the same collision hash place every link alike for the same joints.
  const std::string& collision_hash() const { return collision_hash_; }

 private:
  RobotModel() = default;
  // With `package` null, the SRDF, joint limits and meshes are files found from `options` and
  // `base_dir`; else they are the package's bytes (and `options`' paths are unused).
  static absl::StatusOr<RobotModel> Build(const std::string& urdf_xml, const std::string& origin,
                                          const std::string& base_dir, const LoadOptions& options,
                                          const RobotPackage* package = nullptr);

  std::string name_;
  std::vector<Link> links_;  // topological order: parent index < own index
  std::vector<ChainJoint> chain_;
  std::vector<std::string> joint_names_;
  std::vector<JointLimits> limits_;
  int tip_link_ = -1;
  std::string group_;
  bool has_srdf_ = false;
  std::vector<SrdfCollisionPair> srdf_disabled_collisions_;
  std::vector<std::pair<std::string, Eigen::VectorXd>> named_configurations_;
  Eigen::Isometry3d X_TipE_ = Eigen::Isometry3d::Identity();
  Eigen::Isometry3d X_LastE_ = Eigen::Isometry3d::Identity();
  std::string content_hash_;
  std::string collision_hash_;
};

}  // namespace vrc::model
