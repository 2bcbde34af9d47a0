"""The 6-axis force/torque sensors through which the hands hold the object (the tight grasp).

In the plant, each hand's tool frame E and the ball's grasp frame G are joined by a stiff
``LinearBushingRollPitchYaw``: that spring–damper *is* the sensor element, and its force is what
the sensor measures. :class:`ForceTorqueSensors` reads every hand's bushing and reports

    h_i = [f_i; μ_i] — the wrench that end-effector i exerts on the object,

the paper's sign (eqs. (3) and (5): the arm feels −h_i, the object +h_i), in the paper's order
(force first), expressed in the world frame, with the moment taken about the tool frame origin
(the sensor's own origin, the point whose velocity J_i maps q̇_i to). It is exactly the bushing's
wrench on the hand, negated, so the feed-forward J_iᵀ h_i of eq. (6) cancels the load the sensor
puts on the arm.

How it is computed. Asking Drake (``CalcBushingSpatialForceOnFrameA`` on a plant context set
from the state) cost 30–55 µs per arm and tick; :func:`sensor_readings` evaluates the same law in
one compiled call for all arms, from the hands' poses and twists (the arms' compiled forward
kinematics, :class:`~drake_coop.robots.arm_chain.ArmChain`) and the ball's free-body state. The law
(Drake's documentation of ``LinearBushingRollPitchYaw``; A = E the hand's tool frame, C = G the
grasp frame, both fixed in their bodies), in :func:`bushing_wrench`:

* torque: the roll-pitch-yaw angles q = [r; p; y] of R_AC and their rates q̇ = N(q) ω_AC give
  the gimbal torques τ = −(k_t ∘ q + d_t ∘ q̇), and the torque on C is t = Nᵀ τ (in A; equal
  power). Singular at gimbal lock, where Drake raises (|cos p| < 0.008) and so does this;
* force: frame B is "halfway" between A and C (half R_AC's angle about its axis, ω_AB = ½ ω_AC);
  with p_AoCo = [x; y; z] in B and its rate in B, the force on C is
  f = −(k_f ∘ [x; y; z] + d_f ∘ [ẋ; ẏ; ż]) (in B), applied at Bo, halfway from Ao to Co;
* so the bushing's wrench on C about Ao, which is h_i, is [f; t + ½ p_AoCo × f].

It gives Drake's numbers to round-off: within 1e-10 N, the rounding of positions about 1 m from
the origin times the grasp's 2.5e5 N/m (``tests/systems/test_wrench_sensor_kernel.py``).

On a discrete plant a force element is stepped explicitly (a stiff bushing diverges at 1 ms), so
there each sensor is a :class:`HexapodSensor`: nine compliant distance constraints between the
tool frame A and the grasp frame C, which the discrete solver (SAP) treats implicitly. Along
each axis e_k of A, a leg through the origins (stiffness k_0, damping c_0) and two legs offset
by ±L along e_(k+1) (k_1, c_1 each), every leg of free length d_0 along e_k: at the grasp pose the
translational stiffness is k_0 + 2 k_1 and the rotational one about e_(k+2) is 2 k_1 L², the
dampers alike, so the sensor has the grasp's stiffness and damping on all six axes
(:func:`hexapod_legs`). Drake reports no constraint force on a port; :func:`hexapod_wrench` sums
the legs' spring–damper forces from the frames' poses and twists, the state the step ended in.
"""


import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame, LinearBushingRollPitchYaw
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_coop.errors import NonFiniteSignalError
from drake_coop.math.jit import kernel
from drake_coop.math.spatial import (
    ANG,
    BALL_P,
    BALL_Q,
    BALL_V,
    BALL_W,
    DRAKE_ANG,
    DRAKE_LIN,
    LIN,
    SPATIAL_SIZE,
)
from drake_coop.robots.arm_chain import AXIS, R_MB, R_PF, chain_kinematics
from drake_coop.robots.arm_model import ArmModel

#: One arm's row of :func:`sensor_readings`: h_i (6, paper order), then R_WA (9, row-major).
READING_SIZE = SPATIAL_SIZE + 9
WRENCH, ROTATION = slice(0, SPATIAL_SIZE), slice(SPATIAL_SIZE, READING_SIZE)
#: Rows of a bushing's ``gains`` (4 x 3): torque stiffness and damping (per roll, pitch, yaw),
#: force stiffness and damping (per x, y, z of frame B).
TORQUE_STIFFNESS, TORQUE_DAMPING, FORCE_STIFFNESS, FORCE_DAMPING = 0, 1, 2, 3
#: Drake's gimbal-lock tolerance on |cos(pitch)| (``RollPitchYaw``), below which the bushing's
#: rates q̇ = N(q) ω are not computed and Drake raises.
GIMBAL_LOCK_COS_PITCH = 0.008
#: Status codes of :func:`bushing_wrench` and :func:`sensor_readings`.
SENSOR_OK, SENSOR_NOT_FINITE, SENSOR_GIMBAL_LOCK = 0, 1, 2
#: The law of an arm's sensor in :func:`sensor_readings`: a bushing, or a hexapod of constraints.
BUSHING_LAW, HEXAPOD_LAW = 0, 1
#: A hexapod's rows of ``gains``: [k_0, c_0, L], [k_1, c_1, d_0] (:class:`HexapodSensor`).
HEXAPOD_CENTRE, HEXAPOD_OFFSET = 0, 1
#: The legs' free length d_0 (m) and the least offset L (m) of the offset legs.
HEXAPOD_FREE_LENGTH, HEXAPOD_MIN_OFFSET = 0.05, 0.1


class ForceTorqueSensors(LeafSystem):
    """Measures the wrench h_i each hand exerts on the object through its grasp sensor.

    .. pydrake_system::

        name: ForceTorqueSensors
        input_ports:
        - plant_state
        output_ports:
        - arm1_measured_wrench
        - arm1_sensor_rotation
        - ...
        - armN_measured_wrench
        - armN_sensor_rotation

    ``plant_state`` is the full state of the cooperative plant; ``<arm>_measured_wrench`` is h_i
    (6), [f; μ] in world, about the tool frame origin, for each entry of ``bushings`` (arm name ->
    its sensor's bushing, frame A the arm's tool frame, frame C fixed to a free body);
    ``<arm>_sensor_rotation`` is R_WA of the sensor's frame (the hand's tool frame; 9,
    row-major), for faults that act in the sensor's frame. ``models`` maps the same names to the
    arms' :class:`~drake_coop.robots.arm_model.ArmModel` (their compiled forward kinematics give the
    hands' poses and twists). Every arm's reading at the input state is one cache entry of this
    system's context (its prerequisite: the input), computed in one compiled call, so nothing is
    kept outside Drake's ``Context``. The bushings' law uses the plant's *default* parameters,
    read at construction (the stiffness and damping constants, the grasp frames' offsets: the
    scenario's): a parameter changed in a diagram context's plant
    (``SetForceStiffnessConstants``, a randomized mass) is not seen by the sensors, which cannot
    read another system's context; change the plant config instead.
    """

    def __init__(self, plant: MultibodyPlant, bushings: dict[str, LinearBushingRollPitchYaw],
                 models: dict[str, ArmModel], name: str = "force_torque_sensors"):
        super().__init__()
        self.set_name(name)
        self._arrays = sensor_arrays(plant, bushings, models)
        self._names = list(bushings)
        count = len(bushings)
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._readings = self.DeclareCacheEntry(
            description="every sensor's [h_i; R_WA] at the input state",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(np.zeros((count, READING_SIZE))),
                calc=self._calc_readings),
            prerequisites_of_calc={self._state.ticket()})
        for k, arm in enumerate(bushings):
            for port, part in ((f"{arm}_measured_wrench", WRENCH),
                               (f"{arm}_sensor_rotation", ROTATION)):
                self.DeclareVectorOutputPort(
                    port, part.stop - part.start,
                    lambda context, output, k=k, part=part: output.SetFromVector(
                        self._readings.Eval(context)[k, part]),
                    prerequisites_of_calc={self._readings.ticket()})

    def _calc_readings(self, context, value) -> None:
        status, arm = sensor_readings(*self._arrays, self._state.Eval(context),
                                      value.get_mutable_value())
        if status == SENSOR_NOT_FINITE:  # Drake would abort on a NaN state
            raise NonFiniteSignalError(
                f"{self.get_name()}: the plant state is not finite at "
                f"t = {context.get_time():.6g} s (the simulation diverged before this read)")
        if status == SENSOR_GIMBAL_LOCK:  # as Drake's bushing raises
            raise RuntimeError(
                f"{self.get_name()} at t = {context.get_time():.6g} s: the bushing of "
                f"{self._names[arm]!r} is near gimbal lock (the pitch of its frames' relative "
                f"rotation within {np.degrees(np.arcsin(GIMBAL_LOCK_COS_PITCH)):.2g}° of ±90°), "
                f"where LinearBushingRollPitchYaw's torque law is singular")


def sensor_arrays(plant: MultibodyPlant, bushings: dict[str, LinearBushingRollPitchYaw],
                  models: dict[str, ArmModel]) -> tuple:
    """The arguments of :func:`sensor_readings` before the state: what it needs of ``plant``,
    read once (see :class:`ForceTorqueSensors`).

    Returns (links, ends, joints, bodies, grasps, gains, laws): the arms' :class:`ArmChain` arrays
    stacked (arm, ...); ``joints[k]`` the indices in the plant state of arm k's q (row 0) and q̇
    (row 1) in chain order; ``bodies[k]`` where frame C's free body's quaternion and angular
    velocity start in the state; ``grasps[k]`` X_OC (3 x 4), frame C's pose in that body;
    ``gains[k]`` the bushing's default constants (rows :data:`TORQUE_STIFFNESS` ...) or a
    :class:`HexapodSensor`'s (rows :data:`HEXAPOD_CENTRE`, :data:`HEXAPOD_OFFSET`); ``laws[k]``
    which (:data:`BUSHING_LAW`, :data:`HEXAPOD_LAW`). Raises
    ValueError unless each bushing joins its arm's tool frame (frame A, where the model's chain
    puts it at the plant's default positions) to a frame fixed to a quaternion free body.
    """
    if list(bushings) != list(models):
        raise ValueError(f"ForceTorqueSensors: the bushings' arms {list(bushings)} and the "
                         f"models' {list(models)} differ")
    chains = [model.chain for model in models.values()]
    default = plant.CreateDefaultContext()
    count, n = len(chains), max(chain.links.shape[0] for chain in chains)
    # Arms of fewer joints than the most are padded at the flange with links that do nothing
    # (no offset, no mass, their joints' state index -1: held at 0).
    joints = np.full((count, 2, n), -1, dtype=np.int64)
    bodies = np.empty((count, 2), dtype=np.int64)
    grasps, gains = np.empty((count, 3, 4)), np.empty((count, 4, 3))
    laws = np.full(count, BUSHING_LAW, dtype=np.int64)
    for k, (arm, bushing) in enumerate(bushings.items()):
        model, frame_A, frame_C = models[arm], bushing.frameA(), bushing.frameC()
        for name in model.joint_names:
            joint = plant.GetJointByName(name, frame_A.model_instance())
            chain_index = model.plant.GetJointByName(name).velocity_start()
            joints[k, :, chain_index] = (joint.position_start(),
                                         plant.num_positions() + joint.velocity_start())
        X = np.empty((3, 4))
        chains[k].tool_pose(plant.GetPositions(default)[joints[k, 0]], X)
        if (frame_A.name() != model.tool_frame.name()
                or not np.allclose(X, frame_A.CalcPoseInWorld(default).GetAsMatrix34(),
                                   rtol=0.0, atol=1e-12)):
            raise ValueError(f"ForceTorqueSensors: {arm}'s bushing's frame A is not the tool "
                             f"frame of its model (base at {model.X_WB.translation()})")
        body = frame_C.body()
        if not (body.is_floating_base_body() and body.has_quaternion_dofs()):
            raise ValueError(f"ForceTorqueSensors: {arm}'s bushing's frame C is not fixed to a "
                             f"quaternion free body")
        bodies[k] = (body.floating_positions_start(),
                     plant.num_positions() + body.floating_velocities_start_in_v())
        grasps[k] = frame_C.GetFixedPoseInBodyFrame().GetAsMatrix34()
        if isinstance(bushing, HexapodSensor):
            laws[k] = HEXAPOD_LAW
            gains[k] = 0.0
            gains[k, HEXAPOD_CENTRE] = (bushing.centre_stiffness, bushing.centre_damping,
                                        bushing.offset)
            gains[k, HEXAPOD_OFFSET] = (bushing.offset_stiffness, bushing.offset_damping,
                                        HEXAPOD_FREE_LENGTH)
            continue
        gains[k] = (bushing.torque_stiffness_constants(), bushing.torque_damping_constants(),
                    bushing.force_stiffness_constants(), bushing.force_damping_constants())
    links = np.stack([_padded(chain.links, n) for chain in chains])
    ends = np.stack([chain.ends for chain in chains])
    return links, ends, joints, bodies, grasps, gains, laws


def _padded(links: np.ndarray, n: int) -> np.ndarray:
    """``links`` (an :class:`ArmChain`'s rows) with rows that do nothing up to ``n`` rows: an
    identity offset on either side of a joint held at 0, and no mass."""
    null = np.zeros(links.shape[1])
    for start in (R_PF, R_MB):
        null[start:start + 9] = np.eye(3).ravel()
    null[AXIS + 2] = 1.0
    return np.vstack([links] + [null] * (n - links.shape[0]))


@kernel
def sensor_readings(links, ends, joints, bodies, grasps, gains, laws, state, readings):
    """Every arm's [h_i; R_WA row-major] (:data:`READING_SIZE`) into ``readings[k]`` at the plant
    ``state`` ([q; v], as laid out by :func:`sensor_arrays`, whose arrays come first); returns
    (status, arm): SENSOR_OK, SENSOR_NOT_FINITE (a NaN or infinity in ``state``; nothing
    written) or SENSOR_GIMBAL_LOCK at that arm.

    Frame A (the tool frame): X_WA and V_WA = J q̇ from the arm's chain. Frame C: from its free
    body O's positions [quaternion wxyz; p_WO] and velocities [ω_WO; v_WO] (world; Drake's
    free-body layout), R_WC = R_WO R_OC, p_WC = p_WO + R_WO p_OC, ω_WC = ω_WO and
    v_WC = v_WO + ω_WO × R_WO p_OC.
    """
    for x in state:
        if not np.isfinite(x):
            return SENSOR_NOT_FINITE, -1
    count, n = joints.shape[0], joints.shape[2]
    q, qdot = np.empty(n), np.empty(n)
    X, J, bias = np.empty((3, 4)), np.empty((SPATIAL_SIZE, n)), np.empty(SPATIAL_SIZE)
    V_WA, V_WC = np.empty(SPATIAL_SIZE), np.empty(SPATIAL_SIZE)
    R_WO, R_WC, p_WC = np.empty((3, 3)), np.empty((3, 3)), np.empty(3)
    for k in range(count):
        for j in range(n):
            padded = joints[k, 0, j] < 0
            q[j] = 0.0 if padded else state[joints[k, 0, j]]
            qdot[j] = 0.0 if padded else state[joints[k, 1, j]]
        chain_kinematics(links[k], ends[k], q, qdot, X, J, bias)
        for i in range(SPATIAL_SIZE):
            V_WA[i] = 0.0
            for j in range(n):
                V_WA[i] += J[i, j] * qdot[j]
        # The body's positions [quaternion; p] and velocities [ω; v], as in its 13-vector state.
        positions, velocities = bodies[k, 0], bodies[k, 1]
        _rotation_of_quaternion(state[positions:positions + 4], R_WO)
        X_OC = grasps[k]
        for i in range(3):
            for j in range(3):
                R_WC[i, j] = (R_WO[i, 0] * X_OC[0, j] + R_WO[i, 1] * X_OC[1, j]
                              + R_WO[i, 2] * X_OC[2, j])
        offset = _times(R_WO, (X_OC[0, 3], X_OC[1, 3], X_OC[2, 3]))
        w_WO = _part(state, velocities)
        carried = _cross(w_WO, offset)
        for i in range(3):
            p_WC[i] = state[positions + BALL_P - BALL_Q + i] + offset[i]
            V_WC[DRAKE_ANG + i] = w_WO[i]
            V_WC[DRAKE_LIN + i] = state[velocities + BALL_V - BALL_W + i] + carried[i]
        R_WA = X[:, :3]
        if laws[k] == HEXAPOD_LAW:
            status = hexapod_wrench(R_WA, X[:, 3], V_WA, R_WC, p_WC, V_WC, gains[k],
                                    readings[k])
        else:
            status = bushing_wrench(R_WA, X[:, 3], V_WA, R_WC, p_WC, V_WC, gains[k],
                                    readings[k])
        if status != SENSOR_OK:
            return status, k
        for i in range(3):
            for j in range(3):
                readings[k, SPATIAL_SIZE + 3 * i + j] = R_WA[i, j]
    return SENSOR_OK, -1


@dc.dataclass(frozen=True)
class HexapodSensor:
    """A hand's 6-axis sensor on a discrete plant: the nine distance constraints of
    :func:`add_hexapod` between the tool frame A and the grasp frame C (module docstring)."""

    frame_A: Frame
    frame_C: Frame
    centre_stiffness: float   #: k_0 (N/m), each leg through the origins
    centre_damping: float     #: c_0 (N s/m)
    offset_stiffness: float   #: k_1 (N/m), each offset leg
    offset_damping: float     #: c_1 (N s/m)
    offset: float             #: L (m)

    def frameA(self) -> Frame:  # noqa: N802 (the bushing's method name, which the sensors read)
        return self.frame_A

    def frameC(self) -> Frame:  # noqa: N802
        return self.frame_C


def hexapod_legs(k_t: float, k_r: float, c_t: float, c_r: float) -> tuple[float, ...]:
    """(k_0, c_0, k_1, c_1, L) of a hexapod with translational stiffness and damping k_t, c_t and
    rotational k_r, c_r on every axis: L = max(:data:`HEXAPOD_MIN_OFFSET`, √(k_r / k_t)),
    k_1 = k_r / (2 L²), k_0 = k_t − 2 k_1, c_1 = c_r / (2 L²), c_0 = c_t − 2 c_1 (c_0 at least 0:
    a rotational damping beyond c_t L² comes with that much more translational damping)."""
    offset = max(HEXAPOD_MIN_OFFSET, float(np.sqrt(k_r / k_t)))
    k_1, c_1 = k_r / (2 * offset**2), c_r / (2 * offset**2)
    return max(0.0, k_t - 2 * k_1), max(0.0, c_t - 2 * c_1), k_1, c_1, offset


def add_hexapod(plant: MultibodyPlant, frame_A: Frame, frame_C: Frame, k_t: float, k_r: float,
                c_t: float, c_r: float) -> HexapodSensor:
    """Add to ``plant`` (not finalized) the legs of a hexapod sensor between ``frame_A`` (the
    tool frame) and ``frame_C`` (the grasp frame), with the stiffness and damping of
    :func:`hexapod_legs`; each a ``MultibodyPlant.AddDistanceConstraint``."""
    k_0, c_0, k_1, c_1, offset = hexapod_legs(k_t, k_r, c_t, c_r)
    X_A, X_C = frame_A.GetFixedPoseInBodyFrame(), frame_C.GetFixedPoseInBodyFrame()
    for k in range(3):
        e_k, e_j = np.eye(3)[k], np.eye(3)[(k + 1) % 3]
        for shift, stiffness, damping in ((0.0, k_0, c_0), (offset, k_1, c_1),
                                          (-offset, k_1, c_1)):
            if stiffness == 0.0 and damping == 0.0:
                continue
            plant.AddDistanceConstraint(
                frame_A.body(), X_A @ (shift * e_j), frame_C.body(),
                X_C @ (shift * e_j + HEXAPOD_FREE_LENGTH * e_k), HEXAPOD_FREE_LENGTH,
                stiffness, damping)
    return HexapodSensor(frame_A, frame_C, k_0, c_0, k_1, c_1, offset)


@kernel
def hexapod_wrench(R_WA, p_WA, V_WA, R_WC, p_WC, V_WC, gains, h):
    """h (h[:6], paper order [f; μ], world, about Ao): the wrench the legs of a
    :class:`HexapodSensor` exert on C, from the frames' poses and spatial velocities (as
    :func:`bushing_wrench`) and its ``gains`` (rows :data:`HEXAPOD_CENTRE`,
    :data:`HEXAPOD_OFFSET`). Each leg from P (on A) to Q (on C) pulls Q towards P with
    k (|PQ| − d_0) + c d|PQ|/dt."""
    offset, free = gains[HEXAPOD_CENTRE, 2], gains[HEXAPOD_OFFSET, 2]
    w_A, w_C = _part(V_WA, DRAKE_ANG), _part(V_WC, DRAKE_ANG)
    v_A, v_C = _part(V_WA, DRAKE_LIN), _part(V_WC, DRAKE_LIN)
    for i in range(SPATIAL_SIZE):
        h[i] = 0.0
    for k in range(3):
        j = (k + 1) % 3
        for leg in range(3):
            row = HEXAPOD_CENTRE if leg == 0 else HEXAPOD_OFFSET
            stiffness, damping = gains[row, 0], gains[row, 1]
            if stiffness == 0.0 and damping == 0.0:
                continue
            shift = 0.0 if leg == 0 else (offset if leg == 1 else -offset)
            p_AP = np.zeros(3)
            p_AP[j] = shift
            p_CQ = p_AP.copy()
            p_CQ[k] += free
            r_P, r_Q = _times(R_WA, p_AP), _times(R_WC, p_CQ)
            P, Q = _plus(p_WA[:3], r_P), _plus(p_WC[:3], r_Q)
            v_P, v_Q = _plus(v_A, _cross(w_A, r_P)), _plus(v_C, _cross(w_C, r_Q))
            d = _minus(Q, P)
            length = np.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            u = _scaled(1.0 / length, d)
            rate = u[0] * (v_Q[0] - v_P[0]) + u[1] * (v_Q[1] - v_P[1]) + u[2] * (v_Q[2] - v_P[2])
            pull = -(stiffness * (length - free) + damping * rate)
            f = _scaled(pull, u)
            m = _cross(_minus(Q, p_WA[:3]), f)
            for i in range(3):
                h[LIN + i] += f[i]
                h[ANG + i] += m[i]
    return SENSOR_OK


@kernel
def bushing_wrench(R_WA, p_WA, V_WA, R_WC, p_WC, V_WC, gains, h):
    """h (h[:6], paper order [f; μ], world, about Ao): the wrench a ``LinearBushingRollPitchYaw``
    between frames A and C exerts on C, which is −(its wrench on A), from the frames' poses
    (R_W·, p_W·) and spatial velocities V_W· (Drake's order [ω; v], of the frames' origins,
    world) and the bushing's ``gains`` (4 x 3, rows :data:`TORQUE_STIFFNESS` ...); returns
    SENSOR_OK or SENSOR_GIMBAL_LOCK (h not written). The law: the module docstring.
    """
    # C relative to A, in A: p = p_AoCo, w = ω_AC, v = v_ACo (the derivative of p in A).
    p_W = _minus(_part(p_WC, 0), _part(p_WA, 0))
    w_WA = _part(V_WA, DRAKE_ANG)
    p = _transposed_times(R_WA, p_W)
    w = _transposed_times(R_WA, _minus(_part(V_WC, DRAKE_ANG), w_WA))
    v = _transposed_times(R_WA, _minus(_minus(_part(V_WC, DRAKE_LIN),
                                              _part(V_WA, DRAKE_LIN)), _cross(w_WA, p_W)))
    R_AC = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            R_AC[i, j] = R_WA[0, i] * R_WC[0, j] + R_WA[1, i] * R_WC[1, j] + R_WA[2, i] * R_WC[2, j]
    # Torque: R_AC = Rz(yaw) Ry(pitch) Rx(roll); the rates from ω_AC in A; t = Nᵀ τ.
    pitch = np.arctan2(-R_AC[2, 0], np.sqrt(0.5 * (R_AC[0, 0] ** 2 + R_AC[1, 0] ** 2
                                                   + R_AC[2, 1] ** 2 + R_AC[2, 2] ** 2)))
    cos_pitch = np.cos(pitch)
    if abs(cos_pitch) < GIMBAL_LOCK_COS_PITCH:
        return SENSOR_GIMBAL_LOCK
    roll, yaw = np.arctan2(R_AC[2, 1], R_AC[2, 2]), np.arctan2(R_AC[1, 0], R_AC[0, 0])
    sin_pitch, cos_yaw, sin_yaw = np.sin(pitch), np.cos(yaw), np.sin(yaw)
    roll_rate = (cos_yaw * w[0] + sin_yaw * w[1]) / cos_pitch
    rates = (roll_rate, cos_yaw * w[1] - sin_yaw * w[0], sin_pitch * roll_rate + w[2])
    tau = _spring(gains[TORQUE_STIFFNESS], gains[TORQUE_DAMPING], (roll, pitch, yaw), rates)
    about = (tau[0] + sin_pitch * tau[2]) / cos_pitch
    t = (cos_yaw * about - sin_yaw * tau[1], sin_yaw * about + cos_yaw * tau[1], tau[2])
    # Force: B halfway (R_AB from half R_AC's turn, ω_AB = ½ ω_AC); p and its rate in B.
    R_AB = np.empty((3, 3))
    _rotation_of_quaternion(_half_turn_quaternion(R_AC), R_AB)
    xyz = _transposed_times(R_AB, p)
    xyz_rate = _transposed_times(R_AB, _minus(v, _cross(_scaled(0.5, w), p)))
    f = _times(R_AB, _spring(gains[FORCE_STIFFNESS], gains[FORCE_DAMPING], xyz, xyz_rate))
    # The wrench on C about Ao (f acts at Bo, ½ p from Ao), in world.
    f_W = _times(R_WA, f)
    m_W = _times(R_WA, _plus(t, _cross(_scaled(0.5, p), f)))
    for i in range(3):
        h[LIN + i] = f_W[i]
        h[ANG + i] = m_W[i]
    return SENSOR_OK


@kernel
def _rotation_of_quaternion(q, R):
    """R (3 x 3) of a nonzero quaternion q = (w, x, y, z), scaled by 2/|q|² as Drake's
    ``RotationMatrix(quaternion)`` does (the state's quaternion drifts off unit length)."""
    w, x, y, z = q[0], q[1], q[2], q[3]
    s = 2.0 / (w * w + x * x + y * y + z * z)
    R[0, 0] = 1.0 - s * (y * y + z * z)
    R[0, 1] = s * (x * y - w * z)
    R[0, 2] = s * (x * z + w * y)
    R[1, 0] = s * (x * y + w * z)
    R[1, 1] = 1.0 - s * (x * x + z * z)
    R[1, 2] = s * (y * z - w * x)
    R[2, 0] = s * (x * z - w * y)
    R[2, 1] = s * (y * z + w * x)
    R[2, 2] = 1.0 - s * (x * x + y * y)


@kernel
def _half_turn_quaternion(R):
    """The unit quaternion (w, x, y, z) of half the rotation R (the same axis, half the angle
    θ ∈ [0, π]): R's quaternion q (q0 = cos(θ/2) ≥ 0; from R's largest diagonal term or trace,
    accurate at any angle), then e0 = cos(θ/4) = √(½(1 + q0)), e = q_v / (2 e0)."""
    trace = R[0, 0] + R[1, 1] + R[2, 2]
    largest = max(trace, R[0, 0], R[1, 1], R[2, 2])
    if largest == trace:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = (0.25 * s, (R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s)
    elif largest == R[0, 0]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = ((R[2, 1] - R[1, 2]) / s, 0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s)
    elif largest == R[1, 1]:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] + R[1, 1] - R[2, 2])
        q = ((R[0, 2] - R[2, 0]) / s, (R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s)
    else:
        s = 2.0 * np.sqrt(1.0 - R[0, 0] - R[1, 1] + R[2, 2])
        q = ((R[1, 0] - R[0, 1]) / s, (R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s)
    sign = -1.0 if q[0] < 0.0 else 1.0
    e0 = np.sqrt(0.5 * (1.0 + sign * q[0]))
    return (e0, sign * q[1] / (2.0 * e0), sign * q[2] / (2.0 * e0), sign * q[3] / (2.0 * e0))


# The kernels' 3-vectors are tuples: numba keeps them in registers, where each numpy temporary
# costs a heap allocation (about 45 ns; bushing_wrench took 1.6 µs with arrays, 0.5 with tuples).

@kernel
def _part(vector, start):
    """vector[start:start + 3] as a tuple."""
    return (vector[start], vector[start + 1], vector[start + 2])


@kernel
def _minus(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@kernel
def _plus(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@kernel
def _scaled(s, a):
    return (s * a[0], s * a[1], s * a[2])


@kernel
def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@kernel
def _times(R, a):
    """R a."""
    return (R[0, 0] * a[0] + R[0, 1] * a[1] + R[0, 2] * a[2],
            R[1, 0] * a[0] + R[1, 1] * a[1] + R[1, 2] * a[2],
            R[2, 0] * a[0] + R[2, 1] * a[1] + R[2, 2] * a[2])


@kernel
def _transposed_times(R, a):
    """Rᵀ a."""
    return (R[0, 0] * a[0] + R[1, 0] * a[1] + R[2, 0] * a[2],
            R[0, 1] * a[0] + R[1, 1] * a[1] + R[2, 1] * a[2],
            R[0, 2] * a[0] + R[1, 2] * a[1] + R[2, 2] * a[2])


@kernel
def _spring(stiffness, damping, x, rate):
    """−(k ∘ x + d ∘ ẋ): a spring–damper per axis."""
    return (-(stiffness[0] * x[0] + damping[0] * rate[0]),
            -(stiffness[1] * x[1] + damping[1] * rate[1]),
            -(stiffness[2] * x[2] + damping[2] * rate[2]))
