#include "internal/collision/mesh_box.h"

#include <fcl/math/bv/OBB.h>

#include <algorithm>
#include <cmath>

#include "absl/container/inlined_vector.h"
#include "internal/common/check.h"

namespace vrc::collision {
namespace {

// Projections of the three vertices on an axis against the box's projected radius r: separated
// when all three lie beyond r on one side.
inline bool Separated(double p0, double p1, double p2, double r) {
  return std::min({p0, p1, p2}) > r || std::max({p0, p1, p2}) < -r;
}

// The triangle's vertices in the box's frame, from the mesh's vertices and X_BM.
struct TriangleInBox {
  Eigen::Vector3d a, b, c;
};

inline TriangleInBox Place(const fcl::BVHModel<fcl::OBBRSSd>& mesh, int triangle,
                           const Eigen::Matrix3d& R_BM, const Eigen::Vector3d& p_BM) {
  const fcl::Triangle& t = mesh.tri_indices[triangle];
  return {R_BM * mesh.vertices[t[0]] + p_BM, R_BM * mesh.vertices[t[1]] + p_BM,
          R_BM * mesh.vertices[t[2]] + p_BM};
}

}  // namespace

bool TriangleOverlapsBox(const Eigen::Vector3d& a, const Eigen::Vector3d& b,
                         const Eigen::Vector3d& c, const Eigen::Vector3d& half) {
  // The box's face normals: the triangle's bounding box against the box. Cheapest first, and the
  // one that separates most triangles of a BVH leaf near a face.
  for (int i = 0; i < 3; ++i) {
    if (Separated(a[i], b[i], c[i], half[i])) return false;
  }
  // The triangle's normal: the box's projected radius on n is half . |n|.
  const Eigen::Vector3d e0 = b - a, e1 = c - b, e2 = a - c;
  const Eigen::Vector3d n = e0.cross(e1);
  if (std::abs(n.dot(a)) > half.dot(n.cwiseAbs())) return false;
  // The nine cross products of a box axis with a triangle edge. For axis u_i x e, a vertex v
  // projects to (u_i x e) . v = u_i . (e x v), and the box's radius is sum_k half_k |(u_i x e)_k|.
  for (const Eigen::Vector3d* e : {&e0, &e1, &e2}) {
    const Eigen::Vector3d pa = e->cross(a), pb = e->cross(b), pc = e->cross(c);
    const Eigen::Vector3d abs_e = e->cwiseAbs();
    // u_x x e = (0, -e_z, e_y), u_y x e = (e_z, 0, -e_x), u_z x e = (-e_y, e_x, 0).
    if (Separated(pa.x(), pb.x(), pc.x(), half.y() * abs_e.z() + half.z() * abs_e.y())) {
      return false;
    }
    if (Separated(pa.y(), pb.y(), pc.y(), half.x() * abs_e.z() + half.z() * abs_e.x())) {
      return false;
    }
    if (Separated(pa.z(), pb.z(), pc.z(), half.x() * abs_e.y() + half.y() * abs_e.x())) {
      return false;
    }
  }
  return true;
}

bool MeshTriangleOverlapsBox(const fcl::BVHModel<fcl::OBBRSSd>& mesh, int triangle,
                             const Eigen::Isometry3d& X_WM, const Eigen::Vector3d& half,
                             const Eigen::Isometry3d& X_WB) {
  const Eigen::Isometry3d X_BM = X_WB.inverse() * X_WM;
  const TriangleInBox t = Place(mesh, triangle, X_BM.linear(), X_BM.translation());
  return TriangleOverlapsBox(t.a, t.b, t.c, half);
}

bool MeshOverlapsBox(const fcl::BVHModel<fcl::OBBRSSd>& mesh, const Eigen::Isometry3d& X_WM,
                     const Eigen::Vector3d& half, const Eigen::Isometry3d& X_WB, int* triangle) {
  VRC_CHECK(mesh.getNumBVs() > 0) << "MeshOverlapsBox on a BVH that was not built";
  const Eigen::Isometry3d X_BM = X_WB.inverse() * X_WM;
  const Eigen::Matrix3d R_BM = X_BM.linear();
  const Eigen::Vector3d p_BM = X_BM.translation();
  // Depth-first, left child first (as FCL's own traversal), with an explicit stack.
  absl::InlinedVector<int, 64> stack = {0};
  while (!stack.empty()) {
    const int id = stack.back();
    stack.pop_back();
    const fcl::BVNode<fcl::OBBRSSd>& node = mesh.getBV(id);
    const fcl::OBBd& obb = node.bv.obb;
    // The node's box in the box's frame, and FCL's own OBB separating-axis test (which pads by
    // 1e-6, so it never prunes a volume that touches).
    if (fcl::obbDisjoint<double>(R_BM * obb.axis, R_BM * obb.To + p_BM, half, obb.extent)) {
      continue;
    }
    if (node.isLeaf()) {
      const int t = node.primitiveId();
      const TriangleInBox placed = Place(mesh, t, R_BM, p_BM);
      if (TriangleOverlapsBox(placed.a, placed.b, placed.c, half)) {
        if (triangle != nullptr) *triangle = t;
        return true;
      }
      continue;
    }
    stack.push_back(node.rightChild());
    stack.push_back(node.leftChild());
  }
  return false;
}

}  // namespace vrc::collision
