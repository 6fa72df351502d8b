<robot name="bad">
  <link name="base_link"/>
  <link name="l"/>
  <joint name="j" type="revolute"><parent link="base_link"/><child link="l"/>
    <origin xyz="nan 0 0" rpy="0 0 1e999"/><axis xyz="0 0 0"/><limit lower="2" upper="-2" velocity="-1" effort="1"/></joint>
</robot>
