#include "internal/geometry/geometry.h"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <exception>
#include <filesystem>
#include <fstream>
#include <functional>
#include <system_error>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace vrc::geometry {
namespace {

// Binary STL stores little-endian floats and integers; we write host memory directly.
static_assert(std::endian::native == std::endian::little,
              "binary STL writer assumes little-endian");

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
// Clang 14 does not deduce an aggregate's template arguments (C++20's P1816) without it.
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

absl::Status CheckScale(const std::string& what, const Eigen::Vector3d& scale) {
  if (!scale.allFinite() || (scale.array() == 0).any()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": scale (", scale.x(), " ", scale.y(),
                                                   " ", scale.z(),
                                                   ") must be finite and non-zero"));
  }
  return absl::OkStatus();
}

// Imports with the same settings from a file or from memory (`read` calls the importer's
// ReadFile or ReadFileFromMemory with the flags it is given), so that both give the same mesh for
// the same bytes. `what` names the source in messages ("mesh file 'a.stl'").
absl::StatusOr<std::shared_ptr<const TriangleMesh>> ImportMesh(
    const std::string& what, const Eigen::Vector3d& scale,
    const std::function<const aiScene*(Assimp::Importer&, unsigned flags)>& read) {
  Assimp::Importer importer;
  // Drop everything but positions and faces: we only need the shape, and this keeps
  // JoinIdenticalVertices from keeping duplicates that differ only in normals or UVs.
  importer.SetPropertyInteger(
      AI_CONFIG_PP_RVC_FLAGS,
      aiComponent_NORMALS | aiComponent_TANGENTS_AND_BITANGENTS | aiComponent_COLORS |
          aiComponent_TEXCOORDS | aiComponent_BONEWEIGHTS | aiComponent_ANIMATIONS |
          aiComponent_TEXTURES | aiComponent_LIGHTS | aiComponent_CAMERAS | aiComponent_MATERIALS);
  const aiScene* scene =
      read(importer, aiProcess_RemoveComponent | aiProcess_Triangulate |
                         aiProcess_JoinIdenticalVertices | aiProcess_PreTransformVertices);
  if (scene == nullptr) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " could not be read: ", importer.GetErrorString()));
  }

  auto mesh = std::make_shared<TriangleMesh>();
  // A negative scale along an odd number of axes mirrors the mesh; swap two indices per triangle
  // so that the triangles still wind counter-clockwise seen from outside.
  const bool mirrored = scale.prod() < 0;
  for (unsigned m = 0; m < scene->mNumMeshes; ++m) {
    const aiMesh* sub = scene->mMeshes[m];
    const int offset = static_cast<int>(mesh->vertices.size());
    for (unsigned v = 0; v < sub->mNumVertices; ++v) {
      const aiVector3D& p = sub->mVertices[v];
      mesh->vertices.emplace_back(p.x * scale.x(), p.y * scale.y(), p.z * scale.z());
    }
    for (unsigned f = 0; f < sub->mNumFaces; ++f) {
      const aiFace& face = sub->mFaces[f];
      // Triangulate leaves points and lines as they are; they have no area to collide with.
      if (face.mNumIndices != 3) continue;
      Eigen::Vector3i t(offset + static_cast<int>(face.mIndices[0]),
                        offset + static_cast<int>(face.mIndices[1]),
                        offset + static_cast<int>(face.mIndices[2]));
      if (mirrored) std::swap(t[1], t[2]);
      mesh->triangles.push_back(t);
    }
  }
  if (mesh->triangles.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " holds no triangles"));
  }
  for (const Eigen::Vector3d& v : mesh->vertices) {
    if (!v.allFinite()) {
      return absl::InvalidArgumentError(absl::StrCat(what, " has a non-finite vertex"));
    }
  }
  return std::shared_ptr<const TriangleMesh>(std::move(mesh));
}

absl::StatusOr<std::shared_ptr<const TriangleMesh>> LoadMeshUnguarded(
    const std::string& path, const Eigen::Vector3d& scale) {
  if (absl::Status s = CheckScale(absl::StrCat("mesh '", path, "'"), scale); !s.ok()) return s;
  std::error_code ec;
  const std::filesystem::file_status status = std::filesystem::status(path, ec);
  if (!std::filesystem::exists(status)) {
    return absl::NotFoundError(absl::StrCat("mesh file '", path, "' does not exist"));
  }
  if (!std::filesystem::is_regular_file(status)) {
    return absl::InvalidArgumentError(absl::StrCat("mesh file '", path, "' is not a regular file"));
  }
  return ImportMesh(absl::StrCat("mesh file '", path, "'"), scale,
                    [&path](Assimp::Importer& importer, unsigned flags) {
                      return importer.ReadFile(path, flags);
                    });
}

// Assimp's importers are third-party parsers of untrusted bytes: nothing may escape from `load`.
template <class Load>
absl::StatusOr<std::shared_ptr<const TriangleMesh>> Guarded(const std::string& what, Load load) {
  try {
    return load();
  } catch (const std::exception& e) {
    return absl::InvalidArgumentError(absl::StrCat(what, " could not be read: ", e.what()));
  } catch (...) {
    return absl::InvalidArgumentError(absl::StrCat(what, " could not be read: unknown exception"));
  }
}

void PutFloat(float f, std::string* out) {
  char bytes[4];
  std::memcpy(bytes, &f, 4);
  out->append(bytes, 4);
}

}  // namespace

absl::StatusOr<std::shared_ptr<const TriangleMesh>> LoadMesh(const std::string& path,
                                                             const Eigen::Vector3d& scale) {
  return Guarded(absl::StrCat("mesh file '", path, "'"),
                 [&] { return LoadMeshUnguarded(path, scale); });
}

absl::StatusOr<std::shared_ptr<const TriangleMesh>> LoadMeshFromMemory(
    std::string_view bytes, const std::string& name, const Eigen::Vector3d& scale) {
  const std::string what = absl::StrCat("mesh '", name, "'");
  return Guarded(what, [&]() -> absl::StatusOr<std::shared_ptr<const TriangleMesh>> {
    if (absl::Status s = CheckScale(what, scale); !s.ok()) return s;
    if (bytes.empty()) return absl::InvalidArgumentError(absl::StrCat(what, " is empty"));
    // Assimp picks the importer from the hint, the name's extension (without the dot).
    std::string hint = std::filesystem::path(name).extension().string();
    if (!hint.empty()) hint.erase(0, 1);
    std::transform(hint.begin(), hint.end(), hint.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    return ImportMesh(what, scale, [&](Assimp::Importer& importer, unsigned flags) {
      return importer.ReadFileFromMemory(bytes.data(), bytes.size(), flags, hint.c_str());
    });
  });
}

absl::Status WriteBinaryStl(const std::string& path, const TriangleMesh& mesh) {
  std::string data(80, '\0');
  const std::string header = "vrc binary STL";
  std::copy(header.begin(), header.end(), data.begin());
  const uint32_t count = static_cast<uint32_t>(mesh.triangles.size());
  char count_bytes[4];
  std::memcpy(count_bytes, &count, 4);
  data.append(count_bytes, 4);
  const int num_vertices = static_cast<int>(mesh.vertices.size());
  for (const Eigen::Vector3i& t : mesh.triangles) {
    if ((t.array() < 0).any() || (t.array() >= num_vertices).any()) {
      return absl::InvalidArgumentError(absl::StrCat("cannot write '", path, "': triangle (", t[0],
                                                     ", ", t[1], ", ", t[2], ") indexes past ",
                                                     num_vertices, " vertices"));
    }
    const Eigen::Vector3d& a = mesh.vertices[t[0]];
    const Eigen::Vector3d& b = mesh.vertices[t[1]];
    const Eigen::Vector3d& c = mesh.vertices[t[2]];
    Eigen::Vector3d normal = (b - a).cross(c - a);
    if (normal.norm() > 0) normal.normalize();
    const Eigen::Vector3d& n = normal;
    for (const Eigen::Vector3d* v : {&n, &a, &b, &c}) {
      for (int k = 0; k < 3; ++k) PutFloat(static_cast<float>((*v)[k]), &data);
    }
    data.append(2, '\0');  // attribute byte count
  }
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  if (!out) return absl::InternalError(absl::StrCat("cannot open '", path, "' for writing"));
  out.write(data.data(), static_cast<std::streamsize>(data.size()));
  out.close();
  if (!out) return absl::InternalError(absl::StrCat("cannot write '", path, "'"));
  return absl::OkStatus();
}

Shape Padded(const Shape& shape, double padding_m) {
  if (padding_m <= 0) return shape;
  return std::visit(
      Overloaded{
          [&](const Box& b) -> Shape {
            return Box{b.size + Eigen::Vector3d::Constant(2 * padding_m)};
          },
          [&](const Sphere& s) -> Shape { return Sphere{s.radius + padding_m}; },
          [&](const Cylinder& c) -> Shape {
            return Cylinder{c.radius + padding_m, c.length + 2 * padding_m};
          },
          [&](const Mesh& m) -> Shape {
            if (m.mesh == nullptr) return m;
            const TriangleMesh& in = *m.mesh;
            // The cross product of two edges is twice the triangle's area times its unit
            // normal, so summing it per vertex weights each face by its area.
            std::vector<Eigen::Vector3d> normals(in.vertices.size(), Eigen::Vector3d::Zero());
            for (const Eigen::Vector3i& t : in.triangles) {
              const Eigen::Vector3d n = (in.vertices[t[1]] - in.vertices[t[0]])
                                            .cross(in.vertices[t[2]] - in.vertices[t[0]]);
              for (int k = 0; k < 3; ++k) normals[t[k]] += n;
            }
            auto out = std::make_shared<TriangleMesh>(in);
            for (size_t i = 0; i < out->vertices.size(); ++i) {
              const double norm = normals[i].norm();
              if (norm > 0) out->vertices[i] += (padding_m / norm) * normals[i];
            }
            return Mesh{m.source, std::move(out)};
          },
      },
      shape);
}

int TriangleCount(const Shape& shape) {
  if (const Mesh* m = std::get_if<Mesh>(&shape); m != nullptr && m->mesh != nullptr) {
    return static_cast<int>(m->mesh->triangles.size());
  }
  return 0;
}

const char* ShapeKind(const Shape& shape) {
  return std::visit(Overloaded{
                        [](const Box&) { return "box"; },
                        [](const Sphere&) { return "sphere"; },
                        [](const Cylinder&) { return "cylinder"; },
                        [](const Mesh&) { return "mesh"; },
                    },
                    shape);
}

void HashGeometry(const Geometry& geometry, Sha256* hash) {
  hash->UpdateString(ShapeKind(geometry.shape));
  std::visit(Overloaded{
                 [&](const Box& b) {
                   for (int k = 0; k < 3; ++k) hash->UpdateDouble(b.size[k]);
                 },
                 [&](const Sphere& s) { hash->UpdateDouble(s.radius); },
                 [&](const Cylinder& c) {
                   hash->UpdateDouble(c.radius);
                   hash->UpdateDouble(c.length);
                 },
                 [&](const Mesh& m) {
                   if (m.mesh == nullptr) {
                     hash->UpdateInt(-1);
                     return;
                   }
                   hash->UpdateInt(static_cast<int64_t>(m.mesh->vertices.size()));
                   for (const Eigen::Vector3d& v : m.mesh->vertices) {
                     for (int k = 0; k < 3; ++k) hash->UpdateDouble(v[k]);
                   }
                   hash->UpdateInt(static_cast<int64_t>(m.mesh->triangles.size()));
                   for (const Eigen::Vector3i& t : m.mesh->triangles) {
                     for (int k = 0; k < 3; ++k) hash->UpdateInt(t[k]);
                   }
                 },
             },
             geometry.shape);
  const Eigen::Matrix<double, 3, 4> pose = geometry.X_FG.affine();
  for (int c = 0; c < 4; ++c) {
    for (int r = 0; r < 3; ++r) hash->UpdateDouble(pose(r, c));
  }
}

Eigen::Isometry3d PoseFromXyzRpy(const Eigen::Vector3d& xyz, const Eigen::Vector3d& rpy) {
  Eigen::Isometry3d X = Eigen::Isometry3d::Identity();
  X.linear() = (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) *
                Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
                Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
                   .toRotationMatrix();
  X.translation() = xyz;
  return X;
}

Eigen::Vector3d RpyFromRotation(const Eigen::Matrix3d& R) {
  // R = Rz(yaw) Ry(pitch) Rx(roll): its first column is (cy cp, sy cp, -sp).
  const double cos_pitch = std::hypot(R(0, 0), R(1, 0));
  const double pitch = std::atan2(-R(2, 0), cos_pitch);
  // At pitch = +-pi/2 only roll -+ yaw is defined; take yaw = 0 there. Near it, yaw from the
  // first column is noisy, so roll is taken from what remains after removing yaw and pitch: the
  // two errors then cancel and the angles still reproduce R.
  const double yaw = cos_pitch < 1e-12 ? 0.0 : std::atan2(R(1, 0), R(0, 0));
  const Eigen::Matrix3d R_roll = (Eigen::AngleAxisd(yaw, Eigen::Vector3d::UnitZ()) *
                                  Eigen::AngleAxisd(pitch, Eigen::Vector3d::UnitY()))
                                     .toRotationMatrix()
                                     .transpose() *
                                 R;
  const double roll = std::atan2(R_roll(2, 1), R_roll(1, 1));
  return Eigen::Vector3d(roll, pitch, yaw);
}

}  // namespace vrc::geometry
