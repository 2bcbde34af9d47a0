# Two Franka Emika Pandas on the table top, facing each other across the ball: the paper's task
# (section VI) in their workspace. Each Panda carries the cell's 6-axis sensor and a 10 cm hand
# on its flange (plant.arms[i].hand, the defaults); masses, inertias and limits are the URDF's.
base: paper
plant:
  arms:
  - name: arm1
    model: panda
    base_pose:
      translation: [0.35, -0.6, 0.4]
      rotation: !Rpy {deg: [0.0, 0.0, 90.0]}
    grasp_point: [0.0, -0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [78.0, -77.0, -119.0, -157.0, 144.0, 120.0, -64.0]
  - name: arm2
    model: panda
    base_pose:
      translation: [0.35, 0.6, 0.4]
      rotation: !Rpy {deg: [0.0, 0.0, -90.0]}
    grasp_point: [0.0, 0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [78.0, -77.0, -119.0, -157.0, 144.0, 120.0, -64.0]
