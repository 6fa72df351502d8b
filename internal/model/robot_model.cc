#include "internal/model/robot_model.h"

#include <console_bridge/console.h>
#include <tinyxml.h>
#include <urdf_parser/urdf_parser.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <map>
#include <mutex>
#include <numbers>
#include <optional>
#include <set>
#include <sstream>
#include <system_error>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "internal/common/check.h"
#include "internal/common/file.h"
#include "internal/common/sha256.h"
#include "internal/common/status_macros.h"
#include "internal/model/robot_package.h"
#include "internal/model/srdf.h"
#include "internal/model/tinyxml_text.h"

namespace vrc::model {
namespace {

namespace fs = std::filesystem;
using Matrix6X = Eigen::Matrix<double, 6, Eigen::Dynamic>;

constexpr double kPi = std::numbers::pi;

// Debian's Abseil has its own string_view type, which std::string_view does not convert to.
absl::string_view Sv(std::string_view s) { return absl::string_view(s.data(), s.size()); }

bool IsMovable(JointType type) { return type != JointType::kFixed; }

// Moves the frame X (the joint frame J) by the joint's motion, turning it into the child link's
// frame. In place and allocation-free: this is the inner loop of every planner.
inline void ApplyJointMotion(JointType type, const Eigen::Vector3d& axis_J, double q,
                             Eigen::Isometry3d* X) {
  switch (type) {
    case JointType::kRevolute:
    case JointType::kContinuous: {
      // Most URDF joints turn about a coordinate axis of their frame: then the rotation only mixes
      // two columns of X (12 products instead of building a rotation matrix and a 3x3 product;
      // link poses are about a tenth of a Pick & Place plan's instructions).
      for (int k = 0; k < 3; ++k) {
        const int i = (k + 1) % 3, j = (k + 2) % 3;
        if (axis_J[i] != 0.0 || axis_J[j] != 0.0 || std::abs(axis_J[k]) != 1.0) continue;
        const double angle = axis_J[k] * q;
        const double c = std::cos(angle), s = std::sin(angle);
        const Eigen::Vector3d L_i = X->linear().col(i), L_j = X->linear().col(j);
        X->linear().col(i) = c * L_i + s * L_j;
        X->linear().col(j) = c * L_j - s * L_i;
        return;
      }
      X->linear() = X->linear() * Eigen::AngleAxisd(q, axis_J).toRotationMatrix();
      break;
    }
    case JointType::kPrismatic:
      X->translation() += X->linear() * (q * axis_J);
      break;
    case JointType::kFixed:
      break;
  }
}

// X_AL from X_AP: one link down from its parent P, through the joint's origin and its motion at
// q (or its frozen position off the chain).
inline void MoveToChild(const Link& link, const Eigen::VectorXd& q, Eigen::Isometry3d* X) {
  // Most joint origins only translate (every one of the bundled arm's): then the product with X_PJ
  // is X's translation moved by its rotation, 9 products instead of a 4x4 product, with the same
  // bits (Eigen's isometry product computes the translation by the same expression, and R * I = R).
  if (link.X_PJ.linear() == Eigen::Matrix3d::Identity()) {
    X->translation() += X->linear() * link.X_PJ.translation();
  } else {
    *X = *X * link.X_PJ;
  }
  const double position = link.q_index >= 0 ? q[link.q_index] : link.frozen_position;
  ApplyJointMotion(link.joint_type, link.axis_J, position, X);
}

// One pass down the chain: the end-effector pose and, when J is given, its geometric Jacobian.
void ChainKinematics(const std::vector<ChainJoint>& chain, const Eigen::Isometry3d& X_LastE,
                     const Eigen::VectorXd& q, Eigen::Isometry3d* X_WE, Matrix6X* J) {
  const int n = static_cast<int>(chain.size());
  Eigen::Isometry3d X_WM = Eigen::Isometry3d::Identity();  // moving frame of the last joint seen
  // Joint axes and origins in the world; Jacobian columns need E's final position first.
  Eigen::Matrix<double, 3, Eigen::Dynamic> a_W(3, J != nullptr ? n : 0);
  Eigen::Matrix<double, 3, Eigen::Dynamic> p_WJ(3, J != nullptr ? n : 0);
  for (int k = 0; k < n; ++k) {
    const ChainJoint& joint = chain[k];
    X_WM = X_WM * joint.X_prev_J;
    if (J != nullptr) {
      a_W.col(k) = X_WM.linear() * joint.axis_J;
      p_WJ.col(k) = X_WM.translation();
    }
    ApplyJointMotion(joint.type, joint.axis_J, q[k], &X_WM);
  }
  *X_WE = X_WM * X_LastE;
  if (J == nullptr) return;
  J->resize(6, n);
  const Eigen::Vector3d p_WE = X_WE->translation();
  for (int k = 0; k < n; ++k) {
    if (chain[k].type == JointType::kPrismatic) {
      J->col(k).head<3>().setZero();
      J->col(k).tail<3>() = a_W.col(k);
    } else {
      J->col(k).head<3>() = a_W.col(k);
      J->col(k).tail<3>() = a_W.col(k).cross(p_WE - p_WJ.col(k));
    }
  }
}

// ----------------------------------------------------------------------------------------------
// URDF parsing

// urdfdom reports why it failed only through console_bridge; collect that text so that the
// status can say what is wrong instead of pointing at the console.
class CollectingOutputHandler : public console_bridge::OutputHandler {
 public:
  void log(const std::string& text, console_bridge::LogLevel level, const char* /*filename*/,
           int /*line*/) override {
    if (level < console_bridge::CONSOLE_BRIDGE_LOG_ERROR) return;
    if (!errors_.empty()) errors_ += "; ";
    errors_ += text;
  }
  const std::string& errors() const { return errors_; }

 private:
  std::string errors_;
};

// A link on a loop of the joints' parent -> child edges, if there is one. urdfdom puts every
// child into its parent's child_links (shared_ptr) before it looks for the root, so a loop (a
// joint from a link to itself, a ring of links, or a ring beside the tree) is a reference cycle
// that outlives the parse, whether the parse then fails ("no root") or succeeds: each such file
// leaked its links (found by tests/fuzz, corpus/urdf/leak-joint-loop.urdf). Read with TinyXML
// before urdfdom sees it; text that is not XML is left to urdfdom's message.
std::optional<std::string> LinkOnJointLoop(const std::string& xml) {
  TiXmlDocument doc;
  const std::string text = TinyXmlText(xml);
  doc.Parse(text.c_str());
  const TiXmlElement* robot = doc.Error() ? nullptr : doc.FirstChildElement("robot");
  if (robot == nullptr) return std::nullopt;
  std::map<std::string, std::vector<std::string>> children;  // parent link -> child links
  std::map<std::string, int> parents;                        // link -> joints naming it child
  for (const TiXmlElement* joint = robot->FirstChildElement("joint"); joint != nullptr;
       joint = joint->NextSiblingElement("joint")) {
    const TiXmlElement* parent = joint->FirstChildElement("parent");
    const TiXmlElement* child = joint->FirstChildElement("child");
    const char* parent_link = parent != nullptr ? parent->Attribute("link") : nullptr;
    const char* child_link = child != nullptr ? child->Attribute("link") : nullptr;
    if (parent_link == nullptr || child_link == nullptr) continue;  // urdfdom says which
    children[parent_link].push_back(child_link);
    parents[parent_link] += 0;
    ++parents[child_link];
  }
  // Kahn's algorithm from the links no joint names as child: what it never reaches is on a loop
  // or below one.
  std::vector<std::string> ready;
  for (const auto& [link, count] : parents) {
    if (count == 0) ready.push_back(link);
  }
  while (!ready.empty()) {
    const std::string link = ready.back();
    ready.pop_back();
    for (const std::string& child : children[link]) {
      if (--parents[child] == 0) ready.push_back(child);
    }
  }
  for (const auto& [link, count] : parents) {
    if (count > 0) return link;
  }
  return std::nullopt;
}

absl::StatusOr<urdf::ModelInterfaceSharedPtr> ParseUrdf(const std::string& xml,
                                                        const std::string& origin) {
  if (std::optional<std::string> link = LinkOnJointLoop(xml); link.has_value()) {
    return absl::InvalidArgumentError(
        absl::StrCat(origin, ": malformed URDF: its joints form a loop (link '", *link,
                     "' is on it or below it); a URDF is a tree"));
  }
  // The console_bridge output handler is process-global; loads on several threads take turns.
  // A plain std::mutex: what it guards is console_bridge's global, which ABSL_GUARDED_BY cannot
  // name.
  static std::mutex* const mu = new std::mutex;
  std::lock_guard<std::mutex> lock(*mu);
  CollectingOutputHandler handler;
  console_bridge::useOutputHandler(&handler);
  urdf::ModelInterfaceSharedPtr model;
  std::string exception;
  try {
    model = urdf::parseURDF(TinyXmlText(xml));  // urdfdom parses with TinyXML
  } catch (const std::exception& e) {
    exception = e.what();
  } catch (...) {
    exception = "unknown exception";
  }
  console_bridge::restorePreviousOutputHandler();
  // urdfdom logs some errors and carries on, e.g. it drops a <collision> whose numbers do not
  // parse; a robot silently missing collision geometry is worse than a rejected file.
  if (model != nullptr && model->getRoot() != nullptr && handler.errors().empty() &&
      exception.empty()) {
    return model;
  }
  std::string reason = handler.errors();
  if (!exception.empty())
    reason = reason.empty() ? exception : absl::StrCat(reason, "; ", exception);
  if (reason.empty()) reason = "urdfdom rejected it";
  return absl::InvalidArgumentError(absl::StrCat(origin, ": malformed URDF: ", reason));
}

bool Finite(const urdf::Vector3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

absl::StatusOr<Eigen::Isometry3d> ToIsometry(const urdf::Pose& pose, std::string_view what) {
  const urdf::Rotation& r = pose.rotation;
  if (!Finite(pose.position) || !std::isfinite(r.x) || !std::isfinite(r.y) || !std::isfinite(r.z) ||
      !std::isfinite(r.w)) {
    return absl::InvalidArgumentError(absl::StrCat(Sv(what), ": <origin> is not finite"));
  }
  Eigen::Quaterniond quat(r.w, r.x, r.y, r.z);
  if (quat.norm() < 1e-9) {
    return absl::InvalidArgumentError(absl::StrCat(Sv(what), ": <origin> has no valid rotation"));
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = quat.normalized().toRotationMatrix();
  X.translation() = Eigen::Vector3d(pose.position.x, pose.position.y, pose.position.z);
  return X;
}

// ----------------------------------------------------------------------------------------------
// Files: package:// resolution, joint_limits.yaml

std::string ReadPackageXmlName(const fs::path& dir) {
  std::ifstream in(dir / "package.xml");
  if (!in) return "";
  std::stringstream buffer;
  buffer << in.rdbuf();
  const std::string xml = buffer.str();
  // Good enough for package.xml: the first <name> element is the package's name.
  const size_t open = xml.find("<name>");
  if (open == std::string::npos) return "";
  const size_t begin = open + 6;
  const size_t close = xml.find("</name>", begin);
  if (close == std::string::npos) return "";
  std::string name = xml.substr(begin, close - begin);
  const auto not_space = [](unsigned char c) { return !std::isspace(c); };
  name.erase(name.begin(), std::find_if(name.begin(), name.end(), not_space));
  name.erase(std::find_if(name.rbegin(), name.rend(), not_space).base(), name.end());
  return name;
}

bool IsFile(const fs::path& p) {
  std::error_code ec;
  return fs::is_regular_file(p, ec);
}
bool IsDirectory(const fs::path& p) {
  std::error_code ec;
  return fs::is_directory(p, ec);
}

// Candidate files for a mesh URI, most preferred first (see LoadOptions::package_paths).
std::vector<fs::path> MeshCandidates(const std::string& uri, const std::string& base_dir,
                                     const LoadOptions& options) {
  constexpr std::string_view kPackage = "package://";
  constexpr std::string_view kFile = "file://";
  if (uri.rfind(kFile, 0) == 0) return {fs::path(uri.substr(kFile.size()))};
  if (uri.rfind(kPackage, 0) != 0) {
    const fs::path p(uri);
    return {p.is_absolute() ? p : fs::path(base_dir) / p};
  }
  const std::string rest = uri.substr(kPackage.size());
  const size_t slash = rest.find('/');
  const std::string package = rest.substr(0, slash);
  const std::string relative = slash == std::string::npos ? "" : rest.substr(slash + 1);

  std::vector<std::string> dirs = options.package_paths;
  if (const char* env = std::getenv("ROS_PACKAGE_PATH"); env != nullptr) {
    for (absl::string_view d : absl::StrSplit(env, ':', absl::SkipEmpty())) dirs.emplace_back(d);
  }
  std::vector<fs::path> candidates;
  for (const std::string& d : dirs) {
    const fs::path dir(d);
    if (IsDirectory(dir / package)) candidates.push_back(dir / package / relative);
    fs::path name = dir.lexically_normal();
    if (name.filename().empty()) name = name.parent_path();  // "dir/" names no file
    if (IsDirectory(dir) && (name.filename() == package || ReadPackageXmlName(dir) == package)) {
      candidates.push_back(dir / relative);
    }
  }
  std::error_code ec;
  fs::path ancestor = fs::absolute(fs::path(base_dir), ec).lexically_normal();
  while (!ec && !ancestor.empty()) {
    if (ancestor.filename() == package) candidates.push_back(ancestor / relative);
    if (ancestor == ancestor.parent_path()) break;
    ancestor = ancestor.parent_path();
  }
  return candidates;
}

struct YamlLimits {
  std::optional<double> max_velocity;
  std::optional<double> max_acceleration;
  std::optional<double> max_jerk;  // kept, unused (see JointLimits::max_jerk)
};

// MoveIt joint_limits.yaml text; `path` names it in messages.
absl::StatusOr<std::map<std::string, YamlLimits>> ParseJointLimitsYaml(const std::string& text,
                                                                       const std::string& path) {
  std::map<std::string, YamlLimits> result;
  try {
    const YAML::Node root = YAML::Load(text);
    const YAML::Node limits = root["joint_limits"];
    if (!limits.IsMap()) {
      return absl::InvalidArgumentError(
          absl::StrCat(path, ": no 'joint_limits' map (MoveIt joint_limits.yaml format)"));
    }
    for (const auto& entry : limits) {
      const std::string joint = entry.first.as<std::string>();
      const YAML::Node& node = entry.second;
      YamlLimits& out = result[joint];
      const auto read = [&](const char* has_key, const char* value_key,
                            std::optional<double>* value) -> absl::Status {
        if (!node[has_key] || !node[has_key].as<bool>()) return absl::OkStatus();
        if (!node[value_key]) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, ": joint '", joint, "' sets ", has_key, " but no ", value_key));
        }
        const double v = node[value_key].as<double>();
        if (!std::isfinite(v) || v <= 0) {
          return absl::InvalidArgumentError(
              absl::StrCat(path, ": joint '", joint, "' ", value_key, " = ", v, " must be > 0"));
        }
        *value = v;
        return absl::OkStatus();
      };
      VRC_RETURN_IF_ERROR(read("has_velocity_limits", "max_velocity", &out.max_velocity));
      VRC_RETURN_IF_ERROR(
          read("has_acceleration_limits", "max_acceleration", &out.max_acceleration));
      VRC_RETURN_IF_ERROR(read("has_jerk_limits", "max_jerk", &out.max_jerk));
    }
  } catch (const YAML::Exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": bad joint limits YAML: ", e.what()));
  }
  return result;
}

absl::StatusOr<std::string> ReadJointLimitsFile(const std::string& path) {
  if (!IsFile(path)) {
    return absl::NotFoundError(absl::StrCat("joint limits file '", path, "' does not exist"));
  }
  return ReadTextFile(path, "joint limits");
}

// The joint_limits.yaml a load reads (LoadOptions::joint_limits_yaml); "" when there is none.
std::string FindJointLimitsYaml(const LoadOptions& options, const std::string& base_dir) {
  if (!options.joint_limits_yaml.empty()) return options.joint_limits_yaml;
  std::vector<fs::path> candidates;
  if (!options.srdf_path.empty()) {
    const fs::path srdf_dir = fs::path(options.srdf_path).parent_path();
    candidates.push_back(srdf_dir / "joint_limits.yaml");
    candidates.push_back(srdf_dir / "config" / "joint_limits.yaml");
  }
  candidates.push_back(fs::path(base_dir) / "joint_limits.yaml");
  candidates.push_back(fs::path(base_dir) / ".." / "config" / "joint_limits.yaml");
  for (const fs::path& p : candidates) {
    if (IsFile(p)) return p.string();
  }
  return "";
}

// The file a mesh URI names (normalized), or NOT_FOUND listing the paths tried; `what` names the
// link's collision element.
absl::StatusOr<std::string> ResolveMeshFile(const std::string& uri, const std::string& base_dir,
                                            const LoadOptions& options, const std::string& what) {
  const std::vector<fs::path> candidates = MeshCandidates(uri, base_dir, options);
  const auto found = std::find_if(candidates.begin(), candidates.end(), IsFile);
  if (found == candidates.end()) {
    std::vector<std::string> tried;
    for (const fs::path& p : candidates) tried.push_back(p.string());
    return absl::NotFoundError(
        absl::StrCat(what, ": mesh '", uri, "' not found",
                     tried.empty() ? std::string(" (package not found)")
                                   : absl::StrCat(" (tried ", absl::StrJoin(tried, ", "), ")")));
  }
  return found->lexically_normal().string();
}

// Every collision element of the URDF's links (urdfdom keeps a link's first one apart as well).
std::vector<urdf::CollisionSharedPtr> Collisions(const urdf::Link& l) {
  std::vector<urdf::CollisionSharedPtr> collisions = l.collision_array;
  if (collisions.empty() && l.collision != nullptr) collisions.push_back(l.collision);
  return collisions;
}

// ----------------------------------------------------------------------------------------------
// SRDF planning groups

struct Mimic {
  std::string joint;
  double multiplier = 1;
  double offset = 0;
};

// The link whose parent joint is `joint`, or -1.
int FindJointLink(const std::vector<Link>& links, std::string_view joint) {
  for (size_t i = 1; i < links.size(); ++i) {
    if (links[i].joint_name == joint) return static_cast<int>(i);
  }
  return -1;
}

int FindLinkIndex(const std::vector<Link>& links, std::string_view name) {
  for (size_t i = 0; i < links.size(); ++i) {
    if (links[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

bool IsAncestorLink(const std::vector<Link>& links, int ancestor, int link) {
  for (int l = link; l >= 0; l = links[l].parent) {
    if (l == ancestor) return true;
  }
  return false;
}

// A planning group resolved against the URDF: the links whose parent joints it plans (root first)
// and the base and tip links that span them.
struct GroupPath {
  std::string name;
  std::vector<int> links;
  std::string base_link;
  std::string tip_link;
};

absl::StatusOr<GroupPath> ResolveGroup(const Srdf& srdf, const std::string& requested,
                                       const std::vector<Link>& links,
                                       const std::vector<std::optional<Mimic>>& mimics,
                                       const std::string& urdf_origin) {
  const SrdfGroup* group = nullptr;
  if (requested.empty()) {
    if (srdf.groups.size() != 1) {
      return absl::InvalidArgumentError(absl::StrCat(
          srdf.origin,
          ": name the planning group (--group); the SRDF's groups: ", srdf.GroupNames()));
    }
    group = &srdf.groups[0];
  } else {
    group = srdf.FindGroup(requested);
    if (group == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(
          srdf.origin, ": no planning group '", requested, "' (groups: ", srdf.GroupNames(), ")"));
    }
  }
  const std::string what = absl::StrCat(srdf.origin, ": group '", group->name, "'");
  const auto not_in_urdf = [&](std::string_view kind, std::string_view name) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": ", Sv(kind), " '", Sv(name), "' is not in the URDF ", urdf_origin));
  };
  std::set<int> planned;
  const auto add = [&](int l) {
    const bool passive = std::find(srdf.passive_joints.begin(), srdf.passive_joints.end(),
                                   links[l].joint_name) != srdf.passive_joints.end();
    if (IsMovable(links[l].joint_type) && !passive && !mimics[l].has_value()) planned.insert(l);
  };
  // Subgroups exist and form no cycle (ParseSrdfString checked).
  std::function<absl::Status(const SrdfGroup&)> collect = [&](const SrdfGroup& g) -> absl::Status {
    for (const SrdfChain& chain : g.chains) {
      const int b = FindLinkIndex(links, chain.base_link);
      if (b < 0) return not_in_urdf("chain base link", chain.base_link);
      const int t = FindLinkIndex(links, chain.tip_link);
      if (t < 0) return not_in_urdf("chain tip link", chain.tip_link);
      if (!IsAncestorLink(links, b, t)) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": chain from '", chain.base_link,
                                                       "' to '", chain.tip_link,
                                                       "' is no path down the URDF's tree"));
      }
      for (int l = t; l != b; l = links[l].parent) add(l);
    }
    for (const std::string& joint : g.joints) {
      const int l = FindJointLink(links, joint);
      if (l < 0) return not_in_urdf("joint", joint);
      add(l);
    }
    for (const std::string& link : g.links) {
      const int l = FindLinkIndex(links, link);
      if (l < 0) return not_in_urdf("link", link);
      if (l > 0) add(l);
    }
    for (const std::string& sub : g.subgroups) VRC_RETURN_IF_ERROR(collect(*srdf.FindGroup(sub)));
    return absl::OkStatus();
  };
  VRC_RETURN_IF_ERROR(collect(*group));
  if (planned.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": no joint to plan (fixed, passive and mimic joints are not planned)"));
  }
  for (size_t l = 1; l < links.size(); ++l) {
    if (!mimics[l].has_value()) continue;
    const int source = FindJointLink(links, mimics[l]->joint);
    if (source >= 0 && planned.count(source) > 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          what, ": joint '", links[l].joint_name, "' mimics the planned joint '", mimics[l]->joint,
          "'; a held joint cannot follow a planned one (not supported)"));
    }
  }
  // One serial path: every planned joint above the deepest one, and no other movable joint
  // between them. Links are in topological order, so along one path the index grows with depth.
  const int shallowest = *planned.begin();
  const int deepest = *planned.rbegin();
  for (int l : planned) {
    if (!IsAncestorLink(links, l, deepest)) {
      return absl::InvalidArgumentError(absl::StrCat(
          what, ": joints '", links[l].joint_name, "' and '", links[deepest].joint_name,
          "' are on different branches: the group's joints do not form one serial path"));
    }
  }
  for (int l = deepest; l != shallowest; l = links[l].parent) {
    if (IsMovable(links[l].joint_type) && planned.count(l) == 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": joint '", links[l].joint_name, "' lies between its joints '",
                       links[shallowest].joint_name, "' and '", links[deepest].joint_name,
                       "' but is not planned: the group's joints do not form one serial path"));
    }
  }
  GroupPath path;
  path.name = group->name;
  path.links.assign(planned.begin(), planned.end());
  if (group->chains.size() == 1 && group->joints.empty() && group->links.empty() &&
      group->subgroups.empty()) {
    path.base_link = group->chains[0].base_link;
    path.tip_link = group->chains[0].tip_link;
  } else {
    path.base_link = links[links[shallowest].parent].name;
    path.tip_link = links[deepest].name;
  }
  return path;
}

// ----------------------------------------------------------------------------------------------
// Hashing

void HashIsometry(const Eigen::Isometry3d& X, Sha256* hash) {
  const Eigen::Matrix<double, 3, 4> m = X.affine();
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 3; ++r) hash->UpdateDouble(m(r, c));
  }
}

}  // namespace

// ------------------------------------------------------------------------------------------------
// Loading

absl::StatusOr<RobotModel> RobotModel::LoadUrdfFile(const std::string& urdf_path,
                                                    const LoadOptions& options) {
  if (!IsFile(urdf_path)) {
    return absl::NotFoundError(absl::StrCat("URDF file '", urdf_path, "' does not exist"));
  }
  std::ifstream in(urdf_path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  if (!in && !in.eof()) {
    return absl::NotFoundError(absl::StrCat("URDF file '", urdf_path, "' cannot be read"));
  }
  std::error_code ec;
  const fs::path dir = fs::absolute(fs::path(urdf_path), ec).parent_path();
  return Build(buffer.str(), urdf_path, dir.string(), options);
}

absl::StatusOr<RobotModel> RobotModel::LoadUrdfString(const std::string& urdf_xml,
                                                      const std::string& base_dir,
                                                      const LoadOptions& options) {
  return Build(urdf_xml, "URDF string", base_dir, options);
}

absl::StatusOr<RobotModel> RobotModel::LoadPackage(const RobotPackage& package) {
  LoadOptions options;
  options.base_link = package.base_link;
  options.tip_link = package.tip_link;
  options.group = package.group;
  options.held_positions = package.held_positions;
  // Build reads the package's SRDF when srdf_path is set; the name is for messages.
  if (!package.srdf_xml.empty()) {
    options.srdf_path = package.srdf_name.empty() ? "package SRDF" : package.srdf_name;
  }
  return Build(package.urdf_xml, package.urdf_name.empty() ? "package URDF" : package.urdf_name, "",
               options, &package);
}

uint64_t RobotPackage::ByteSize() const {
  uint64_t bytes = urdf_xml.size() + srdf_xml.size() + joint_limits_yaml.size() + group.size() +
                   base_link.size() + tip_link.size();
  for (const auto& [joint, value] : held_positions) bytes += joint.size() + sizeof(value);
  for (const auto& [uri, content] : meshes) bytes += uri.size() + content.size();
  return bytes;
}

absl::StatusOr<RobotPackage> ReadRobotPackage(const std::string& urdf_path,
                                              const LoadOptions& options) {
  RobotPackage package;
  if (!IsFile(urdf_path)) {
    return absl::NotFoundError(absl::StrCat("URDF file '", urdf_path, "' does not exist"));
  }
  VRC_ASSIGN_OR_RETURN(package.urdf_xml, ReadTextFile(urdf_path, "URDF"));
  package.urdf_name = fs::path(urdf_path).filename().string();
  std::error_code ec;
  const std::string base_dir = fs::absolute(fs::path(urdf_path), ec).parent_path().string();
  if (!options.srdf_path.empty()) {
    VRC_ASSIGN_OR_RETURN(package.srdf_xml, ReadTextFile(options.srdf_path, "SRDF"));
    package.srdf_name = fs::path(options.srdf_path).filename().string();
  }
  if (const std::string yaml = FindJointLimitsYaml(options, base_dir); !yaml.empty()) {
    VRC_ASSIGN_OR_RETURN(package.joint_limits_yaml, ReadJointLimitsFile(yaml));
    package.joint_limits_name = fs::path(yaml).filename().string();
  }
  package.group = options.group;
  package.base_link = options.base_link;
  package.tip_link = options.tip_link;
  package.held_positions = options.held_positions;
  VRC_ASSIGN_OR_RETURN(const urdf::ModelInterfaceSharedPtr urdf,
                       ParseUrdf(package.urdf_xml, urdf_path));
  std::vector<urdf::LinkSharedPtr> links;
  urdf->getLinks(links);
  for (const urdf::LinkSharedPtr& l : links) {
    for (const urdf::CollisionSharedPtr& c : Collisions(*l)) {
      if (c == nullptr || c->geometry == nullptr || c->geometry->type != urdf::Geometry::MESH) {
        continue;
      }
      const std::string& uri = static_cast<const urdf::Mesh&>(*c->geometry).filename;
      if (package.meshes.count(uri) > 0) continue;
      VRC_ASSIGN_OR_RETURN(
          const std::string path,
          ResolveMeshFile(uri, base_dir, options,
                          absl::StrCat(urdf_path, ": link '", l->name, "' collision")));
      std::ifstream in(path, std::ios::binary);
      std::stringstream bytes;
      bytes << in.rdbuf();
      if (!in && !in.eof()) {
        return absl::NotFoundError(absl::StrCat("mesh file '", path, "' cannot be read"));
      }
      package.meshes.emplace(uri, bytes.str());
    }
  }
  return package;
}

absl::StatusOr<RobotModel> RobotModel::Build(const std::string& urdf_xml, const std::string& origin,
                                             const std::string& base_dir,
                                             const LoadOptions& options,
                                             const RobotPackage* package) {
  VRC_ASSIGN_OR_RETURN(const urdf::ModelInterfaceSharedPtr urdf, ParseUrdf(urdf_xml, origin));
  RobotModel model;
  model.name_ = urdf->getName();

  // Links in depth-first order from the root, so that a parent always precedes its children.
  std::vector<urdf::LinkConstSharedPtr> urdf_links;
  {
    std::vector<urdf::LinkConstSharedPtr> stack = {urdf->getRoot()};
    std::vector<int> parents = {-1};
    while (!stack.empty()) {
      urdf::LinkConstSharedPtr l = stack.back();
      const int parent = parents.back();
      stack.pop_back();
      parents.pop_back();
      const int index = static_cast<int>(urdf_links.size());
      urdf_links.push_back(l);
      Link link;
      link.name = l->name;
      link.parent = parent;
      model.links_.push_back(std::move(link));
      // Reverse so that children come out in urdfdom's (joint-name) order.
      for (auto it = l->child_links.rbegin(); it != l->child_links.rend(); ++it) {
        stack.push_back(*it);
        parents.push_back(index);
      }
    }
  }
  const int num_links = static_cast<int>(model.links_.size());

  // Joints: frames, axes and raw URDF limits. Planar and floating joints are not supported on
  // the chain; elsewhere they are held at their zero pose, i.e. treated as fixed.
  std::vector<JointLimits> urdf_limits(num_links);
  std::vector<bool> has_urdf_velocity(num_links, false);
  std::vector<bool> unsupported(num_links, false);
  std::vector<std::optional<Mimic>> mimics(num_links);
  for (int i = 1; i < num_links; ++i) {
    const urdf::JointConstSharedPtr j = urdf_links[i]->parent_joint;
    VRC_CHECK(j != nullptr) << "urdfdom link without parent joint: " << urdf_links[i]->name;
    Link& link = model.links_[i];
    link.joint_name = j->name;
    const std::string what = absl::StrCat(origin, ": joint '", j->name, "'");
    VRC_ASSIGN_OR_RETURN(link.X_PJ, ToIsometry(j->parent_to_joint_origin_transform, what));
    switch (j->type) {
      case urdf::Joint::REVOLUTE:
        link.joint_type = JointType::kRevolute;
        break;
      case urdf::Joint::CONTINUOUS:
        link.joint_type = JointType::kContinuous;
        break;
      case urdf::Joint::PRISMATIC:
        link.joint_type = JointType::kPrismatic;
        break;
      case urdf::Joint::FIXED:
        link.joint_type = JointType::kFixed;
        break;
      default:
        link.joint_type = JointType::kFixed;
        unsupported[i] = true;
        break;
    }
    if (!IsMovable(link.joint_type)) continue;
    if (j->mimic != nullptr) {
      mimics[i] = Mimic{j->mimic->joint_name, j->mimic->multiplier, j->mimic->offset};
    }
    const Eigen::Vector3d axis(j->axis.x, j->axis.y, j->axis.z);
    if (!axis.allFinite() || axis.norm() < 1e-9) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": <axis> (", axis.x(), " ", axis.y(),
                                                     " ", axis.z(),
                                                     ") must be finite and non-zero"));
    }
    link.axis_J = axis.normalized();
    JointLimits& limits = urdf_limits[i];
    if (link.joint_type == JointType::kContinuous) {
      // See JointLimits: one full turn, so that uniform sampling covers every orientation once.
      limits.lower = -kPi;
      limits.upper = kPi;
    } else if (j->limits == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": no <limit>"));
    } else {
      limits.lower = j->limits->lower;
      limits.upper = j->limits->upper;
      if (!std::isfinite(limits.lower) || !std::isfinite(limits.upper)) {
        return absl::InvalidArgumentError(absl::StrCat(what, ": <limit> lower/upper not finite"));
      }
      if (limits.lower > limits.upper) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": <limit> lower ", limits.lower, " > upper ", limits.upper));
      }
    }
    if (j->limits != nullptr) {
      // Checked once we know whether joint_limits.yaml overrides it.
      limits.max_velocity = j->limits->velocity;
      has_urdf_velocity[i] = true;
    }
  }

  // Base and tip.
  const auto find = [&](const std::string& name) { return FindLinkIndex(model.links_, name); };
  const auto is_ancestor = [&](int ancestor, int link) {
    return IsAncestorLink(model.links_, ancestor, link);
  };

  // The SRDF's planning group: which joints are planned, and the base and tip they imply.
  std::string base_link = options.base_link;
  std::string tip_link = options.tip_link;
  std::optional<Srdf> srdf;
  GroupPath group;
  if (!options.group.empty() && options.srdf_path.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("planning group '", options.group, "' needs an SRDF (--srdf)"));
  }
  if (!options.srdf_path.empty()) {
    if (package != nullptr) {
      VRC_ASSIGN_OR_RETURN(srdf, ParseSrdfString(package->srdf_xml, options.srdf_path));
    } else {
      VRC_ASSIGN_OR_RETURN(srdf, ParseSrdfFile(options.srdf_path));
    }
    VRC_ASSIGN_OR_RETURN(group, ResolveGroup(*srdf, options.group, model.links_, mimics, origin));
    if (base_link.empty()) base_link = group.base_link;
    if (tip_link.empty()) tip_link = group.tip_link;
    model.group_ = group.name;
    model.has_srdf_ = true;
  }
  const int base = base_link.empty() ? 0 : find(base_link);
  if (base < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(origin, ": base link '", base_link, "' is not in the URDF"));
  }
  int tip = -1;
  if (!tip_link.empty()) {
    tip = find(tip_link);
    if (tip < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(origin, ": tip link '", tip_link, "' is not in the URDF"));
    }
  } else {
    // The movable joints below the base must lie on one path; the deepest one ends it.
    int deepest = -1;
    for (int i = 0; i < num_links; ++i) {
      if (!IsMovable(model.links_[i].joint_type) || !is_ancestor(base, i) || i == base) continue;
      if (deepest < 0 || is_ancestor(deepest, i)) {
        deepest = i;
      } else if (!is_ancestor(i, deepest)) {
        return absl::InvalidArgumentError(absl::StrCat(
            origin, ": movable joints '", model.links_[deepest].joint_name, "' and '",
            model.links_[i].joint_name, "' are on different branches; give a tip link"));
      }
    }
    if (deepest < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(origin, ": no movable joint below base '", model.links_[base].name, "'"));
    }
    // Follow a unique chain of fixed children (flange, tool0, ...).
    tip = deepest;
    while (true) {
      int only_child = -1;
      int children = 0;
      for (int i = tip + 1; i < num_links; ++i) {
        if (model.links_[i].parent == tip) {
          ++children;
          only_child = i;
        }
      }
      if (children != 1) break;
      tip = only_child;
    }
  }
  if (!is_ancestor(base, tip)) {
    return absl::InvalidArgumentError(absl::StrCat(origin, ": no path from base '",
                                                   model.links_[base].name, "' to tip '",
                                                   model.links_[tip].name, "'"));
  }
  model.tip_link_ = tip;

  // The chain: movable joints on the path from base to tip.
  std::vector<int> chain_links;
  for (int l = tip; l != base; l = model.links_[l].parent) {
    if (unsupported[l]) {
      return absl::InvalidArgumentError(absl::StrCat(origin, ": joint '",
                                                     model.links_[l].joint_name,
                                                     "' on the chain is planar or floating, "
                                                     "which is not supported"));
    }
    if (IsMovable(model.links_[l].joint_type)) chain_links.push_back(l);
  }
  std::reverse(chain_links.begin(), chain_links.end());
  if (chain_links.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(origin, ": the chain from base '", model.links_[base].name, "' to tip '",
                     model.links_[tip].name, "' has no movable joint"));
  }
  if (srdf.has_value() && chain_links != group.links) {
    const auto joint_list = [&](const std::vector<int>& ls) {
      std::vector<std::string> names;
      for (int l : ls) names.push_back(model.links_[l].joint_name);
      return absl::StrJoin(names, ", ");
    };
    return absl::InvalidArgumentError(absl::StrCat(
        srdf->origin, ": group '", group.name, "' plans joints [", joint_list(group.links),
        "], but the chain from base '", model.links_[base].name, "' to tip '",
        model.links_[tip].name, "' has [", joint_list(chain_links), "]"));
  }

  // Limits: URDF position limits, velocity and acceleration from joint_limits.yaml when present.
  std::map<std::string, YamlLimits> yaml_limits;
  if (package != nullptr) {
    if (!package->joint_limits_yaml.empty()) {
      VRC_ASSIGN_OR_RETURN(yaml_limits, ParseJointLimitsYaml(package->joint_limits_yaml,
                                                             package->joint_limits_name.empty()
                                                                 ? "package joint limits"
                                                                 : package->joint_limits_name));
    }
  } else if (const std::string yaml_path = FindJointLimitsYaml(options, base_dir);
             !yaml_path.empty()) {
    VRC_ASSIGN_OR_RETURN(const std::string text, ReadJointLimitsFile(yaml_path));
    VRC_ASSIGN_OR_RETURN(yaml_limits, ParseJointLimitsYaml(text, yaml_path));
  }
  for (int k = 0; k < static_cast<int>(chain_links.size()); ++k) {
    const int l = chain_links[k];
    Link& link = model.links_[l];
    link.q_index = k;
    JointLimits limits = urdf_limits[l];
    const auto yaml = yaml_limits.find(link.joint_name);
    if (yaml != yaml_limits.end() && yaml->second.max_velocity.has_value()) {
      limits.max_velocity = *yaml->second.max_velocity;
    } else if (!has_urdf_velocity[l]) {
      limits.max_velocity = link.joint_type == JointType::kPrismatic ? 0.5 : 1.0;
    } else if (!std::isfinite(limits.max_velocity) || limits.max_velocity <= 0) {
      return absl::InvalidArgumentError(absl::StrCat(origin, ": joint '", link.joint_name,
                                                     "': <limit> velocity ", limits.max_velocity,
                                                     " must be > 0"));
    }
    if (yaml != yaml_limits.end() && yaml->second.max_acceleration.has_value()) {
      limits.max_acceleration = *yaml->second.max_acceleration;
    } else {
      limits.max_acceleration = 2 * limits.max_velocity;
    }
    if (yaml != yaml_limits.end() && yaml->second.max_jerk.has_value()) {
      limits.max_jerk = *yaml->second.max_jerk;
    }
    model.chain_.push_back(
        ChainJoint{l, link.joint_type, Eigen::Isometry3d::Identity(), link.axis_J});
    model.joint_names_.push_back(link.joint_name);
    model.limits_.push_back(limits);
  }
  // Movable joints off the chain: at the caller's value, else following the joint they mimic when
  // that one was given a value, else at 0 or the limit nearest to it.
  for (const auto& [joint, value] : options.held_positions) {
    const int l = FindJointLink(model.links_, joint);
    if (l < 0) {
      return absl::InvalidArgumentError(
          absl::StrCat(origin, ": held joint '", joint, "' is not a joint of the URDF"));
    }
    if (!std::isfinite(value)) {
      return absl::InvalidArgumentError(
          absl::StrCat(origin, ": held joint '", joint, "' = ", value, " is not finite"));
    }
  }
  for (int i = 1; i < num_links; ++i) {
    Link& link = model.links_[i];
    if (!IsMovable(link.joint_type) || link.q_index >= 0) continue;
    const auto held = options.held_positions.find(link.joint_name);
    if (held != options.held_positions.end()) {
      link.frozen_position = held->second;
      continue;
    }
    link.frozen_position = std::clamp(0.0, urdf_limits[i].lower, urdf_limits[i].upper);
    if (mimics[i].has_value()) {
      const auto source = options.held_positions.find(mimics[i]->joint);
      const int source_link = FindJointLink(model.links_, mimics[i]->joint);
      if (source != options.held_positions.end() && source_link >= 0 &&
          model.links_[source_link].q_index < 0) {
        link.frozen_position = mimics[i]->multiplier * source->second + mimics[i]->offset;
      }
    }
  }

  // The SRDF's named configurations of the group, and its disable_collisions pairs.
  if (srdf.has_value()) {
    for (const SrdfGroupState& state : srdf->group_states) {
      if (state.group != model.group_) continue;
      const std::string what = absl::StrCat(srdf->origin, ": group_state '", state.name,
                                            "' of group '", state.group, "'");
      Eigen::VectorXd q = Eigen::VectorXd::Constant(static_cast<int>(model.chain_.size()),
                                                    std::numeric_limits<double>::quiet_NaN());
      for (const auto& [joint, value] : state.values) {
        const int l = FindJointLink(model.links_, joint);
        if (l < 0) {
          return absl::InvalidArgumentError(
              absl::StrCat(what, ": joint '", joint, "' is not in the URDF ", origin));
        }
        if (model.links_[l].q_index >= 0) q[model.links_[l].q_index] = value;
      }
      for (int k = 0; k < q.size(); ++k) {
        if (std::isnan(q[k])) {
          return absl::InvalidArgumentError(
              absl::StrCat(what, ": no value for its joint '", model.joint_names_[k], "'"));
        }
      }
      model.named_configurations_.emplace_back(state.name, std::move(q));
    }
    for (const SrdfDisabledCollision& pair : srdf->disabled_collisions) {
      SrdfCollisionPair p{FindLinkIndex(model.links_, pair.link1),
                          FindLinkIndex(model.links_, pair.link2), pair.reason};
      if (p.link_a < 0 || p.link_b < 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            srdf->origin, ": <disable_collisions link1='", pair.link1, "' link2='", pair.link2,
            "'>: link '", p.link_a < 0 ? pair.link1 : pair.link2, "' is not in the URDF ", origin));
      }
      model.srdf_disabled_collisions_.push_back(std::move(p));
    }
  }

  // Constant transforms between consecutive chain joints, for incremental kinematics.
  const auto X_parent_child = [&](int l) {
    Eigen::Isometry3d X = model.links_[l].X_PJ;
    ApplyJointMotion(model.links_[l].joint_type, model.links_[l].axis_J,
                     model.links_[l].frozen_position, &X);
    return X;
  };
  // Pose of `link` in the frame of its ancestor `above` (-1: the world) at frozen positions; the
  // path between them holds no chain joint.
  const auto X_above_link = [&](int above, int link) {
    Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
    for (int l = link; l != above && l > 0; l = model.links_[l].parent) X = X_parent_child(l) * X;
    return X;
  };
  for (size_t k = 0; k < model.chain_.size(); ++k) {
    const int l = model.chain_[k].link;
    const int previous = k == 0 ? -1 : model.chain_[k - 1].link;
    model.chain_[k].X_prev_J =
        X_above_link(previous, model.links_[l].parent) * model.links_[l].X_PJ;
  }
  if (!options.X_TipE.matrix().allFinite()) {
    return absl::InvalidArgumentError(absl::StrCat(origin, ": X_TipE is not finite"));
  }
  model.X_TipE_ = options.X_TipE;
  model.X_LastE_ = X_above_link(model.chain_.back().link, tip) * options.X_TipE;

  // Collision geometry.
  std::map<std::pair<std::string, std::string>, std::shared_ptr<const geometry::TriangleMesh>>
      mesh_cache;
  for (int i = 0; i < num_links; ++i) {
    const urdf::LinkConstSharedPtr& l = urdf_links[i];
    for (const urdf::CollisionSharedPtr& c : Collisions(*l)) {
      if (c == nullptr || c->geometry == nullptr) continue;
      const std::string what = absl::StrCat(origin, ": link '", l->name, "' collision");
      geometry::Geometry g;
      VRC_ASSIGN_OR_RETURN(g.X_FG, ToIsometry(c->origin, what));
      const urdf::Geometry& ug = *c->geometry;
      const auto bad_size = [&](std::string_view shape) {
        return absl::InvalidArgumentError(
            absl::StrCat(what, ": ", Sv(shape), " dimensions must be finite and >= 0"));
      };
      switch (ug.type) {
        case urdf::Geometry::BOX: {
          const auto& box = static_cast<const urdf::Box&>(ug);
          const Eigen::Vector3d size(box.dim.x, box.dim.y, box.dim.z);
          if (!size.allFinite() || (size.array() < 0).any()) return bad_size("box");
          g.shape = geometry::Box{size};
          break;
        }
        case urdf::Geometry::SPHERE: {
          const auto& sphere = static_cast<const urdf::Sphere&>(ug);
          if (!std::isfinite(sphere.radius) || sphere.radius < 0) return bad_size("sphere");
          g.shape = geometry::Sphere{sphere.radius};
          break;
        }
        case urdf::Geometry::CYLINDER: {
          const auto& cyl = static_cast<const urdf::Cylinder&>(ug);
          if (!std::isfinite(cyl.radius) || !std::isfinite(cyl.length) || cyl.radius < 0 ||
              cyl.length < 0) {
            return bad_size("cylinder");
          }
          g.shape = geometry::Cylinder{cyl.radius, cyl.length};
          break;
        }
        case urdf::Geometry::MESH: {
          const auto& mesh = static_cast<const urdf::Mesh&>(ug);
          const Eigen::Vector3d scale(mesh.scale.x, mesh.scale.y, mesh.scale.z);
          // Files: by the path found; a package: by the URI (its key).
          std::string key_path = mesh.filename;
          const std::string* bytes = nullptr;
          if (package != nullptr) {
            const auto it = package->meshes.find(mesh.filename);
            if (it == package->meshes.end()) {
              return absl::NotFoundError(absl::StrCat(what, ": mesh '", mesh.filename,
                                                      "' is not in the package's meshes"));
            }
            bytes = &it->second;
          } else {
            VRC_ASSIGN_OR_RETURN(key_path, ResolveMeshFile(mesh.filename, base_dir, options, what));
          }
          const auto key =
              std::make_pair(key_path, absl::StrCat(scale.x(), " ", scale.y(), " ", scale.z()));
          auto cached = mesh_cache.find(key);
          if (cached == mesh_cache.end()) {
            absl::StatusOr<std::shared_ptr<const geometry::TriangleMesh>> loaded =
                bytes != nullptr ? geometry::LoadMeshFromMemory(*bytes, mesh.filename, scale)
                                 : geometry::LoadMesh(key_path, scale);
            if (!loaded.ok()) {
              return absl::Status(
                  loaded.status().code(),
                  absl::StrCat(what, ": mesh '", mesh.filename, "': ", loaded.status().message()));
            }
            cached = mesh_cache.emplace(key, *std::move(loaded)).first;
          }
          g.shape = geometry::Mesh{mesh.filename, cached->second};
          break;
        }
        default:
          return absl::InvalidArgumentError(absl::StrCat(what, ": unsupported geometry type"));
      }
      model.links_[i].collision.push_back(std::move(g));
    }
  }

  // Content hash: everything that changes what the robot is, nothing about where it came from.
  // The collision hash is the same without the TCP, which moves no link.
  auto hash_model = [&model, num_links](bool with_tcp) {
    Sha256 hash;
    hash.UpdateString("vrc.RobotModel.v1");
    hash.UpdateInt(num_links);
    for (const Link& link : model.links_) {
      hash.UpdateString(link.name);
      hash.UpdateInt(link.parent);
      hash.UpdateString(link.joint_name);
      hash.UpdateInt(static_cast<int>(link.joint_type));
      HashIsometry(link.X_PJ, &hash);
      for (int k = 0; k < 3; ++k) hash.UpdateDouble(link.axis_J[k]);
      hash.UpdateInt(link.q_index);
      hash.UpdateDouble(link.frozen_position);
      hash.UpdateInt(static_cast<int64_t>(link.collision.size()));
      for (const geometry::Geometry& g : link.collision) geometry::HashGeometry(g, &hash);
    }
    hash.UpdateInt(model.tip_link_);
    if (with_tcp) HashIsometry(model.X_TipE_, &hash);
    hash.UpdateInt(static_cast<int64_t>(model.chain_.size()));
    for (size_t k = 0; k < model.chain_.size(); ++k) {
      hash.UpdateInt(model.chain_[k].link);
      const JointLimits& limits = model.limits_[k];
      hash.UpdateDouble(limits.lower);
      hash.UpdateDouble(limits.upper);
      hash.UpdateDouble(limits.max_velocity);
      hash.UpdateDouble(limits.max_acceleration);
    }
    // Only with an SRDF, so that robots loaded without one keep their hashes. The group's joints
    // and the held positions are in the links' q_index and frozen_position above.
    if (model.has_srdf_) {
      hash.UpdateString("srdf.disable_collisions");
      hash.UpdateInt(static_cast<int64_t>(model.srdf_disabled_collisions_.size()));
      for (const SrdfCollisionPair& p : model.srdf_disabled_collisions_) {
        hash.UpdateInt(std::min(p.link_a, p.link_b));
        hash.UpdateInt(std::max(p.link_a, p.link_b));
      }
    }
    return hash.HexDigest();
  };
  model.content_hash_ = hash_model(/*with_tcp=*/true);
  model.collision_hash_ = hash_model(/*with_tcp=*/false);
  return model;
}

// ------------------------------------------------------------------------------------------------
// Queries and kinematics

absl::StatusOr<Eigen::VectorXd> RobotModel::NamedConfiguration(std::string_view name) const {
  for (const auto& [state, q] : named_configurations_) {
    if (state == name) return q;
  }
  if (!has_srdf_) {
    return absl::NotFoundError(absl::StrCat("no named configuration '", Sv(name),
                                            "': the robot was loaded without an SRDF"));
  }
  const std::vector<std::string> names = NamedConfigurationNames();
  return absl::NotFoundError(
      absl::StrCat("no group_state '", Sv(name), "' of group '", group_,
                   "' (its states: ", names.empty() ? "none" : absl::StrJoin(names, ", "), ")"));
}

std::vector<std::string> RobotModel::NamedConfigurationNames() const {
  std::vector<std::string> names;
  for (const auto& entry : named_configurations_) names.push_back(entry.first);
  return names;
}

int RobotModel::FindLink(std::string_view name) const {
  for (int i = 0; i < num_links(); ++i) {
    if (links_[i].name == name) return i;
  }
  return -1;
}

absl::Status RobotModel::CheckConfiguration(const Eigen::VectorXd& q, std::string_view what) const {
  if (q.size() != num_positions()) {
    return absl::InvalidArgumentError(absl::StrCat(Sv(what), " has ", q.size(), " entries, robot '",
                                                   name_, "' has ", num_positions(), " joints"));
  }
  for (int k = 0; k < num_positions(); ++k) {
    if (!std::isfinite(q[k])) {
      return absl::InvalidArgumentError(
          absl::StrCat(Sv(what), ": joint '", joint_names_[k], "' = ", q[k], " is not finite"));
    }
    if (q[k] < limits_[k].lower || q[k] > limits_[k].upper) {
      return absl::InvalidArgumentError(absl::StrCat(Sv(what), ": joint '", joint_names_[k],
                                                     "' = ", q[k], " outside [", limits_[k].lower,
                                                     ", ", limits_[k].upper, "]"));
    }
  }
  return absl::OkStatus();
}

void RobotModel::CalcLinkPoses(const Eigen::VectorXd& q,
                               std::vector<Eigen::Isometry3d>* X_WL) const {
  VRC_CHECK(q.size() == num_positions())
      << "CalcLinkPoses: q has " << q.size() << " entries, expected " << num_positions();
  if (X_WL->size() != links_.size()) X_WL->resize(links_.size());
  (*X_WL)[0].setIdentity();
  for (size_t i = 1; i < links_.size(); ++i) {
    const Link& link = links_[i];
    (*X_WL)[i] = (*X_WL)[link.parent];
    MoveToChild(link, q, &(*X_WL)[i]);
  }
}

namespace {

// The nearest common ancestor of links a and b (links are in topological order: a parent's index
// is below its children's).
int CommonAncestor(const std::vector<Link>& links, int a, int b) {
  while (a != b) {
    if (a > b) {
      a = links[a].parent;
    } else {
      b = links[b].parent;
    }
  }
  return a;
}

// X_CL for an ancestor C of link l, composed root-side first along the path.
Eigen::Isometry3d PoseBelow(const std::vector<Link>& links, int c, int l,
                            const Eigen::VectorXd& q) {
  int path[64];
  int depth = 0;
  for (int i = l; i != c; i = links[i].parent) {
    VRC_CHECK(depth < 64) << "kinematic path deeper than 64 links";
    path[depth++] = i;
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  for (int k = depth - 1; k >= 0; --k) MoveToChild(links[path[k]], q, &X);
  return X;
}

}  // namespace

Eigen::Isometry3d RobotModel::CalcRelativePose(int a, int b, const Eigen::VectorXd& q) const {
  VRC_CHECK(q.size() == num_positions())
      << "CalcRelativePose: q has " << q.size() << " entries, expected " << num_positions();
  VRC_CHECK(a >= 0 && a < num_links() && b >= 0 && b < num_links())
      << "CalcRelativePose: links " << a << ", " << b << " of " << num_links();
  const int c = CommonAncestor(links_, a, b);
  const Eigen::Isometry3d X_CB = PoseBelow(links_, c, b, q);
  if (c == a) return X_CB;
  return PoseBelow(links_, c, a, q).inverse() * X_CB;
}

std::vector<int> RobotModel::PathPositions(int a, int b) const {
  VRC_CHECK(a >= 0 && a < num_links() && b >= 0 && b < num_links())
      << "PathPositions: links " << a << ", " << b << " of " << num_links();
  const int c = CommonAncestor(links_, a, b);
  std::vector<int> positions;
  for (int start : {a, b}) {
    for (int i = start; i != c; i = links_[i].parent) {
      if (links_[i].q_index >= 0) positions.push_back(links_[i].q_index);
    }
  }
  std::sort(positions.begin(), positions.end());
  return positions;
}

Eigen::Isometry3d RobotModel::CalcEndEffectorPose(const Eigen::VectorXd& q) const {
  VRC_CHECK(q.size() == num_positions())
      << "CalcEndEffectorPose: q has " << q.size() << " entries, expected " << num_positions();
  Eigen::Isometry3d X_WE;
  ChainKinematics(chain_, X_LastE_, q, &X_WE, nullptr);
  return X_WE;
}

Eigen::Matrix<double, 6, Eigen::Dynamic> RobotModel::CalcEndEffectorJacobian(
    const Eigen::VectorXd& q) const {
  VRC_CHECK(q.size() == num_positions())
      << "CalcEndEffectorJacobian: q has " << q.size() << " entries, expected " << num_positions();
  Eigen::Isometry3d X_WE;
  Matrix6X J;
  ChainKinematics(chain_, X_LastE_, q, &X_WE, &J);
  return J;
}

// ------------------------------------------------------------------------------------------------
// Inverse kinematics

absl::StatusOr<Eigen::VectorXd> RobotModel::SolveIk(const Eigen::Isometry3d& X_WE_target,
                                                    const Eigen::VectorXd& q_seed,
                                                    const IkOptions& options, Rng* rng) const {
  VRC_RETURN_IF_ERROR(CheckConfiguration(q_seed, "IK seed"));
  if (!X_WE_target.matrix().allFinite()) {
    return absl::InvalidArgumentError("IK target pose is not finite");
  }
  const int n = num_positions();
  const double lambda2 = options.damping * options.damping;
  const Eigen::Vector3d p_target = X_WE_target.translation();
  const Eigen::Matrix3d R_target = X_WE_target.linear();

  // Keeps q inside the limits. A rotary joint whose range spans a full turn (every continuous
  // joint, and e.g. a UR arm's +-2pi) wraps instead of clamping: q and q + 2pi are the same pose,
  // and a clamp there would only be an artificial wall that traps the solver. URDFs write such
  // ranges with few digits ("-3.14159 3.14159"), hence the slack; a value wrapped into the
  // remaining sliver is clamped, which costs the solver at most that much in one step.
  constexpr double kFullTurnSlackRad = 1e-3;
  std::vector<bool> wraps(n);
  for (int k = 0; k < n; ++k) {
    wraps[k] = chain_[k].type != JointType::kPrismatic &&
               limits_[k].upper - limits_[k].lower >= 2 * kPi - kFullTurnSlackRad;
  }
  const auto project = [&](Eigen::VectorXd* q) {
    for (int k = 0; k < n; ++k) {
      double& v = (*q)[k];
      if (wraps[k] && (v < limits_[k].lower || v > limits_[k].upper)) {
        v = limits_[k].lower + std::fmod(v - limits_[k].lower, 2 * kPi);
        if (v < limits_[k].lower) v += 2 * kPi;
      }
      v = std::clamp(v, limits_[k].lower, limits_[k].upper);
    }
  };
  // Error twist from the current pose to the target, in the world: angular then linear.
  struct Error {
    Eigen::Matrix<double, 6, 1> e;
    double position_m;
    double orientation_rad;
    double cost;
  };
  const auto error_of = [&](const Eigen::Isometry3d& X_WE) {
    Error err;
    err.e.tail<3>() = p_target - X_WE.translation();
    const Eigen::AngleAxisd rot(R_target * X_WE.linear().transpose());
    err.e.head<3>() = rot.angle() * rot.axis();
    err.position_m = err.e.tail<3>().norm();
    err.orientation_rad = options.position_only ? 0.0 : err.e.head<3>().norm();
    err.cost = err.position_m * err.position_m + err.orientation_rad * err.orientation_rad;
    return err;
  };
  const auto converged = [&](const Error& err) {
    return err.position_m <= options.position_tolerance_m &&
           err.orientation_rad <= options.orientation_tolerance_rad;
  };

  double best_position = std::numeric_limits<double>::infinity();
  double best_orientation = std::numeric_limits<double>::infinity();
  double best_cost = std::numeric_limits<double>::infinity();
  const int tries = 1 + (rng != nullptr ? std::max(0, options.num_random_restarts) : 0);
  Eigen::VectorXd q(n), q_new(n), dq(n), active(n);
  Matrix6X J(6, n), J_new(6, n), J_active(6, n);
  Eigen::Isometry3d X_WE;
  for (int attempt = 0; attempt < tries; ++attempt) {
    if (attempt == 0) {
      q = q_seed;
    } else {
      for (int k = 0; k < n; ++k) q[k] = rng->Uniform(limits_[k].lower, limits_[k].upper);
    }
    project(&q);
    ChainKinematics(chain_, X_LastE_, q, &X_WE, &J);
    Error err = error_of(X_WE);
    // Levenberg-Marquardt style: the damping starts at options.damping, grows while steps fail
    // to reduce the error (strong nonlinearity) and shrinks on success. Shrinking below the
    // starting value matters near singular poses, where a fixed damping converges only linearly
    // and slowly along the weak direction.
    double mu = lambda2;
    for (int iteration = 0; iteration < options.max_iterations && !converged(err); ++iteration) {
      // Joints resting on a limit that the step would push further are taken out of the
      // problem, so the other joints make up for them instead of the step being clipped away.
      active.setOnes();
      for (int pass = 0; pass < 2; ++pass) {
        J_active = J * active.asDiagonal();
        // Damped least squares: dq = J^T (J J^T + mu I)^-1 e.
        if (options.position_only) {
          const Eigen::Matrix3d A =
              J_active.bottomRows<3>() * J_active.bottomRows<3>().transpose() +
              mu * Eigen::Matrix3d::Identity();
          dq = J_active.bottomRows<3>().transpose() * A.ldlt().solve(err.e.tail<3>());
        } else {
          const Eigen::Matrix<double, 6, 6> A =
              J_active * J_active.transpose() + mu * Eigen::Matrix<double, 6, 6>::Identity();
          dq = J_active.transpose() * A.ldlt().solve(err.e);
        }
        bool blocked = false;
        for (int k = 0; k < n; ++k) {
          if (wraps[k] || active[k] == 0) continue;
          if ((q[k] <= limits_[k].lower && dq[k] < 0) || (q[k] >= limits_[k].upper && dq[k] > 0)) {
            active[k] = 0;
            blocked = true;
          }
        }
        if (!blocked) break;
      }
      // Far from the target the linearisation is poor; cap the step so one iteration cannot
      // throw the arm into another branch.
      const double max_step = dq.cwiseAbs().maxCoeff();
      if (max_step > 0.5) dq *= 0.5 / max_step;
      q_new = q + dq;
      project(&q_new);
      Eigen::Isometry3d X_new;
      ChainKinematics(chain_, X_LastE_, q_new, &X_new, &J_new);
      const Error err_new = error_of(X_new);
      if (err_new.cost < err.cost) {
        q = q_new;
        err = err_new;
        J = J_new;
        mu = std::max(lambda2 * 1e-6, mu * 0.1);
      } else {
        mu *= 10;
        if (mu > 1e6) break;  // no descent direction left: a local minimum, try a restart
      }
    }
    if (converged(err)) return q;
    if (err.cost < best_cost) {
      best_cost = err.cost;
      best_position = err.position_m;
      best_orientation = err.orientation_rad;
    }
  }
  return absl::NotFoundError(absl::StrCat("pose unreachable: no IK solution in ", tries,
                                          " tries; best residual ", best_position, " m, ",
                                          best_orientation, " rad"));
}

}  // namespace vrc::model
