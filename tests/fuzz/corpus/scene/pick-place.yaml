# The Pick & Place workspace of the paper (Fig. 6), rebuilt from boxes. World frame: the robot's
# base_link, z up, the arm's base plate standing on z = 0 (on a 20 mm mounting plate that is not
# modelled, so the floor's top is at z = -0.02). The pick station A is on the +y side of the
# robot, the place station B on the -y side; a low wall in front (+x) stands between them, so the
# direct joint-space move A -> B (shoulder yaw through 0) hits it. 12 boxes + the carried box: as
# meshes 13 x 12 = 156 triangles (the paper: ~150).
objects:
  - name: floor
    type: box
    size: [1.8, 1.8, 0.03]
    pose: {xyz: [0, 0, -0.035]}
  # Pick station A: a conveyor along x with a guard rail on its far side.
  - name: pick_conveyor
    type: box
    size: [0.70, 0.24, 0.20]
    pose: {xyz: [0, 0.544, 0.08]}
  - name: pick_guard_rail
    type: box
    size: [0.70, 0.02, 0.06]
    pose: {xyz: [0, 0.674, 0.21]}
  # Place station B: a table with a back stop, its top 5 cm above the conveyor's.
  - name: place_table
    type: box
    size: [0.30, 0.30, 0.25]
    pose: {xyz: [0, -0.4365, 0.105]}
  - name: place_backstop
    type: box
    size: [0.30, 0.02, 0.12]
    pose: {xyz: [0, -0.5965, 0.29]}
  # Between A and B, in front of the robot.
  - name: wall
    type: box
    size: [0.06, 0.60, 0.48]
    pose: {xyz: [0.47, 0, 0.22]}
  # Behind the robot.
  - name: rear_column
    type: box
    size: [0.16, 0.16, 1.50]
    pose: {xyz: [-0.46, 0, 0.73]}
  - name: control_cabinet
    type: box
    size: [0.40, 0.30, 0.90]
    pose: {xyz: [-0.60, 0.62, 0.43]}
  - name: parts_bin
    type: box
    size: [0.24, 0.20, 0.14]
    pose: {xyz: [0.55, 0.55, 0.05]}
  # A gantry frame over the front of the cell.
  - name: gantry_beam
    type: box
    size: [0.08, 1.70, 0.08]
    pose: {xyz: [0.30, 0, 1.34]}
  - name: gantry_post_left
    type: box
    size: [0.08, 0.08, 1.40]
    pose: {xyz: [0.30, 0.85, 0.68]}
  - name: gantry_post_right
    type: box
    size: [0.08, 0.08, 1.40]
    pose: {xyz: [0.30, -0.85, 0.68]}
attached:
  # The carried box, held between the gripper's fingers: its centre is the scenario's TCP.
  - name: carried_box
    link: tool
    type: box
    size: [0.08, 0.08, 0.08]
    pose: {xyz: [0, 0, 0.095]}
    touch_links: [tool, link_6]
