"""The task-space inverse-dynamics motion controller of one arm, eqs. (6)–(10).

    τ_i = C_i q̇_i + g_i + J_iᵀ h_i + M_i J_i⁻¹ (u_i − J̇_i q̇_i)                        (6)

with the task-space input u_i of eq. (7) computed by
:func:`drake_coop.math.impedance.follower_law` (leader x_ir, follower x_i, D = I, B = K_v,
S = K_p). Deviation from the paper as printed: (7) writes K_v,α ξ_i; the error dynamics (10)
need K_v,α ξ̇_i with ξ̇_i = L_iᵀ ω_ir − L_i ω_i (``tests/math/test_so3.py`` checks that identity;
``tests/systems/test_stages.py`` fits (10) to a closed-loop step response).

The controller uses its own model of its arm (:class:`~drake_coop.robots.arm_model.ArmModel`); each
tick it takes the tool pose, J_i, J̇_i q̇_i and M_i q̈_i + C_i q̇_i + g_i from that model's chain
(:class:`~drake_coop.robots.arm_chain.ArmChain`, two compiled passes; Drake's plant queries cost 50
µs a tick). K_p and K_v are numeric parameters of its context (:meth:`MotionController.set_gains`
re-tunes a built diagram). It runs every ``period`` seconds and holds its torque in between
(discrete state). It clips the torque to the arm's torque limits, as the drives would; a demand
beyond a limit for longer than ``max_saturation_time`` stops the run with
:class:`TorqueLimitError` (which arm, which joint, when).

A redundant arm (n > 6 joints, as the Panda's 7) has no J_i⁻¹. Its joint acceleration is the
task's through the dynamically consistent generalized inverse J̄_i = M_i⁻¹ J_iᵀ (J_i M_i⁻¹
J_iᵀ)⁻¹ plus a posture task in its null space N_i = I − J̄_i J_i:

    q̈_i = J̄_i (u_i − J̇_i q̇_i) + N_i q̈_0,   q̈_0 = −K_n (q_i − q_n) − D_n q̇_i,

with q_n the posture the arm started in and K_n, D_n the ``posture_gains``. J_i N_i = 0, so the
hand's acceleration is u_i exactly, as with (6): the posture task moves the elbow, never the hand,
and every stage above sees the arm it sees on six joints. With six joints the law is (6) itself
(J̄_i = J_i⁻¹, N_i = 0; :func:`redundant_joint_acceleration` agrees with it to round-off).
"""


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    LeafSystem,
    NumericParameterIndex,
    ValueProducer,
)

from drake_coop.errors import NonFiniteSignalError, TorqueLimitError
from drake_coop.math.impedance import ERRORS_SIZE, LAW_OK, follower_law, law_failure
from drake_coop.math.jit import kernel
from drake_coop.math.signals import MOTION_A, MOTION_SIZE, ROTATION
from drake_coop.math.spatial import (
    ANG,
    DRAKE_ANG,
    DRAKE_LIN,
    LIN,
    SPATIAL_SIZE,
    jacobian_paper_from_drake,
    paper_from_drake,
)
from drake_coop.robots.arm_model import ArmModel
from drake_coop.systems.ticks import declare_periodic_tick


class MotionController(LeafSystem):
    """Inverse dynamics in task space with angle/axis errors and wrench feed-forward.

    .. pydrake_system::

        name: MotionController
        input_ports:
        - arm_state
        - measured_wrench
        - reference_motion
        - wrench_rate (only with wrench_rate_lead)
        - desired_motion (only with wrench_rate_lead)
        output_ports:
        - joint_torque

    ``arm_state`` [q_i; q̇_i] (2n for n joints); ``measured_wrench`` h_i (6, [f; μ], world);
    ``reference_motion`` x_ir with its twist and acceleration (24, see
    :mod:`drake_coop.math.signals`); ``joint_torque`` τ_i (n), held between updates.

    With ``wrench_rate_lead`` (s) the feed-forward of eq. (6) is J_iᵀ (h_i + lead ḣ_i), ḣ_i
    (``wrench_rate``, 6) a model's prediction of the wrench's rate. A deviation from the paper's
    continuous law: the torque is held for the tick while the sensed wrench keeps changing, so
    J_iᵀ h_i(t_k) falls short of the tick's mean load by ḣ T / 2; a ramping contact force (12–17
    N/s per hand in the paper's task) then leaves the hands tens of µm behind. A lead of T / 2
    takes the tick's mean. The reference acceleration is advanced alike, by lead / T of the last
    tick's change of x_id's (``desired_motion``, 24: the rigid grasp's motion, not x_ir, whose
    acceleration carries the measured internal wrench: advanced by a difference of that
    measurement, the paper's loop is unstable, ρ = 1.112).
    """

    def __init__(self, arm: ArmModel, kp, kv, period: float = 1e-3,
                 max_saturation_time: float = 0.01, wrench_rate_lead: float | None = None,
                 name: str = "motion_controller", posture=None,
                 posture_gains: tuple[float, float] = (100.0, 20.0),
                 before_plant_step: bool = False):
        """``posture`` q_n and ``posture_gains`` (K_n in 1/s², D_n in 1/s): the null-space task
        of a redundant arm (``posture`` is then required; unused on six joints).
        ``before_plant_step``: tick before a discrete plant's step at the same time, so the step
        applies this tick's torque (:mod:`drake_coop.systems.ticks`; set it on a discrete
        cell)."""
        super().__init__()
        self.set_name(name)
        if arm.num_joints < 6:
            raise ValueError(f"{name}: the task has 6 coordinates and this arm {arm.num_joints} "
                             f"joints; an arm needs at least 6")
        self._arm = arm
        n = arm.num_joints
        self._n = n
        self._redundant = n > 6
        if self._redundant:
            if posture is None:
                raise ValueError(f"{name}: a redundant arm ({n} joints) needs its posture q_n")
            self._posture = np.asarray(posture, dtype=float).copy()
            self._posture_kp, self._posture_kv = (float(g) for g in posture_gains)
            self._mass = np.empty((n, n))
            self._posture_acceleration = np.empty(n)
        self._limits = arm.torque_limits
        self._max_saturation_time = max_saturation_time
        self._state = self.DeclareVectorInputPort("arm_state", 2 * n)
        self._wrench = self.DeclareVectorInputPort("measured_wrench", SPATIAL_SIZE)
        self._reference = self.DeclareVectorInputPort("reference_motion", MOTION_SIZE)
        self._lead, self._period = wrench_rate_lead, period
        if wrench_rate_lead is not None:
            self._wrench_rate = self.DeclareVectorInputPort("wrench_rate", SPATIAL_SIZE)
            self._desired = self.DeclareVectorInputPort("desired_motion", MOTION_SIZE)
            # x_id's acceleration at the last update (NaN before the first)
            self._previous_group = self.DeclareDiscreteState(np.full(SPATIAL_SIZE, np.nan))
            self._led_wrench = np.empty(SPATIAL_SIZE)
            self._led_reference = np.empty(MOTION_SIZE)
        self._kp = self.DeclareNumericParameter(BasicVector(np.asarray(kp, dtype=float)))
        self._kv = self.DeclareNumericParameter(BasicVector(np.asarray(kv, dtype=float)))
        self._gains = self.DeclareCacheEntry(
            description="K_p, K_v as 6 x 6 matrices",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make((np.eye(6), np.eye(6))),
                calc=self._calc_gains),
            prerequisites_of_calc={self.numeric_parameter_ticket(NumericParameterIndex(i))
                                   for i in (self._kp, self._kv)})
        self._chain = arm.chain
        self._torque_group = self.DeclareDiscreteState(n)
        # The time the torque demand first exceeded a limit in the current stretch (-1: never).
        self._saturation_group = self.DeclareDiscreteState(np.array([-1.0]))
        self.DeclareStateOutputPort("joint_torque", self._torque_group)
        self.DeclareInitializationDiscreteUpdateEvent(self._update)
        declare_periodic_tick(self, period, self._update, before_plant_step)
        # Scratch for the per-tick kernels (written and read within one update; no state).
        self._pose = np.empty((3, 4))
        self._jacobian = np.empty((SPATIAL_SIZE, n))
        self._bias = np.empty(SPATIAL_SIZE)
        self._rigid_body_torque = np.empty(n)
        self._u = np.empty(SPATIAL_SIZE)
        self._errors = np.empty(ERRORS_SIZE)
        self._joint_acceleration = np.empty(n)
        self._torque = np.empty(n)

    def state_names(self) -> dict[int, tuple[str, ...]]:
        """The name of each entry of each discrete state group
        (:meth:`drake_coop.stability.multipliers.PeriodMap.coordinate_names`): the held torques
        τ_1, ..., the time the torque first passed a limit, and (with the wrench-rate lead)
        x_id's acceleration at the last update."""
        names = {int(self._torque_group): tuple(f"τ_{k + 1}" for k in range(len(self._limits))),
                 int(self._saturation_group): ("saturated_since",)}
        if self._lead is not None:
            names[int(self._previous_group)] = ("a_x", "a_y", "a_z", "α_x", "α_y", "α_z")
        return names

    def set_gains(self, context, kp, kv) -> None:
        """Set the diagonals of K_p and K_v (6 each, > 0) in this controller's ``context``."""
        context.get_mutable_numeric_parameter(self._kp).SetFromVector(np.asarray(kp, float))
        context.get_mutable_numeric_parameter(self._kv).SetFromVector(np.asarray(kv, float))

    def gains(self, context) -> tuple[np.ndarray, np.ndarray]:
        """The diagonals of (K_p, K_v) in ``context``."""
        return (context.get_numeric_parameter(self._kp).CopyToVector(),
                context.get_numeric_parameter(self._kv).CopyToVector())

    def _calc_gains(self, context, value) -> None:
        kp, kv = self.gains(context)
        value.set_value((np.diag(kp), np.diag(kv)))

    def task_space_input(self, context) -> tuple[np.ndarray, np.ndarray]:
        """(u_i, [Δx_i; Δẋ_i]) at ``context``: eq. (7) and the errors of eq. (8)."""
        x = self._state.Eval(context)
        self._solve(context, x, self._reference.Eval(context))
        return self._u.copy(), self._errors.copy()

    def _solve(self, context, x, reference) -> np.ndarray:
        """u_i, the errors and q̈_i = J_i⁻¹(u_i − J̇_i q̇_i) (a redundant arm's: see the module
        docstring) into the scratch buffers; returns J_i (Drake's order)."""
        if not np.isfinite(x).all():
            raise NonFiniteSignalError(
                f"{self.get_name()} at t = {context.get_time():.6g} s: non-finite arm state {x}")
        n = self._n
        X, J = self._pose, self._jacobian
        self._chain.kinematics(x[:n], x[n:], X, J, self._bias)
        kp, kv = self._gains.Eval(context)
        if self._redundant:
            self._chain.mass_matrix(x[:n], self._mass)
            posture_acceleration(x[:n], x[n:], self._posture, self._posture_kp,
                                 self._posture_kv, self._posture_acceleration)
            status = redundant_task_space_acceleration(
                reference, X, J, x[n:], self._bias, kv, kp, self._mass,
                self._posture_acceleration, self._u, self._errors, self._joint_acceleration)
        else:
            status = task_space_acceleration(
                reference, X, J, x[n:], self._bias, kv, kp, self._u, self._errors,
                self._joint_acceleration)
        if status == JACOBIAN_SINGULAR:
            raise np.linalg.LinAlgError(
                f"{self.get_name()} at t = {context.get_time():.6g} s: the arm's Jacobian is "
                f"singular at q = {x[:self._n]} (the arm is at a kinematic singularity)")
        if status != LAW_OK:
            error = law_failure(status, reference[ROTATION], X[:, :3])
            raise type(error)(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error
        return J

    def _update(self, context, discrete_state):
        time = context.get_time()
        x = self._state.Eval(context)
        reference = self._reference.Eval(context)
        wrench = self._wrench.Eval(context)
        if self._lead is not None:
            _lead_into(wrench, self._wrench_rate.Eval(context), self._desired.Eval(context),
                       reference, self._lead, self._lead / self._period,
                       discrete_state.get_mutable_vector(self._previous_group)
                       .get_mutable_value(), self._led_wrench, self._led_reference)
            wrench, reference = self._led_wrench, self._led_reference
        arm = self._arm
        n = self._n
        J = self._solve(context, x, reference)
        torque = self._torque
        # τ = (M J⁻¹(u − J̇q̇) + C q̇ + g) + Jᵀh: the first term in one Newton–Euler pass.
        self._chain.inverse_dynamics(x[:n], x[n:], self._joint_acceleration,
                                     self._rigid_body_torque)
        within = finish_torque(self._rigid_body_torque, J, wrench, self._limits, torque)
        saturated = not within
        if saturated and not np.isfinite(torque).all():
            raise NonFiniteSignalError(
                f"{self.get_name()} at t = {time:.6g} s: non-finite torque {torque} "
                f"(state {x}, measured wrench {wrench})")
        since = discrete_state.get_value(self._saturation_group)[0]
        if saturated:
            since = time if since < 0 else since
            if time - since > self._max_saturation_time:
                joint = int(np.argmax(np.abs(torque) / self._limits))
                raise TorqueLimitError(
                    f"{self.get_name()} at t = {time:.6g} s: joint {arm.joint_names[joint]!r} "
                    f"has demanded {torque[joint]:.4g} N m, beyond its limit "
                    f"{self._limits[joint]:g} N m, since t = {since:.6g} s (allowed "
                    f"{self._max_saturation_time:g} s)")
            torque = np.clip(torque, -self._limits, self._limits)
        else:
            since = -1.0
        discrete_state.get_mutable_vector(self._torque_group).set_value(torque)
        discrete_state.get_mutable_vector(self._saturation_group).SetAtIndex(0, since)


@kernel
def _lead_into(wrench, rate, desired, reference, lead, gain, previous, led_wrench,
               led_reference):
    """The half-tick lead of :class:`MotionController`: ``led_wrench`` = h_i + lead ḣ_i,
    ``led_reference`` = x_ir with its acceleration advanced by gain (a_id − ``previous``) (not
    before the first update, while ``previous`` is NaN); then ``previous`` = a_id, x_id's
    acceleration (``desired``, 24)."""
    for i in range(SPATIAL_SIZE):
        led_wrench[i] = wrench[i] + lead * rate[i]
    led_reference[:] = reference
    known = True
    for i in range(SPATIAL_SIZE):
        known = known and np.isfinite(previous[i])
    for i in range(SPATIAL_SIZE):
        if known:
            led_reference[MOTION_A + i] = (reference[MOTION_A + i]
                                           + gain * (desired[MOTION_A + i] - previous[i]))
        previous[i] = desired[MOTION_A + i]


#: :func:`task_space_acceleration`'s status beyond the law's (:mod:`drake_coop.math.impedance`).
JACOBIAN_SINGULAR = 4


@kernel
def task_space_acceleration(reference, X, J, qdot, bias, kv, kp, u, errors, joint_acceleration):
    """Eq. (7) and the joint acceleration of (6): u_i into ``u``, [Δx; Δẋ] into ``errors``, and
    q̈ = J_i⁻¹(u_i − J̇_i q̇_i) into ``joint_acceleration``; returns a status.

    ``reference`` x_ir (motion 24-vector), ``X`` the tool pose [R | p] (3 x 4), ``J`` and
    ``bias`` (J̇q̇) in Drake's order [ω; v] (converted here by :mod:`drake_coop.math.spatial`),
    ``qdot`` q̇_i, ``kv``, ``kp`` 6 x 6. The follower of the law is the end-effector, with D = I,
    B = K_v, S = K_p, w = 0.
    """
    jacobian = np.empty((SPATIAL_SIZE, qdot.shape[0]))
    rhs = np.empty(SPATIAL_SIZE)
    status = _task_acceleration(reference, X, J, qdot, bias, kv, kp, u, errors, jacobian, rhs)
    if status != LAW_OK:
        return status
    if not _solve_in_place(jacobian, rhs):
        return JACOBIAN_SINGULAR
    joint_acceleration[:] = rhs
    return LAW_OK


@kernel
def _task_acceleration(reference, X, J, qdot, bias, kv, kp, u, errors, jacobian, rhs):
    """Eq. (7) as :func:`task_space_acceleration` states it: u_i into ``u``, [Δx; Δẋ] into
    ``errors``, J_i in the paper's order into ``jacobian`` (6 x n) and the task acceleration
    the joints must give, u_i − J̇_i q̇_i, into ``rhs``; returns the law's status."""
    n = qdot.shape[0]
    jacobian_paper_from_drake(J, jacobian)  # the paper's order [v; ω]
    twist = np.zeros(SPATIAL_SIZE)
    for r in range(SPATIAL_SIZE):
        for c in range(n):
            twist[r] += jacobian[r, c] * qdot[c]
    status = follower_law(reference, X[:, 3], X[:, 0:3], twist, np.eye(SPATIAL_SIZE), kv, kp,
                          np.zeros(SPATIAL_SIZE), u, errors)
    if status != LAW_OK:
        return status
    paper_from_drake(bias, rhs)  # J̇q̇ in the paper's order
    for r in range(SPATIAL_SIZE):
        rhs[r] = u[r] - rhs[r]
    return LAW_OK


@kernel
def redundant_task_space_acceleration(reference, X, J, qdot, bias, kv, kp, M,
                                      posture_acceleration, u, errors, joint_acceleration):
    """Eq. (7) and the redundant arm's joint acceleration (module docstring): as
    :func:`task_space_acceleration`, with ``M`` M_i (n x n) and ``posture_acceleration`` q̈_0."""
    jacobian = np.empty((SPATIAL_SIZE, qdot.shape[0]))
    rhs = np.empty(SPATIAL_SIZE)
    status = _task_acceleration(reference, X, J, qdot, bias, kv, kp, u, errors, jacobian, rhs)
    if status != LAW_OK:
        return status
    if not redundant_joint_acceleration(jacobian, M, rhs, posture_acceleration,
                                        joint_acceleration):
        return JACOBIAN_SINGULAR
    return LAW_OK


@kernel
def redundant_joint_acceleration(jacobian, M, rhs, posture_acceleration, out) -> bool:
    """q̈ = q̈_0 + J̄ (r − J q̈_0) into ``out``: the task acceleration ``rhs`` r = u − J̇q̇
    through the dynamically consistent inverse J̄ = M⁻¹Jᵀ(J M⁻¹ Jᵀ)⁻¹, and q̈_0 =
    ``posture_acceleration`` projected into the null space (N q̈_0 = q̈_0 − J̄ J q̈_0). ``jacobian``
    J (6 x n, any order matching ``rhs``), ``M`` the mass matrix. False if J M⁻¹ Jᵀ or M is
    singular to working precision."""
    n = M.shape[0]
    Y = np.empty((n, SPATIAL_SIZE))  # M⁻¹ Jᵀ, column by column
    column = np.empty(n)
    for c in range(SPATIAL_SIZE):
        factor = M.copy()
        for j in range(n):
            column[j] = jacobian[c, j]
        if not _solve_in_place(factor, column):
            return False
        for j in range(n):
            Y[j, c] = column[j]
    A = np.zeros((SPATIAL_SIZE, SPATIAL_SIZE))  # J M⁻¹ Jᵀ
    z = np.empty(SPATIAL_SIZE)  # r − J q̈_0
    for r in range(SPATIAL_SIZE):
        total = rhs[r]
        for j in range(n):
            total -= jacobian[r, j] * posture_acceleration[j]
        z[r] = total
        for c in range(SPATIAL_SIZE):
            value = 0.0
            for j in range(n):
                value += jacobian[r, j] * Y[j, c]
            A[r, c] = value
    if not _solve_in_place(A, z):
        return False
    for j in range(n):
        value = posture_acceleration[j]
        for c in range(SPATIAL_SIZE):
            value += Y[j, c] * z[c]
        out[j] = value
    return True


@kernel
def posture_acceleration(q, qdot, posture, kp, kv, out) -> None:
    """q̈_0 = −K_n (q − q_n) − D_n q̇ into ``out`` (scalar gains ``kp``, ``kv``)."""
    for j in range(q.shape[0]):
        out[j] = -kp * (q[j] - posture[j]) - kv * qdot[j]


@kernel
def _solve_in_place(A, b) -> bool:
    """A x = b by Gaussian elimination with partial pivoting; x overwrites b, A is destroyed.

    False if A is singular to working precision (a pivot below 1e-12 of A's largest entry).
    """
    n = b.shape[0]
    scale = 0.0
    for i in range(n):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    for k in range(n):
        pivot = k
        for i in range(k + 1, n):
            if abs(A[i, k]) > abs(A[pivot, k]):
                pivot = i
        if not abs(A[pivot, k]) > 1e-12 * scale:
            return False
        if pivot != k:
            for j in range(n):
                A[k, j], A[pivot, j] = A[pivot, j], A[k, j]
            b[k], b[pivot] = b[pivot], b[k]
        for i in range(k + 1, n):
            factor = A[i, k] / A[k, k]
            for j in range(k, n):
                A[i, j] -= factor * A[k, j]
            b[i] -= factor * b[k]
    for k in range(n - 1, -1, -1):
        total = b[k]
        for j in range(k + 1, n):
            total -= A[k, j] * b[j]
        b[k] = total / A[k, k]
    return True


@kernel
def finish_torque(rigid_body_torque, J, wrench, limits, torque) -> bool:
    """τ = (M q̈ + C q̇ + g) + J_iᵀ h_i into ``torque``; True if within ±``limits`` (and finite).

    ``J`` in Drake's order [ω; v], ``wrench`` h_i = [f; μ].
    """
    within = True
    for j in range(torque.shape[0]):
        value = rigid_body_torque[j]
        for r in range(3):  # J_iᵀ h_i, the rows of J matched to the halves of h
            value += J[DRAKE_LIN + r, j] * wrench[LIN + r] + J[DRAKE_ANG + r, j] * wrench[ANG + r]
        torque[j] = value
        if not abs(value) <= limits[j]:  # NaN fails every comparison
            within = False
    return within
