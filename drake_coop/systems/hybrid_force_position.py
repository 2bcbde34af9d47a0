"""Hybrid position/force control at object level: the desired object motion x_od from x_oc and
an explicit loop on the measured contact force.

The selection of Raibert & Craig, "Hybrid position/force control of manipulators", ASME J.
Dynamic Systems, Measurement, and Control 103(2), 1981, applied to the grasped object as in
Uchiyama & Dauchez, "A symmetric hybrid position/force control scheme for the coordination of two
robots", IEEE ICRA 1988 (the paper's references [3], [4]): along the surface normal n the object
is force controlled, in the other directions (and in orientation) position controlled,

    Σ = n nᵀ,    p_od = (I − Σ) p_oc + Σ (p_oc − δ n) = p_oc − δ n,    R_od = R_oc,

with δ (m, positive into the surface) the output of an integral force loop on the *measured*
contact force (the cell's force plate, not a model of the environment as in the paper's
eq. (19)):

    δ̇ = k_i (f_c − f),    f = n · f_ball,    f_c = −n · f_ext,c,

f_ball the contact force on the ball (up, out of the surface), f_ext,c the commanded contact
force the object shall exert on the environment (into the surface). If the object tracks x_od
and the surface is a spring of stiffness s_env, f = s_env δ and the loop is first order with its
pole at k_i s_env; the controller's config chooses k_i from a *model* s_env and that pole
(:mod:`drake_coop.diagrams.controllers.hybrid_force_position`).

The offset is fed forward with its rate and acceleration, and they are consistent under the
semi-implicit Euler step with which the downstream followers integrate
(:mod:`drake_coop.systems.impedance_stage`): δ_{k+1} = δ_k + T δ̇_{k+1}, δ̇_{k+1} = δ̇_k + T δ̈_k. The
rate k_i (f_c − f) computed at tick k becomes the offset's velocity at tick k + 1, and the
acceleration at tick k is the step to it, (k_i (f_c − f)_k − δ̇_k) / T. The internal impedance
(:class:`~drake_coop.systems.InternalImpedance`, a follower of x_id) and the motion controller
then pass x_od through without lag, and the force loop is the first-order one above with one tick
of delay. (The acceleration is thus k_i times the difference of the sampled force error over a
tick: the loop acts on the measured force's rate too, through the motion controller's
feed-forward.) Fed forward inconsistently they filter it instead: with the rate only
(acceleration x_oc's) the internal impedance lags x_od at its 10 rad/s, and at the default gain
the contact force overshot to 6.2 N and still rang between 4.91 and 5.16 N at 0.95–1 s of the
paper's task (measured); with the position only the loop s³ + K_v s² + K_p s + K_p k_i s_env
through the motion controller's (10) is unstable for k_i s_env > K_v = 30 rad/s (continuous-time
analysis).

Anti-windup: δ is clamped to [0, ``max_depth``] and the fed-forward rate is the rate actually
applied (zero while clamped; conditional integration). The lower bound 0: the loop only ever
presses the object from x_oc into the surface, never lifts it above the commanded path (x_oc lies
on or above the surface, :class:`~drake_coop.diagrams.controllers.base.Commands`), so in free
motion (f_c = 0, f ≥ 0) δ stays exactly 0 and the object is purely position controlled on x_oc,
even if it grazes the surface while landing; without it such a touch would wind δ negative and
leave the object hovering above the surface when the force is commanded. The upper bound: with a
force commanded and no surface where expected, δ would grow without bound (at k_i f_c: 1.6 cm/s
for the default gain and 5 N); clamped, the object is pushed at most ``max_depth`` past x_oc.

The offset [δ; δ̇; k_i (f_c − f)] is discrete state, advanced once per period by a periodic
discrete update from the inputs sampled at the tick; the output depends on x_oc and that state
only (no direct feed-through from the measured force, so the loop through the plant holds no
algebraic loop). The law is in the plain numpy functions below, testable without a diagram.
"""

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.math.signals import LINEAR_ACCELERATION, MOTION_SIZE, POSITION, VELOCITY
from drake_coop.math.spatial import SPATIAL_SIZE, commanded_normal_force, normal_contact_force

#: The stage's state, the offset along −n: [δ (m); δ̇ (m/s); the rate for the next tick (m/s)].
STATE_SIZE = 3


def integral_step(depth: float, commanded_force: float, measured_force: float, gain: float,
                  period: float, max_depth: float) -> tuple[float, float]:
    """One tick of δ̇ = k_i (f_c − f), clamped: (δ_next, δ̇) with δ_next in [0, max_depth].

    Explicit Euler over ``period``; the returned rate is the one applied,
    (δ_next − δ) / period, so it is zero while the clamp holds (conditional integration).
    """
    unclamped = depth + period * gain * (commanded_force - measured_force)
    next_depth = min(max(unclamped, 0.0), max_depth)
    return next_depth, (next_depth - depth) / period


def advance_offset(offset, commanded_force: float, measured_force: float, gain: float,
                   period: float, max_depth: float) -> np.ndarray:
    """The offset [δ; δ̇; rate] one tick on: the pending rate becomes the velocity (δ moves by
    ``period`` times it), and the integral step from there gives the next pending rate."""
    depth, _, rate = offset
    depth += period * rate
    _, next_rate = integral_step(depth, commanded_force, measured_force, gain, period, max_depth)
    return np.array([depth, rate, next_rate])


def offset_acceleration(offset, period: float) -> float:
    """δ̈ (m/s²) of an offset [δ; δ̇; rate]: the step of its velocity to the pending rate."""
    return (offset[2] - offset[1]) / period


def hybrid_motion(commanded_motion, normal, offset, period: float,
                  out: np.ndarray | None = None) -> np.ndarray:
    """x_od (24): x_oc position controlled along I − Σ and moved δ into the surface along Σ;
    its velocity and acceleration likewise with δ̇ and δ̈; its rotation and angular motion
    x_oc's. ``offset`` is the state [δ; δ̇; rate].

    (I − Σ) x + Σ (x − δ n) = x − δ n since Σ n = n; computed in the second form, so that with
    δ = 0 x_od is x_oc to the bit (pure position control, as in free motion).
    """
    commanded = np.asarray(commanded_motion, dtype=float)
    motion = np.empty(MOTION_SIZE) if out is None else out
    motion[:] = commanded
    n = np.asarray(normal, dtype=float)
    motion[POSITION] -= offset[0] * n
    motion[VELOCITY] -= offset[1] * n
    motion[LINEAR_ACCELERATION] -= offset_acceleration(offset, period) * n
    return motion


class HybridForcePosition(LeafSystem):
    """x_od from x_oc, the commanded contact wrench and the measured one (see the module).

    .. pydrake_system::

        name: HybridForcePosition
        input_ports:
        - commanded_motion
        - commanded_contact_wrench
        - contact_wrench
        output_ports:
        - desired_motion

    ``commanded_motion`` x_oc (24, :mod:`drake_coop.math.signals`, on or above the surface),
    ``commanded_contact_wrench`` h_ext,c (6, [f; μ] the object shall exert on the environment,
    world), ``contact_wrench`` the measured contact wrench on the ball (6, [τ; f], Drake's order,
    about its centre), ``desired_motion`` x_od (24). ``normal`` n (3, out of the surface),
    ``integral_gain`` k_i (m/(N s)), ``max_depth`` the upper clamp of δ (m).
    """

    def __init__(self, *, normal, integral_gain: float, max_depth: float, period: float = 1e-3,
                 name: str = "hybrid_force_position"):
        super().__init__()
        self.set_name(name)
        normal = np.asarray(normal, dtype=float)
        if normal.shape != (3,) or not np.isclose(np.linalg.norm(normal), 1.0):
            raise ValueError(f"{name}: normal = {normal!r} must be a unit 3-vector")
        for label, value in (("integral_gain", integral_gain), ("max_depth", max_depth),
                             ("period", period)):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {label} = {value!r} must be a finite number > 0")
        self.normal = normal
        self.integral_gain = float(integral_gain)
        self.max_depth = float(max_depth)
        self.period = float(period)
        self._commanded = self.DeclareVectorInputPort("commanded_motion", MOTION_SIZE)
        self._commanded_wrench = self.DeclareVectorInputPort("commanded_contact_wrench",
                                                             SPATIAL_SIZE)
        self._contact_wrench = self.DeclareVectorInputPort("contact_wrench", SPATIAL_SIZE)
        self._state_index = self.DeclareDiscreteState(np.zeros(STATE_SIZE))
        self.DeclareVectorOutputPort(
            "desired_motion", BasicVector(MOTION_SIZE), self._calc_desired,
            prerequisites_of_calc={self._commanded.ticket(), self.xd_ticket()})
        self.DeclarePeriodicDiscreteUpdateEvent(self.period, 0.0, self._update)

    def offset(self, context) -> tuple[float, float, float]:
        """(δ, δ̇, δ̈) at ``context``: how far x_od lies below x_oc along n, and its rates."""
        state = self._state(context)
        return float(state[0]), float(state[1]), float(offset_acceleration(state, self.period))

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _calc_desired(self, context, output):
        hybrid_motion(self._commanded.Eval(context), self.normal, self._state(context),
                      self.period, output.get_mutable_value())

    def _update(self, context, discrete_state):
        commanded = float(commanded_normal_force(self.normal,
                                                 self._commanded_wrench.Eval(context)))
        measured = float(normal_contact_force(self.normal, self._contact_wrench.Eval(context)))
        discrete_state.get_mutable_vector(self._state_index).set_value(advance_offset(
            self._state(context), commanded, measured, self.integral_gain, self.period,
            self.max_depth))
