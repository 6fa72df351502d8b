#include "tools/robotgen/powercube_design.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

#include "absl/strings/str_cat.h"
#include "internal/common/check.h"
#include "internal/common/status_macros.h"

namespace vrc::robotgen {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kLimit = 170.0 * kPi / 180.0;

Eigen::Isometry3d At(double x, double y, double z) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.translation() = Eigen::Vector3d(x, y, z);
  return X;
}

// A cylinder whose axis is the link's y axis (side flanges of pitch modules).
Eigen::Isometry3d AlongY(double x, double y, double z) {
  Eigen::Isometry3d X = At(x, y, z);
  X.linear() = Eigen::AngleAxisd(-kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  return X;
}

Primitive RoundedBox(std::string label, const Eigen::Isometry3d& X_LP, const Eigen::Vector3d& size,
                     double rounding, int arc, int flat) {
  Primitive p;
  p.kind = Primitive::Kind::kRoundedBox;
  p.label = std::move(label);
  p.X_LP = X_LP;
  p.size = size;
  p.rounding = rounding;
  p.arc = arc;
  p.flat = flat;
  return p;
}

Primitive Cylinder(std::string label, const Eigen::Isometry3d& X_LP, double radius, double length,
                   int around, int rings) {
  Primitive p;
  p.kind = Primitive::Kind::kCylinder;
  p.label = std::move(label);
  p.X_LP = X_LP;
  p.radius = radius;
  p.length = length;
  p.arc = around;
  p.flat = rings;
  return p;
}

// A PowerCube rotary module housing: a cube with rounded edges, finely tessellated like a CAD
// export.
Primitive Module(std::string label, double z, double edge) {
  return RoundedBox(std::move(label), At(0, 0, z), Eigen::Vector3d::Constant(edge), 0.11 * edge, 13,
                    4);
}

// The parts of a pitch joint's output: a flange on the module's +y face, an L-shaped bracket up
// the +y side and over the module's top. `half` is the module's half edge.
void AddPitchBracket(double half, double flange_radius, double width, double plate, double top_z,
                     LinkDesign* link) {
  const double flange = 0.014;
  link->primitives.push_back(Cylinder(link->name + " output flange",
                                      AlongY(0, half + flange / 2, 0), flange_radius, flange, 96,
                                      1));
  const double side_y = half + flange + plate / 2;
  const double bottom = -half;
  link->primitives.push_back(
      RoundedBox(link->name + " bracket side plate", At(0, side_y, (bottom + top_z) / 2),
                 Eigen::Vector3d(width, plate, top_z - bottom), 0.004, 6, 2));
  const double y_min = -(half + 0.01);
  const double y_max = side_y + plate / 2;
  link->primitives.push_back(RoundedBox(link->name + " bracket top plate",
                                        At(0, (y_min + y_max) / 2, top_z - plate / 2),
                                        Eigen::Vector3d(width, y_max - y_min, plate), 0.004, 6, 2));
}

// A 1-D sample list across [-h, h] for a rounded box: `arc` segments in each rounded band
// (uniform in angle over its 45 degrees), `flat` segments across the flat stretch.
std::vector<double> Samples(double h, double r, int arc, int flat) {
  const double c = h - r;
  std::vector<double> s;
  s.push_back(-h);
  for (int j = 1; j < arc; ++j) s.push_back(-c - r * std::tan(kPi / 4 * (arc - j) / arc));
  s.push_back(-c);
  for (int i = 1; i < flat; ++i) s.push_back(-c + 2 * c * i / flat);
  s.push_back(c);
  for (int j = 1; j < arc; ++j) s.push_back(c + r * std::tan(kPi / 4 * j / arc));
  s.push_back(h);
  return s;
}

// Merges vertices with exactly equal coordinates (the seams of a rounded box's six faces are
// computed identically from both sides).
class MeshBuilder {
 public:
  int Vertex(const Eigen::Vector3d& v) {
    const std::array<double, 3> key = {v.x(), v.y(), v.z()};
    auto [it, inserted] = index_.emplace(key, static_cast<int>(mesh_.vertices.size()));
    if (inserted) mesh_.vertices.push_back(v);
    return it->second;
  }
  void Triangle(int a, int b, int c) {
    if (a == b || b == c || a == c) return;
    mesh_.triangles.emplace_back(a, b, c);
  }
  geometry::TriangleMesh Take() { return std::move(mesh_); }

 private:
  geometry::TriangleMesh mesh_;
  std::map<std::array<double, 3>, int> index_;
};

geometry::TriangleMesh MeshRoundedBox(const Primitive& p) {
  const Eigen::Vector3d h = p.size / 2;
  const double r = p.rounding;
  VRC_CHECK(r > 0 && r < h.minCoeff()) << p.label << ": rounding " << r;
  const Eigen::Vector3d c = h - Eigen::Vector3d::Constant(r);
  std::array<std::vector<double>, 3> samples;
  for (int a = 0; a < 3; ++a) {
    // More flat segments on longer edges, as a CAD tessellator would make them.
    const int flat = std::max(1, static_cast<int>(std::lround(p.flat * p.size[a] / 0.1)));
    samples[a] = Samples(h[a], r, p.arc, flat);
  }
  MeshBuilder builder;
  for (int a = 0; a < 3; ++a) {
    for (int sign : {+1, -1}) {
      // In-face axes (b, c) with b x c = +a for the + face; swapped for the - face.
      int b = (a + 1) % 3, d = (a + 2) % 3;
      if (sign < 0) std::swap(b, d);
      const std::vector<double>& sb = samples[b];
      const std::vector<double>& sd = samples[d];
      std::vector<std::vector<int>> grid(sb.size(), std::vector<int>(sd.size()));
      for (size_t i = 0; i < sb.size(); ++i) {
        for (size_t j = 0; j < sd.size(); ++j) {
          Eigen::Vector3d q;
          q[a] = sign * h[a];
          q[b] = sb[i];
          q[d] = sd[j];
          const Eigen::Vector3d inner = q.cwiseMax(-c).cwiseMin(c);
          const Eigen::Vector3d v = inner + r * (q - inner).normalized();
          grid[i][j] = builder.Vertex(p.X_LP * v);
        }
      }
      for (size_t i = 0; i + 1 < sb.size(); ++i) {
        for (size_t j = 0; j + 1 < sd.size(); ++j) {
          builder.Triangle(grid[i][j], grid[i + 1][j], grid[i + 1][j + 1]);
          builder.Triangle(grid[i][j], grid[i + 1][j + 1], grid[i][j + 1]);
        }
      }
    }
  }
  return builder.Take();
}

geometry::TriangleMesh MeshCylinder(const Primitive& p) {
  const int n = p.arc;
  const int rings = p.flat;
  geometry::TriangleMesh mesh;
  auto ring_vertex = [n](int ring, int j) { return ring * n + (j % n); };
  for (int ring = 0; ring <= rings; ++ring) {
    const double z = -p.length / 2 + p.length * ring / rings;
    for (int j = 0; j < n; ++j) {
      const double angle = 2 * kPi * j / n;
      mesh.vertices.push_back(
          p.X_LP * Eigen::Vector3d(p.radius * std::cos(angle), p.radius * std::sin(angle), z));
    }
  }
  const int bottom = static_cast<int>(mesh.vertices.size());
  mesh.vertices.push_back(p.X_LP * Eigen::Vector3d(0, 0, -p.length / 2));
  const int top = bottom + 1;
  mesh.vertices.push_back(p.X_LP * Eigen::Vector3d(0, 0, p.length / 2));
  for (int ring = 0; ring < rings; ++ring) {
    for (int j = 0; j < n; ++j) {
      const int a = ring_vertex(ring, j), b = ring_vertex(ring, j + 1);
      const int c = ring_vertex(ring + 1, j + 1), d = ring_vertex(ring + 1, j);
      mesh.triangles.emplace_back(a, b, c);
      mesh.triangles.emplace_back(a, c, d);
    }
  }
  for (int j = 0; j < n; ++j) {
    mesh.triangles.emplace_back(bottom, ring_vertex(0, j + 1), ring_vertex(0, j));
    mesh.triangles.emplace_back(top, ring_vertex(rings, j), ring_vertex(rings, j + 1));
  }
  return mesh;
}

std::string Num(double v) {
  if (std::abs(v) < 1e-12) v = 0;
  std::ostringstream out;
  out << std::setprecision(10) << v;
  return out.str();
}

std::string Xyz(const Eigen::Vector3d& v) {
  return absl::StrCat(Num(v.x()), " ", Num(v.y()), " ", Num(v.z()));
}

absl::Status WriteText(const std::filesystem::path& path, const std::string& text) {
  std::ofstream out(path, std::ios::binary);
  out << text;
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write '", path.string(), "'"));
  return absl::OkStatus();
}

// Box-shaped inertia over the link's primitives' bounding box (good enough for a simulator).
std::string Inertial(const LinkDesign& link) {
  Eigen::AlignedBox3d bounds;
  for (const Primitive& p : link.primitives) {
    const Eigen::Vector3d half = p.kind == Primitive::Kind::kRoundedBox
                                     ? Eigen::Vector3d(p.size / 2)
                                     : Eigen::Vector3d(p.radius, p.radius, p.length / 2);
    for (int corner = 0; corner < 8; ++corner) {
      const Eigen::Vector3d local((corner & 1) ? half.x() : -half.x(),
                                  (corner & 2) ? half.y() : -half.y(),
                                  (corner & 4) ? half.z() : -half.z());
      bounds.extend(p.X_LP * local);
    }
  }
  const Eigen::Vector3d s = bounds.sizes();
  const double m = link.mass;
  return absl::StrCat("    <inertial>\n      <origin xyz=\"", Xyz(bounds.center()),
                      "\" rpy=\"0 0 0\"/>\n      <mass value=\"", Num(m), "\"/>\n",
                      "      <inertia ixx=\"", Num(m / 12 * (s.y() * s.y() + s.z() * s.z())),
                      "\" ixy=\"0\" ixz=\"0\" iyy=\"",
                      Num(m / 12 * (s.x() * s.x() + s.z() * s.z())), "\" iyz=\"0\" izz=\"",
                      Num(m / 12 * (s.x() * s.x() + s.y() * s.y())), "\"/>\n    </inertial>\n");
}

std::string Urdf(const RobotDesign& design) {
  std::string urdf =
      absl::StrCat("<?xml version=\"1.0\"?>\n",
                   "<!-- Generated by vrc-robotgen (tools/robotgen); do not edit. A six-module "
                   "PowerCube-style\n",
                   "     arm: joints z-y-y-z-y-z, collision meshes in meshes/. -->\n",
                   "<robot name=\"", design.name, "\">\n");
  for (const LinkDesign& link : design.links) {
    const std::string mesh = absl::StrCat("package://", design.name, "/meshes/", link.name, ".stl");
    absl::StrAppend(&urdf, "  <link name=\"", link.name, "\">\n", Inertial(link),
                    "    <visual>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n",
                    "      <geometry><mesh filename=\"", mesh, "\"/></geometry>\n",
                    "    </visual>\n    <collision>\n      <origin xyz=\"0 0 0\" rpy=\"0 0 0\"/>\n",
                    "      <geometry><mesh filename=\"", mesh, "\"/></geometry>\n",
                    "    </collision>\n  </link>\n");
  }
  for (const JointDesign& joint : design.joints) {
    absl::StrAppend(&urdf, "  <joint name=\"", joint.name, "\" type=\"",
                    joint.fixed ? "fixed" : "revolute", "\">\n", "    <parent link=\"",
                    joint.parent, "\"/>\n    <child link=\"", joint.child, "\"/>\n",
                    "    <origin xyz=\"", Xyz(joint.xyz), "\" rpy=\"0 0 0\"/>\n");
    if (!joint.fixed) {
      absl::StrAppend(&urdf, "    <axis xyz=\"", Xyz(joint.axis), "\"/>\n", "    <limit lower=\"",
                      Num(joint.lower), "\" upper=\"", Num(joint.upper), "\" effort=\"",
                      Num(joint.effort), "\" velocity=\"", Num(joint.max_velocity), "\"/>\n");
    }
    absl::StrAppend(&urdf, "  </joint>\n");
  }
  absl::StrAppend(&urdf, "</robot>\n");
  return urdf;
}

std::string JointLimitsYaml(const RobotDesign& design) {
  std::string yaml =
      absl::StrCat("# Generated by vrc-robotgen; MoveIt's joint_limits.yaml format.\n",
                   "# Position limits are in the URDF; these add velocity and acceleration.\n",
                   "joint_limits:\n");
  for (const JointDesign& joint : design.joints) {
    if (joint.fixed) continue;
    absl::StrAppend(&yaml, "  ", joint.name, ":\n", "    has_velocity_limits: true\n",
                    "    max_velocity: ", Num(joint.max_velocity), "\n",
                    "    has_acceleration_limits: true\n",
                    "    max_acceleration: ", Num(joint.max_acceleration), "\n");
  }
  return yaml;
}

}  // namespace

RobotDesign PowerCube6() {
  RobotDesign d;
  d.name = "powercube6";

  LinkDesign base{"base_link", {}, 3.0};
  base.primitives.push_back(Cylinder("base plate", At(0, 0, 0.01), 0.10, 0.02, 512, 2));
  base.primitives.push_back(Module("module 1 housing (shoulder yaw)", 0.075, 0.11));

  LinkDesign link1{"link_1", {}, 2.5};
  link1.primitives.push_back(Cylinder("output flange 1", At(0, 0, 0.0075), 0.045, 0.015, 192, 1));
  link1.primitives.push_back(Cylinder("column tube", At(0, 0, 0.095), 0.04, 0.16, 192, 8));
  link1.primitives.push_back(Module("module 2 housing (shoulder pitch)", 0.22, 0.11));

  LinkDesign link2{"link_2", {}, 2.2};
  AddPitchBracket(0.055, 0.042, 0.09, 0.016, 0.125, &link2);
  link2.primitives.push_back(Cylinder("upper arm tube", At(0, 0, 0.2425), 0.035, 0.235, 192, 16));
  link2.primitives.push_back(Module("module 3 housing (elbow)", 0.40, 0.10));

  LinkDesign link3{"link_3", {}, 1.8};
  AddPitchBracket(0.05, 0.038, 0.08, 0.015, 0.115, &link3);
  link3.primitives.push_back(Cylinder("forearm adapter", At(0, 0, 0.1175), 0.035, 0.015, 160, 1));
  link3.primitives.push_back(Module("module 4 housing (wrist roll)", 0.16, 0.08));

  LinkDesign link4{"link_4", {}, 1.3};
  link4.primitives.push_back(Cylinder("output flange 4", At(0, 0, 0.006), 0.035, 0.012, 160, 1));
  link4.primitives.push_back(Cylinder("forearm tube", At(0, 0, 0.0635), 0.03, 0.103, 160, 8));
  link4.primitives.push_back(Module("module 5 housing (wrist pitch)", 0.15, 0.08));

  LinkDesign link5{"link_5", {}, 1.0};
  AddPitchBracket(0.04, 0.032, 0.07, 0.014, 0.08, &link5);
  link5.primitives.push_back(Module("module 6 housing (flange roll)", 0.115, 0.07));

  LinkDesign link6{"link_6", {}, 0.2};
  link6.primitives.push_back(Cylinder("tool flange adapter", At(0, 0, 0.015), 0.032, 0.03, 128, 2));

  LinkDesign tool{"tool", {}, 0.4};
  tool.primitives.push_back(Cylinder("tool plate", At(0, 0, 0.006), 0.042, 0.012, 128, 1));
  tool.primitives.push_back(
      RoundedBox("gripper body", At(0, 0, 0.032), Eigen::Vector3d(0.10, 0.05, 0.04), 0.006, 8, 2));
  for (double side : {+1.0, -1.0}) {
    tool.primitives.push_back(RoundedBox(side > 0 ? "finger +x" : "finger -x",
                                         At(side * 0.0505, 0, 0.087),
                                         Eigen::Vector3d(0.014, 0.03, 0.07), 0.003, 6, 2));
  }

  d.links = {base, link1, link2, link3, link4, link5, link6, tool};

  auto revolute = [](std::string name, std::string parent, std::string child,
                     const Eigen::Vector3d& xyz, const Eigen::Vector3d& axis, double velocity,
                     double acceleration, double effort) {
    JointDesign j;
    j.name = std::move(name);
    j.parent = std::move(parent);
    j.child = std::move(child);
    j.xyz = xyz;
    j.axis = axis;
    j.lower = -kLimit;
    j.upper = kLimit;
    j.max_velocity = velocity;
    j.max_acceleration = acceleration;
    j.effort = effort;
    return j;
  };
  const Eigen::Vector3d z = Eigen::Vector3d::UnitZ(), y = Eigen::Vector3d::UnitY();
  d.joints.push_back(revolute("joint_1", "base_link", "link_1", {0, 0, 0.13}, z, 1.0, 2.0, 120));
  d.joints.push_back(revolute("joint_2", "link_1", "link_2", {0, 0, 0.22}, y, 1.0, 2.0, 120));
  // The shoulder leans back at most 45 degrees (forward 125): cells mount such arms with their
  // cable loom behind the shoulder, and it keeps the arm from reaching over its own top.
  d.joints.back().lower = -45.0 * kPi / 180.0;
  d.joints.back().upper = 125.0 * kPi / 180.0;
  d.joints.push_back(revolute("joint_3", "link_2", "link_3", {0, 0, 0.40}, y, 1.2, 2.5, 60));
  // Elbow and wrist pitch bend one way only (10 degrees of the other for reach), as a controller's
  // posture setting keeps them: every TCP pose then has one arm posture, and a straight joint
  // move between two poses does not swing the elbow or flip the wrist through the cell.
  d.joints.back().lower = -10.0 * kPi / 180.0;
  d.joints.push_back(revolute("joint_4", "link_3", "link_4", {0, 0, 0.20}, z, 1.5, 3.0, 20));
  d.joints.push_back(revolute("joint_5", "link_4", "link_5", {0, 0, 0.15}, y, 1.5, 3.0, 20));
  d.joints.back().lower = -10.0 * kPi / 180.0;
  d.joints.push_back(revolute("joint_6", "link_5", "link_6", {0, 0, 0.15}, z, 1.5, 3.0, 10));
  JointDesign tool_joint;
  tool_joint.name = "tool_joint";
  tool_joint.parent = "link_6";
  tool_joint.child = "tool";
  tool_joint.fixed = true;
  tool_joint.xyz = {0, 0, 0.03};
  d.joints.push_back(tool_joint);
  return d;
}

geometry::TriangleMesh MeshPrimitive(const Primitive& primitive) {
  return primitive.kind == Primitive::Kind::kRoundedBox ? MeshRoundedBox(primitive)
                                                        : MeshCylinder(primitive);
}

geometry::TriangleMesh MeshLink(const LinkDesign& link) {
  geometry::TriangleMesh mesh;
  for (const Primitive& primitive : link.primitives) {
    const geometry::TriangleMesh part = MeshPrimitive(primitive);
    const int offset = static_cast<int>(mesh.vertices.size());
    mesh.vertices.insert(mesh.vertices.end(), part.vertices.begin(), part.vertices.end());
    for (const Eigen::Vector3i& t : part.triangles) {
      mesh.triangles.push_back(t + Eigen::Vector3i::Constant(offset));
    }
  }
  return mesh;
}

double SignedDistance(const Primitive& primitive, const Eigen::Vector3d& p_L) {
  const Eigen::Vector3d p = primitive.X_LP.inverse() * p_L;
  if (primitive.kind == Primitive::Kind::kRoundedBox) {
    const Eigen::Vector3d inner =
        primitive.size / 2 - Eigen::Vector3d::Constant(primitive.rounding);
    const Eigen::Vector3d q = p.cwiseAbs() - inner;
    return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0) - primitive.rounding;
  }
  const Eigen::Vector2d q(p.head<2>().norm() - primitive.radius,
                          std::abs(p.z()) - primitive.length / 2);
  return q.cwiseMax(0.0).norm() + std::min(q.maxCoeff(), 0.0);
}

double SignedDistance(const LinkDesign& link, const Eigen::Vector3d& p_L) {
  double d = std::numeric_limits<double>::infinity();
  for (const Primitive& primitive : link.primitives)
    d = std::min(d, SignedDistance(primitive, p_L));
  return d;
}

std::vector<Eigen::Isometry3d> LinkPoses(const RobotDesign& design, const Eigen::VectorXd& q) {
  std::vector<Eigen::Isometry3d> X_WL(design.links.size(), Eigen::Isometry3d::Identity());
  int qi = 0;
  for (size_t j = 0; j < design.joints.size(); ++j) {
    const JointDesign& joint = design.joints[j];
    // Joints are listed in chain order: joint j connects links[j] to links[j + 1].
    Eigen::Isometry3d X_PC = Eigen::Isometry3d::Identity();
    X_PC.translation() = joint.xyz;
    if (!joint.fixed) {
      VRC_CHECK(qi < q.size()) << "need " << qi + 1 << " joint values";
      X_PC.linear() = Eigen::AngleAxisd(q[qi++], joint.axis).toRotationMatrix();
    }
    X_WL[j + 1] = X_WL[j] * X_PC;
  }
  return X_WL;
}

absl::Status WriteRobot(const RobotDesign& design, const std::string& dir) {
  const std::filesystem::path root(dir);
  std::error_code ec;
  std::filesystem::create_directories(root / "meshes", ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", dir, "': ", ec.message()));
  for (const LinkDesign& link : design.links) {
    VRC_RETURN_IF_ERROR(geometry::WriteBinaryStl((root / "meshes" / (link.name + ".stl")).string(),
                                                 MeshLink(link)));
  }
  VRC_RETURN_IF_ERROR(WriteText(root / (design.name + ".urdf"), Urdf(design)));
  VRC_RETURN_IF_ERROR(WriteText(root / "joint_limits.yaml", JointLimitsYaml(design)));
  VRC_RETURN_IF_ERROR(WriteText(
      root / "package.xml",
      absl::StrCat("<?xml version=\"1.0\"?>\n<!-- Generated by vrc-robotgen. -->\n",
                   "<package format=\"3\">\n  <name>", design.name, "</name>\n",
                   "  <version>0.1.0</version>\n",
                   "  <description>Six-module PowerCube-style arm bundled with vrc</description>\n",
                   "  <maintainer email=\"vrc@example.com\">vrc</maintainer>\n",
                   "  <license>Apache-2.0</license>\n</package>\n")));
  return absl::OkStatus();
}

}  // namespace vrc::robotgen
