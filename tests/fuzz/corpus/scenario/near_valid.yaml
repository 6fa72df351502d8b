name: bad
robot: missing.urdf
scene: scene.yaml
tcp: {xyz: [0, 0], rpy: [0, 0, .nan]}
start_joints: [0, 0, 0]
goal_joints: [0, 0]
horizontal_constraint: {tool_axis: [0, 0, 0], tolerance_deg: 0}
unknown: 1
