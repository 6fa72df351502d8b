// SRDF parsing (model::ParseSrdfString) and, for an SRDF that parses, its application to a small
// URDF tree (a three-joint planar arm with a two-finger gripper hanging off its tip): groups,
// chains, group states, the disable_collisions pairs, held and mimic joints.
#include <cstddef>
#include <cstdint>

#include "internal/model/robot_model.h"
#include "internal/model/srdf.h"
#include "tests/fuzz/fuzz_util.h"

namespace {

// Links base_link, link_1..link_3, hand, finger_l, finger_r; joints j1..j3 (revolute), hand_joint
// (fixed), finger_joint_l (prismatic) and finger_joint_r (mimics it).
constexpr char kArm[] = R"(<robot name="arm">
  <link name="base_link"/>
  <link name="link_1"><collision><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <link name="link_2"><collision><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <link name="link_3"><collision><geometry><box size="0.4 0.05 0.05"/></geometry></collision></link>
  <link name="hand"/>
  <link name="finger_l"><collision><geometry><box size="0.02 0.02 0.05"/></geometry></collision></link>
  <link name="finger_r"><collision><geometry><box size="0.02 0.02 0.05"/></geometry></collision></link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="link_1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="j2" type="revolute"><parent link="link_1"/><child link="link_2"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="link_2"/><child link="link_3"/>
    <origin xyz="0.4 0 0"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="1" effort="1"/></joint>
  <joint name="hand_joint" type="fixed"><parent link="link_3"/><child link="hand"/>
    <origin xyz="0.4 0 0"/></joint>
  <joint name="finger_joint_l" type="prismatic"><parent link="hand"/><child link="finger_l"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" velocity="0.1" effort="1"/></joint>
  <joint name="finger_joint_r" type="prismatic"><parent link="hand"/><child link="finger_r"/>
    <axis xyz="0 -1 0"/><limit lower="0" upper="0.04" velocity="0.1" effort="1"/>
    <mimic joint="finger_joint_l"/></joint>
</robot>
)";

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text = vrc::fuzz::AsText(data, size);
  absl::StatusOr<vrc::model::Srdf> srdf = vrc::model::ParseSrdfString(text, "fuzz");
  if (!srdf.ok()) return 0;
  (void)srdf->GroupNames();
  vrc::model::LoadOptions options;
  options.srdf_path = vrc::fuzz::WriteTempFile("arm.srdf", text);
  if (!srdf->groups.empty()) options.group = srdf->groups.front().name;
  absl::StatusOr<vrc::model::RobotModel> model =
      vrc::model::RobotModel::LoadUrdfString(kArm, vrc::fuzz::TempDir(), options);
  if (model.ok()) vrc::fuzz::ExerciseModel(*model);
  return 0;
}
