# Press and turn: set the ball down on the surface, press it with 5 N, and turn it 30° about the
# surface normal (z_w) while pressing.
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
  - name: turn              # 30° about the surface normal, pressing 5 N (judged all along)
    duration: 1.0
    turn: {axis: [0.0, 0.0, 1.0], deg: 30.0}
  - name: hold              # holding the turned ball, pressing
    duration: 0.3
simulation:
  duration: 2.2
