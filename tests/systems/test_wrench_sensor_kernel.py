"""ForceTorqueSensors' compiled bushing law against Drake's own LinearBushingRollPitchYaw.

The sensors evaluate the bushings' law themselves (:func:`drake_coop.systems.wrench_sensor.
bushing_wrench`, from the arms' compiled kinematics and the ball's state); Drake's
``CalcBushingSpatialForceOnFrameA`` and ``CalcRotationMatrixInWorld`` on the real cell plant are
the oracle, at random states far from and near the paper's.

The tolerance: h is the difference of two positions about 1 m from the world origin, whose
rounding (2e-16 m) the grasp's 2.5e5 N/m multiplies: about 5e-11 N separates any two correct
evaluations (two forward kinematics round differently), whatever the wrench.
"""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix

from drake_coop.errors import NonFiniteSignalError
from drake_coop.math.spatial import to_paper
from drake_coop.systems.wrench_sensor import (
    GIMBAL_LOCK_COS_PITCH,
    SENSOR_GIMBAL_LOCK,
    SENSOR_OK,
    bushing_wrench,
)

ROUNDING_N = 1e-10  # N or N m (see the module docstring)


def drake_reading(arm, plant_context):
    """(h_i, R_WA row-major) by Drake: −R_WA × the bushing's spatial force on A, paper order."""
    R_WA = arm.bushing.frameA().CalcRotationMatrixInWorld(plant_context).matrix()
    F_A = arm.bushing.CalcBushingSpatialForceOnFrameA(plant_context).get_coeffs()  # [τ; f] in A
    return -to_paper(np.concatenate([R_WA @ F_A[:3], R_WA @ F_A[3:]])), R_WA.reshape(-1)


def sensor_reading(cell, arm, context):
    sensors_context = cell.sensors.GetMyContextFromRoot(context)
    return (cell.sensors.GetOutputPort(f"{arm.name}_measured_wrench").Eval(sensors_context),
            cell.sensors.GetOutputPort(f"{arm.name}_sensor_rotation").Eval(sensors_context))


def turned(quaternion_wxyz, axis, angle):
    """The quaternion (wxyz) of Rot(axis, angle) R(quaternion): turned about ``axis`` in world."""
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    turn = Quaternion(np.concatenate([[np.cos(angle / 2)], np.sin(angle / 2) * axis]))
    return turn.multiply(Quaternion(quaternion_wxyz)).wxyz()


# Regimes: (joint noise rad, ball turn rad, ball shift m, velocity noise): near the paper's
# states (deflections of micrometres, h ~ 10 N), and far (large relative rotations and rates).
REGIMES = {"paper": (1e-4, 1e-4, 1e-5, 0.01), "moderate": (0.05, 0.05, 1e-3, 0.5),
           "large": (0.5, np.radians(30.0), 0.02, 2.0)}


@pytest.mark.parametrize("regime", list(REGIMES))
def test_readings_are_drakes_bushing_wrench_at_random_states(paper_plant, regime):
    """At 60 random states per regime (joint angles, the ball's pose with a quaternion off unit
    length, every velocity) every h_i is Drake's to ROUNDING_N (plus 1e-15 relative, for the
    1e5 N of the large deflections) and every R_WA to 1e-14."""
    diagram, cell = paper_plant
    plant, ball = cell.plant, cell.ball
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    q0 = plant.GetPositions(plant_context).copy()
    start = ball.floating_positions_start()
    quaternion, position = slice(start, start + 4), slice(start + 4, start + 7)
    arm_joints = np.setdiff1d(np.arange(plant.num_positions()), np.arange(start, start + 7))
    joint_noise, turn, shift, speed = REGIMES[regime]
    rng = np.random.default_rng(list(REGIMES).index(regime))
    scale = 0.0
    for _ in range(60):
        q = q0.copy()
        q[arm_joints] += rng.normal(scale=joint_noise, size=len(arm_joints))
        q[quaternion] = turned(q0[quaternion], rng.normal(size=3), turn * rng.uniform())
        q[quaternion] *= 1.0 + rng.normal(scale=1e-6)
        q[position] += rng.normal(scale=shift, size=3)
        plant.SetPositions(plant_context, q)
        plant.SetVelocities(plant_context, rng.normal(scale=speed, size=plant.num_velocities()))
        for arm in cell.arms:
            h, R = sensor_reading(cell, arm, context)
            h_drake, R_drake = drake_reading(arm, plant_context)
            np.testing.assert_allclose(h, h_drake, rtol=0.0,
                                       atol=ROUNDING_N + 1e-15 * np.abs(h_drake).max())
            np.testing.assert_allclose(R, R_drake, rtol=0.0, atol=1e-14)
            scale = max(scale, np.abs(h_drake).max())
    assert scale > {"paper": 1.0, "moderate": 1e3, "large": 1e4}[regime]  # the wrenches are real


def test_gimbal_lock_raises_like_drakes_bushing(paper_plant):
    """The ball turned 90° about a hand's tool y axis puts that bushing's pitch at gimbal lock:
    Drake raises, and so do the sensors (a RuntimeError naming the arm)."""
    diagram, cell = paper_plant
    plant, ball = cell.plant, cell.ball
    context = diagram.CreateDefaultContext()
    plant_context = plant.GetMyMutableContextFromRoot(context)
    arm = cell.arms[0]
    y_A = arm.bushing.frameA().CalcRotationMatrixInWorld(plant_context).matrix()[:, 1]
    q = plant.GetPositions(plant_context).copy()
    start = ball.floating_positions_start()
    q[start:start + 4] = turned(q[start:start + 4], y_A, np.pi / 2)
    plant.SetPositions(plant_context, q)
    with pytest.raises(RuntimeError, match="gimbal"):
        drake_reading(arm, plant_context)
    with pytest.raises(RuntimeError, match=f"{arm.name}.*gimbal lock"):
        sensor_reading(cell, arm, context)


def test_a_non_finite_state_is_reported_with_the_time(paper_plant):
    """(Drake's plant refuses a NaN state, so the sensors' input is fixed to one.)"""
    _, cell = paper_plant
    sensors = cell.sensors
    context = sensors.CreateDefaultContext()
    context.SetTime(0.25)
    state = cell.plant.GetPositionsAndVelocities(cell.plant.CreateDefaultContext())
    state[-1] = np.nan
    sensors.get_input_port().FixValue(context, state)
    with pytest.raises(NonFiniteSignalError, match=r"not finite at t = 0\.25 s"):
        sensors.GetOutputPort(f"{cell.arms[0].name}_measured_wrench").Eval(context)


def _wrench(R_WA, p_WA, V_WA, R_WC, p_WC, V_WC, gains):
    h = np.full(6, np.nan)
    assert bushing_wrench(R_WA, p_WA, V_WA, R_WC, p_WC, V_WC, gains, h) == SENSOR_OK
    return h


def test_bushing_wrench_by_hand():
    """Without a plant: C displaced along A's x is pulled back by k_f x (and its moment about
    Ao vanishes, f ∥ p); C turned about A's z by θ (origins together) feels −k_t θ about z,
    spinning at ω −d_t ω, sliding at v along z −d_f v, and all in world through R_WA."""
    gains = np.array([[3.0, 4.0, 5.0], [0.3, 0.4, 0.5], [300.0, 400.0, 500.0],
                      [30.0, 40.0, 50.0]])
    R_WA = RotationMatrix.MakeZRotation(0.7).matrix()
    p_WA, still = np.array([0.1, 0.2, 0.3]), np.zeros(6)
    x = 1e-3
    h = _wrench(R_WA, p_WA, still, R_WA, p_WA + R_WA @ [x, 0.0, 0.0], still, gains)
    np.testing.assert_allclose(h, np.concatenate([R_WA @ [-300.0 * x, 0.0, 0.0], np.zeros(3)]),
                               atol=1e-15)
    theta = 0.2
    R_WC = R_WA @ RotationMatrix.MakeZRotation(theta).matrix()
    h = _wrench(R_WA, p_WA, still, R_WC, p_WA, still, gains)
    np.testing.assert_allclose(h, np.concatenate([np.zeros(3), R_WA @ [0.0, 0.0, -5.0 * theta]]),
                               atol=1e-15)
    moving = np.concatenate([R_WA @ [0.0, 0.0, 2.0], R_WA @ [0.0, 0.0, 0.1]])  # [ω; v], world
    h = _wrench(R_WA, p_WA, still, R_WA, p_WA, moving, gains)
    np.testing.assert_allclose(h, np.concatenate([R_WA @ [0.0, 0.0, -50.0 * 0.1],
                                                  R_WA @ [0.0, 0.0, -0.5 * 2.0]]), atol=1e-15)


def test_bushing_wrench_reports_gimbal_lock():
    R_C = RotationMatrix.MakeYRotation(np.pi / 2 - 0.5 * GIMBAL_LOCK_COS_PITCH).matrix()
    h = np.zeros(6)
    assert bushing_wrench(np.eye(3), np.zeros(3), np.zeros(6), R_C, np.zeros(3), np.zeros(6),
                          np.ones((4, 3)), h) == SENSOR_GIMBAL_LOCK
