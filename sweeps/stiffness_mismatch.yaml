# The surface is softer or stiffer than the cascade believes (the paper's Remark 2): the real
# plant.environment.stiffness runs from 0.3x to 3x of 1e4 N/m while the cascade's environment
# model, controller.environment_model.stiffness, stays at the paper's 1e4 N/m. The cascade turns
# the commanded 5 N into a position through that model (eq. 19), so its contact force scales with
# the real stiffness (1.5 N on the softest surface, 15.0 N on the stiffest); the hybrid
# position/force baseline closes a loop on the measured force, but at the paper's touchdown its
# internal impedance presses the ball millimetres deep and its force loop only pushes, so over
# the last 50 ms it still presses 3.5-16.7 N, missing on every surface. Plot
# contact.contact_force_N against the stiffness, one line per controller:
#   drake-coop sweep sweeps/stiffness_mismatch.yaml --out out/stiffness_mismatch
#   drake-coop sweep --plot out/stiffness_mismatch
base: paper
axes:
- key: plant.environment.stiffness
  values: [3000, 5000, 7000, 10000, 15000, 20000, 30000]
- key: controller
  values: [HeckCascade, HybridForcePosition]
