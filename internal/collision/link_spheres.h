// A conservative sphere prefilter in front of the exact (FCL) check, as VAMP puts spheres in front
// of everything, except that here the spheres may only prove "free", never "in collision": the
// verdict stays the meshes' own.
//
// Each robot body (a link's collision element or an attached object, padded as the checker pads
// it) gets a small set of spheres in its link's frame L that together CONTAIN it: every triangle of
// a mesh (a sphere holding a triangle's three vertices holds the triangle, spheres being convex),
// the whole solid of a box, cylinder or sphere. A mesh is split top-down along the principal axis
// of each cluster's triangle centroids at the median, while the two halves' spheres hold less
// volume than the whole's; triangles with an edge longer than 1/8 of the mesh's box diagonal are
// first cut into smaller ones for bounding only (the pieces cover the triangle, so their spheres
// hold it). Boxes and cylinders are cut into slabs along their longest axis. One sphere around
// the whole set goes first (a two-level hierarchy, as VAMP's per-link sphere). Attached objects
// are bounded like links (no fall-through to FCL for them).
//
// Workspace objects get an exact solid bound: a box or a cylinder as itself, a sphere as itself, a
// mesh as the box of its vertices in its own frame (FCL tests the mesh's triangles, which that box
// holds). When every sphere of a body is farther than kSphereMargin from an object's bound (or
// from every sphere of another body), the pair is proven free and the exact test can be skipped.
// The margin (10 um) stands for the tolerances of the exact tests and the rounding between the
// frames the two sides compose their poses in (about 1e-15 m): a verdict is the exact test's as
// long as that test never reports a contact between shapes more than 10 um apart.
//
// Frames: spheres of a body in its link frame L (p_LC); obstacle bounds in the world W; link poses
// X_WL. Lengths in metres.
//
// Thread-safety: SphereModel is immutable and may be shared between threads; a SpherePrefilter is
// one checker's scratch state (not thread-safe).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "internal/geometry/geometry.h"
#include "internal/model/robot_model.h"
#include "internal/scene/scene.h"

namespace vrc::collision {

// Pairs closer than this are left to the exact test (see the top of this file).
inline constexpr double kSphereMargin = 1e-5;

struct BoundingSphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0;
};

// Spheres that together contain one shape, and one sphere that contains them all (`bound`).
struct SphereSet {
  BoundingSphere bound;
  std::vector<BoundingSphere> spheres;  // at least one
};

struct SphereOptions {
  int max_spheres = 8;  // per shape, >= 1
  // A cluster is split only when its two halves' spheres have less than this fraction of its own
  // sphere's volume together (keeps few spheres where more would not help).
  double min_volume_gain = 0.9;
};

// Spheres in frame F containing `shape` placed at X_FG (an empty mesh gives one sphere of radius 0
// at X_FG's origin). Deterministic.
SphereSet BoundShape(const geometry::Shape& shape, const Eigen::Isometry3d& X_FG,
                     const SphereOptions& options = {});

// A workspace object's solid bound in W: a box (half extents), a sphere or a cylinder (along z of
// its pose), centred at X_WB's origin.
struct ObstacleBound {
  enum Kind { kBox, kSphere, kCylinder } kind = kBox;
  Eigen::Isometry3d X_WB = Eigen::Isometry3d::Identity();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();  // kBox
  double radius = 0;                                       // kSphere, kCylinder
  double half_length = 0;                                  // kCylinder
};
// The bound of `shape` at X_WG: itself for primitives, the box of a mesh's vertices in G.
ObstacleBound BoundObstacle(const geometry::Shape& shape, const Eigen::Isometry3d& X_WG);
// Distance from point p_W to the bound's solid (0 inside).
double DistanceToBound(const ObstacleBound& bound, const Eigen::Vector3d& p_W);

// One robot body: the link it rides on and its spheres in that link's frame.
struct BodySpheres {
  int link = -1;
  SphereSet spheres;
};

// What the prefilter knows of a checker's robot bodies and workspace, in the checker's own body
// and object order.
struct SphereModel {
  std::vector<BodySpheres> bodies;
  std::vector<ObstacleBound> obstacles;
};

// The model of a checker of `robot` in `scene`, in FclCollisionChecker's order: bodies are every
// link's collision elements (grown by padding_m, geometry::Padded), link by link and in element
// order, then the scene's attached objects (padded too); obstacles are the scene's objects in order
// (unpadded, as the checker keeps them). Precondition: every attached object's link exists
// (checked, aborts; the checker refuses such a scene before). The robot's spheres are remembered
// for the last robot content, padding and options (a process makes many checkers of one robot).
// Thread-safe.
SphereModel BuildSphereModel(const model::RobotModel& robot, const scene::Scene& scene,
                             double padding_m, const SphereOptions& options = {});

// Counters of a prefilter: how many exact pair tests it was asked about and how many it proved
// free (the exact tests skipped).
struct SpherePrefilterStats {
  uint64_t world_asked = 0;
  uint64_t world_proven_free = 0;
  uint64_t self_asked = 0;
  uint64_t self_proven_free = 0;
};

// One checker's prefilter: places the bodies' spheres lazily (once per body and set of link
// poses) and answers "proven free" for a body against an obstacle or another body.
class SpherePrefilter {
 public:
  // `model` must outlive the prefilter.
  explicit SpherePrefilter(const SphereModel* model);

  // The link poses changed: forget the placed spheres. X_WL must stay valid (and unchanged) until
  // the next call; it is read for every body asked about.
  void SetLinkPoses(const std::vector<Eigen::Isometry3d>* X_WL);
  // True when body `body` is proven farther than kSphereMargin from obstacle `obstacle`.
  bool BodyFreeOfObstacle(int body, int obstacle);
  // True when bodies a and b are proven farther than kSphereMargin apart.
  bool BodiesFree(int a, int b);

  const SpherePrefilterStats& stats() const { return stats_; }

 private:
  // The body's spheres in W (bound first, then the set), placed on first use.
  const BoundingSphere* Placed(int body);

  const SphereModel* model_;
  const std::vector<Eigen::Isometry3d>* X_WL_ = nullptr;
  uint64_t generation_ = 1;
  std::vector<uint64_t> placed_generation_;  // per body: generation_ when placed
  std::vector<int> offset_;                  // per body: its first entry in placed_
  std::vector<BoundingSphere> placed_;
  SpherePrefilterStats stats_;
};

}  // namespace vrc::collision
