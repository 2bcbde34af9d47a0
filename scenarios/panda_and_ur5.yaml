# A Franka Emika Panda and a Universal Robots UR5 on the table top, facing each other across the
# ball: the paper's task (section VI) in a mixed cell. Each arm carries the cell's 6-axis sensor
# and a 10 cm hand on its flange (plant.arms[i].hand, the defaults); masses, inertias and limits
# are the URDFs'.
base: paper
plant:
  arms:
  - name: panda
    model: panda
    base_pose:
      translation: [0.35, -0.6, 0.4]
      rotation: !Rpy {deg: [0.0, 0.0, 90.0]}
    grasp_point: [0.0, -0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [78.0, -77.0, -119.0, -157.0, 144.0, 120.0, -64.0]
  - name: ur5
    model: ur5
    base_pose:
      translation: [0.35, 0.6, 0.4]
      rotation: !Rpy {deg: [0.0, 0.0, -90.0]}
    grasp_point: [0.0, 0.1, 0.0]
    grasp_roll_deg: 0.0
    initial_guess_deg: [-23.0, -93.0, 137.0, -43.0, 67.0, -90.0]
