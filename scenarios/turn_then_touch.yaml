# Turn, then touch: the paper's motion and forces with the turn finished before the touch. The
# ball moves to 5 mm above the paper's touch point while turning 20° about y_w and squeezing 10 N
# (0.45 s, rest to rest), comes down the last 5 mm (0.1 s, landing at rest) and is pressed with
# 5 N. The paper's own task lands at 0.1 m/s still turning at 0.7 rad/s; on a surface with
# friction the ball then sticks turned past its command (its contact orientation error 2.1e-3
# rad at mu = 0.5 on the discrete cell), until the wrench feed-forward slips it back after the
# paper's 1 s. Landing at rest without a turn, this task meets its commands at any friction
# (docs/cell.md).
base: paper
task:
  segments:
  - name: move_and_turn     # to 5 mm above the touch point, turning 20° about y_w, squeezing
    duration: 0.45
    position: [0.35, 0.0, 0.505]
    turn: {axis: [0.0, 1.0, 0.0], deg: 20.0}
    squeeze: {force: 10.0, ramp: 0.2}
  - name: touch_down        # the last 5 mm straight down, landing at rest
    duration: 0.1
    position: [0.35, 0.0, 0.5]
  - name: press             # the contact force up to 5 N, holding still
    duration: 0.45
    contact: {force: 5.0, ramp: 0.2}
simulation:
  duration: 1.0
