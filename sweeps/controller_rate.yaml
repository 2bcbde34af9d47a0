# How fast the controllers must run: the paper's task under the cascade at 250, 500, 1000 and
# 2000 Hz, the grasp and every gain as in the paper. The free-motion error shrinks about in
# proportion to the control period, the contact phase hardly changes, and the slowest rate brings
# the loop held at the end of the motion to the edge of stability (its one-tick spectral radius,
# closed_loop_spectral_radius_end_of_motion, just below 1, and the loop in contact at the end of
# the run, closed_loop_spectral_radius_final, within 1e-9 of 1); a rate whose sampled loop is unstable
# would be refused before it runs and marked so in the figures. Every run logs every 4 ms, one
# control period of the slowest rate (simulation.log_period may not be shorter than that).
base: paper
set:
  simulation.log_period: 0.004
axes:
- key: controller.rate
  values: [250, 500, 1000, 2000]
