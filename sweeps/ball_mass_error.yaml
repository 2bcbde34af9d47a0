# The controller's model of the ball's mass is wrong: faults.model.ball_mass_scale is the mass the
# model believes, as a multiple of the true 0.1 kg (0.25x to 4x; the plant's ball is unchanged),
# under the cascade and the object impedance. The object impedance computes the object's
# dynamics from that mass, so its motion and internal force errors grow on either side of 1x
# (the object pose off by tenths of a millimetre to over a millimetre, the orientation past its
# 1 mrad bound); the cascade has no model of the object's mass (the measured grasp wrenches carry
# its weight into the arms' torques, eq. 6), so its runs are the same at every scale. (The object
# impedance misses the contact force at every scale, the mass right included: Remark 1.)
# Plot the free motion's errors against the scale, one line per controller:
#   drake-coop sweep --plot DIR --metrics free.object_position_error_m,free.object_orientation_error_rad
base: paper
axes:
- key: faults.model.ball_mass_scale
  values: [0.25, 0.5, 1.0, 2.0, 4.0]
- key: controller
  values: [HeckCascade, ObjectImpedance]
