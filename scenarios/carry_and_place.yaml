# Carry and place: squeeze the ball with 10 N, carry it 20 cm along y_w, set it down on the
# surface and place it there with 3 N, let go of the contact, lift it off and move it away.
base: paper
task:
  segments:
  - name: grasp             # the squeeze up to 10 N, holding still at the start
    duration: 0.3
    squeeze: {force: 10.0, ramp: 0.2}
  - name: carry             # 20 cm along y_w, level, rest to rest
    duration: 1.0
    position: [0.35, 0.2, 0.55]
  - name: lower             # 5 cm down onto the surface, landing at rest
    duration: 0.5
    position: [0.35, 0.2, 0.5]
  - name: place             # the contact force up to 3 N
    duration: 0.4
    contact: {force: 3.0, ramp: 0.2}
  - name: release           # the contact force down to 0 before leaving the surface
    duration: 0.3
    contact: {force: 0.0, ramp: 0.2}
  - name: lift              # 5 cm up, off the surface
    duration: 0.5
    position: [0.35, 0.2, 0.55]
  - name: move_away         # 10 cm back along y_w
    duration: 0.6
    position: [0.35, 0.1, 0.55]
simulation:
  duration: 3.6
