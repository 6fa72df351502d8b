#include "internal/collision/fcl_checker.h"

#include <fcl/fcl.h>
#include <fcl/narrowphase/detail/traversal/collision/intersect.h>

#include <algorithm>
#include <cmath>
#include <exception>
#include <list>
#include <variant>

#include "absl/base/casts.h"
#include "absl/container/flat_hash_map.h"
#include "absl/container/inlined_vector.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "internal/collision/mesh_overlap.h"
#include "internal/common/check.h"
#include "internal/common/mutex.h"
#include "internal/common/rng.h"
#include "internal/common/sha256.h"

namespace vrc::collision {
namespace {

using fcl::CollisionGeometryd;
using fcl::CollisionObjectd;

// Converts a shape to FCL geometry. Meshes become BVHs with OBBRSS bounding volumes; primitives
// stay primitives (solid), so boxes are exact and cheap: a mesh against a box goes to
// MeshOverlapsBox, a box against a box to FCL's box-box test. (Before MeshOverlapsBox, boxes riding
// on the robot were turned into their 12-triangle surface mesh, since FCL's mesh-box test with GJK
// on every triangle measured 60-180 us per link pair near a carried box.)
std::shared_ptr<CollisionGeometryd> ToFcl(const geometry::Shape& shape) {
  struct Visitor {
    std::shared_ptr<CollisionGeometryd> operator()(const geometry::Box& b) const {
      return std::make_shared<fcl::Boxd>(b.size.x(), b.size.y(), b.size.z());
    }
    std::shared_ptr<CollisionGeometryd> operator()(const geometry::Sphere& s) const {
      return std::make_shared<fcl::Sphered>(s.radius);
    }
    std::shared_ptr<CollisionGeometryd> operator()(const geometry::Cylinder& c) const {
      return std::make_shared<fcl::Cylinderd>(c.radius, c.length);
    }
    std::shared_ptr<CollisionGeometryd> operator()(const geometry::Mesh& m) const {
      auto bvh = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
      std::vector<fcl::Vector3d> points(m.mesh->vertices.begin(), m.mesh->vertices.end());
      std::vector<fcl::Triangle> triangles;
      triangles.reserve(m.mesh->triangles.size());
      for (const Eigen::Vector3i& t : m.mesh->triangles) triangles.emplace_back(t[0], t[1], t[2]);
      bvh->beginModel(static_cast<int>(triangles.size()), static_cast<int>(points.size()));
      bvh->addSubModel(points, triangles);
      bvh->endModel();
      return bvh;
    }
  };
  auto geometry = std::visit(Visitor{}, shape);
  geometry->computeLocalAABB();
  return geometry;
}

// A collision object whose world AABB is the exact box around its rotated local AABB. FCL's own
// computeAABB() bounds a rotated object by a cube around its bounding sphere, which for an
// elongated link is several times larger: the broad phase then sends most links to the narrow
// phase (measured on Pick & Place: link_4 against the workspace 20 us a query with FCL's box, 6.7
// us with this one).
class PlacedObject : public CollisionObjectd {
 public:
  using CollisionObjectd::CollisionObjectd;
  void Place(const Eigen::Isometry3d& X_WG) {
    setTransform(X_WG);
    const fcl::AABBd& local = collisionGeometry()->aabb_local;
    const Eigen::Vector3d center = X_WG * (0.5 * (local.min_ + local.max_));
    const Eigen::Vector3d half = X_WG.linear().cwiseAbs() * (0.5 * (local.max_ - local.min_));
    aabb.min_ = center - half;
    aabb.max_ = center + half;
  }
};

// A geometry at a pose: what the narrow phase works on. Workspace pairs are tested in the world
// (the pose is the collision object's), pairs of robot bodies in the frame of the first body's link
// (see self_pair_in_contact in FclCollisionChecker::PosesFree).
struct Posed {
  const CollisionGeometryd* geometry = nullptr;
  const fcl::Transform3d* X = nullptr;
};

Posed Of(const CollisionObjectd* o) {
  return Posed{o->collisionGeometry().get(), &o->getTransform()};
}

// A pair of primitives (mesh triangles, or a triangle and a whole primitive shape) found in
// contact: g1's primitive b1 touches g2's primitive b2 (b = -1 for a primitive shape).
struct Witness {
  const CollisionGeometryd* g1 = nullptr;
  const CollisionGeometryd* g2 = nullptr;
  int b1 = -1;
  int b2 = -1;
};

const fcl::CollisionRequestd& Request() {
  static const fcl::CollisionRequestd kRequest(/*num_max_contacts=*/1, /*enable_contact=*/false);
  return kRequest;
}

const fcl::BVHModel<fcl::OBBRSSd>* AsMesh(const CollisionGeometryd* g) {
  return g->getObjectType() == fcl::OT_BVH ? static_cast<const fcl::BVHModel<fcl::OBBRSSd>*>(g)
                                           : nullptr;
}

const fcl::Boxd* AsBox(const CollisionGeometryd* g) {
  return g->getNodeType() == fcl::GEOM_BOX ? static_cast<const fcl::Boxd*>(g) : nullptr;
}

// The collision test of a pair; on contact, `witness` (if given) receives the primitives that
// touch. A mesh against a box goes to MeshOverlapsBox and a mesh against a mesh to MeshesOverlap
// (see mesh_overlap.h for why), everything else to FCL.
bool Collide(const Posed& a, const Posed& b, Witness* witness = nullptr) {
  if (AsMesh(a.geometry) != nullptr && AsMesh(b.geometry) != nullptr) {
    int ta = -1, tb = -1;
    if (!MeshesOverlap(*AsMesh(a.geometry), *a.X, *AsMesh(b.geometry), *b.X, &ta, &tb)) {
      return false;
    }
    if (witness != nullptr) *witness = Witness{a.geometry, b.geometry, ta, tb};
    return true;
  }
  {
    Posed mesh = a, box = b;
    if (AsMesh(mesh.geometry) == nullptr || AsBox(box.geometry) == nullptr) std::swap(mesh, box);
    if (AsMesh(mesh.geometry) != nullptr && AsBox(box.geometry) != nullptr) {
      int triangle = -1;
      if (!MeshOverlapsBox(*AsMesh(mesh.geometry), *mesh.X, 0.5 * AsBox(box.geometry)->side, *box.X,
                           &triangle)) {
        return false;
      }
      if (witness != nullptr) *witness = Witness{mesh.geometry, box.geometry, triangle, -1};
      return true;
    }
  }
  fcl::CollisionResultd result;
  fcl::collide(a.geometry, *a.X, b.geometry, *b.X, Request(), result);
  if (!result.isCollision()) return false;
  if (witness != nullptr) {
    // FCL reports the mesh first in a mesh-shape pair, whichever order it was given.
    const fcl::Contactd& contact = result.getContact(0);
    const bool a_first = contact.o1 == a.geometry;
    *witness = Witness{a_first ? a.geometry : b.geometry, a_first ? b.geometry : a.geometry,
                       static_cast<int>(contact.b1), static_cast<int>(contact.b2)};
  }
  return true;
}

bool Collide(const CollisionObjectd* a, const CollisionObjectd* b, Witness* witness = nullptr) {
  return Collide(Of(a), Of(b), witness);
}

// FCL's own leaf test of one mesh triangle against a primitive shape (as the mesh-shape traversal
// calls it, with the solver fcl::collide sets up for Request()).
template <typename Shape>
bool TriangleTouches(const fcl::BVHModel<fcl::OBBRSSd>& mesh, int triangle,
                     const fcl::Transform3d& X_M, const CollisionGeometryd& shape,
                     const fcl::Transform3d& X_S) {
  fcl::detail::GJKSolver_libccd<double> solver;
  solver.collision_tolerance = Request().gjk_tolerance;
  const fcl::Triangle& t = mesh.tri_indices[triangle];
  return solver.shapeTriangleIntersect(static_cast<const Shape&>(shape), X_S, mesh.vertices[t[0]],
                                       mesh.vertices[t[1]], mesh.vertices[t[2]], X_M, nullptr,
                                       nullptr, nullptr);
}

// Whether the witness's primitives still touch with the pair (a, b, in either order) at the given
// poses, by the same leaf test Collide's traversal applies to them. True means Collide on the pair
// reports a contact too (the traversal prunes only bounding volumes that are disjoint, and the
// bounding volumes hold their triangles), so taking this shortcut never changes a verdict; false
// says nothing, and the full test follows.
bool WitnessTouches(const Witness& w, const Posed& a, const Posed& b) {
  if (w.g1 == nullptr || w.g1 == w.g2) return false;
  const Posed* p1 = w.g1 == a.geometry ? &a : (w.g1 == b.geometry ? &b : nullptr);
  const Posed* p2 = w.g2 == a.geometry ? &a : (w.g2 == b.geometry ? &b : nullptr);
  if (p1 == nullptr || p2 == nullptr) return false;
  const fcl::BVHModel<fcl::OBBRSSd>* m1 = AsMesh(w.g1);
  if (m1 == nullptr || w.b1 < 0 || w.b1 >= m1->num_tris) return false;
  const fcl::Transform3d& X_1 = *p1->X;
  const fcl::Transform3d& X_2 = *p2->X;
  if (const fcl::BVHModel<fcl::OBBRSSd>* m2 = AsMesh(w.g2); m2 != nullptr) {
    if (w.b2 < 0 || w.b2 >= m2->num_tris) return false;
    fcl::Matrix3d R;
    fcl::Vector3d T;
    fcl::relativeTransform(X_1.linear(), X_1.translation(), X_2.linear(), X_2.translation(), R, T);
    const fcl::Triangle& p = m1->tri_indices[w.b1];
    const fcl::Triangle& q = m2->tri_indices[w.b2];
    return fcl::detail::Intersect<double>::intersect_Triangle(
        m1->vertices[p[0]], m1->vertices[p[1]], m1->vertices[p[2]], m2->vertices[q[0]],
        m2->vertices[q[1]], m2->vertices[q[2]], R, T);
  }
  switch (w.g2->getNodeType()) {
    case fcl::GEOM_BOX:
      return MeshTriangleOverlapsBox(*m1, w.b1, X_1, 0.5 * AsBox(w.g2)->side, X_2);
    case fcl::GEOM_SPHERE:
      return TriangleTouches<fcl::Sphered>(*m1, w.b1, X_1, *w.g2, X_2);
    case fcl::GEOM_CYLINDER:
      return TriangleTouches<fcl::Cylinderd>(*m1, w.b1, X_1, *w.g2, X_2);
    default:
      return false;
  }
}

// The FCL geometry of every robot link's collision elements (padded), indexed [link][element].
using LinkGeometries = std::vector<std::vector<std::shared_ptr<CollisionGeometryd>>>;

// Builds the link geometries, or returns those built for the same robot content and padding a
// moment ago: building the BVHs of a 105,000-triangle arm takes about 0.3 s, and a process makes
// several checkers of one robot (the allowed-collision matrix's, the planner's, a pod's one per
// scene). The geometry is immutable once built, so checkers in any thread share it. The cache
// keeps the last few robots alive (a few tens of MB each); the key is the robot's collision
// content hash, so a changed mesh or URDF never hits an old entry.
std::shared_ptr<const LinkGeometries> RobotGeometry(const model::RobotModel& robot,
                                                    double padding_m) {
  constexpr size_t kCapacity = 4;
  struct Cache {
    Mutex mu;
    std::list<std::pair<std::string, std::shared_ptr<const LinkGeometries>>> entries
        ABSL_GUARDED_BY(mu);  // the most recently used first
  };
  static Cache* const cache = new Cache;  // never destroyed (threads may outlive main)
  Sha256 key_hash;
  key_hash.UpdateString(robot.collision_hash());
  key_hash.UpdateDouble(padding_m);
  const std::string key = key_hash.HexDigest();
  {
    MutexLock lock(&cache->mu);
    for (auto it = cache->entries.begin(); it != cache->entries.end(); ++it) {
      if (it->first != key) continue;
      cache->entries.splice(cache->entries.begin(), cache->entries, it);
      return cache->entries.front().second;
    }
  }
  // Built without the lock (it takes a while); two threads building the same robot at once both
  // get a correct result, and the second one's entry simply replaces the first.
  auto built = std::make_shared<LinkGeometries>(robot.num_links());
  for (int i = 0; i < robot.num_links(); ++i) {
    for (const geometry::Geometry& g : robot.link(i).collision) {
      (*built)[i].push_back(ToFcl(geometry::Padded(g.shape, padding_m)));
    }
  }
  MutexLock lock(&cache->mu);
  cache->entries.remove_if([&](const auto& entry) { return entry.first == key; });
  cache->entries.emplace_front(key, built);
  if (cache->entries.size() > kCapacity) cache->entries.pop_back();
  return built;
}

}  // namespace

// One collision geometry riding on a robot link: a link's own <collision> element or an attached
// object. `owner` indexes the owners: robot links [0, num_links), attached objects after them.
struct Body {
  int link = -1;
  int owner = -1;
  std::shared_ptr<CollisionGeometryd> geometry;
  Eigen::Isometry3d X_LG = Eigen::Isometry3d::Identity();
  bool at_link_origin = false;  // X_LG is exactly the identity
};

namespace {

// Places a body's collision object at its link pose X_WL[body.link] times X_LG. Link meshes
// mostly sit at their link's origin: no product then.
void PlaceBody(const Body& body, const std::vector<Eigen::Isometry3d>& X_WL, PlacedObject* object) {
  object->Place(body.at_link_origin ? X_WL[body.link] : X_WL[body.link] * body.X_LG);
}

}  // namespace

struct SceneBody {
  std::string name;
  std::shared_ptr<CollisionGeometryd> geometry;
  Eigen::Isometry3d X_WO = Eigen::Isometry3d::Identity();
};

// Two robot bodies (indices into Shared::bodies) tested against each other, and the entries of q
// their relative pose depends on (RobotModel::PathPositions of their links).
struct SelfPair {
  int a = -1;
  int b = -1;
  std::vector<int> positions;
};

// A self pair's verdict is a function of its positions' joint values alone (the pair is tested in
// the frame of a's link, with the relative pose composed along the path between the two links), so
// it is remembered under them. Values are keyed by their bits, with -0 as +0 (both give the same
// transforms).
struct SelfKey {
  int pair = -1;
  absl::InlinedVector<uint64_t, 6> q_bits;
  bool operator==(const SelfKey& o) const { return pair == o.pair && q_bits == o.q_bits; }
  template <typename H>
  friend H AbslHashValue(H h, const SelfKey& k) {
    return H::combine(std::move(h), k.pair, k.q_bits);
  }
};

struct FclCollisionChecker::Shared {
  model::RobotModel robot;
  AllowedCollisionMatrix acm;
  std::vector<std::string> owner_names;
  std::vector<Body> bodies;
  std::vector<std::vector<int>> bodies_of_link;  // robot link -> bodies riding on it
  std::vector<SelfPair> self_pairs;              // body pairs to check against each other
  std::vector<SceneBody> scene;
  std::string hash;
  std::string collision_model_hash;
  std::shared_ptr<const SphereModel> spheres;  // null: no sphere prefilter
};

// The last pair found in contact: a robot body and a workspace object or another body, and the
// primitives of theirs that touched.
struct LastHit {
  enum Kind { kNone, kWorld, kSelf } kind = kNone;
  int body = -1;   // kWorld: the body; kSelf: unused
  int other = -1;  // kWorld: the workspace object; kSelf: the index into Shared::self_pairs
  Witness witness;
};

// Up to this many workspace objects the broad phase sweeps a body's box over all of theirs; above
// it, FCL's dynamic AABB tree finds the objects near the body. Either way the narrow phase then
// runs in object order, so the verdicts and the contact named are the same.
constexpr size_t kSweepMaxObjects = 32;

// Broad-phase callback of the tree: collects the index of every object whose box overlaps.
bool CollectNear(CollisionObjectd* o1, CollisionObjectd* o2, void* data) {
  auto* near = static_cast<std::pair<const CollisionObjectd*, std::vector<int>*>*>(data);
  const CollisionObjectd* object = o1 == near->first ? o2 : o1;
  near->second->push_back(static_cast<int>(reinterpret_cast<size_t>(object->getUserData())));
  return false;
}

// Self-pair verdicts remembered per checker (see SelfKey). On Pick & Place about half of the
// self-pair tests repeat an earlier key: the planner's configurations lie on a lattice, so a pair
// spanning few joints sees few distinct values. The map is emptied when it reaches this size
// (about 3 MB), which bounds memory without changing any verdict.
constexpr size_t kMaxSelfVerdicts = 1 << 15;

struct FclCollisionChecker::State {
  LastHit last_hit;
  Eigen::VectorXd q;
  bool q_valid = false;  // X_WL came from q (false: the caller gave link poses)
  absl::flat_hash_map<SelfKey, bool> self_verdicts;
  std::vector<int> self_order;  // self pairs, the one in contact most recently first
  std::vector<Eigen::Isometry3d> X_WL;
  std::vector<std::unique_ptr<PlacedObject>> body_objects;
  std::vector<std::unique_ptr<PlacedObject>> scene_objects;
  // Large workspaces only (see kSweepMaxObjects): FCL's tree over the objects' boxes, and the
  // indices of the objects it found near a body.
  std::unique_ptr<fcl::DynamicAABBTreeCollisionManagerd> manager;
  std::vector<int> near_objects;
  std::unique_ptr<SpherePrefilter> prefilter;  // when shared.spheres

  explicit State(const Shared& shared) {
    if (shared.spheres != nullptr) {
      prefilter = std::make_unique<SpherePrefilter>(shared.spheres.get());
    }
    q.resize(shared.robot.num_positions());
    X_WL.resize(shared.robot.num_links());
    for (int k = 0; k < static_cast<int>(shared.self_pairs.size()); ++k) self_order.push_back(k);
    for (const Body& body : shared.bodies) {
      body_objects.push_back(std::make_unique<PlacedObject>(body.geometry));
    }
    std::vector<CollisionObjectd*> raw;
    for (size_t i = 0; i < shared.scene.size(); ++i) {
      auto object = std::make_unique<PlacedObject>(shared.scene[i].geometry);
      object->Place(shared.scene[i].X_WO);
      object->setUserData(reinterpret_cast<void*>(i));
      raw.push_back(object.get());
      scene_objects.push_back(std::move(object));
    }
    if (scene_objects.size() > kSweepMaxObjects) {
      manager = std::make_unique<fcl::DynamicAABBTreeCollisionManagerd>();
      manager->registerObjects(raw);
      manager->setup();
    }
  }
};

namespace {

absl::StatusOr<AllowedCollisionMatrix> ResolveAcm(const model::RobotModel& robot,
                                                  const FclOptions& options) {
  if (!options.acm.has_value()) return ComputeAllowedCollisionMatrix(robot);
  if (options.acm->num_links() != robot.num_links()) {
    return absl::InvalidArgumentError(
        absl::StrFormat("allowed-collision matrix has %d links, robot '%s' has %d",
                        options.acm->num_links(), robot.name(), robot.num_links()));
  }
  return *options.acm;
}

}  // namespace

FclFootprint EstimateFclFootprint(const scene::Scene& scene) {
  FclFootprint f;
  auto add = [&f](const geometry::Shape& shape) {
    ++f.objects;
    if (const auto* mesh = std::get_if<geometry::Mesh>(&shape); mesh != nullptr && mesh->mesh) {
      f.triangles += mesh->mesh->triangles.size();
      f.vertices += mesh->mesh->vertices.size();
    }
  };
  for (const scene::Object& object : scene.objects) add(object.geometry.shape);
  for (const scene::AttachedObject& object : scene.attached) add(object.geometry.shape);
  constexpr uint64_t kPerTriangle =
      2 * sizeof(fcl::BVNode<fcl::OBBRSSd>) + sizeof(fcl::Triangle) + sizeof(unsigned int);
  f.bytes =
      f.triangles * kPerTriangle + f.vertices * sizeof(fcl::Vector3d) + f.objects * kFclObjectBytes;
  return f;
}

absl::StatusOr<std::unique_ptr<FclCollisionChecker>> FclCollisionChecker::Create(
    const model::RobotModel& robot, const scene::Scene& scene, const FclOptions& options) {
  if (!(options.padding_m >= 0.0) || !std::isfinite(options.padding_m)) {
    return absl::InvalidArgumentError(
        absl::StrCat("padding_m must be finite and >= 0, got ", options.padding_m));
  }
  auto shared = std::make_shared<Shared>(Shared{robot, {}, {}, {}, {}, {}, {}, {}, {}, {}});
  auto acm = ResolveAcm(robot, options);
  if (!acm.ok()) return acm.status();
  shared->acm = *std::move(acm);

  const int n = robot.num_links();
  shared->bodies_of_link.resize(n);
  try {
    const std::shared_ptr<const LinkGeometries> links = RobotGeometry(robot, options.padding_m);
    for (int i = 0; i < n; ++i) {
      shared->owner_names.push_back(robot.link(i).name);
      for (size_t k = 0; k < robot.link(i).collision.size(); ++k) {
        shared->bodies_of_link[i].push_back(static_cast<int>(shared->bodies.size()));
        shared->bodies.push_back(Body{i, i, (*links)[i][k], robot.link(i).collision[k].X_FG});
      }
    }
    // Owners that may touch: within the robot, the ACM; an attached object, its link and touch
    // links. Attached objects are checked against every other robot link and each other.
    std::vector<std::vector<bool>> allowed(n + scene.attached.size(),
                                           std::vector<bool>(n + scene.attached.size(), false));
    for (int a = 0; a < n; ++a) {
      for (int b = 0; b < n; ++b) allowed[a][b] = shared->acm.IsAllowed(a, b);
    }
    for (size_t k = 0; k < scene.attached.size(); ++k) {
      const scene::AttachedObject& object = scene.attached[k];
      const int owner = n + static_cast<int>(k);
      const int link = robot.FindLink(object.link);
      if (link < 0) {
        return absl::InvalidArgumentError(
            absl::StrFormat("attached object '%s': unknown link '%s' on robot '%s'", object.name,
                            object.link, robot.name()));
      }
      allowed[owner][owner] = true;
      allowed[owner][link] = allowed[link][owner] = true;
      for (const std::string& touch : object.touch_links) {
        const int t = robot.FindLink(touch);
        if (t < 0) {
          return absl::InvalidArgumentError(
              absl::StrFormat("attached object '%s': unknown touch link '%s'", object.name, touch));
        }
        allowed[owner][t] = allowed[t][owner] = true;
      }
      shared->owner_names.push_back(object.name);
      shared->bodies_of_link[link].push_back(static_cast<int>(shared->bodies.size()));
      shared->bodies.push_back(
          Body{link, owner, ToFcl(geometry::Padded(object.geometry.shape, options.padding_m)),
               object.geometry.X_FG});
    }
    for (Body& body : shared->bodies) {
      body.at_link_origin = body.X_LG.matrix() == Eigen::Matrix4d::Identity();
    }
    for (size_t a = 0; a < shared->bodies.size(); ++a) {
      for (size_t b = a + 1; b < shared->bodies.size(); ++b) {
        if (!allowed[shared->bodies[a].owner][shared->bodies[b].owner]) {
          shared->self_pairs.push_back(
              SelfPair{static_cast<int>(a), static_cast<int>(b),
                       robot.PathPositions(shared->bodies[a].link, shared->bodies[b].link)});
        }
      }
    }
    for (const scene::Object& object : scene.objects) {
      shared->scene.push_back(
          SceneBody{object.name, ToFcl(object.geometry.shape), object.geometry.X_FG});
    }
  } catch (const std::exception& e) {
    return absl::InternalError(absl::StrCat("FCL failed to build the collision model: ", e.what()));
  }
  if (options.sphere_prefilter) {
    shared->spheres =
        std::make_shared<const SphereModel>(BuildSphereModel(robot, scene, options.padding_m));
  }

  shared->collision_model_hash = CollisionModelHash(robot, options.padding_m, shared->acm);
  shared->hash = CheckerHash(shared->collision_model_hash, scene::SceneHash(scene));
  return std::unique_ptr<FclCollisionChecker>(new FclCollisionChecker(std::move(shared)));
}

FclCollisionChecker::FclCollisionChecker(std::shared_ptr<const Shared> shared)
    : CollisionChecker(&shared->robot),
      shared_(std::move(shared)),
      state_(std::make_unique<State>(*shared_)) {}

FclCollisionChecker::~FclCollisionChecker() = default;

std::unique_ptr<FclCollisionChecker> FclCollisionChecker::Clone() const {
  return std::unique_ptr<FclCollisionChecker>(new FclCollisionChecker(shared_));
}

std::string CollisionModelHash(const model::RobotModel& robot, double padding_m,
                               const AllowedCollisionMatrix& acm) {
  const int n = acm.num_links();
  Sha256 hash;
  // v2: boxes solid everywhere, self pairs tested in a link frame (verdicts may differ from v1
  // at contact, so pods of the two versions must not be mixed).
  hash.UpdateString("vrc.fcl.v2");
  hash.UpdateString(robot.collision_hash());
  hash.UpdateDouble(padding_m);
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) hash.UpdateInt(acm.IsAllowed(a, b) ? 1 : 0);
  }
  return hash.HexDigest();
}

std::string FclCollisionChecker::checker_hash() const { return shared_->hash; }
const std::string& FclCollisionChecker::collision_model_hash() const {
  return shared_->collision_model_hash;
}
const AllowedCollisionMatrix& FclCollisionChecker::acm() const { return shared_->acm; }
SpherePrefilterStats FclCollisionChecker::sphere_prefilter_stats() const {
  return state_->prefilter != nullptr ? state_->prefilter->stats() : SpherePrefilterStats{};
}

// The whole check for link poses already in state_->X_WL. Returns true when free; on contact fills
// `contact` if given. The workspace comes first: in a planner's expansion step most contacts are
// with obstacles, so this order finds them soonest.
bool FclCollisionChecker::PosesFree(bool self, int only_link, Contact* contact) {
  const Shared& s = *shared_;
  State& st = *state_;
  for (size_t i = 0; i < s.bodies.size(); ++i) {
    if (only_link >= 0 && s.bodies[i].link != only_link) continue;
    PlaceBody(s.bodies[i], st.X_WL, st.body_objects[i].get());
  }
  // The sphere prefilter proves pairs free before their exact test (link_spheres.h).
  if (st.prefilter != nullptr) st.prefilter->SetLinkPoses(&st.X_WL);
  // A self pair is tested in the frame of its first body's link, with the relative pose composed
  // along the kinematic path between the links (RobotModel::CalcRelativePose), so that its verdict
  // depends on the path's joint values alone and can be remembered under them (SelfKey). Link
  // poses given by the caller (AreLinkPosesFree) have no joint values: X_AB is then X_WA^-1 X_WB,
  // equal up to rounding, and nothing is remembered.
  const auto self_pair_in_contact = [&](int k, const Witness* hint, Witness* witness) {
    const SelfPair& pair = s.self_pairs[k];
    if (st.prefilter != nullptr && st.prefilter->BodiesFree(pair.a, pair.b)) {
      if (witness != nullptr) *witness = Witness{};
      return false;
    }
    SelfKey key;
    if (st.q_valid) {
      key.pair = k;
      for (int j : pair.positions) {
        key.q_bits.push_back(st.q[j] == 0.0 ? 0 : absl::bit_cast<uint64_t>(st.q[j]));
      }
      if (auto it = st.self_verdicts.find(key); it != st.self_verdicts.end()) {
        if (witness != nullptr) *witness = Witness{};
        return it->second;
      }
    }
    const Body& a = s.bodies[pair.a];
    const Body& b = s.bodies[pair.b];
    const Eigen::Isometry3d X_AB = st.q_valid ? s.robot.CalcRelativePose(a.link, b.link, st.q)
                                              : st.X_WL[a.link].inverse() * st.X_WL[b.link];
    const fcl::Transform3d X_A_Ga = a.X_LG;
    const fcl::Transform3d X_A_Gb = b.at_link_origin ? X_AB : X_AB * b.X_LG;
    const Posed pa{a.geometry.get(), &X_A_Ga}, pb{b.geometry.get(), &X_A_Gb};
    bool in_contact = false;
    if (hint != nullptr && WitnessTouches(*hint, pa, pb)) {
      in_contact = true;
      if (witness != nullptr && witness != hint) *witness = *hint;
    } else {
      in_contact = Collide(pa, pb, witness);
    }
    if (st.q_valid) {
      if (st.self_verdicts.size() >= kMaxSelfVerdicts) st.self_verdicts.clear();
      st.self_verdicts.emplace(std::move(key), in_contact);
    }
    return in_contact;
  };
  // The pair that was in contact last time goes first, and within it the two primitives that
  // touched: a planner asks about runs of nearby configurations (an expansion step, a motion),
  // which mostly hit the same thing at the same place, and one triangle test then replaces a
  // traversal of two BVHs (measured on Pick & Place: 11-20 us a query down to about 2.5 us). Only
  // the order changes, never the verdict (see WitnessTouches); FindContact (contact != nullptr)
  // keeps the fixed order so that its message does not depend on history.
  const bool use_last_hit = contact == nullptr && self && only_link < 0;
  // When the cached pair turns out free, the loops below skip it: a pair that was in contact a
  // moment ago is near contact now, the most expensive kind of free pair to test.
  LastHit known_free;
  if (use_last_hit && st.last_hit.kind == LastHit::kWorld) {
    const CollisionObjectd* oa = st.body_objects[st.last_hit.body].get();
    const CollisionObjectd* ob = st.scene_objects[st.last_hit.other].get();
    if (oa->getAABB().overlap(ob->getAABB())) {
      if (WitnessTouches(st.last_hit.witness, Of(oa), Of(ob)) ||
          ((st.prefilter == nullptr ||
            !st.prefilter->BodyFreeOfObstacle(st.last_hit.body, st.last_hit.other)) &&
           Collide(oa, ob, &st.last_hit.witness))) {
        return false;
      }
      known_free = st.last_hit;
    }
  } else if (use_last_hit && st.last_hit.kind == LastHit::kSelf) {
    const SelfPair& pair = s.self_pairs[st.last_hit.other];
    if (st.body_objects[pair.a]->getAABB().overlap(st.body_objects[pair.b]->getAABB())) {
      if (self_pair_in_contact(st.last_hit.other, &st.last_hit.witness, &st.last_hit.witness)) {
        return false;
      }
      known_free = st.last_hit;
    }
  }
  // The narrow phase runs in body order and then object order, so that FindContact names the same
  // pair every time. The broad phase of a cell of a few tens of objects is a sweep of the body's
  // world box over the objects' boxes: FCL's dynamic AABB tree with its recursion and callback cost
  // more than the boxes it skipped (seed 1 of Pick & Place: 5.17 G instructions with it, 4.92 G
  // with the sweep). Larger workspaces keep the tree.
  const size_t num_objects = st.scene_objects.size();
  for (size_t i = 0; i < s.bodies.size(); ++i) {
    if (only_link >= 0 && s.bodies[i].link != only_link) continue;
    const PlacedObject& body = *st.body_objects[i];
    const fcl::AABBd& box = body.getAABB();
    if (st.manager != nullptr) {
      st.near_objects.clear();
      std::pair<const CollisionObjectd*, std::vector<int>*> near{&body, &st.near_objects};
      st.manager->collide(st.body_objects[i].get(), &near, &CollectNear);
      std::sort(st.near_objects.begin(), st.near_objects.end());
    }
    const size_t candidates = st.manager != nullptr ? st.near_objects.size() : num_objects;
    for (size_t c = 0; c < candidates; ++c) {
      const size_t j = st.manager != nullptr ? st.near_objects[c] : c;
      const PlacedObject& object = *st.scene_objects[j];
      if (!box.overlap(object.getAABB())) continue;
      if (known_free.kind == LastHit::kWorld && known_free.body == static_cast<int>(i) &&
          known_free.other == static_cast<int>(j)) {
        continue;
      }
      if (st.prefilter != nullptr && st.prefilter->BodyFreeOfObstacle(i, j)) continue;
      Witness witness;
      if (!Collide(&body, &object, &witness)) continue;
      if (contact != nullptr) *contact = Contact{s.owner_names[s.bodies[i].owner], s.scene[j].name};
      if (use_last_hit) {
        st.last_hit = {LastHit::kWorld, static_cast<int>(i), static_cast<int>(j), witness};
      }
      return false;
    }
  }
  if (!self) return true;
  // Self pairs in contact lately go first (move to front), for the same reason as the last hit:
  // a run of configurations that hits the arm itself mostly hits the same few pairs, and the
  // pairs before them in index order are near contact too, the costly kind of free pair (seed 1:
  // 4.47 G -> 4.31 G instructions). Only the order changes, never the verdict; FindContact keeps
  // the index order.
  const int num_pairs = static_cast<int>(s.self_pairs.size());
  for (int n = 0; n < num_pairs; ++n) {
    const int k = use_last_hit ? st.self_order[n] : n;
    if (known_free.kind == LastHit::kSelf && known_free.other == k) continue;
    const SelfPair& pair = s.self_pairs[k];
    if (!st.body_objects[pair.a]->getAABB().overlap(st.body_objects[pair.b]->getAABB())) continue;
    Witness witness;
    if (self_pair_in_contact(k, nullptr, &witness)) {
      if (contact != nullptr) {
        *contact =
            Contact{s.owner_names[s.bodies[pair.a].owner], s.owner_names[s.bodies[pair.b].owner]};
      }
      if (use_last_hit) {
        st.last_hit = {LastHit::kSelf, -1, k, witness};
        std::rotate(st.self_order.begin(), st.self_order.begin() + n,
                    st.self_order.begin() + n + 1);
      }
      return false;
    }
  }
  return true;
}

void FclCollisionChecker::LoadConfiguration(const double* q) {
  const int dof = shared_->robot.num_positions();
  for (int j = 0; j < dof; ++j) state_->q[j] = q[j];
  shared_->robot.CalcLinkPoses(state_->q, &state_->X_WL);
  state_->q_valid = true;
}

absl::StatusOr<bool> FclCollisionChecker::DoIsLinkPoseFree(int link_index,
                                                           const Eigen::Isometry3d& X_WL) {
  state_->X_WL[link_index] = X_WL;
  state_->q_valid = false;
  return PosesFree(/*self=*/false, link_index, nullptr);
}

absl::StatusOr<bool> FclCollisionChecker::DoAreLinkPosesFree(
    absl::Span<const Eigen::Isometry3d> X_WL) {
  for (size_t i = 0; i < X_WL.size(); ++i) state_->X_WL[i] = X_WL[i];
  state_->q_valid = false;
  return PosesFree(/*self=*/true, -1, nullptr);
}

absl::StatusOr<bool> FclCollisionChecker::DoIsConfigurationFree(const ConfigurationRef& q) {
  LoadConfiguration(q.data());
  return PosesFree(/*self=*/true, -1, nullptr);
}

absl::StatusOr<Contact> FclCollisionChecker::DoFindContact(const ConfigurationRef& q) {
  LoadConfiguration(q.data());
  Contact contact;
  PosesFree(/*self=*/true, -1, &contact);
  return contact;
}

// Of the link pairs marked in `undecided` (n x n, a < b), those in contact at q, for the
// allowed-collision matrix: no workspace, no early exit.
std::vector<std::pair<int, int>> FclCollisionChecker::LinkPairsInContact(
    const Eigen::VectorXd& q, const std::vector<bool>& undecided) {
  const Shared& s = *shared_;
  State& st = *state_;
  const int n = s.robot.num_links();
  s.robot.CalcLinkPoses(q, &st.X_WL);
  st.q_valid = false;  // X_WL is q's, but st.q is not: nothing may be remembered under st.q
  for (size_t i = 0; i < s.bodies.size(); ++i) {
    PlaceBody(s.bodies[i], st.X_WL, st.body_objects[i].get());
  }
  std::vector<std::pair<int, int>> pairs;
  for (size_t a = 0; a < s.bodies.size(); ++a) {
    for (size_t b = a + 1; b < s.bodies.size(); ++b) {
      const int la = std::min(s.bodies[a].link, s.bodies[b].link);
      const int lb = std::max(s.bodies[a].link, s.bodies[b].link);
      if (la == lb || !undecided[static_cast<size_t>(la) * n + lb]) continue;
      if (!pairs.empty() && pairs.back() == std::make_pair(la, lb)) continue;
      const CollisionObjectd* oa = st.body_objects[a].get();
      const CollisionObjectd* ob = st.body_objects[b].get();
      if (oa->getAABB().overlap(ob->getAABB()) && Collide(oa, ob)) pairs.emplace_back(la, lb);
    }
  }
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  return pairs;
}

AllowedCollisionMatrix ComputeAllowedCollisionMatrix(const model::RobotModel& robot,
                                                     const AcmOptions& options) {
  if (robot.has_srdf()) return SrdfAllowedCollisionMatrix(robot);
  using Reason = AllowedCollisionMatrix::Reason;
  const int n = robot.num_links();
  AllowedCollisionMatrix acm(n);

  // Adjacent: links joined by a joint, where links joined by fixed joints count as one rigid body.
  std::vector<int> rigid(n);
  for (int i = 0; i < n; ++i) {
    const model::Link& link = robot.link(i);
    rigid[i] =
        (link.parent >= 0 && link.joint_type == model::JointType::kFixed) ? rigid[link.parent] : i;
  }
  for (int a = 0; a < n; ++a) {
    for (int b = 0; b < n; ++b) {
      const int pa = robot.link(rigid[a]).parent, pb = robot.link(rigid[b]).parent;
      const bool joined = rigid[a] == rigid[b] || (pa >= 0 && rigid[pa] == rigid[b]) ||
                          (pb >= 0 && rigid[pb] == rigid[a]);
      if (a != b && joined) acm.Allow(a, b, Reason::kAdjacent);
    }
  }

  // A checker with nothing allowed but adjacency, to see which other pairs touch.
  FclOptions fcl_options;
  fcl_options.acm = acm;
  fcl_options.sphere_prefilter = false;  // LinkPairsInContact does not use it
  auto checker = FclCollisionChecker::Create(robot, scene::Scene{}, fcl_options);
  VRC_CHECK(checker.ok()) << checker.status();

  const int dof = robot.num_positions();
  std::vector<bool> undecided(static_cast<size_t>(n) * n, false);
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      undecided[static_cast<size_t>(a) * n + b] = !acm.IsAllowed(a, b) &&
                                                  !robot.link(a).collision.empty() &&
                                                  !robot.link(b).collision.empty();
    }
  }
  Eigen::VectorXd q_default(dof);
  for (int j = 0; j < dof; ++j) {
    q_default[j] = std::clamp(0.0, robot.limits()[j].lower, robot.limits()[j].upper);
  }
  for (const auto& [a, b] : (*checker)->LinkPairsInContact(q_default, undecided)) {
    acm.Allow(a, b, Reason::kDefault);
    undecided[static_cast<size_t>(a) * n + b] = false;
  }

  // A pair seen both in contact and apart is decided (checked) and is not tested again: that
  // keeps the sampling cheap, since only pairs that might be "always" or "never" stay in it.
  std::vector<int> contacts(static_cast<size_t>(n) * n, 0);
  Rng rng(options.seed);
  Eigen::VectorXd q(dof);
  for (int k = 0; k < options.num_samples; ++k) {
    for (int j = 0; j < dof; ++j)
      q[j] = rng.Uniform(robot.limits()[j].lower, robot.limits()[j].upper);
    const auto in_contact = (*checker)->LinkPairsInContact(q, undecided);
    size_t next = 0;
    for (int a = 0; a < n; ++a) {
      for (int b = a + 1; b < n; ++b) {
        const size_t ab = static_cast<size_t>(a) * n + b;
        if (!undecided[ab]) continue;
        const bool touching = next < in_contact.size() && in_contact[next] == std::make_pair(a, b);
        if (touching) {
          ++next;
          ++contacts[ab];
        }
        if (contacts[ab] > 0 && contacts[ab] < k + 1) undecided[ab] = false;
      }
    }
  }
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      const size_t ab = static_cast<size_t>(a) * n + b;
      if (robot.link(a).collision.empty() || robot.link(b).collision.empty()) {
        acm.Allow(a, b, Reason::kNever);  // a link without geometry touches nothing
        continue;
      }
      if (!undecided[ab]) continue;
      if (options.num_samples > 0 && contacts[ab] == options.num_samples) {
        acm.Allow(a, b, Reason::kAlways);
      } else if (options.disable_never_colliding && contacts[ab] == 0) {
        acm.Allow(a, b, Reason::kNever);
      }
    }
  }
  return acm;
}

namespace {

// The world AABB of geometry g at X_WG (the exact box around its rotated local AABB, as
// PlacedObject::Place computes it).
fcl::AABBd WorldAabb(const CollisionGeometryd& g, const Eigen::Isometry3d& X_WG) {
  const fcl::AABBd& local = g.aabb_local;
  const Eigen::Vector3d center = X_WG * (0.5 * (local.min_ + local.max_));
  const Eigen::Vector3d half = X_WG.linear().cwiseAbs() * (0.5 * (local.max_ - local.min_));
  return fcl::AABBd(center - half, center + half);
}

}  // namespace

std::optional<RobotPairContact> FindRobotPairContact(const model::RobotModel& a,
                                                     absl::Span<const Eigen::Isometry3d> X_WL_a,
                                                     const model::RobotModel& b,
                                                     absl::Span<const Eigen::Isometry3d> X_WL_b,
                                                     double padding_m) {
  VRC_CHECK(static_cast<int>(X_WL_a.size()) == a.num_links());
  VRC_CHECK(static_cast<int>(X_WL_b.size()) == b.num_links());
  const std::shared_ptr<const LinkGeometries> geometry_a = RobotGeometry(a, padding_m);
  const std::shared_ptr<const LinkGeometries> geometry_b = RobotGeometry(b, padding_m);
  struct Placed {
    int link = -1;
    const CollisionGeometryd* geometry = nullptr;
    fcl::Transform3d X_WG;
    fcl::AABBd aabb;
  };
  const auto place = [](const model::RobotModel& robot, const LinkGeometries& geometries,
                        absl::Span<const Eigen::Isometry3d> X_WL) {
    std::vector<Placed> placed;
    for (int i = 0; i < robot.num_links(); ++i) {
      for (size_t k = 0; k < geometries[i].size(); ++k) {
        const Eigen::Isometry3d X_WG = X_WL[i] * robot.link(i).collision[k].X_FG;
        placed.push_back(
            Placed{i, geometries[i][k].get(), X_WG, WorldAabb(*geometries[i][k], X_WG)});
      }
    }
    return placed;
  };
  const std::vector<Placed> placed_a = place(a, *geometry_a, X_WL_a);
  const std::vector<Placed> placed_b = place(b, *geometry_b, X_WL_b);
  for (const Placed& pa : placed_a) {
    for (const Placed& pb : placed_b) {
      if (!pa.aabb.overlap(pb.aabb)) continue;
      if (Collide(Posed{pa.geometry, &pa.X_WG}, Posed{pb.geometry, &pb.X_WG})) {
        return RobotPairContact{pa.link, pb.link};
      }
    }
  }
  return std::nullopt;
}

}  // namespace vrc::collision
