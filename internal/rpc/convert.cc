#include "internal/rpc/convert.h"

#include <cmath>
#include <set>

#include "absl/strings/str_cat.h"

namespace vrc::rpc {
namespace {

absl::Status NotFinite(absl::string_view field, double value) {
  return absl::InvalidArgumentError(
      absl::StrCat(field, " is ", std::isnan(value) ? "NaN" : "infinite"));
}

absl::Status CheckFinite(absl::string_view field, double value) {
  return std::isfinite(value) ? absl::OkStatus() : NotFinite(field, value);
}

absl::StatusOr<double> Positive(absl::string_view field, double value) {
  if (!std::isfinite(value)) return NotFinite(field, value);
  if (!(value > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(field, " must be > 0, got ", value));
  }
  return value;
}

absl::StatusOr<geometry::Shape> ShapeFromProto(const v1::Shape& shape, absl::string_view field) {
  switch (shape.shape_case()) {
    case v1::Shape::kBox: {
      geometry::Box box;
      const v1::Vector3& s = shape.box().size_m();
      const double xyz[3] = {s.x(), s.y(), s.z()};
      for (int i = 0; i < 3; ++i) {
        absl::StatusOr<double> v = Positive(
            absl::StrCat(field, ".box.size_m.", absl::string_view("xyz").substr(i, 1)), xyz[i]);
        if (!v.ok()) return v.status();
        box.size[i] = *v;
      }
      return box;
    }
    case v1::Shape::kSphere: {
      absl::StatusOr<double> r =
          Positive(absl::StrCat(field, ".sphere.radius_m"), shape.sphere().radius_m());
      if (!r.ok()) return r.status();
      return geometry::Sphere{*r};
    }
    case v1::Shape::kCylinder: {
      absl::StatusOr<double> r =
          Positive(absl::StrCat(field, ".cylinder.radius_m"), shape.cylinder().radius_m());
      if (!r.ok()) return r.status();
      absl::StatusOr<double> l =
          Positive(absl::StrCat(field, ".cylinder.length_m"), shape.cylinder().length_m());
      if (!l.ok()) return l.status();
      return geometry::Cylinder{*r, *l};
    }
    case v1::Shape::kMesh: {
      const v1::Mesh& m = shape.mesh();
      if (m.vertices_m_size() % 3 != 0 || m.triangles_size() % 3 != 0 || m.triangles_size() == 0) {
        return absl::InvalidArgumentError(absl::StrCat(
            field,
            ".mesh needs 3 values per vertex and 3 indices per triangle (at least one), got ",
            m.vertices_m_size(), " values and ", m.triangles_size(), " indices"));
      }
      auto mesh = std::make_shared<geometry::TriangleMesh>();
      const int num_vertices = m.vertices_m_size() / 3;
      mesh->vertices.resize(num_vertices);
      for (int i = 0; i < m.vertices_m_size(); ++i) {
        if (absl::Status s =
                CheckFinite(absl::StrCat(field, ".mesh.vertices_m[", i, "]"), m.vertices_m(i));
            !s.ok()) {
          return s;
        }
        mesh->vertices[i / 3][i % 3] = m.vertices_m(i);
      }
      mesh->triangles.resize(m.triangles_size() / 3);
      for (int i = 0; i < m.triangles_size(); ++i) {
        if (m.triangles(i) < 0 || m.triangles(i) >= num_vertices) {
          return absl::InvalidArgumentError(absl::StrCat(field, ".mesh.triangles[", i,
                                                         "] = ", m.triangles(i), " outside [0, ",
                                                         num_vertices, ")"));
        }
        mesh->triangles[i / 3][i % 3] = m.triangles(i);
      }
      return geometry::Mesh{"", std::move(mesh)};
    }
    case v1::Shape::SHAPE_NOT_SET:
      break;
  }
  return absl::InvalidArgumentError(
      absl::StrCat(field, " has no shape (set box, sphere, cylinder or mesh)"));
}

void ShapeToProto(const geometry::Shape& shape, v1::Shape* out) {
  if (const auto* box = std::get_if<geometry::Box>(&shape)) {
    Vector3ToProto(box->size, out->mutable_box()->mutable_size_m());
  } else if (const auto* sphere = std::get_if<geometry::Sphere>(&shape)) {
    out->mutable_sphere()->set_radius_m(sphere->radius);
  } else if (const auto* cylinder = std::get_if<geometry::Cylinder>(&shape)) {
    out->mutable_cylinder()->set_radius_m(cylinder->radius);
    out->mutable_cylinder()->set_length_m(cylinder->length);
  } else {
    const geometry::TriangleMesh& mesh = *std::get<geometry::Mesh>(shape).mesh;
    v1::Mesh* m = out->mutable_mesh();
    m->mutable_vertices_m()->Reserve(static_cast<int>(3 * mesh.vertices.size()));
    for (const Eigen::Vector3d& v : mesh.vertices) {
      for (int i = 0; i < 3; ++i) m->add_vertices_m(v[i]);
    }
    m->mutable_triangles()->Reserve(static_cast<int>(3 * mesh.triangles.size()));
    for (const Eigen::Vector3i& t : mesh.triangles) {
      for (int i = 0; i < 3; ++i) m->add_triangles(t[i]);
    }
  }
}

absl::Status CheckName(const std::string& name, absl::string_view field,
                       std::set<std::string>* seen) {
  if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(field, ".name is empty"));
  if (!seen->insert(name).second) {
    return absl::InvalidArgumentError(absl::StrCat(field, ".name '", name, "' is used twice"));
  }
  return absl::OkStatus();
}

}  // namespace

absl::StatusOr<Eigen::VectorXd> JointsFromProto(const DoubleList& values, int expected_size,
                                                absl::string_view field) {
  if (expected_size < 0 && values.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field, " is empty"));
  }
  if (expected_size >= 0 && values.size() != expected_size) {
    return absl::InvalidArgumentError(absl::StrCat(field, " has ", values.size(),
                                                   " joint values, the robot has ", expected_size));
  }
  Eigen::VectorXd q(values.size());
  for (int i = 0; i < values.size(); ++i) {
    if (absl::Status s = CheckFinite(absl::StrCat(field, "[", i, "]"), values[i]); !s.ok()) {
      return s;
    }
    q[i] = values[i];
  }
  return q;
}

void JointsToProto(const Eigen::VectorXd& q, DoubleList* values) {
  values->Clear();
  values->Add(q.data(), q.data() + q.size());
}

absl::StatusOr<Eigen::MatrixXd> BatchFromProto(const DoubleList& values, int n, int max_columns,
                                               absl::string_view field) {
  if (values.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(field,
                                                   " is empty: a batch needs at least one "
                                                   "configuration"));
  }
  if (n <= 0 || values.size() % n != 0) {
    return absl::InvalidArgumentError(absl::StrCat(field, " has ", values.size(),
                                                   " values, not a multiple of the ", n,
                                                   " joints of the robot"));
  }
  const int columns = values.size() / n;
  if (columns > max_columns) {
    return absl::InvalidArgumentError(absl::StrCat(field, " has ", columns,
                                                   " configurations, more than the ", max_columns,
                                                   " a call may carry"));
  }
  Eigen::MatrixXd q_batch(n, columns);
  for (int i = 0; i < values.size(); ++i) {
    if (!std::isfinite(values[i])) {
      return NotFinite(absl::StrCat(field, ": configuration ", i / n, " joint ", i % n), values[i]);
    }
  }
  // Column-major storage is exactly the packed layout.
  std::copy(values.begin(), values.end(), q_batch.data());
  return q_batch;
}

void BatchToProto(const Eigen::MatrixXd& q_batch, DoubleList* values) {
  values->Clear();
  values->Add(q_batch.data(), q_batch.data() + q_batch.size());
}

absl::StatusOr<Eigen::Vector3d> Vector3FromProto(const v1::Vector3& v, absl::string_view field) {
  const Eigen::Vector3d out(v.x(), v.y(), v.z());
  for (int i = 0; i < 3; ++i) {
    if (absl::Status s =
            CheckFinite(absl::StrCat(field, ".", absl::string_view("xyz").substr(i, 1)), out[i]);
        !s.ok()) {
      return s;
    }
  }
  return out;
}

void Vector3ToProto(const Eigen::Vector3d& v, v1::Vector3* out) {
  out->set_x(v.x());
  out->set_y(v.y());
  out->set_z(v.z());
}

absl::StatusOr<Eigen::Isometry3d> PoseFromProto(const v1::Pose& pose, absl::string_view field) {
  absl::StatusOr<Eigen::Vector3d> p =
      Vector3FromProto(pose.position_m(), absl::StrCat(field, ".position_m"));
  if (!p.ok()) return p.status();
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  switch (pose.rotation_case()) {
    case v1::Pose::kMatrix: {
      const auto& m = pose.matrix().row_major();
      if (m.size() != 9) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".matrix.row_major has ", m.size(),
                                                       " values, a rotation matrix has 9"));
      }
      for (int i = 0; i < 9; ++i) {
        if (absl::Status s = CheckFinite(absl::StrCat(field, ".matrix.row_major[", i, "]"), m[i]);
            !s.ok()) {
          return s;
        }
        R(i / 3, i % 3) = m[i];
      }
      const double orthonormal_error = (R * R.transpose() - Eigen::Matrix3d::Identity()).norm();
      if (orthonormal_error > 1e-6 || R.determinant() < 0) {
        return absl::InvalidArgumentError(
            absl::StrCat(field, ".matrix is not a rotation (|R R^T - I| = ", orthonormal_error,
                         ", det = ", R.determinant(), ")"));
      }
      break;
    }
    case v1::Pose::kRpyRad: {
      const v1::Rpy& rpy = pose.rpy_rad();
      const double v[3] = {rpy.roll(), rpy.pitch(), rpy.yaw()};
      const char* names[3] = {"roll", "pitch", "yaw"};
      for (int i = 0; i < 3; ++i) {
        if (absl::Status s = CheckFinite(absl::StrCat(field, ".rpy_rad.", names[i]), v[i]);
            !s.ok()) {
          return s;
        }
      }
      R = geometry::PoseFromXyzRpy(Eigen::Vector3d::Zero(), Eigen::Vector3d(v[0], v[1], v[2]))
              .linear();
      break;
    }
    case v1::Pose::kQuaternion: {
      const v1::Quaternion& q = pose.quaternion();
      Eigen::Quaterniond quat(q.w(), q.x(), q.y(), q.z());
      for (int i = 0; i < 4; ++i) {
        if (absl::Status s = CheckFinite(
                absl::StrCat(field, ".quaternion.", absl::string_view("wxyz").substr(i, 1)),
                i == 0 ? q.w() : quat.vec()[i - 1]);
            !s.ok()) {
          return s;
        }
      }
      if (quat.norm() < 1e-9) {
        return absl::InvalidArgumentError(absl::StrCat(field, ".quaternion is zero"));
      }
      R = quat.normalized().toRotationMatrix();
      break;
    }
    case v1::Pose::ROTATION_NOT_SET:
      break;
  }
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = R;
  X.translation() = *p;
  return X;
}

void PoseToProto(const Eigen::Isometry3d& X, v1::Pose* out) {
  Vector3ToProto(X.translation(), out->mutable_position_m());
  auto* m = out->mutable_matrix()->mutable_row_major();
  m->Clear();
  m->Reserve(9);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) m->Add(X.linear()(i, j));
  }
}

absl::StatusOr<scene::Scene> SceneFromProto(const v1::Scene& in) {
  scene::Scene out;
  std::set<std::string> names;
  for (int i = 0; i < in.objects_size(); ++i) {
    const v1::SceneObject& o = in.objects(i);
    const std::string field = absl::StrCat("scene.objects[", i, "]");
    if (absl::Status s = CheckName(o.name(), field, &names); !s.ok()) return s;
    const std::string named = absl::StrCat(field, " ('", o.name(), "')");
    absl::StatusOr<geometry::Shape> shape = ShapeFromProto(o.shape(), named);
    if (!shape.ok()) return shape.status();
    absl::StatusOr<Eigen::Isometry3d> X_WO = PoseFromProto(o.pose(), absl::StrCat(named, ".pose"));
    if (!X_WO.ok()) return X_WO.status();
    out.objects.push_back(scene::Object{o.name(), geometry::Geometry{*std::move(shape), *X_WO}});
  }
  for (int i = 0; i < in.attached_size(); ++i) {
    const v1::AttachedObject& a = in.attached(i);
    const std::string field = absl::StrCat("scene.attached[", i, "]");
    if (absl::Status s = CheckName(a.name(), field, &names); !s.ok()) return s;
    const std::string named = absl::StrCat(field, " ('", a.name(), "')");
    if (a.link().empty()) return absl::InvalidArgumentError(absl::StrCat(named, ".link is empty"));
    absl::StatusOr<geometry::Shape> shape = ShapeFromProto(a.shape(), named);
    if (!shape.ok()) return shape.status();
    absl::StatusOr<Eigen::Isometry3d> X_LO = PoseFromProto(a.pose(), absl::StrCat(named, ".pose"));
    if (!X_LO.ok()) return X_LO.status();
    out.attached.push_back(scene::AttachedObject{
        a.name(), a.link(), geometry::Geometry{*std::move(shape), *X_LO},
        std::vector<std::string>(a.touch_links().begin(), a.touch_links().end())});
  }
  return out;
}

void SceneToProto(const scene::Scene& in, v1::Scene* out) {
  out->Clear();
  for (const scene::Object& o : in.objects) {
    v1::SceneObject* p = out->add_objects();
    p->set_name(o.name);
    ShapeToProto(o.geometry.shape, p->mutable_shape());
    PoseToProto(o.geometry.X_FG, p->mutable_pose());
  }
  for (const scene::AttachedObject& a : in.attached) {
    v1::AttachedObject* p = out->add_attached();
    p->set_name(a.name);
    p->set_link(a.link);
    ShapeToProto(a.geometry.shape, p->mutable_shape());
    PoseToProto(a.geometry.X_FG, p->mutable_pose());
    for (const std::string& t : a.touch_links) p->add_touch_links(t);
  }
}

model::RobotPackage RobotPackageFromProto(const v1::RobotPackage& in) {
  model::RobotPackage p;
  p.urdf_name = in.urdf_name();
  p.srdf_name = in.srdf_name();
  p.joint_limits_name = in.joint_limits_name();
  p.urdf_xml = in.urdf_xml();
  p.srdf_xml = in.srdf_xml();
  p.joint_limits_yaml = in.joint_limits_yaml();
  p.group = in.group();
  p.base_link = in.base_link();
  p.tip_link = in.tip_link();
  p.held_positions.insert(in.held_positions().begin(), in.held_positions().end());
  p.meshes.insert(in.meshes().begin(), in.meshes().end());
  return p;
}

void RobotPackageToProto(const model::RobotPackage& package, v1::RobotPackage* out) {
  out->set_urdf_name(package.urdf_name);
  out->set_srdf_name(package.srdf_name);
  out->set_joint_limits_name(package.joint_limits_name);
  out->set_urdf_xml(package.urdf_xml);
  out->set_srdf_xml(package.srdf_xml);
  out->set_joint_limits_yaml(package.joint_limits_yaml);
  out->set_group(package.group);
  out->set_base_link(package.base_link);
  out->set_tip_link(package.tip_link);
  out->mutable_held_positions()->insert(package.held_positions.begin(),
                                        package.held_positions.end());
  out->mutable_meshes()->insert(package.meshes.begin(), package.meshes.end());
}

void JointLimitsToProto(const model::RobotModel& robot,
                        google::protobuf::RepeatedPtrField<v1::JointLimits>* out) {
  out->Clear();
  for (int j = 0; j < robot.num_positions(); ++j) {
    v1::JointLimits* l = out->Add();
    l->set_name(robot.joint_names()[j]);
    l->set_lower(robot.limits()[j].lower);
    l->set_upper(robot.limits()[j].upper);
    l->set_max_velocity(robot.limits()[j].max_velocity);
    l->set_max_acceleration(robot.limits()[j].max_acceleration);
  }
}

absl::StatusOr<interpolation::Trajectory> TrajectoryFromProto(const v1::Trajectory& in) {
  interpolation::Trajectory out;
  out.joint_names.assign(in.joint_names().begin(), in.joint_names().end());
  const int n = static_cast<int>(out.joint_names.size());
  if (n == 0) return absl::InvalidArgumentError("trajectory.joint_names is empty");
  double previous_t = -1;
  for (int k = 0; k < in.points_size(); ++k) {
    const v1::TrajectoryPoint& p = in.points(k);
    const std::string field = absl::StrCat("trajectory.points[", k, "]");
    interpolation::TrajectoryPoint point;
    if (absl::Status s =
            CheckFinite(absl::StrCat(field, ".time_from_start_s"), p.time_from_start_s());
        !s.ok()) {
      return s;
    }
    if (p.time_from_start_s() <= previous_t) {
      return absl::InvalidArgumentError(
          absl::StrCat(field, ".time_from_start_s = ", p.time_from_start_s(),
                       " does not increase (previous ", previous_t, ")"));
    }
    previous_t = p.time_from_start_s();
    point.time_from_start_s = p.time_from_start_s();
    absl::StatusOr<Eigen::VectorXd> q =
        JointsFromProto(p.positions(), n, absl::StrCat(field, ".positions"));
    if (!q.ok()) return q.status();
    point.positions = *std::move(q);
    // Velocities and accelerations are optional (a position-only trajectory): zero when absent.
    point.velocities = Eigen::VectorXd::Zero(n);
    point.accelerations = Eigen::VectorXd::Zero(n);
    if (p.velocities_size() > 0) {
      absl::StatusOr<Eigen::VectorXd> v =
          JointsFromProto(p.velocities(), n, absl::StrCat(field, ".velocities"));
      if (!v.ok()) return v.status();
      point.velocities = *std::move(v);
    }
    if (p.accelerations_size() > 0) {
      absl::StatusOr<Eigen::VectorXd> a =
          JointsFromProto(p.accelerations(), n, absl::StrCat(field, ".accelerations"));
      if (!a.ok()) return a.status();
      point.accelerations = *std::move(a);
    }
    out.points.push_back(std::move(point));
  }
  return out;
}

void TrajectoryToProto(const interpolation::Trajectory& in, double cycle_s, v1::Trajectory* out) {
  out->Clear();
  for (const std::string& name : in.joint_names) out->add_joint_names(name);
  out->set_cycle_s(cycle_s);
  for (const interpolation::TrajectoryPoint& p : in.points) {
    v1::TrajectoryPoint* o = out->add_points();
    o->set_time_from_start_s(p.time_from_start_s);
    JointsToProto(p.positions, o->mutable_positions());
    JointsToProto(p.velocities, o->mutable_velocities());
    if (p.accelerations.size() > 0) JointsToProto(p.accelerations, o->mutable_accelerations());
  }
}

}  // namespace vrc::rpc
