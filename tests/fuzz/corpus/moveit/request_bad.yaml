name: s
--- request ---
group_name: arm
goal_constraints: []
path_constraints: {joint_constraints: [{joint_name: j1}]}
max_velocity_scaling_factor: 2
