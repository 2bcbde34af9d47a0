# The surface is softer or stiffer than the cascade believes (the paper's Remark 2): the real
# plant.environment.stiffness runs from 0.3x to 3x of 1e4 N/m while the cascade's environment
# model, controller.environment_model.stiffness, stays at the paper's 1e4 N/m. The cascade turns
# the commanded 5 N into a position through that model (eq. 19), so its contact force scales with
# the real stiffness (about 1.5 N on the softest surface, 14.8 N on the stiffest); the hybrid
# position/force baseline closes a loop on the measured force and stays near 5 N. Plot
# contact.contact_force_N against the stiffness, one line per controller:
#   drake-coop sweep sweeps/stiffness_mismatch.yaml --out out/stiffness_mismatch
#   drake-coop sweep --plot out/stiffness_mismatch
base: paper
axes:
- key: plant.environment.stiffness
  values: [3000, 5000, 7000, 10000, 15000, 20000, 30000]
- key: controller
  values: [HeckCascade, HybridForcePosition]
