<robot name="kinds">
  <link name="base_link"/>
  <link name="a"><collision><geometry><mesh filename="part.stl" scale="2 2 2"/></geometry></collision></link>
  <link name="b"><collision><geometry><sphere radius="0.05"/></geometry></collision></link>
  <link name="c"><collision><geometry><mesh filename="package://nowhere/part.stl"/></geometry></collision></link>
  <joint name="j1" type="continuous"><parent link="base_link"/><child link="a"/><axis xyz="0 0 1"/></joint>
  <joint name="j2" type="prismatic"><parent link="a"/><child link="b"/><axis xyz="1 0 0"/>
    <limit lower="0" upper="0.5" velocity="0.2" effort="1"/></joint>
  <joint name="j3" type="revolute"><parent link="a"/><child link="c"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="1" effort="1"/><mimic joint="j1" multiplier="2" offset="0.1"/></joint>
</robot>
