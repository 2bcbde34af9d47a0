# How fast the controllers must run: the paper's task under the cascade at 250, 500, 1000 and
# 2000 Hz, the grasp and every gain as in the paper. The free-motion error falls with the control
# period (6.3, 3.7, 2.3, 1.8 um; about in proportion to it with controller.wrench_rate_feedforward:
# false), the contact phase hardly changes, and every rate is stable: the one-tick spectral radius
# held at the end of the motion (closed_loop_spectral_radius_end_of_motion) and in contact at the
# end of the run (closed_loop_spectral_radius_final) goes from 0.978 at 250 Hz to 0.997 at 2 kHz,
# one decay sampled at four rates. A rate whose sampled loop is unstable would be refused before
# it runs and marked so in the figures. Every run logs every 4 ms, one control period of the
# slowest rate (simulation.log_period may not be shorter than that).
base: paper
set:
  simulation.log_period: 0.004
axes:
- key: controller.rate
  values: [250, 500, 1000, 2000]
