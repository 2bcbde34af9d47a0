"""The external (object–environment) impedance, eqs. (16)–(21).

    D_o Δẍ_ocd + B_o Δẋ_ocd + S_o Δx_ocd = Δh_ext,cd,    Δx_ocd = x_oc − x_od            (16), (17)

turns the commanded object motion x_oc and the commanded contact force into the desired object
motion x_od that the arms then realise. The contact wrenches come from the known environment
model (19), never from a measurement (Remark 1; the optional :class:`ContactForceCorrection`
measures only the surface's stiffness, to place the set point):

    h_ext(x) = Σ S_env (x − x_env) + Σ B_env ẋ                                            (19)

with Σ = n nᵀ the contact direction (n the surface normal), x_env the object position at first
touch. h_ext is the force the object exerts on the environment (it points into the surface).

Which form of the model is used where. The stage needs only the *difference* of (19) at x_oc and
x_od, and takes it as the paper does, (20): Δh_ext,cd = Σ S_env Δx_ocd + Σ B_env Δẋ_ocd, the
linear model differenced, everywhere (:func:`_model_wrench_difference`). x_env cancels, so the
difference pulls nothing towards the surface; (16) becomes the homogeneous (21) with D_o,
B_o − ΣB_env, S_o − ΣS_env in every direction, in contact and out of it (the paper's tuning
critically damped at √(98.7 / 0.1) = 31.4 rad/s). The model force h_ext *itself*, on the other
hand, is a surface's push: :meth:`EnvironmentModel.wrench` gives it one-sided, zero out of
contact and never pulling (applied as a force the linear (19) would pull the ball down from far
above the surface: 500 N at 5 cm). That is the model's prediction of the contact force at a pose
(the stage tests and the ``controller_stages`` notebook read it at the set point), and
:class:`ContactForceCorrection` measures the penetration from the same x_env. (The stage does
not difference the one-sided h_ext: that is the same (20) while x_oc and x_od are both in
contact, but out of contact the normal direction of (16) would run with the full
S_o = 1e4 + 98.7 N/m against D_o = 0.1, a 318 rad/s, ζ ≈ 0.11 mode instead of (21).)

How x_oc and the commanded contact force relate. With (20), (16) is (21): x_od → x_oc, and the
contact force converges to the model force *at x_oc*. A contact force f_c is therefore reached by
commanding the pose where the model gives it: this stage takes x_oc on the surface (the nominal
path a user draws) and the commanded contact wrench h_ext,c, and moves x_oc into the surface by
f_c / S_env along Σ (0.5 mm for the paper's 5 N against 1e4 N/m), so that h_ext(x_oc) = h_ext,c.
(Adding h_ext,c as a separate term in (16) instead settles the ball f_c / S_o *above* the surface
with no contact at all.) The shift's rate is not fed forward: while the commanded force changes,
(21) smooths the approach.

The state x_od (pose and twist) advances once per period
(:mod:`drake_coop.systems.impedance_stage`).
"""

import dataclasses as dc

import numpy as np
from pydrake.systems.framework import BasicVector

from drake_coop.math.jit import kernel
from drake_coop.math.signals import (
    ACCELERATION,
    MOTION_A,
    MOTION_P,
    MOTION_SIZE,
    MOTION_V,
    POSITION,
)
from drake_coop.math.spatial import (
    BALL_POSITION,
    BALL_STATE_SIZE,
    LIN,
    LINEAR,
    SPATIAL_SIZE,
    commanded_normal_force,
)
from drake_coop.systems.impedance_stage import ImpedanceStage


class EnvironmentModel:
    """The controller's model (19) of a flat environment: n, x_env, S_env, B_env.

    The stage's law uses the model's difference (20), two-sided (the module docstring);
    :meth:`wrench` is the model force itself, one-sided (zero out of contact).

    ``normal`` n (unit, out of the surface), ``touch_position``: the object origin's position at
    first touch (for a ball on a plane: a point at height z_env + r), ``stiffness`` S_env (N/m),
    ``damping`` B_env (N s/m).
    """

    def __init__(self, normal, touch_position, stiffness: float, damping: float):
        self.normal = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
        self.touch_position = np.asarray(touch_position, dtype=float)
        self.stiffness = float(stiffness)
        self.damping = float(damping)
        self.selection = np.zeros((SPATIAL_SIZE, SPATIAL_SIZE))  # Σ, on the translational part
        self.selection[LINEAR, LINEAR] = np.outer(self.normal, self.normal)

    def wrench(self, position, velocity) -> np.ndarray:
        """h_ext, eq. (19), as a surface's push: the force the object exerts on the environment
        ([f; μ], world), zero out of contact and never pulling. The model's prediction of the
        contact force at a pose, not what the stage's law uses (that is (20), two-sided)."""
        wrench = np.zeros(SPATIAL_SIZE)
        _add_model_wrench(self.normal, self.touch_position, self.stiffness, self.damping,
                          np.asarray(position, dtype=float), np.asarray(velocity, dtype=float),
                          1.0, wrench)
        return wrench

    def shifted_for_force(self, position, force: float) -> np.ndarray:
        """``position`` moved ``force`` / S_env into the environment along the normal.

        From a position at first touch, that is where the spring of (19) gives ``force`` (N).
        """
        return position - (force / self.stiffness) * self.normal


@dc.dataclass(frozen=True)
class ContactForceCorrection:
    """The ``adaptive`` contact-force correction (beyond the paper; Remark 1 has none).

    The paper's stage reaches f_c only if the model's S_env is the surface's: it commands the
    pose f_c / S_env inside the surface, where the *real* surface gives S_true f_c / S_env. This
    correction estimates the surface's stiffness Ŝ from the contact force and the penetration,
    and commands f_c / Ŝ instead. The contact force is estimated from the F/T sensors and the
    object model, never read from the plant: the ball's Newton equation
    m a = Σ f_i + f_s + m g gives the surface's push f_s = m a_oc − Σ f_i − m g (Σ f_i the net
    force of the hands, measured; a_oc the commanded acceleration), f̂ = n · f_s. The penetration
    is δ = n · (x_touch − x_o) of the object's measured position (its desired pose x_od would do
    on a soft surface, but on a stiff one the object's lag behind it, µm, is several % of δ,
    and biased Ŝ low by as much while it moved). While
    δ > ``min_depth`` and f̂ > ``min_force`` (in contact), once per period

        Ŝ ← Ŝ + ``bandwidth`` T (f̂ / δ − Ŝ),   f̂ / δ clipped to ``bounds`` × S_env,

    a first-order filter of the measured secant stiffness, from Ŝ = S_env at the start.

    Why it is stable. (16) itself is unchanged: its Δh_ext,cd still uses the model's S_env and
    B_env at both poses, so (21) still holds with the paper's D_o, B_o − ΣB_env, S_o − ΣS_env,
    whatever the surface, and the loop's modes are the paper's (Remark 2 is not needed for the
    correction). Ŝ only moves (21)'s set point x_oc. At rest f̂ = S_true δ for every δ > 0: the
    secant stiffness does not depend on where the set point is, so the estimate has no static
    loop gain and converges to S_true at the filter's rate; only the damper B_env δ̇ of a moving
    contact and the sensors' dynamics feed back, through the filter. The one-tick spectral
    radius checks it: held in contact at the end of the paper's task it is 0.9944 from 0.3× to
    3× the modelled stiffness, the paper's own slowest mode, as without the correction
    (tests/diagrams/test_contact_force_correction.py). The filter's 40 rad/s is what settles the
    force within 2 % by the end of the paper's task on a 3× surface (15 rad/s left 5.13–5.23 N).
    """

    mass: float                  #: the object's mass in the model (kg)
    gravity: tuple               #: the gravity vector (3, m/s², world)
    bandwidth: float = 40.0      #: the filter's rate (rad/s)
    min_depth: float = 1e-5      #: the least penetration (m) the estimate learns from
    min_force: float = 0.05      #: the least contact force (N) it learns from
    bounds: tuple = (0.1, 10.0)  #: Ŝ / S_env stays within these


class ExternalImpedance(ImpedanceStage):
    """x_od from x_oc and the commanded contact wrench, by the impedance law (16).

    .. pydrake_system::

        name: ExternalImpedance
        input_ports:
        - commanded_motion
        - commanded_contact_wrench
        output_ports:
        - desired_motion
        - force_commanded_motion
        - object_wrench_rate

    ``commanded_motion`` x_oc (24, on or above the surface), ``commanded_contact_wrench`` h_ext,c
    (6, [f; μ] the object shall exert on the environment, world), ``desired_motion`` x_od (24),
    ``force_commanded_motion`` x_oc moved f_c / S_env into the surface: the pose x_od converges to
    and the one the object's motion errors are measured from. ``object_wrench_rate`` ḣ_o (6,
    world): the rate of the net wrench the hands must exert on the object as the model's
    contact force changes along x_od, ḣ_o = −ḟ n with f = S_env δ + B_env δ̇ at x_od, ḟ =
    −S_env n·v_od − B_env n·a_od (the object's inertia left out); zero unless x_od is in
    contact both with the model's surface and with x_oc's (the model's force differenced from
    x_oc, as in (20), is positive: a commanded contact force puts x_oc on the real surface, so
    a model that believes the surface higher than it is does not push the ball down early).
    The motion controllers feed it forward over half a tick
    (:class:`~drake_coop.systems.motion_controller.MotionController`'s ``wrench_rate``).
    ``inertia``, ``damping``, ``stiffness`` are the paper's D_o, B_o − ΣB_env, S_o − ΣS_env
    (6 x 6); the stage adds ΣB_env and ΣS_env of ``environment`` itself.

    With a ``correction`` (:class:`ContactForceCorrection`) the stage also has the inputs
    ``object_wrench`` (6, the net wrench the hands exert on the object, from the sensors) and
    ``object_state`` (13, the object's measured state, Drake's [q; p; ω; v]) and the output
    ``stiffness_estimate`` (1, Ŝ, N/m, a discrete state), and shifts x_oc by f_c / Ŝ.
    """

    def __init__(self, *, inertia, damping, stiffness, environment: EnvironmentModel,
                 initial_motion: np.ndarray, period: float = 1e-3,
                 correction: ContactForceCorrection | None = None,
                 name: str = "external_impedance"):
        selection = environment.selection
        super().__init__(
            inertia=inertia,
            damping=np.array(damping, dtype=float) + environment.damping * selection,
            stiffness=np.array(stiffness, dtype=float) + environment.stiffness * selection,
            initial_motion=initial_motion, period=period, output_name="desired_motion")
        self.set_name(name)
        self.environment = environment
        self._commanded = self.DeclareVectorInputPort("commanded_motion", MOTION_SIZE)
        self._contact = self.DeclareVectorInputPort("commanded_contact_wrench", SPATIAL_SIZE)
        self._wrench = np.empty(SPATIAL_SIZE)
        self.correction = correction
        if correction is not None:
            self._object_wrench = self.DeclareVectorInputPort("object_wrench", SPATIAL_SIZE)
            self._object_state = self.DeclareVectorInputPort("object_state", BALL_STATE_SIZE)
            self._estimate = self.DeclareDiscreteState(np.array([environment.stiffness]))
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update_estimate)
            self.DeclareStateOutputPort("stiffness_estimate", self._estimate)
        self._force_commanded = self.DeclareVectorOutputPort(
            "force_commanded_motion", BasicVector(MOTION_SIZE), self._calc_force_commanded,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket()},
        )
        self.DeclareVectorOutputPort(
            "object_wrench_rate", BasicVector(SPATIAL_SIZE), self._calc_object_wrench_rate,
            prerequisites_of_calc={self._follower_output.cache_entry().ticket(),
                                   self._commanded.ticket(), self.xd_ticket()})

    def impedance(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D_o, B_o − ΣB_env, S_o − ΣS_env) in ``context``: the paper's design matrices, as the
        constructor takes them (the law itself uses B_o and S_o)."""
        inertia, damping, stiffness = super().impedance(context)
        model = self.environment
        return (inertia, damping - model.damping * model.selection,
                stiffness - model.stiffness * model.selection)

    def set_impedance(self, context, *, inertia, damping, stiffness) -> None:
        """Set D_o, B_o − ΣB_env, S_o − ΣS_env (6 x 6 each, the constructor's meaning) in this
        stage's ``context``; ΣB_env and ΣS_env of the environment model are added here."""
        model = self.environment
        super().set_impedance(
            context, inertia=inertia,
            damping=np.asarray(damping, dtype=float) + model.damping * model.selection,
            stiffness=np.asarray(stiffness, dtype=float) + model.stiffness * model.selection)

    def _calc_force_commanded(self, context, output):
        """x_oc moved to where the model gives the commanded contact force."""
        motion = output.get_mutable_value()
        motion[:] = self._commanded.Eval(context)
        model = self.environment
        force = float(commanded_normal_force(model.normal, self._contact.Eval(context)))
        motion[POSITION] -= (force / self._surface_stiffness(context)) * model.normal

    def _surface_stiffness(self, context) -> float:
        """S_env as the stage uses it: the model's, or with the correction its estimate Ŝ."""
        if self.correction is None:
            return self.environment.stiffness
        return context.get_discrete_state(self._estimate).get_value()[0]

    def _calc_object_wrench_rate(self, context, output):
        """ḣ_o = −ḟ n of the model at x_od (see the class docstring)."""
        model = self.environment
        _object_wrench_rate(model.normal, model.touch_position, self._surface_stiffness(context),
                            model.damping,
                            self._follower_output.Eval(context), self._commanded.Eval(context),
                            output.get_mutable_value())

    def _update_estimate(self, context, discrete_state) -> None:
        """One step of Ŝ's filter (:class:`ContactForceCorrection`)."""
        correction, model = self.correction, self.environment
        commanded = self._commanded.Eval(context)
        hands = self._object_wrench.Eval(context)[LINEAR]
        pushed = correction.mass * (commanded[ACCELERATION][:3] - np.asarray(correction.gravity))
        force = float(model.normal @ (pushed - hands))
        position = self._object_state.Eval(context)[BALL_POSITION]
        depth = float(model.normal @ (model.touch_position - position))
        if depth > correction.min_depth and force > correction.min_force:
            low, high = correction.bounds
            secant = float(np.clip(force / depth, low * model.stiffness, high * model.stiffness))
            estimate = discrete_state.get_mutable_vector(self._estimate)
            value = estimate.GetAtIndex(0)
            estimate.SetAtIndex(0, value + correction.bandwidth * self._period * (secant - value))

    def leader_vector(self, context) -> np.ndarray:
        """The force-shifted x_oc (24; computed once per state: its output port caches it)."""
        return self._force_commanded.Eval(context)

    def wrench(self, context, leader, state) -> np.ndarray:
        """Δh_ext,cd of (20): the linear model (19) at x_oc minus at x_od, two-sided."""
        model = self.environment
        _model_wrench_difference(model.normal, model.stiffness, model.damping, leader, state,
                                 self._wrench)
        return self._wrench


@kernel
def _model_wrench_difference(normal, stiffness, damping, leader, follower, wrench):
    """wrench = Δh_ext,cd = Σ S_env Δx + Σ B_env Δẋ, eq. (20), Σ = n nᵀ, from the positions and
    velocities of a leader motion (24) and a follower state (18).

    The paper's difference of the linear (19) at both poses, wherever they are: x_env cancels, so
    out of contact too (16) is (21). Deliberately not the one-sided h_ext(leader) −
    h_ext(follower) (:func:`_add_model_wrench`): that vanishes out of contact and leaves the
    normal direction of (16) with the full S_o, B_o (module docstring)."""
    depth = 0.0  # n · (p_leader − p_follower)
    rate = 0.0   # n · (v_leader − v_follower)
    for i in range(3):
        depth += normal[i] * (leader[MOTION_P + i] - follower[MOTION_P + i])
        rate += normal[i] * (leader[MOTION_V + i] - follower[MOTION_V + i])
    wrench[:] = 0.0
    force = stiffness * depth + damping * rate
    for i in range(3):
        wrench[LIN + i] = force * normal[i]


@kernel
def _object_wrench_rate(normal, touch_position, stiffness, damping, motion, commanded, rate):
    """rate = ḣ_o = −ḟ n, f = S δ + B δ̇ the model force at ``motion`` (24: x_od with its
    acceleration), δ = n·(x_touch − p); zero unless f > 0 both with the model's surface and
    with ``commanded``'s (x_oc's) position and velocity in place of x_touch's (see
    :class:`ExternalImpedance`)."""
    depth = 0.0
    commanded_depth = 0.0
    speed = 0.0             # δ̇ = −n·v
    commanded_speed = 0.0
    acceleration = 0.0      # δ̈ = −n·a
    for i in range(3):
        depth += normal[i] * (touch_position[i] - motion[MOTION_P + i])
        commanded_depth += normal[i] * (commanded[MOTION_P + i] - motion[MOTION_P + i])
        speed -= normal[i] * motion[MOTION_V + i]
        commanded_speed += normal[i] * (commanded[MOTION_V + i] - motion[MOTION_V + i])
        acceleration -= normal[i] * motion[MOTION_A + i]
    rate[:] = 0.0
    if (depth > 0.0 and stiffness * depth + damping * speed > 0.0
            and commanded_depth > 0.0
            and stiffness * commanded_depth + damping * commanded_speed > 0.0):
        force_rate = stiffness * speed + damping * acceleration
        for i in range(3):
            rate[LIN + i] = -force_rate * normal[i]


@kernel
def _add_model_wrench(normal, touch_position, stiffness, damping, position, velocity, sign,
                      wrench):
    """wrench += sign · h_ext(position, velocity) of the model (19) as a surface's push: a
    one-sided spring–damper along the normal, zero out of contact and never pulling (a force:
    the wrench's translational half). For :meth:`EnvironmentModel.wrench` only."""
    depth = 0.0
    rate = 0.0
    for i in range(3):
        depth += normal[i] * (touch_position[i] - position[i])
        rate -= normal[i] * velocity[i]
    if depth > 0.0:
        force = max(0.0, stiffness * depth + damping * rate)
        for i in range(3):
            wrench[LIN + i] -= sign * force * normal[i]
