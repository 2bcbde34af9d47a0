"""The commanded task: x_oc(t), the desired internal wrenches and the commanded contact wrench.

The object moves from its initial pose X_WO,0 along a straight line to its final position and
turns about a fixed world axis k by θ, both on one motion profile s(t) (any trajectory from 0 to
1; the scenario's is the quintic of :func:`drake_coop.math.trajectories.quintic_profile`, arriving
at ``task.touchdown_speed``, minimum jerk when that is 0):

    p(t) = p_0 + s (p_1 − p_0),   R(t) = exp(s θ Λ(k)) R_0,
    v = ṡ Δp,  ω = ṡ θ k,  a = s̈ Δp,  α = s̈ θ k.

The squeeze is a total internal force F: each of the n hands pushes F/n towards the object's
centre along its virtual stick, projected onto the internal subspace null(J_oᵀ) of the commanded
grasp geometry (for symmetric grasps, as the paper's, the projection changes nothing). The
commanded contact force f_c pushes the object into the environment along −n. Both ramp on their
own profiles (the scenario's: minimum jerk).
"""

import bisect

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem
from pydrake.trajectories import PiecewisePolynomial

from drake_coop.math.cooperative_kinematics import split_wrenches_into
from drake_coop.math.impedance import turn_rotation
from drake_coop.math.jit import kernel
from drake_coop.math.signals import (
    MOTION_A,
    MOTION_ALPHA,
    MOTION_P,
    MOTION_SIZE,
    MOTION_V,
    MOTION_W,
    ROTATION,
)
from drake_coop.math.so3 import rotate_by_motion
from drake_coop.math.spatial import ANG, LIN, LINEAR, SPATIAL_SIZE

#: The task's numeric parameter: p_0 (3), R_0 (9, row-major), Δp (3), θk (3), the squeeze per
#: hand (N), the contact force (N).
TASK_P0, TASK_R0, TASK_DISPLACEMENT, TASK_ROTATION = (slice(0, 3), slice(3, 12), slice(12, 15),
                                                      slice(15, 18))
TASK_SQUEEZE, TASK_CONTACT, TASK_SIZE = 18, 19, 20


def _declare_task_ports(system: LeafSystem, grasps: dict[str, RigidTransform],
                        contact_normal) -> None:
    """The three output ports every commanded task has (``commanded_motion``,
    ``desired_internal_wrenches``, ``commanded_contact_wrench``, computed by ``system``'s
    ``_calc_motion``, ``_calc_internal``, ``_calc_contact`` from its time and parameters), and
    what the squeeze's split needs: the surface normal n, the grasp points p_OE and the work
    space of :func:`~drake_coop.math.cooperative_kinematics.split_wrenches_into`."""
    count = len(grasps)
    system._normal = np.asarray(contact_normal, dtype=float)
    system._p_OE = np.array([X_OE.translation() for X_OE in grasps.values()])
    system._sticks = np.empty((count, 3))
    # the squeeze, its motion-inducing part, h_o: split_wrenches_into's work space
    system._squeeze_buffer = np.empty(2 * SPATIAL_SIZE * count + SPATIAL_SIZE)
    timed = {system.time_ticket(), system.all_parameters_ticket()}
    system._commanded = system.DeclareVectorOutputPort(
        "commanded_motion", BasicVector(MOTION_SIZE), system._calc_motion,
        prerequisites_of_calc=timed)
    system._internal = system.DeclareVectorOutputPort(
        "desired_internal_wrenches", BasicVector(SPATIAL_SIZE * count), system._calc_internal,
        prerequisites_of_calc=timed | {system._commanded.cache_entry().ticket()})
    system.DeclareVectorOutputPort(
        "commanded_contact_wrench", BasicVector(SPATIAL_SIZE), system._calc_contact,
        prerequisites_of_calc=timed)


class CommandedTask(LeafSystem):
    """Time -> x_oc, h_Iid for every arm, and h_ext,c.

    .. pydrake_system::

        name: CommandedTask
        output_ports:
        - commanded_motion
        - desired_internal_wrenches
        - commanded_contact_wrench

    ``desired_internal_wrenches`` stacks h_Iid of every arm (6n, [f; μ], world).
    ``grasps`` maps arm names to X_OE (grasp in the object frame). ``motion_profile``,
    ``squeeze_profile``, ``contact_profile``: s(t) trajectories from 0 to 1 (their first and
    second derivatives are the commanded rates: a profile must hold 1 at rest after its end, as
    :func:`drake_coop.math.trajectories.quintic_profile` does).
    """

    def __init__(self, X_WO_start: RigidTransform, final_position, rotation_axis,
                 rotation_angle: float, motion_profile: PiecewisePolynomial,
                 grasps: dict[str, RigidTransform], squeeze_force: float,
                 squeeze_profile: PiecewisePolynomial, contact_normal, contact_force: float,
                 contact_profile: PiecewisePolynomial, name: str = "commanded_task"):
        super().__init__()
        self.set_name(name)
        p0 = X_WO_start.translation()
        axis = np.asarray(rotation_axis, dtype=float)
        # The task's numbers are a numeric parameter of the context (TASK_SIZE entries, laid out
        # as the TASK_* slices): :meth:`hold_at` turns a built task into a hold at another pose.
        self._task = self.DeclareNumericParameter(BasicVector(np.concatenate((
            p0, X_WO_start.rotation().matrix().reshape(9),  # R_0 row-major
            np.asarray(final_position, dtype=float) - p0,
            rotation_angle * axis / np.linalg.norm(axis),
            [squeeze_force / len(grasps), contact_force]))))
        self._motion = motion_profile
        self._motion_rate = motion_profile.MakeDerivative(1)
        self._motion_acceleration = motion_profile.MakeDerivative(2)
        self._squeeze = squeeze_profile
        self._contact = contact_profile
        _declare_task_ports(self, grasps, contact_normal)

    def hold_at(self, context, X_WO: RigidTransform, squeeze: bool = False,
                contact: bool = False) -> None:
        """Make this task, in ``context``, a hold at X_WO: no motion, and no squeeze and no
        contact force, or with ``squeeze`` and ``contact`` the task's own (on their profiles, at
        the context's time); for :func:`drake_coop.stability.holds.held_radius`."""
        parameter = context.get_mutable_numeric_parameter(self._task)
        task = np.zeros(TASK_SIZE)
        task[TASK_P0] = X_WO.translation()
        task[TASK_R0] = X_WO.rotation().matrix().reshape(9)
        if squeeze:
            task[TASK_SQUEEZE] = parameter.GetAtIndex(TASK_SQUEEZE)
        if contact:
            task[TASK_CONTACT] = parameter.GetAtIndex(TASK_CONTACT)
        parameter.SetFromVector(task)

    def set_forces(self, context, squeeze_force: float, contact_force: float) -> None:
        """Set, in ``context``, the total internal force (N, shared equally by the grasps) and the
        contact force (N) the task commands at the ends of their ramps: what a built task takes
        from its context (:data:`drake_coop.diagrams.scenario_diagram.CONTEXT_FIELDS`)."""
        parameter = context.get_mutable_numeric_parameter(self._task)
        parameter.SetAtIndex(TASK_SQUEEZE, squeeze_force / len(self._p_OE))
        parameter.SetAtIndex(TASK_CONTACT, contact_force)

    def _task_vector(self, context) -> np.ndarray:
        return context.get_numeric_parameter(self._task).get_value()

    def _write_motion(self, task, t: float, out: np.ndarray) -> None:
        _commanded_motion(task[TASK_P0], task[TASK_R0], task[TASK_DISPLACEMENT],
                          task[TASK_ROTATION], self._motion.value(t)[0, 0],
                          self._motion_rate.value(t)[0, 0],
                          self._motion_acceleration.value(t)[0, 0], out)

    def _calc_motion(self, context, output):
        self._write_motion(self._task_vector(context), context.get_time(),
                           output.get_mutable_value())

    def _calc_internal(self, context, output):
        t = context.get_time()
        _squeeze_wrenches(self._p_OE, self._commanded.Eval(context),
                          self._task_vector(context)[TASK_SQUEEZE] * self._squeeze.value(t)[0, 0],
                          self._sticks,
                          self._squeeze_buffer, output.get_mutable_value())

    def _calc_contact(self, context, output):
        wrench = output.get_mutable_value()
        wrench[:] = 0.0
        wrench[LINEAR] = (-self._task_vector(context)[TASK_CONTACT]
                          * self._contact.value(context.get_time())[0, 0] * self._normal)


@kernel
def _commanded_motion(p0, R0, displacement, rotation, s, s_dot, s_ddot, out):
    """x_oc = (p_0 + s Δp, exp(s θ Λ(k)) R_0, ṡ [Δp; θk], s̈ [Δp; θk]) into ``out`` (24);
    R_0 as 9 entries, row-major."""
    turn_rotation(s * rotation[0], s * rotation[1], s * rotation[2], R0, out[ROTATION])
    for i in range(3):
        out[MOTION_P + i] = p0[i] + s * displacement[i]
        out[MOTION_V + i] = s_dot * displacement[i]
        out[MOTION_W + i] = s_dot * rotation[i]
        out[MOTION_A + i] = s_ddot * displacement[i]
        out[MOTION_ALPHA + i] = s_ddot * rotation[i]


@kernel
def _squeeze_wrenches(p_OE, motion, magnitude, sticks, buffer, out):
    """h_Iid of every hand into ``out`` (6n): ``magnitude`` N along each virtual stick
    p_i = −R_oc p_OE_i (towards the object's centre), projected onto null(J_oᵀ)."""
    count = p_OE.shape[0]
    size = SPATIAL_SIZE * count  # of the stacked wrenches
    for e in range(count):
        sticks[e] = -rotate_by_motion(motion, p_OE[e])
        norm = 0.0
        for i in range(3):
            norm += sticks[e, i] ** 2
        norm = np.sqrt(norm)
        for i in range(3):
            buffer[SPATIAL_SIZE * e + LIN + i] = magnitude * sticks[e, i] / norm
            buffer[SPATIAL_SIZE * e + ANG + i] = 0.0
    # For symmetric grasps (the paper's) the squeeze is internal already; else keep that part.
    split_wrenches_into(buffer[:size], sticks, buffer[size:2 * size], out, buffer[2 * size:])


#: A segment's part of :class:`SegmentedTask`'s numeric parameter: p_start (3), R_start (9,
#: row-major), Δp (3), θk (3).
SEGMENT_SIZE = 18
#: A force ramp's part: the level at its start and at its end (per hand for the squeeze, N).
RAMP_SIZE = 2


class SegmentedTask(LeafSystem):
    """Time -> x_oc, h_Iid for every arm, and h_ext,c, for a task of segments
    (:mod:`drake_coop.config.segments`).

    .. pydrake_system::

        name: SegmentedTask
        output_ports:
        - commanded_motion
        - desired_internal_wrenches
        - commanded_contact_wrench

    In segment k, [t_k, t_k+1) (the last one holds on after its end), the object moves as in
    :class:`CommandedTask` from that segment's start pose: p = p_k + s_k Δp_k, R = exp(s_k θk_k)
    R_k, on the segment's profile s_k (``motion_profiles[k]``, from 0 to 1). The squeeze per hand
    and the contact force each follow their ramps (``squeeze_ramps``, ``contact_ramps``: lists
    of (start time, profile, level at start, level at end), levels in N, the squeeze's the total
    internal force): the value is a + (b − a) r(t) of the last ramp started by t (before the
    first ramp, the first ramp's, i.e. its start level), and exactly 0 once a ramp to 0 has
    ended (so that no round-off presses an object lifted off). ``grasps``, ``contact_normal`` as for
    :class:`CommandedTask`. The pose and the levels are the context's numeric parameter
    (:meth:`hold_at`).
    """

    def __init__(self, segment_starts, segment_poses, motion_profiles,
                 grasps: dict[str, RigidTransform], squeeze_ramps, contact_normal,
                 contact_ramps, name: str = "commanded_task"):
        super().__init__()
        self.set_name(name)
        count = len(grasps)
        self._starts = [float(start) for start in segment_starts]
        poses = []
        for p_start, R_start, dp, rotation in segment_poses:
            poses += [np.asarray(p_start, dtype=float), np.asarray(R_start).reshape(9),
                      np.asarray(dp, dtype=float), np.asarray(rotation, dtype=float)]
        self._segments = len(segment_starts)
        self._squeeze_count, self._contact_count = len(squeeze_ramps), len(contact_ramps)
        levels = [[a / count, b / count] for _, _, a, b in squeeze_ramps]
        levels += [[a, b] for _, _, a, b in contact_ramps]
        self._task = self.DeclareNumericParameter(BasicVector(np.concatenate(
            poses + [np.asarray(level, dtype=float) for level in levels])))
        self._profiles = [(profile, profile.MakeDerivative(1), profile.MakeDerivative(2))
                          for profile in motion_profiles]
        self._squeeze_ramps = ([float(start) for start, *_ in squeeze_ramps],
                               [profile for _, profile, *_ in squeeze_ramps])
        self._contact_ramps = ([float(start) for start, *_ in contact_ramps],
                               [profile for _, profile, *_ in contact_ramps])
        _declare_task_ports(self, grasps, contact_normal)

    def hold_at(self, context, X_WO: RigidTransform, squeeze: bool = False,
                contact: bool = False) -> None:
        """Make this task, in ``context``, a hold at X_WO (as :meth:`CommandedTask.hold_at`):
        every segment at X_WO without motion, the squeeze and the contact force zero or, with
        ``squeeze`` and ``contact``, the task's own."""
        parameter = context.get_mutable_numeric_parameter(self._task)
        task = parameter.get_value().copy()
        for k in range(self._segments):
            part = task[SEGMENT_SIZE * k:SEGMENT_SIZE * (k + 1)]
            part[:] = 0.0
            part[0:3] = X_WO.translation()
            part[3:12] = X_WO.rotation().matrix().reshape(9)
        levels = SEGMENT_SIZE * self._segments
        squeeze_end = levels + RAMP_SIZE * self._squeeze_count
        if not squeeze:
            task[levels:squeeze_end] = 0.0
        if not contact:
            task[squeeze_end:] = 0.0
        parameter.SetFromVector(task)

    def _segment(self, t: float) -> int:
        return max(bisect.bisect_right(self._starts, t) - 1, 0)

    def _calc_motion(self, context, output):
        t = context.get_time()
        k = self._segment(t)
        task = context.get_numeric_parameter(self._task).get_value()
        part = task[SEGMENT_SIZE * k:SEGMENT_SIZE * (k + 1)]
        profile, rate, acceleration = self._profiles[k]
        _commanded_motion(part[0:3], part[3:12], part[12:15], part[15:18],
                          profile.value(t)[0, 0], rate.value(t)[0, 0],
                          acceleration.value(t)[0, 0], output.get_mutable_value())

    def _level(self, context, ramps, offset: int) -> float:
        starts, profiles = ramps
        if not starts:
            return 0.0
        t = context.get_time()
        k = max(bisect.bisect_right(starts, t) - 1, 0)
        task = context.get_numeric_parameter(self._task).get_value()
        a, b = task[offset + RAMP_SIZE * k:offset + RAMP_SIZE * (k + 1)]
        if b == 0.0 and t >= profiles[k].end_time():
            return 0.0  # a ramp to zero ends at zero, not at its polynomial's round-off
        return a + (b - a) * profiles[k].value(t)[0, 0]

    def _calc_internal(self, context, output):
        magnitude = self._level(context, self._squeeze_ramps, SEGMENT_SIZE * self._segments)
        _squeeze_wrenches(self._p_OE, self._commanded.Eval(context), magnitude, self._sticks,
                          self._squeeze_buffer, output.get_mutable_value())

    def _calc_contact(self, context, output):
        offset = SEGMENT_SIZE * self._segments + RAMP_SIZE * self._squeeze_count
        wrench = output.get_mutable_value()
        wrench[:] = 0.0
        wrench[LINEAR] = -self._level(context, self._contact_ramps, offset) * self._normal
