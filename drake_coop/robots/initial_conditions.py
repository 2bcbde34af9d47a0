"""A consistent start: joint positions that hold the ball at its desired pose, at rest.

From the ball's desired initial pose X_WO and each grasp frame X_OG_i, every hand's tool frame must
be at X_WE_i = X_WO X_OG_i. :func:`solve_arm_inverse_kinematics` finds the joint positions by
Newton's method on the arm's own Drake model (exact to machine precision, so a stiff grasp starts
without spurious wrench), seeded by the configured guess that selects the posture; it fails with
an error naming the arm if the pose is out of reach, violates joint limits or is singular.

The ball then hangs in its sensors: :func:`preloaded_ball_pose` moves it by the small static
deflection δ under its weight, δ = K_o⁻¹ w_g with K_o = Σ J_oiᵀ K_i J_oi the grasp stiffness seen
by the ball (eq. (2)), so that at t = 0 the sensors already carry the ball and the measured
wrenches equal its weight shared between the arms.

A held state may also carry a squeeze (``grasp_wrenches``: what each hand pushes on the ball):
each hand then stands where its sensor is compressed by f_i / k_t and turned by μ_i / k_r from
its grasp pose (:func:`loaded_grasp_pose`), so the sensors measure the squeeze the controller
commands. The closed loop's squeeze modes need that load to show (docs/stability.md).
"""

import dataclasses as dc
import itertools

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix

from drake_coop.config.plant import ConfigError, PlantConfig, grasp_frame_pose, initial_guess
from drake_coop.math.cooperative_kinematics import object_jacobian
from drake_coop.math.spatial import ANGULAR, LINEAR
from drake_coop.robots.arm_model import ArmModel

#: Largest accepted condition number of an arm's Jacobian at its initial configuration.
MAX_JACOBIAN_CONDITION = 200.0
#: Newton iterations end when the pose error (m and rad combined) is below this.
IK_TOLERANCE = 1e-12
#: How far (rad) inside its position limits every joint must start: 3 degrees.
JOINT_LIMIT_MARGIN = np.radians(3.0)


class UnreachableGraspError(ConfigError):
    """An arm cannot hold its grasp: out of reach, beyond its joint limits, or singular."""


def solve_arm_inverse_kinematics(
    arm: ArmModel, X_WE: RigidTransform, q_guess: np.ndarray, label: str,
    max_iterations: int = 100,
) -> np.ndarray:
    """Joint positions q with tool pose X_WE, by Newton's method from ``q_guess``.

    The step solves J Δq = e for the pose error e = [p_WE − p; θk] (θk the angle/axis of
    R_WE Rᵀ) in the least-squares sense, limited to 0.5 rad per iteration. A redundant arm's
    step also moves in the null space of J towards ``q_guess`` brought inside the joint limits
    by :data:`JOINT_LIMIT_MARGIN` (the posture the guess asks for, within the limits). The result
    must keep that margin from every position limit. ``label`` names the arm in errors.
    """
    q = np.array(q_guess, dtype=float)
    lower, upper = arm.position_lower_limits, arm.position_upper_limits
    margin = np.minimum(JOINT_LIMIT_MARGIN, 0.25 * (upper - lower))
    target = np.clip(q, lower + margin, upper - margin)
    redundant = arm.num_joints > 6
    error = np.full(6, np.inf)
    for _ in range(max_iterations):
        arm.set_state(q)
        X = arm.tool_pose()
        angle_axis = AngleAxis((X_WE.rotation() @ X.rotation().inverse()).matrix())
        error = np.concatenate(
            (X_WE.translation() - X.translation(), angle_axis.angle() * angle_axis.axis())
        )
        J = arm.jacobian()
        posture = (0.5 * (np.eye(arm.num_joints) - np.linalg.pinv(J) @ J) @ (target - q)
                   if redundant else np.zeros(arm.num_joints))
        if np.linalg.norm(error) < IK_TOLERANCE and np.linalg.norm(posture) < IK_TOLERANCE:
            break
        step = np.linalg.lstsq(J, error, rcond=None)[0] + posture
        size = np.linalg.norm(step)
        q += step * min(1.0, 0.5 / size) if size > 0 else 0.0
    else:
        raise UnreachableGraspError(
            f"{label}: no joint positions reach the grasp pose (position "
            f"{np.round(X_WE.translation(), 4).tolist()} m); the closest found misses by "
            f"{np.linalg.norm(error[LINEAR]):.3g} m and {np.linalg.norm(error[ANGULAR]):.3g} rad — "
            f"move the arm's base_pose, the grasp_point or ball.initial_pose, or change "
            f"initial_guess_deg"
        )
    # The joints are revolute: each into (-pi, pi], then by whole turns nearest the guess
    # (within a range wider than a turn, as a UR5's).
    q = np.arctan2(np.sin(q), np.cos(q))
    q += 2 * np.pi * np.round((target - q) / (2 * np.pi))
    outside = (q < lower + margin) | (q > upper - margin)
    if np.any(outside):
        index = int(np.argmax(outside))
        joint = arm.joint_names[index]
        raise UnreachableGraspError(
            f"{label}: the grasp needs joint {joint!r} at {np.degrees(q[index]):.1f} deg, outside "
            f"its limits [{np.degrees(lower[index]):.1f}, {np.degrees(upper[index]):.1f}] deg "
            f"less a margin of {np.degrees(margin[index]):.1f} deg — move the arm's base_pose "
            f"or the grasp, or change initial_guess_deg"
        )
    arm.set_state(q)
    condition = np.linalg.cond(arm.jacobian())
    if condition > MAX_JACOBIAN_CONDITION:
        raise UnreachableGraspError(
            f"{label}: the grasp configuration is (near) singular: cond(J) = {condition:.3g}, "
            f"allowed <= {MAX_JACOBIAN_CONDITION:g}"
        )
    return q


def grasp_stiffness_on_object(config: PlantConfig, sticks: np.ndarray) -> np.ndarray:
    """K_o = Σ J_oiᵀ K_i J_oi: the 6 x 6 stiffness of all sensors seen by the ball (paper order).

    Each sensor's stiffness K_i = diag(k_t I, k_r I) is isotropic, hence the same in every frame.
    """
    grasp = config.grasp
    K = np.diag([grasp.translational_stiffness] * 3 + [grasp.rotational_stiffness] * 3)
    return sum(object_jacobian(p).T @ K @ object_jacobian(p) for p in sticks)


def preloaded_ball_pose(config: PlantConfig, X_WO: RigidTransform) -> RigidTransform:
    """The ball's pose when its weight deflects the sensors from the grasp pose X_WO."""
    X_OGs = [grasp_frame_pose(arm) for arm in config.arms]
    sticks = np.array([X_WO.translation() - (X_WO @ X_OG).translation() for X_OG in X_OGs])
    weight = np.array([0.0, 0.0, -config.ball.mass * config.gravity, 0.0, 0.0, 0.0])
    deflection = np.linalg.solve(grasp_stiffness_on_object(config, sticks), weight)
    turn = deflection[ANGULAR]
    rotation = RotationMatrix(AngleAxis(np.linalg.norm(turn), _unit(turn)))
    return RigidTransform(rotation @ X_WO.rotation(), X_WO.translation() + deflection[LINEAR])


def _unit(v: np.ndarray) -> np.ndarray:
    norm = np.linalg.norm(v)
    return v / norm if norm > 0 else np.array([1.0, 0.0, 0.0])


@dc.dataclass
class InitialState:
    """Joint positions of every arm and the (preloaded) ball pose: the cell at rest at t = 0."""

    arm_positions: list[np.ndarray]
    ball_pose: RigidTransform


def loaded_grasp_pose(X_WE: RigidTransform, wrench, config: PlantConfig) -> RigidTransform:
    """The hand's tool pose when its sensor carries ``wrench`` (h_i = [f; μ] in world, what the
    hand exerts on the ball) and the ball stands where the unloaded grasp pose X_WE puts it:
    moved by f / k_t and turned by μ / k_r (the sensor's springs, linearized)."""
    wrench = np.asarray(wrench, dtype=float)
    grasp = config.grasp
    turn = wrench[ANGULAR] / grasp.rotational_stiffness
    rotation = RotationMatrix(AngleAxis(np.linalg.norm(turn), _unit(turn)))
    return RigidTransform(rotation @ X_WE.rotation(),
                          X_WE.translation() + wrench[LINEAR] / grasp.translational_stiffness)


def require_clear(arm: ArmModel, q: np.ndarray, config: PlantConfig, X_WO: RigidTransform,
                  label: str) -> None:
    """The arm at joint positions ``q`` clear of the surface and of the ball at X_WO:
    :class:`UnreachableGraspError` naming the arm (``label``), the point and the distance
    otherwise. The links lie along the polyline of :meth:`ArmModel.chain_points` (base, joint
    centres, hand): each point at or above the surface's plane, and each segment but the last
    (the hand's, which ends on the ball) at least the ball's radius from its centre. The arms
    have no collision geometry in the cell, so a cell that breaks this would run."""
    arm.set_state(q)
    points = arm.chain_points()
    height = config.environment.height
    for name, point in points:
        if point[2] < height - SURFACE_CLEARANCE:
            raise UnreachableGraspError(
                f"{label}: its {name} is {height - point[2]:.3g} m below the surface "
                f"(plant.environment.height = {height:g} m); the arm would pass through it")
    centre, radius = X_WO.translation(), config.ball.radius
    for (_, a), (name, b) in itertools.pairwise(points[:-1]):
        distance = _segment_distance(centre, a, b)
        if distance < radius - SURFACE_CLEARANCE:
            raise UnreachableGraspError(
                f"{label}: its link to the {name} passes {radius - distance:.3g} m inside the "
                f"ball (plant.ball.radius = {radius:g} m)")


#: How far (m) a chain point may lie below the surface or inside the ball: round-off only.
SURFACE_CLEARANCE = 1e-9


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    """The distance from ``p`` to the segment from ``a`` to ``b``."""
    ab = b - a
    length = float(ab @ ab)
    t = 0.0 if length == 0.0 else min(1.0, max(0.0, float((p - a) @ ab) / length))
    return float(np.linalg.norm(p - (a + t * ab)))


def solve_initial_state(
    config: PlantConfig, arm_models: list[ArmModel], X_WO: RigidTransform | None = None,
    grasp_wrenches=None,
) -> InitialState:
    """The consistent initial state for the ball at X_WO (default: ``config.ball.initial_pose``);
    with ``grasp_wrenches`` (one h_i per arm) the sensors also carry those
    (:func:`loaded_grasp_pose`)."""
    if X_WO is None:
        X_WO = config.ball.initial_pose.GetDeterministicValue()
    positions = []
    for i, (arm_config, arm) in enumerate(zip(config.arms, arm_models, strict=True)):
        X_WE = X_WO @ grasp_frame_pose(arm_config)
        if grasp_wrenches is not None:
            X_WE = loaded_grasp_pose(X_WE, grasp_wrenches[i], config)
        label = f"arms[{i}] ({arm_config.name!r})"
        positions.append(solve_arm_inverse_kinematics(
            arm, X_WE, initial_guess(config, arm_config), label=label))
        require_clear(arm, positions[-1], config, X_WO, label)
    state = InitialState(positions, preloaded_ball_pose(config, X_WO))
    _require_holding_torques(config, arm_models, positions, X_WO)
    return state


def _require_holding_torques(config: PlantConfig, arm_models: list[ArmModel], positions,
                             X_WO: RigidTransform) -> None:
    """Each arm's torque to hold itself and its share of the ball at rest, τ = g_i + J_iᵀ h_i
    with h_i the weight m g / n lifted at the ball's centre, within its torque limits;
    :class:`UnreachableGraspError` naming the arm and the joint otherwise (a drive that cannot
    hold the start cannot run the task)."""
    share = config.ball.mass * config.gravity / len(arm_models)
    for i, (arm_config, arm, q) in enumerate(zip(config.arms, arm_models, positions,
                                                 strict=True)):
        arm.set_state(q, np.zeros(arm.num_joints))
        lever = X_WO.translation() - arm.tool_pose().translation()  # tool origin -> centre
        force = np.array([0.0, 0.0, share])
        wrench = np.concatenate((force, np.cross(lever, force)))
        torque = arm.gravity_torques() + arm.jacobian().T @ wrench
        limits = arm.torque_limits
        joint = int(np.argmax(np.abs(torque) / limits))
        if abs(torque[joint]) > limits[joint]:
            raise UnreachableGraspError(
                f"plant.arms[{i}].torque_limits_Nm[{joint}] = {limits[joint]:g}: holding the "
                f"ball at the start needs {abs(torque[joint]):.3g} N m at joint {joint + 1} of "
                f"{arm_config.name!r}")
