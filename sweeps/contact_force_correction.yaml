# The commanded 5 N of contact force on a surface 0.3x to 3x as stiff as the cascade's model
# (1e4 N/m), with the paper's cascade (controller.contact_force_correction: none) and with its
# adaptive correction, which estimates the surface's stiffness from the F/T sensors and sets the
# force's set point by it. The paper's cascade presses S_true / S_model x 5 N; the corrected one
# stays within 2 % of 5 N. Plot the contact force against the stiffness, one line each:
#   drake-coop sweep sweeps/contact_force_correction.yaml --out out/contact_force_correction
#   drake-coop sweep --plot out/contact_force_correction --metrics contact.contact_force_N
base: paper
axes:
- key: plant.environment.stiffness
  values: [3000, 5000, 7000, 10000, 15000, 20000, 30000]
- key: controller.contact_force_correction
  values: [none, adaptive]
