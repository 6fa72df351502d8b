#include "internal/collision/link_spheres.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <utility>
#include <variant>

#include "internal/common/check.h"
#include "internal/common/mutex.h"
#include "internal/common/sha256.h"

namespace vrc::collision {
namespace {

// Grows a radius computed as a maximum distance so that rounding in a later distance computation
// cannot put a point it holds outside it.
double Safe(double radius) { return radius * (1 + 1e-12) + 1e-12; }

double Volume(double radius) { return radius * radius * radius; }  // up to 4/3 pi

// Points of the mesh (vertices, and the corners of the pieces big triangles are cut into) and the
// triangles (indices into points) whose union covers every triangle of the mesh.
struct Cover {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3i> triangles;
};

// Cuts triangle (a, b, c) into four at its edge midpoints until no edge is longer than max_edge
// (at most `depth` times). The pieces cover the triangle exactly.
void AddCut(const Eigen::Vector3d& a, const Eigen::Vector3d& b, const Eigen::Vector3d& c,
            double max_edge, int depth, Cover* cover) {
  const double longest = std::max({(a - b).norm(), (b - c).norm(), (c - a).norm()});
  if (longest <= max_edge || depth == 0) {
    const int n = static_cast<int>(cover->points.size());
    cover->points.push_back(a);
    cover->points.push_back(b);
    cover->points.push_back(c);
    cover->triangles.emplace_back(n, n + 1, n + 2);
    return;
  }
  const Eigen::Vector3d ab = 0.5 * (a + b), bc = 0.5 * (b + c), ca = 0.5 * (c + a);
  AddCut(a, ab, ca, max_edge, depth - 1, cover);
  AddCut(ab, b, bc, max_edge, depth - 1, cover);
  AddCut(ca, bc, c, max_edge, depth - 1, cover);
  AddCut(ab, bc, ca, max_edge, depth - 1, cover);
}

Cover CoverOf(const geometry::TriangleMesh& mesh) {
  Cover cover;
  if (mesh.vertices.empty()) return cover;
  Eigen::AlignedBox3d box;
  for (const Eigen::Vector3d& v : mesh.vertices) box.extend(v);
  const double max_edge = box.diagonal().norm() / 8;
  cover.points = mesh.vertices;
  for (const Eigen::Vector3i& t : mesh.triangles) {
    const Eigen::Vector3d &a = mesh.vertices[t[0]], &b = mesh.vertices[t[1]],
                          &c = mesh.vertices[t[2]];
    if (std::max({(a - b).norm(), (b - c).norm(), (c - a).norm()}) <= max_edge) {
      cover.triangles.push_back(t);
    } else {
      AddCut(a, b, c, max_edge, /*depth=*/4, &cover);
    }
  }
  return cover;
}

// A small sphere holding every point listed in `indices`: the centre of their box, moved by
// Badoiu-Clarkson steps towards the farthest point (which converge to the smallest enclosing
// sphere), keeping the best centre seen. The steps look at an even subset of at most 1024 points
// (a large mesh's vertices are dense); the radius is the exact farthest distance over all of them.
BoundingSphere EnclosingSphere(const std::vector<Eigen::Vector3d>& points,
                               const std::vector<int>& indices) {
  Eigen::AlignedBox3d box;
  for (int i : indices) box.extend(points[i]);
  const size_t stride = std::max<size_t>(1, indices.size() / 1024);
  const auto farthest = [&](const Eigen::Vector3d& c, size_t step, int* which) {
    double best = -1;
    for (size_t k = 0; k < indices.size(); k += step) {
      const double d = (points[indices[k]] - c).squaredNorm();
      if (d > best) {
        best = d;
        *which = indices[k];
      }
    }
    return std::sqrt(std::max(best, 0.0));
  };
  Eigen::Vector3d c = box.center();
  int far = indices.front();
  Eigen::Vector3d best_c = c;
  double best_r = farthest(c, stride, &far);
  constexpr int kSteps = 48;
  for (int step = 1; step <= kSteps; ++step) {
    c += (points[far] - c) / (step + 1);
    const double r = farthest(c, stride, &far);
    if (r < best_r) {
      best_r = r;
      best_c = c;
    }
  }
  return BoundingSphere{best_c, Safe(farthest(best_c, 1, &far))};
}

struct Cluster {
  std::vector<int> triangles;  // into Cover::triangles
  BoundingSphere sphere;
  bool final = false;
};

BoundingSphere FitCluster(const Cover& cover, const std::vector<int>& triangles,
                          std::vector<int>* scratch, std::vector<char>* seen) {
  scratch->clear();
  for (int t : triangles) {
    for (int k = 0; k < 3; ++k) {
      const int p = cover.triangles[t][k];
      if (!(*seen)[p]) {
        (*seen)[p] = 1;
        scratch->push_back(p);
      }
    }
  }
  for (int p : *scratch) (*seen)[p] = 0;
  return EnclosingSphere(cover.points, *scratch);
}

// Splits the cluster along the principal axis of its triangles' centroids at the median.
std::pair<std::vector<int>, std::vector<int>> SplitCluster(const Cover& cover,
                                                           const std::vector<int>& triangles) {
  std::vector<Eigen::Vector3d> centroids;
  centroids.reserve(triangles.size());
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (int t : triangles) {
    const Eigen::Vector3i& tri = cover.triangles[t];
    centroids.push_back((cover.points[tri[0]] + cover.points[tri[1]] + cover.points[tri[2]]) / 3);
    mean += centroids.back();
  }
  mean /= static_cast<double>(triangles.size());
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  for (const Eigen::Vector3d& c : centroids) covariance += (c - mean) * (c - mean).transpose();
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> solver(covariance);
  const Eigen::Vector3d axis = solver.eigenvectors().col(2);  // largest eigenvalue
  std::vector<int> order(triangles.size());
  std::iota(order.begin(), order.end(), 0);
  std::vector<double> along(triangles.size());
  for (size_t i = 0; i < triangles.size(); ++i) along[i] = axis.dot(centroids[i]);
  const size_t half = triangles.size() / 2;
  std::nth_element(order.begin(), order.begin() + half, order.end(), [&](int x, int y) {
    return along[x] != along[y] ? along[x] < along[y] : x < y;
  });
  std::pair<std::vector<int>, std::vector<int>> parts;
  for (size_t i = 0; i < order.size(); ++i) {
    (i < half ? parts.first : parts.second).push_back(triangles[order[i]]);
  }
  return parts;
}

std::vector<BoundingSphere> MeshSpheres(const geometry::TriangleMesh& mesh,
                                        const SphereOptions& options) {
  const Cover cover = CoverOf(mesh);
  if (cover.triangles.empty()) {
    // No triangles: nothing to hold but the points (none for an empty mesh).
    std::vector<int> all(cover.points.size());
    std::iota(all.begin(), all.end(), 0);
    if (all.empty()) return {BoundingSphere{}};
    return {EnclosingSphere(cover.points, all)};
  }
  std::vector<int> scratch;
  std::vector<char> seen(cover.points.size(), 0);
  std::vector<Cluster> clusters(1);
  clusters[0].triangles.resize(cover.triangles.size());
  std::iota(clusters[0].triangles.begin(), clusters[0].triangles.end(), 0);
  clusters[0].sphere = FitCluster(cover, clusters[0].triangles, &scratch, &seen);
  while (static_cast<int>(clusters.size()) < options.max_spheres) {
    int widest = -1;
    for (int i = 0; i < static_cast<int>(clusters.size()); ++i) {
      if (clusters[i].final || clusters[i].triangles.size() < 2) continue;
      if (widest < 0 || clusters[i].sphere.radius > clusters[widest].sphere.radius) widest = i;
    }
    if (widest < 0) break;
    auto [first, second] = SplitCluster(cover, clusters[widest].triangles);
    Cluster a{std::move(first), {}, false}, b{std::move(second), {}, false};
    a.sphere = FitCluster(cover, a.triangles, &scratch, &seen);
    b.sphere = FitCluster(cover, b.triangles, &scratch, &seen);
    if (Volume(a.sphere.radius) + Volume(b.sphere.radius) >=
        options.min_volume_gain * Volume(clusters[widest].sphere.radius)) {
      clusters[widest].final = true;
      continue;
    }
    clusters[widest] = std::move(a);
    clusters.push_back(std::move(b));
  }
  std::vector<BoundingSphere> spheres;
  for (const Cluster& c : clusters) spheres.push_back(c.sphere);
  return spheres;
}

// k equal slabs of a solid along its axis `axis` (half length h), each held by a sphere of radius
// sqrt((h/k)^2 + rest^2) where `rest` bounds the section; k minimises their total volume.
std::vector<BoundingSphere> SlabSpheres(const Eigen::Vector3d& axis, double h, double rest,
                                        int max_spheres) {
  int best_k = 1;
  double best_volume = 0;
  for (int k = 1; k <= max_spheres; ++k) {
    const double r = std::hypot(h / k, rest);
    const double volume = k * Volume(r);
    if (k == 1 || volume < best_volume) {
      best_k = k;
      best_volume = volume;
    }
  }
  std::vector<BoundingSphere> spheres;
  const double r = Safe(std::hypot(h / best_k, rest));
  for (int i = 0; i < best_k; ++i) {
    const double t = -h + h / best_k * (2 * i + 1);
    spheres.push_back(BoundingSphere{t * axis, r});
  }
  return spheres;
}

}  // namespace

SphereSet BoundShape(const geometry::Shape& shape, const Eigen::Isometry3d& X_FG,
                     const SphereOptions& options) {
  struct Visitor {
    const SphereOptions& options;
    std::vector<BoundingSphere> operator()(const geometry::Box& b) const {
      const Eigen::Vector3d h = 0.5 * b.size;
      int axis = 0;
      h.maxCoeff(&axis);
      const double rest = std::hypot(h[(axis + 1) % 3], h[(axis + 2) % 3]);
      return SlabSpheres(Eigen::Vector3d::Unit(axis), h[axis], rest, options.max_spheres);
    }
    std::vector<BoundingSphere> operator()(const geometry::Sphere& s) const {
      return {BoundingSphere{Eigen::Vector3d::Zero(), Safe(s.radius)}};
    }
    std::vector<BoundingSphere> operator()(const geometry::Cylinder& c) const {
      return SlabSpheres(Eigen::Vector3d::UnitZ(), 0.5 * c.length, c.radius, options.max_spheres);
    }
    std::vector<BoundingSphere> operator()(const geometry::Mesh& m) const {
      if (m.mesh == nullptr) return {BoundingSphere{}};
      return MeshSpheres(*m.mesh, options);
    }
  };
  SphereOptions clamped = options;
  clamped.max_spheres = std::max(1, options.max_spheres);
  std::vector<BoundingSphere> in_G = std::visit(Visitor{clamped}, shape);
  SphereSet set;
  // The bound: around the centre of the spheres' box, holding every sphere.
  Eigen::AlignedBox3d box;
  for (const BoundingSphere& s : in_G) {
    box.extend(s.center - Eigen::Vector3d::Constant(s.radius));
    box.extend(s.center + Eigen::Vector3d::Constant(s.radius));
  }
  const Eigen::Vector3d c = box.center();
  double r = 0;
  for (const BoundingSphere& s : in_G) r = std::max(r, (s.center - c).norm() + s.radius);
  set.bound = BoundingSphere{X_FG * c, Safe(r)};
  if (in_G.size() == 1) set.bound = BoundingSphere{X_FG * in_G[0].center, in_G[0].radius};
  for (const BoundingSphere& s : in_G) set.spheres.push_back({X_FG * s.center, s.radius});
  return set;
}

ObstacleBound BoundObstacle(const geometry::Shape& shape, const Eigen::Isometry3d& X_WG) {
  struct Visitor {
    const Eigen::Isometry3d& X_WG;
    ObstacleBound operator()(const geometry::Box& b) const {
      return ObstacleBound{ObstacleBound::kBox, X_WG, 0.5 * b.size, 0, 0};
    }
    ObstacleBound operator()(const geometry::Sphere& s) const {
      return ObstacleBound{ObstacleBound::kSphere, X_WG, Eigen::Vector3d::Zero(), s.radius, 0};
    }
    ObstacleBound operator()(const geometry::Cylinder& c) const {
      return ObstacleBound{ObstacleBound::kCylinder, X_WG, Eigen::Vector3d::Zero(), c.radius,
                           0.5 * c.length};
    }
    ObstacleBound operator()(const geometry::Mesh& m) const {
      Eigen::AlignedBox3d box;
      if (m.mesh != nullptr) {
        for (const Eigen::Vector3d& v : m.mesh->vertices) box.extend(v);
      }
      if (box.isEmpty()) box.extend(Eigen::Vector3d::Zero());
      Eigen::Isometry3d X_WB = X_WG * Eigen::Translation3d(box.center());
      const Eigen::Vector3d half = 0.5 * box.sizes();
      return ObstacleBound{ObstacleBound::kBox, X_WB,
                           half + Eigen::Vector3d::Constant(1e-12 + 1e-12 * half.norm()), 0, 0};
    }
  };
  return std::visit(Visitor{X_WG}, shape);
}

double DistanceToBound(const ObstacleBound& bound, const Eigen::Vector3d& p_W) {
  const Eigen::Vector3d p = bound.X_WB.linear().transpose() * (p_W - bound.X_WB.translation());
  switch (bound.kind) {
    case ObstacleBound::kBox:
      return (p.cwiseAbs() - bound.half_extents).cwiseMax(0.0).norm();
    case ObstacleBound::kSphere:
      return std::max(p.norm() - bound.radius, 0.0);
    case ObstacleBound::kCylinder:
      return std::hypot(std::max(std::hypot(p.x(), p.y()) - bound.radius, 0.0),
                        std::max(std::abs(p.z()) - bound.half_length, 0.0));
  }
  return 0;
}

namespace {

// The spheres of the robot's own links. Building them walks every triangle of the robot, and a
// process makes many checkers of one robot (one per scene), so the last robot's are kept, keyed by
// its collision content, the padding and the options.
std::vector<BodySpheres> RobotBodySpheres(const model::RobotModel& robot, double padding_m,
                                          const SphereOptions& options) {
  struct Last {
    Mutex mu;
    std::string key ABSL_GUARDED_BY(mu);
    std::vector<BodySpheres> bodies ABSL_GUARDED_BY(mu);
  };
  static Last* const last = new Last;  // never destroyed (threads may outlive main)
  Sha256 key_hash;
  key_hash.UpdateString(robot.collision_hash());
  key_hash.UpdateDouble(padding_m);
  key_hash.UpdateInt(options.max_spheres);
  key_hash.UpdateDouble(options.min_volume_gain);
  const std::string key = key_hash.HexDigest();
  {
    MutexLock lock(&last->mu);
    if (last->key == key) return last->bodies;
  }
  std::vector<BodySpheres> bodies;
  for (int i = 0; i < robot.num_links(); ++i) {
    for (const geometry::Geometry& g : robot.link(i).collision) {
      bodies.push_back(
          BodySpheres{i, BoundShape(geometry::Padded(g.shape, padding_m), g.X_FG, options)});
    }
  }
  MutexLock lock(&last->mu);
  last->key = key;
  last->bodies = bodies;
  return bodies;
}

}  // namespace

SphereModel BuildSphereModel(const model::RobotModel& robot, const scene::Scene& scene,
                             double padding_m, const SphereOptions& options) {
  SphereModel model;
  model.bodies = RobotBodySpheres(robot, padding_m, options);
  for (const scene::AttachedObject& object : scene.attached) {
    const int link = robot.FindLink(object.link);
    VRC_CHECK(link >= 0) << "attached object '" << object.name << "' on unknown link '"
                         << object.link << "'";
    model.bodies.push_back(
        BodySpheres{link, BoundShape(geometry::Padded(object.geometry.shape, padding_m),
                                     object.geometry.X_FG, options)});
  }
  for (const scene::Object& object : scene.objects) {
    model.obstacles.push_back(BoundObstacle(object.geometry.shape, object.geometry.X_FG));
  }
  return model;
}

SpherePrefilter::SpherePrefilter(const SphereModel* model)
    : model_(model), placed_generation_(model->bodies.size(), 0) {
  int offset = 0;
  for (const BodySpheres& body : model->bodies) {
    offset_.push_back(offset);
    offset += 1 + static_cast<int>(body.spheres.spheres.size());
  }
  placed_.resize(offset);
}

void SpherePrefilter::SetLinkPoses(const std::vector<Eigen::Isometry3d>* X_WL) {
  X_WL_ = X_WL;
  ++generation_;
}

const BoundingSphere* SpherePrefilter::Placed(int body) {
  BoundingSphere* out = &placed_[offset_[body]];
  if (placed_generation_[body] == generation_) return out;
  placed_generation_[body] = generation_;
  const BodySpheres& b = model_->bodies[body];
  const Eigen::Isometry3d& X_WL = (*X_WL_)[b.link];
  out[0] = BoundingSphere{X_WL * b.spheres.bound.center, b.spheres.bound.radius};
  for (size_t k = 0; k < b.spheres.spheres.size(); ++k) {
    out[k + 1] = BoundingSphere{X_WL * b.spheres.spheres[k].center, b.spheres.spheres[k].radius};
  }
  return out;
}

bool SpherePrefilter::BodyFreeOfObstacle(int body, int obstacle) {
  ++stats_.world_asked;
  const BoundingSphere* s = Placed(body);
  const int n = static_cast<int>(model_->bodies[body].spheres.spheres.size());
  const ObstacleBound& bound = model_->obstacles[obstacle];
  if (DistanceToBound(bound, s[0].center) <= s[0].radius + kSphereMargin) {
    if (n == 1) return false;  // the one sphere is the bound
    for (int k = 1; k <= n; ++k) {
      if (DistanceToBound(bound, s[k].center) <= s[k].radius + kSphereMargin) return false;
    }
  }
  ++stats_.world_proven_free;
  return true;
}

bool SpherePrefilter::BodiesFree(int a, int b) {
  ++stats_.self_asked;
  const auto apart = [](const BoundingSphere& x, const BoundingSphere& y) {
    const double reach = x.radius + y.radius + kSphereMargin;
    return (x.center - y.center).squaredNorm() > reach * reach;
  };
  const BoundingSphere* sa = Placed(a);
  const BoundingSphere* sb = Placed(b);
  if (!apart(sa[0], sb[0])) {
    // The detailed spheres: the bound itself when it is the only one.
    const int na = static_cast<int>(model_->bodies[a].spheres.spheres.size());
    const int nb = static_cast<int>(model_->bodies[b].spheres.spheres.size());
    const BoundingSphere* da = na == 1 ? sa : sa + 1;
    const BoundingSphere* db = nb == 1 ? sb : sb + 1;
    for (int i = 0; i < na; ++i) {
      if (apart(da[i], sb[0])) continue;
      for (int j = 0; j < nb; ++j) {
        if (!apart(da[i], db[j])) return false;
      }
    }
  }
  ++stats_.self_proven_free;
  return true;
}

}  // namespace vrc::collision
