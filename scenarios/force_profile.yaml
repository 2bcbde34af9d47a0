# Force profile: set the ball down on the surface and press it with a contact force that steps
# 2 N -> 8 N -> 4 N, each step a 0.1 s minimum-jerk ramp held for 0.4 s.
base: paper
task:
  segments:
  - name: approach          # 5 cm down onto the surface, landing at rest, squeezing 10 N
    duration: 0.5
    position: [0.35, 0.0, 0.5]
    squeeze: {force: 10.0, ramp: 0.2}
  - name: press_2N
    duration: 0.5
    contact: {force: 2.0, ramp: 0.1}
  - name: press_8N
    duration: 0.5
    contact: {force: 8.0, ramp: 0.1}
  - name: press_4N
    duration: 0.5
    contact: {force: 4.0, ramp: 0.1}
simulation:
  duration: 2.0
