# Wipe: set the ball down on the surface, press it with 5 N, slide it 10 cm along x_w while
# pressing (8 cm of it at a constant 5 cm/s), let go of the contact and lift it off.
base: paper
task:
  segments:
  - name: approach          # 5 cm down onto the surface, landing at rest, squeezing 10 N
    duration: 0.5
    position: [0.35, 0.0, 0.5]
    squeeze: {force: 10.0, ramp: 0.2}
  - name: press             # the contact force up to 5 N, holding still
    duration: 0.4
    contact: {force: 5.0, ramp: 0.2}
  - name: speed_up          # 1 cm, from rest to 5 cm/s
    duration: 0.4
    position: [0.36, 0.0, 0.5]
    end_speed: 0.05
  - name: slide             # 8 cm at a constant 5 cm/s
    duration: 1.6
    position: [0.44, 0.0, 0.5]
    start_speed: 0.05
    end_speed: 0.05
  - name: slow_down         # 1 cm, from 5 cm/s to rest
    duration: 0.4
    position: [0.45, 0.0, 0.5]
    start_speed: 0.05
  - name: release           # the contact force down to 0 before leaving the surface
    duration: 0.3
    contact: {force: 0.0, ramp: 0.2}
  - name: lift              # 5 cm up, off the surface
    duration: 0.5
    position: [0.45, 0.0, 0.55]
simulation:
  duration: 4.1
