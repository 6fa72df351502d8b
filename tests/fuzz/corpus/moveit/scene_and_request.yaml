name: small
robot_model_name: arm
world:
  collision_objects:
    - id: crate
      header: {frame_id: world}
      pose:                      # object pose: lifts everything by 1 m
        position: {x: 0, y: 0, z: 1}
        orientation: {x: 0, y: 0, z: 0, w: 1}
      primitives:
        - {type: box, dimensions: [0.1, 0.2, 0.3]}
      primitive_poses:           # 90 degrees about z, written unnormalised (x2)
        - {position: [1, 2, 3], orientation: [0, 0, 1.4142135623730951, 1.4142135623730951]}
    - primitive_poses:
        - orientation: [0, 0, 0, 1]
          position: [0.5, 0, 0]
        - {position: {x: -0.5}}
      primitives:
        - {dimensions: [0.4, 0.05], type: 3}
        - {type: sphere, dimensions: [0.1]}
      id: posts
    - id: wedge
      meshes:
        - vertices: [{x: 0, y: 0, z: 0}, [1, 0, 0], {x: 0, y: 1, z: 0}, [0, 0, 1]]
          triangles: [{vertex_indices: [0, 2, 1]}, [0, 1, 3]]
      mesh_poses: [{position: [0, 0, 2]}]
robot_state:
  joint_state: {name: [j1, j2, j3], position: [0.1, -0.2, 0.03]}
  multi_dof_joint_state:
    joint_names: [virtual_joint]
    transforms: [{translation: [1, 0, 0], rotation: [0, 0, 0, 1]}]
  attached_collision_objects:
    - link_name: link_2
      touch_links: [link_1]
      object:
        id: tool
        header: {frame_id: link_2}
        primitives: [{type: box, dimensions: [0.01, 0.02, 0.03]}]
        primitive_poses: [{position: [0, 0, 0.05]}]
allowed_collision_matrix:
  entry_names: [link_1, link_2, crate]
  entry_values:
    - {enabled: [false, true, false]}
    - {enabled: [true, false, true]}
    - {enabled: [false, true, false]}
  default_entry_names: [posts]
  default_entry_values: [true]

--- request ---
planner_id: RRTConnect
allowed_planning_time: 5
max_velocity_scaling_factor: 0.5
start_state:
  is_diff: true
  joint_state: {name: [j1, j2, j3], position: [0.1, 0.2, 0.04]}
group_name: arm
goal_constraints:
  - name: reach
    joint_constraints:
      - {joint_name: j2, position: -0.5, tolerance_above: 0.01, tolerance_below: 0.02}
      - {position: 0.5, joint_name: j1}
    position_constraints:
      - link_name: link_2
        header: {frame_id: world}
        target_point_offset: {x: 0.4, y: 0, z: 0}
        constraint_region:
          primitives: [{type: sphere, dimensions: [0.001]}]
          primitive_poses: [{position: [0.3, 0.2, 0], orientation: [0, 0, 0, 1]}]
    orientation_constraints:
      - link_name: link_2
        orientation: {x: 0, y: 0, z: 1, w: 1}
        absolute_x_axis_tolerance: 0.1
        absolute_y_axis_tolerance: 0.2
        absolute_z_axis_tolerance: 0.3
        parameterization: 1
