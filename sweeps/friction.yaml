# The cascade on a surface with friction: the discrete cell (Drake's SAP at 1 ms, the sensors as
# hexapods of compliant constraints), the surface's Coulomb friction from 0 (the paper's) to 1.0,
# under the paper's task and four shipped tasks of segments. The paper designs the cascade for a
# frictionless surface (model (19) has no tangential part), so friction is a disturbance it meets:
# the paper's task lands while still turning and sticks turned past its command (its contact
# orientation misses from mu = 0.5 within its 1 s), while turn_then_touch, the same motion with the turn
# finished before a landing at rest, meets at every mu; from mu = 0.3 a wipe's slide turns the
# grasped ball and SAP presses it 5 % too hard; placing and a force profile are met at every mu
# (docs/cell.md). Plot a figure against the friction, one line per task:
#   drake-coop sweep sweeps/friction.yaml --out out/friction
#   drake-coop sweep --plot out/friction --metrics contact.object_orientation_error_rad
base: paper
set:
  plant.formulation.time_step: 0.001
  plant.formulation.discrete_contact_approximation: sap
axes:
- key: plant.environment.friction
  values: [0.0, 0.3, 0.5, 1.0]
- key: task
  values: [paper, turn_then_touch, carry_and_place, force_profile, wipe]
