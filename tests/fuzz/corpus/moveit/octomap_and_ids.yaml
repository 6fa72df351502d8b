name: s
world:
  collision_objects:
    - {id: a, primitives: [{type: cylinder, dimensions: [0.1, 0.02]}], primitive_poses: [{position: [0, 0, 0], orientation: [0, 0, 0, 0]}]}
    - {id: a, planes: [{coef: [0, 0, 1, 0]}]}
  octomap: {octomap: {data: [1, 2]}}
robot_state: {joint_state: {name: [j1, j9], position: [.nan, 1]}}
allowed_collision_matrix: {entry_names: [a], entry_values: [{enabled: [true, false]}]}
