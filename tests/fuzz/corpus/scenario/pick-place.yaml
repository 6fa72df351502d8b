# The paper's Pick & Place task: carry a box from A (above the pick conveyor) to B (above the
# place table) around the wall, keeping the box level (Con=1: 10 degrees). A and B are the
# approach poses a cell program plans between: the box 10 cm above its station (a LIN move goes
# down to pick or place and back up). Paths are relative to
# this file; the build lays out share/vrc/{robots,scenes,scenarios}/ the same way.
#
# With q4 = 0 the pitch axes 2, 3, 5 are parallel, so q5 = pi - q2 - q3 points the tool straight
# down: A and B both use q5 = pi - q2 - q3.
name: pick-place
robot: robot.urdf
scene: scene.yaml
tip_link: tool
# The TCP: the carried box's centre, z flipped so that E's z points up when the tool points down.
tcp: {xyz: [0, 0, 0.095], rpy: [3.141592653589793, 0, 0]}
start_joints: [1.5707963267948966, 0.5226, 1.2266, 0, 1.3923926535897935, 0]   # A
goal_joints: [-1.5707963267948966, 0.2283, 1.4949, 0, 1.4183926535897933, 0]   # B
horizontal_constraint:
  tool_axis: [0, 0, 1]   # E's z (the box's up) ...
  tolerance_deg: 10      # ... stays within 10 degrees of the world's +z
