name: empty
robot: robot.urdf
start_joints: [0, 0, 0, 0, 0, 0]
goal_joints: [1, 0.5, 0.2, 0, 0, 0]
horizontal_constraint: {tool_axis: [0, 0, 1], tolerance_deg: 180, enabled: false}
