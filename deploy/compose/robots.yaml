# The compose planner's robots (mounted at /etc/vrc/robots/robots.yaml): the bundled PowerCube arm
# twice, each with its own machine box (the services machinebox-arm-left/-right, on their own
# virtual buses), both with the pick-place scenario's tip link and TCP (as data/cells/two-arms.yaml),
# so that `hmi plan/move --scenario pick-place --robot-name NAME` describes either. The image
# holds the robot under /opt/vrc/share/vrc.
- name: arm_left
  urdf: /opt/vrc/share/vrc/robots/powercube6/powercube6.urdf
  tip_link: tool
  # The carried box's centre, z flipped (as in scenarios/pick-place.yaml).
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: machinebox-arm-left:50053
- name: arm_right
  urdf: /opt/vrc/share/vrc/robots/powercube6/powercube6.urdf
  tip_link: tool
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: machinebox-arm-right:50053
