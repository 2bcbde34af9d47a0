# Sensor noise against control delay, under the paper's cascade: white noise of sigma per force
# axis on every F/T sensor (faults.sensors.noise_force_N; the moments noise-free) and whole
# control ticks between the controller's torque and the joints (faults.actuation.delay_ticks).
# The cascade feeds the measured wrench forward (eq. 6) and squeezes by it (eq. 12), so the
# noise goes straight into the internal force error; the delay alone costs little until the
# sampled loop runs out of margin. Plot the internal force error over both axes:
#   drake-coop sweep sweeps/noise_delay.yaml --out out/noise_delay
#   drake-coop sweep --plot out/noise_delay --metrics internal_force_error_N --layout heatmap
base: paper
axes:
- key: faults.sensors.noise_force_N
  values: [0.0, 0.005, 0.02, 0.05]
- key: faults.actuation.delay_ticks
  values: [0, 1, 2, 4]
