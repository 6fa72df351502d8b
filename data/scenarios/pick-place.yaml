# The paper's Pick & Place task: carry a box from A (above the pick conveyor) to B (above the
# place table) around the wall, keeping the box level (Con=1: 10 degrees). Paths are relative to
# this file; the build lays out share/vrc/{robots,scenes,scenarios}/ the same way.
#
# With q4 = 0 the pitch axes 2, 3, 5 are parallel, so q5 = pi - q2 - q3 points the tool straight
# down: A and B both use q2 + q3 = 2, q5 = pi - 2.
name: pick-place
robot: ../robots/powercube6/powercube6.urdf
scene: ../scenes/pick-place.yaml
tip_link: tool
# The TCP: the carried box's centre, z flipped so that E's z points up when the tool points down.
tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
start_joints: [1.5707963267948966, 0.6, 1.4, 0, 1.1415926535897931, 0]   # A
goal_joints: [-1.5707963267948966, 0.3, 1.7, 0, 1.1415926535897931, 0]   # B
horizontal_constraint:
  tool_axis: [0, 0, 1]   # E's z (the box's up) ...
  tolerance_deg: 10      # ... stays within 10 degrees of the world's +z
