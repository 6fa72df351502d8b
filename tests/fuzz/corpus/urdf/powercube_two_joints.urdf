<?xml version="1.0"?>
<!-- The first two modules of the bundled powercube6 arm, with boxes for its meshes. -->
<robot name="powercube2">
  <link name="base_link">
    <collision><geometry><cylinder radius="0.07" length="0.13"/></geometry></collision>
  </link>
  <link name="link_1">
    <collision><origin xyz="0 0 0.1375" rpy="0 0 0"/><geometry><box size="0.11 0.11 0.275"/></geometry></collision>
  </link>
  <link name="link_2">
    <collision><origin xyz="0 0.01 0.1975" rpy="0 0 0"/><geometry><box size="0.09 0.09 0.395"/></geometry></collision>
  </link>
  <link name="tool"/>
  <joint name="joint_1" type="revolute">
    <parent link="base_link"/><child link="link_1"/>
    <origin xyz="0 0 0.13" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.967059728" upper="2.967059728" effort="120" velocity="1"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <parent link="link_1"/><child link="link_2"/>
    <origin xyz="0 0 0.275" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.1" upper="2.1" effort="120" velocity="1"/>
  </joint>
  <joint name="tool_joint" type="fixed">
    <parent link="link_2"/><child link="tool"/><origin xyz="0 0 0.395" rpy="3.14159 0 0"/>
  </joint>
</robot>
