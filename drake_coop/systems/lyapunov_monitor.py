"""The paper's Lyapunov functions V₁ (11), V₂ (25), V₃ (Proposition 2) along a run of the cascade.

Per arm i, with the errors defined exactly as the stages define them (the law of
:mod:`drake_coop.math.impedance`: e = [p_leader − p_follower; ξ(R_follower, R_leader)] of eqs. (8),
(13), (17), and its rate ė = [v_l − v_f; Lᵀω_l − L ω_f], which really is de/dt):

* Δx_i, Δẋ_i: leader x_ir (the internal impedance's ``reference_motion``, the motion
  controller's input), follower the end-effector x_i (pose and twist J_i q̇_i from the arm state
  through the arm's own model, as the motion controller computes them);
* Δx̃_i, Δx̃̇_i: leader x_id (``desired_motion``), follower x_ir;
* Δx_ocd, Δẋ_ocd: leader x_oc moved f_c / S_env into the surface (``force_commanded_motion``),
  follower x_od (``desired_motion`` of the external impedance).

    V₁,i = ½ Δẋ_iᵀ Δẋ_i + ½ Δx_iᵀ K_p Δx_i                                              (11)
    V₂,i = V₁,i + ½ Δx̃̇_iᵀ D_i Δx̃̇_i + ½ Δx̃_iᵀ S_i Δx̃_i                                  (25)
    V₃   = Σ_i V₂,i + ½ Δẋ_ocdᵀ D_o Δẋ_ocd + ½ Δx_ocdᵀ (S_o − ΣS_env) Δx_ocd            (Prop. 2)

Which derivatives are output, and why. The monitor cannot differentiate (it has no state and a
sampled loop has no derivative of its own); it outputs the derivatives *as the paper writes them*,
evaluated at the measured errors:

    V̇₁,i     = −Δẋ_iᵀ K_v Δẋ_i                                  (along (10))
    V̇₂,i     = −Δẋ_iᵀ K_v Δẋ_i − Δx̃̇_iᵀ B_i Δx̃̇_i                 (31), after Lemma 3
    V̇₂,i(26) = V̇₁,i + Δx̃̇_iᵀ [Δh_Ii − B_i Δx̃̇_i]                   (26), with the measured Δh_I
    V̇₃       = Σ_i V̇₂,i − Δẋ_ocdᵀ (B_o − ΣB_env) Δẋ_ocd           (along (21))

(31)'s first term is printed −Δx̃̇ᵀ K_v Δx̃̇ in the paper; V̇₁ of (10) is meant. V̇₃'s external
part is the rate along (21) in contact and out of it: the external impedance takes the model's
difference (20) two-sided (:mod:`drake_coop.systems.external_impedance`), so (16) is (21)
wherever the ball is. These are the
rates the continuous, rigid-grasp proof gives; the finite differences of the logged V are the
rates the simulated loop has. Where they differ the proof's assumptions do not hold
(``docs/conventions.md``, "The Lyapunov functions along a run"): the torque is held between
ticks, the impedances advance by an Euler step, the grasp is compliant, and (31) drops the power
Δx̃̇ᵀ Δh_I that (26) keeps (zero only if the x_ir of the arms move as one rigid body, (28)–(30)).
(26) differs from (31) by exactly that term, so both are output.

Δh_Ii = h_Ii − h_Iid, the internal impedance's default sign (``docs/conventions.md``,
deviation 3). The parameters K_p, K_v, D_i, B_i, S_i, D_o, B_o − ΣB_env, S_o − ΣS_env are given at
construction (:func:`add_lyapunov_monitor` reads them from the stages' default contexts); a
context re-tuned after the build (``set_gains``, ``set_impedance``) is not followed.

The functions below are plain numpy: the definitions, which the tests check by hand. The system
gathers its inputs and computes the same with one compiled kernel (:func:`_monitor_values`; the
numpy functions cost it about 0.3 ms a tick, more than the whole cascade's stages), which
``tests/systems/test_lyapunov.py`` checks against them.
"""

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, OutputPort, ValueProducer

from drake_coop.math.impedance import (
    ERROR,
    ERROR_RATE,
    ERRORS_SIZE,
    follower_errors_into,
    rotation_error_matrix,
)
from drake_coop.math.jit import kernel
from drake_coop.math.signals import (
    MOTION_P,
    MOTION_R,
    MOTION_SIZE,
    MOTION_V,
    POSITION,
    ROTATION,
    TWIST,
)
from drake_coop.math.spatial import ANGULAR, LINEAR, SPATIAL_SIZE

#: The monitor's outputs, by log name: per arm (n entries) or one scalar.
PER_ARM_OUTPUTS = ("V1", "V1_dot", "V2", "V2_dot", "V2_dot_26")
SCALAR_OUTPUTS = ("V3", "V3_dot")
OUTPUTS = PER_ARM_OUTPUTS + SCALAR_OUTPUTS


def pose_errors(leader: np.ndarray, p_f, R_f, twist_f) -> tuple[np.ndarray, np.ndarray]:
    """(e, ė) of a follower (p_f, R_f (3 x 3), twist_f [v; ω]) behind a ``leader`` motion (24):
    e = [p_l − p_f; ξ(R_f, R_l)], ė = [v_l − v_f; Lᵀω_l − L ω_f], L = ½(tr Q I − Qᵀ),
    Q = R_l R_fᵀ: the errors the law :func:`drake_coop.math.impedance.follower_law` drives."""
    leader = np.asarray(leader, dtype=float)
    R_l = leader[ROTATION].reshape(3, 3)
    Q = R_l @ np.asarray(R_f, dtype=float).T
    L = 0.5 * (np.trace(Q) * np.eye(3) - Q.T)
    twist_l = leader[TWIST]
    twist_f = np.asarray(twist_f, dtype=float)
    e = np.empty(SPATIAL_SIZE)
    e_dot = np.empty(SPATIAL_SIZE)
    e[LINEAR] = leader[POSITION] - np.asarray(p_f, dtype=float)
    e[ANGULAR] = 0.5 * np.array([Q[2, 1] - Q[1, 2], Q[0, 2] - Q[2, 0], Q[1, 0] - Q[0, 1]])
    e_dot[LINEAR] = twist_l[LINEAR] - twist_f[LINEAR]
    e_dot[ANGULAR] = L.T @ twist_l[ANGULAR] - L @ twist_f[ANGULAR]
    return e, e_dot


def follower_of(motion: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p, R, twist) of a motion 24-vector, as a follower for :func:`pose_errors`."""
    motion = np.asarray(motion, dtype=float)
    return motion[POSITION], motion[ROTATION].reshape(3, 3), motion[TWIST]


def energy(e, e_dot, inertia, stiffness) -> float:
    """½ ėᵀ D ė + ½ eᵀ S e (D = ``inertia``, S = ``stiffness``, 6 x 6)."""
    return 0.5 * float(e_dot @ inertia @ e_dot) + 0.5 * float(e @ stiffness @ e)


def dissipation(e_dot, damping) -> float:
    """ėᵀ B ė, the power a damping ``B`` takes out of :func:`energy`."""
    return float(e_dot @ damping @ e_dot)


def motion_lyapunov(dx, dx_dot, kp) -> float:
    """V₁ of one arm, eq. (11): ½ Δẋᵀ Δẋ + ½ Δxᵀ K_p Δx (``kp`` 6 x 6)."""
    return energy(dx, dx_dot, np.eye(SPATIAL_SIZE), kp)


def motion_lyapunov_rate(dx_dot, kv) -> float:
    """V̇₁ of one arm along (10): −Δẋᵀ K_v Δẋ."""
    return -dissipation(dx_dot, kv)


def lyapunov_values(motion_errors, internal_errors, wrench_errors, external_errors, *, kp, kv,
                    impedances, external_impedance) -> dict[str, np.ndarray]:
    """Every output of the monitor from the errors, by name (:data:`OUTPUTS`).

    ``motion_errors``: per arm (Δx_i, Δẋ_i); ``internal_errors``: per arm (Δx̃_i, Δx̃̇_i);
    ``wrench_errors``: per arm Δh_Ii = h_Ii − h_Iid (6); ``external_errors``: (Δx_ocd, Δẋ_ocd);
    ``kp``, ``kv``: per arm K_p, K_v (6 x 6); ``impedances``: per arm (D_i, B_i, S_i);
    ``external_impedance``: (D_o, B_o − ΣB_env, S_o − ΣS_env). Per-arm outputs are arrays of
    n entries, V3 and V3_dot arrays of one.
    """
    count = len(motion_errors)
    out = {name: np.empty(count) for name in PER_ARM_OUTPUTS}
    for i in range(count):
        dx, dx_dot = motion_errors[i]
        dxt, dxt_dot = internal_errors[i]
        inertia, damping, stiffness = impedances[i]
        v1 = motion_lyapunov(dx, dx_dot, kp[i])
        v1_dot = motion_lyapunov_rate(dx_dot, kv[i])
        out["V1"][i] = v1
        out["V1_dot"][i] = v1_dot
        out["V2"][i] = v1 + energy(dxt, dxt_dot, inertia, stiffness)
        out["V2_dot"][i] = v1_dot - dissipation(dxt_dot, damping)
        out["V2_dot_26"][i] = v1_dot + float(dxt_dot @ (np.asarray(wrench_errors[i])
                                                        - damping @ dxt_dot))
    do, do_dot = external_errors
    inertia_o, damping_o, stiffness_o = external_impedance
    out["V3"] = np.array([out["V2"].sum() + energy(do, do_dot, inertia_o, stiffness_o)])
    out["V3_dot"] = np.array([out["V2_dot"].sum() - dissipation(do_dot, damping_o)])
    return out


def _matrix(gain) -> np.ndarray:
    """A 6 x 6 matrix from a diagonal (6) or a matrix."""
    gain = np.asarray(gain, dtype=float)
    return np.diag(gain) if gain.ndim == 1 else gain.copy()


class LyapunovMonitor(LeafSystem):
    """V₁, V₂ of every arm and V₃ of the cascade, with their rates as the paper writes them.

    .. pydrake_system::

        name: LyapunovMonitor
        input_ports:
        - <arm>_state (one per arm)
        - <arm>_reference_motion (one per arm)
        - <arm>_desired_motion (one per arm)
        - wrench_split
        - desired_internal_wrenches
        - force_commanded_motion
        - desired_object_motion
        output_ports:
        - V1
        - V1_dot
        - V2
        - V2_dot
        - V2_dot_26
        - V3
        - V3_dot

    ``<arm>_state`` [q_i; q̇_i] (12); ``<arm>_reference_motion`` x_ir and ``<arm>_desired_motion``
    x_id (24 each); ``wrench_split`` the internal wrench estimator's [h_I1; …; h_In; h_o] (6n + 6);
    ``desired_internal_wrenches`` h_Iid of every arm (6n); ``force_commanded_motion`` x_oc moved
    into the surface and ``desired_object_motion`` x_od (24 each). V1, V1_dot, V2, V2_dot and
    V2_dot_26 have one entry per arm, V3 and V3_dot one (the module docstring gives each).
    Stateless: every output is computed from the inputs when evaluated (by the loggers).

    ``arms``: (name, :class:`~drake_coop.robots.arm_model.ArmModel`) per arm; ``kp``, ``kv``:
    per arm K_p, K_v (diagonals or 6 x 6); ``impedances``: per arm (D_i, B_i, S_i);
    ``external_impedance``: (D_o, B_o − ΣB_env, S_o − ΣS_env).
    """

    def __init__(self, arms, *, kp, kv, impedances, external_impedance,
                 name: str = "lyapunov_monitor"):
        super().__init__()
        self.set_name(name)
        count = len(arms)
        self._count = count
        self._models = [model for _, model in arms]
        self._kp = [_matrix(k) for k in kp]
        self._kv = [_matrix(k) for k in kv]
        self._impedances = [tuple(_matrix(m) for m in stage) for stage in impedances]
        self._external = tuple(_matrix(m) for m in external_impedance)
        if not (len(self._kp) == len(self._kv) == len(self._impedances) == count):
            raise ValueError(f"{name}: kp, kv and impedances need one entry per arm ({count})")
        self._states, self._references, self._desired = [], [], []
        self._chains = [model.chain for _, model in arms]
        self._jacobian = np.empty((SPATIAL_SIZE, SPATIAL_SIZE))
        self._bias = np.empty(SPATIAL_SIZE)
        # The kernel's inputs, stacked per arm.
        self._poses = np.empty((count, 3, 4))
        self._twists = np.empty((count, SPATIAL_SIZE))
        self._reference_motions = np.empty((count, MOTION_SIZE))
        self._desired_motions = np.empty((count, MOTION_SIZE))
        self._gains = np.array([[kp_i, kv_i] for kp_i, kv_i in zip(self._kp, self._kv,
                                                                    strict=True)])
        self._stage_impedances = np.array([list(stage) for stage in self._impedances])
        self._external_impedance = np.array(self._external)
        for arm_name, model in arms:
            state = self.DeclareVectorInputPort(f"{arm_name}_state", 2 * model.num_joints)
            self._states.append(state)
            self._references.append(
                self.DeclareVectorInputPort(f"{arm_name}_reference_motion", MOTION_SIZE))
            self._desired.append(
                self.DeclareVectorInputPort(f"{arm_name}_desired_motion", MOTION_SIZE))
        self._wrench_split = self.DeclareVectorInputPort("wrench_split",
                                                         SPATIAL_SIZE * (count + 1))
        self._desired_internal = self.DeclareVectorInputPort("desired_internal_wrenches",
                                                             SPATIAL_SIZE * count)
        self._commanded = self.DeclareVectorInputPort("force_commanded_motion", MOTION_SIZE)
        self._object = self.DeclareVectorInputPort("desired_object_motion", MOTION_SIZE)
        self._values = self.DeclareCacheEntry(
            description="V1, V2, V3 and their rates",
            value_producer=ValueProducer(allocate=lambda: AbstractValue.Make({}),
                                         calc=self._calc_values),
            prerequisites_of_calc={self.all_input_ports_ticket()})
        for output in OUTPUTS:
            size = count if output in PER_ARM_OUTPUTS else 1
            self.DeclareVectorOutputPort(
                output, BasicVector(size), self._output_calc(output),
                prerequisites_of_calc={self._values.ticket()})

    def _output_calc(self, output: str):
        def calc(context, vector):
            vector.SetFromVector(self._values.Eval(context)[output])
        return calc

    def _gather(self, context) -> None:
        """Each arm's tool pose and twist ([v; ω], from its state through its model's chain),
        x_ir and x_id at ``context`` into the stacked arrays."""
        for i, model in enumerate(self._models):
            state = self._states[i].Eval(context)
            n = model.num_joints
            self._chains[i].kinematics(state[:n], state[n:], self._poses[i], self._jacobian,
                                       self._bias)
            _paper_twist(self._jacobian, state[n:], self._twists[i])
            self._reference_motions[i] = self._references[i].Eval(context)
            self._desired_motions[i] = self._desired[i].Eval(context)

    def errors(self, context):
        """(motion, internal, wrench, external) errors at ``context``, as
        :func:`lyapunov_values` takes them."""
        self._gather(context)
        split = self._wrench_split.Eval(context)
        desired_internal = self._desired_internal.Eval(context)
        motion, internal, wrench = [], [], []
        for i in range(self._count):
            pose, reference = self._poses[i], self._reference_motions[i]
            motion.append(pose_errors(reference, pose[:, 3], pose[:, :3], self._twists[i]))
            internal.append(pose_errors(self._desired_motions[i], *follower_of(reference)))
            part = slice(SPATIAL_SIZE * i, SPATIAL_SIZE * (i + 1))
            wrench.append(split[part] - desired_internal[part])
        external = pose_errors(self._commanded.Eval(context),
                               *follower_of(self._object.Eval(context)))
        return motion, internal, wrench, external

    def _calc_values(self, context, value) -> None:
        self._gather(context)
        count = self._count
        values = np.empty(len(PER_ARM_OUTPUTS) * count + len(SCALAR_OUTPUTS))
        _monitor_values(self._poses, self._twists, self._reference_motions,
                        self._desired_motions, self._wrench_split.Eval(context),
                        self._desired_internal.Eval(context), self._commanded.Eval(context),
                        self._object.Eval(context), self._gains, self._stage_impedances,
                        self._external_impedance, values)
        out = {name: values[count * k:count * (k + 1)] for k, name in enumerate(PER_ARM_OUTPUTS)}
        scalars = len(PER_ARM_OUTPUTS) * count
        out["V3"], out["V3_dot"] = values[scalars:scalars + 1], values[scalars + 1:scalars + 2]
        value.set_value(out)


@kernel
def _paper_twist(J, qdot, twist):
    """twist = J q̇ in the paper's order [v; ω] from J in Drake's [ω; v]."""
    for r in range(3):
        v = 0.0
        w = 0.0
        for c in range(qdot.shape[0]):
            v += J[3 + r, c] * qdot[c]
            w += J[r, c] * qdot[c]
        twist[r] = v
        twist[3 + r] = w


@kernel
def _errors_into(leader, p_f, R_f, twist_f, errors):
    """:func:`pose_errors` of a follower (p_f, R_f, twist_f [v; ω]) behind ``leader`` (24) into
    ``errors`` ([e; ė], 12): the law's own errors
    (:func:`~drake_coop.math.impedance.follower_law`)."""
    Q = np.empty((3, 3))
    follower_errors_into(leader, p_f, twist_f, Q, rotation_error_matrix(leader, R_f, Q), errors)


@kernel
def _quadratic(x, M, y):
    """xᵀ M y (6-vectors, 6 x 6 M)."""
    total = 0.0
    for i in range(6):
        row = 0.0
        for j in range(6):
            row += M[i, j] * y[j]
        total += x[i] * row
    return total


@kernel
def _monitor_values(poses, twists, references, desired, split, desired_internal, commanded,
                    object_motion, gains, impedances, external, values):
    """Every output of the monitor into ``values`` ([V1; V1_dot; V2; V2_dot; V2_dot_26] per arm,
    then V3, V3_dot): :func:`lyapunov_values` of the errors :func:`pose_errors` gives."""
    count = poses.shape[0]
    motion_errors, internal_errors = np.empty(ERRORS_SIZE), np.empty(ERRORS_SIZE)
    e, e_dot = motion_errors[ERROR:ERROR + 6], motion_errors[ERROR_RATE:ERROR_RATE + 6]
    et, et_dot = internal_errors[ERROR:ERROR + 6], internal_errors[ERROR_RATE:ERROR_RATE + 6]
    dh = np.empty(6)
    v2_sum = 0.0
    v2_dot_sum = 0.0
    for i in range(count):
        _errors_into(references[i], poses[i, :, 3], poses[i, :, :3], twists[i], motion_errors)
        reference = references[i]
        R_r = np.empty((3, 3))
        for a in range(3):
            for b in range(3):
                R_r[a, b] = reference[MOTION_R + 3 * a + b]
        _errors_into(desired[i], reference[MOTION_P:MOTION_P + 3], R_r,
                     reference[MOTION_V:MOTION_V + 6], internal_errors)
        for k in range(6):
            dh[k] = split[6 * i + k] - desired_internal[6 * i + k]
        kinetic = 0.0
        for k in range(6):
            kinetic += e_dot[k] * e_dot[k]
        v1 = 0.5 * kinetic + 0.5 * _quadratic(e, gains[i, 0], e)
        v1_dot = -_quadratic(e_dot, gains[i, 1], e_dot)
        inertia, damping, stiffness = impedances[i, 0], impedances[i, 1], impedances[i, 2]
        v2 = v1 + 0.5 * _quadratic(et_dot, inertia, et_dot) + 0.5 * _quadratic(et, stiffness, et)
        v2_dot = v1_dot - _quadratic(et_dot, damping, et_dot)
        power = 0.0
        for k in range(6):
            power += et_dot[k] * dh[k]
        values[i] = v1
        values[count + i] = v1_dot
        values[2 * count + i] = v2
        values[3 * count + i] = v2_dot
        values[4 * count + i] = v1_dot + power - _quadratic(et_dot, damping, et_dot)
        v2_sum += v2
        v2_dot_sum += v2_dot
    R_o = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            R_o[a, b] = object_motion[MOTION_R + 3 * a + b]
    _errors_into(commanded, object_motion[MOTION_P:MOTION_P + 3], R_o,
                 object_motion[MOTION_V:MOTION_V + 6], motion_errors)
    values[5 * count] = (v2_sum + 0.5 * _quadratic(e_dot, external[0], e_dot)
                         + 0.5 * _quadratic(e, external[2], e))
    values[5 * count + 1] = v2_dot_sum - _quadratic(e_dot, external[1], e_dot)


@dc.dataclass
class MonitoredStages:
    """What the monitor reads of a controller's build (the paper's cascade gives it, its registry
    entry's ``lyapunov_stages``): per arm (in the cell's order) its MotionController, its
    InternalImpedance and the ports of its reference motion x_ir and desired motion x_id; the
    ExternalImpedance; the internal wrench estimator's ``wrench_split`` port; and the ports of
    the force-commanded and the desired object motion."""

    motion_controllers: list
    internal_impedances: list
    reference_motions: list[OutputPort]
    desired_motions: list[OutputPort]
    external_impedance: object
    wrench_split: OutputPort
    force_commanded_motion: OutputPort
    desired_object_motion: OutputPort


def add_lyapunov_monitor(builder, cell, stages: MonitoredStages, commands,
                         name: str = "lyapunov_monitor"):
    """Add a :class:`LyapunovMonitor` to ``builder``, wired to the ``stages`` of a controller
    on ``cell`` (:class:`MonitoredStages`); returns it.

    The parameters come from the stages' default contexts: K_p, K_v of each motion controller,
    (D_i, B_i, S_i) of each internal impedance, (D_o, B_o − ΣB_env, S_o − ΣS_env) of the
    external impedance.
    """
    arms = cell.model.arms
    kp, kv, impedances = [], [], []
    for controller, stage in zip(stages.motion_controllers, stages.internal_impedances,
                                 strict=True):
        gains = controller.gains(controller.CreateDefaultContext())
        kp.append(gains[0])
        kv.append(gains[1])
        impedances.append(stage.impedance(stage.CreateDefaultContext()))
    external = stages.external_impedance
    monitor = builder.AddSystem(LyapunovMonitor(
        [(arm.name, arm.model) for arm in arms], kp=kp, kv=kv, impedances=impedances,
        external_impedance=external.impedance(external.CreateDefaultContext()), name=name))
    for i, arm in enumerate(arms):
        builder.Connect(cell.arm_state_output_port(i), monitor.GetInputPort(f"{arm.name}_state"))
        builder.Connect(stages.reference_motions[i],
                        monitor.GetInputPort(f"{arm.name}_reference_motion"))
        builder.Connect(stages.desired_motions[i],
                        monitor.GetInputPort(f"{arm.name}_desired_motion"))
    builder.Connect(stages.wrench_split, monitor.GetInputPort("wrench_split"))
    builder.Connect(commands.desired_internal_wrenches,
                    monitor.GetInputPort("desired_internal_wrenches"))
    builder.Connect(stages.force_commanded_motion,
                    monitor.GetInputPort("force_commanded_motion"))
    builder.Connect(stages.desired_object_motion,
                    monitor.GetInputPort("desired_object_motion"))
    return monitor
