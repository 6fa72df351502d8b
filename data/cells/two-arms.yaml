# Two robots for one planner (planner --robots cells/two-arms.yaml): the bundled PowerCube arm
# twice, each under its own name with its own machine box, both with the pick-place scenario's
# tip link and TCP (so that `hmi plan/move --scenario pick-place --robot-name NAME` describes
# either). Paths are relative to this
# file (the build and the image lay out share/vrc/{robots,cells}/ alike). A request names its
# robot (hmi plan/move --robot-name arm_left); both robots' collision checks go to the planner's
# one --collision-target.
- name: arm_left
  urdf: ../robots/powercube6/powercube6.urdf
  tip_link: tool
  # The carried box's centre, z flipped (as in scenarios/pick-place.yaml).
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: 127.0.0.1:50071
- name: arm_right
  urdf: ../robots/powercube6/powercube6.urdf
  tip_link: tool
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: 127.0.0.1:50072
