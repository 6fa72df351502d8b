// Small robots built from URDF text for unit tests across libraries.
#pragma once

#include <string>

namespace vrc::testing {

// A planar arm of `num_links` box links (each 0.4 m long along x, 0.05 m square section) joined by
// revolute joints about z; joint i sits at the end of link i-1; joint limits [-3, 3] rad.
// Link names link_1..link_n, joints j1..jn; base_link has no geometry.
std::string PlanarArmUrdf(int num_links);

}  // namespace vrc::testing
