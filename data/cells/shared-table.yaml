# Two bundled PowerCube arms in one cell (planner --robots cells/shared-table.yaml): both name the
# cell `table`, so the planner checks each arm's motion against the other's running motion at the
# same times before the box moves (planner::Cell; a motion that would touch is refused, or waits
# with PlanRequest.wait_for_cell). The bases face each other 0.9 m apart across the table between
# them: arm_left's root at the world origin, arm_right's at x = 0.9 m turned half a turn about z,
# so each arm's +x points at the other. Stretched out (about 0.9 m from the shoulder) the arms
# reach each other's base; bent over the table's middle they touch.
#
# Each arm plans in its own base frame (its scenes, starts and goals are in it); the base poses
# place them in one world only for the check between them. TCP and tip as in two-arms.yaml.
- name: arm_left
  urdf: ../robots/powercube6/powercube6.urdf
  tip_link: tool
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: 127.0.0.1:50071
  cell: table
  base: {xyz: [0, 0, 0], rpy: [0, 0, 0]}
- name: arm_right
  urdf: ../robots/powercube6/powercube6.urdf
  tip_link: tool
  tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
  machinebox: 127.0.0.1:50072
  cell: table
  base: {xyz: [0.9, 0, 0], rpy: [0, 0, 3.141592653589793]}
