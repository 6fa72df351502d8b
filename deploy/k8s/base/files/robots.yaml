# The planner's robots (planner --robots /etc/vrc/robots/robots.yaml, ConfigMap vrc-robots): two
# PowerCube arms of one cell, each with its own machine box (machinebox/arm-left, arm-right), by
# its Service's DNS name. URDF paths are relative to this file: the planner mounts the list and
# the robot files (ConfigMap vrc-robot) in one directory; the meshes come from the image. Both
# carry the pick-place scenario's tip link and TCP (as data/cells/two-arms.yaml), so that
# `hmi plan/move --scenario pick-place --robot-name NAME` describes either.
- name: arm_left
  urdf: powercube6/powercube6.urdf
  package_path: /opt/vrc/share/vrc/robots
  tip_link: tool
  # The carried box's centre, z flipped (as in scenarios/pick-place.yaml).
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: machinebox-arm-left.vrc.svc.cluster.local:50053
- name: arm_right
  urdf: powercube6/powercube6.urdf
  package_path: /opt/vrc/share/vrc/robots
  tip_link: tool
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: machinebox-arm-right.vrc.svc.cluster.local:50053
