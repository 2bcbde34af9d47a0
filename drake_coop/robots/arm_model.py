"""A controller's own model of one arm: kinematics and dynamics of the arm alone.

Each controller stage of the paper works with the model of *its* arm (eq. (3) without the object):
the inertia matrix M_i(q_i), the bias terms C_i(q_i, q̇_i) q̇_i, the gravity vector g_i(q_i), the
geometric Jacobian J_i(q_i) of eq. (1) and J̇_i q̇_i. :class:`ArmModel` computes them with a
:class:`~pydrake.multibody.plant.MultibodyPlant` that holds the arm only, welded at its base pose,
so every quantity is expressed in the world frame like the paper's.

Order convention: the paper orders twists [v; ω] and wrenches [f; μ]; Drake orders spatial vectors
[ω; v]. :meth:`ArmModel.jacobian` and :meth:`ArmModel.bias_acceleration` return the paper order
(converted by :mod:`drake_coop.math.spatial`), :meth:`ArmModel.spatial_jacobian` and
:meth:`ArmModel.spatial_bias_acceleration` Drake's (for the per-tick kernels, which convert
themselves).

Where the arm's state lives. A stage that needs the model in a simulation keeps a context of the
arm's plant as a *cache entry of its own context* (:meth:`ArmModel.declare_arm_context`, as Drake's
C++ ``InverseDynamics`` does), set from its ``arm_state`` input whenever that input changes, so
nothing is kept outside Drake's ``Context`` and the evaluation order of the stages does not
matter. Every query takes that context. Outside a simulation (inverse kinematics, tuning, tests)
:meth:`ArmModel.set_state` sets the model's own offline context, which the queries use when
given none.
"""

import functools
import threading

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, MultibodyForces, SpatialInertia
from pydrake.systems.framework import CacheEntry, InputPort, LeafSystem, ValueProducer

from drake_coop.errors import NonFiniteSignalError
from drake_coop.math.spatial import jacobian_to_paper, to_paper
from drake_coop.models import ARM_DESCRIPTIONS, DEFAULT_ARM, ArmDescription, HandMount
from drake_coop.robots.descriptions import add_arm


class ArmModel:
    """The model of one arm welded at ``X_WB`` under ``gravity`` (m/s², along −z_w); every query
    takes a context of :attr:`plant`.

    In a LeafSystem, :meth:`declare_arm_context` gives the context; offline, :meth:`set_state`
    sets the model's own, which a query uses when given ``context=None``.
    """

    def __init__(self, X_WB: RigidTransform, gravity: float = 9.81, torque_limits=None,
                 link_mass_scale: float = 1.0, description: ArmDescription | None = None,
                 hand: HandMount | None = None):
        """``torque_limits`` (N m, one per joint) replace the model file's; ``link_mass_scale``
        multiplies every link's mass and inertia (a model that is wrong about the arm, for
        :mod:`drake_coop.config.faults`); ``description`` is the arm's model file and frames
        (a row of :data:`drake_coop.models.ARM_DESCRIPTIONS`; the default arm if None);
        ``hand`` the sensor and hand on its flange, if it has one (the default mount if None)."""
        description = ARM_DESCRIPTIONS[DEFAULT_ARM] if description is None else description
        self.description = description
        self.hand = hand
        self.plant = MultibodyPlant(time_step=0.0)
        # The cell's gravity, not Drake's default: g_i(q_i) of a model under 9.81 m/s² left the
        # arms 17 mm low under 20 m/s².
        self.plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -gravity])
        instance = add_arm(self.plant, description, X_WB, hand=hand)
        self.plant.Finalize()
        self.instance = instance
        self.X_WB = RigidTransform(X_WB)
        self.tool_frame = self.plant.GetFrameByName(description.tool_frame, instance)
        #: A context with the model's parameters that nothing changes: what every context of
        #: this model starts as (the link masses are parameters of a context, not defaults).
        self._pristine = self.plant.CreateDefaultContext()
        if link_mass_scale != 1.0:
            for index in self.plant.GetBodyIndices(instance):
                body = self.plant.get_body(index)
                M = body.default_spatial_inertia()
                body.SetSpatialInertiaInBodyFrame(self._pristine, SpatialInertia(
                    M.get_mass() * link_mass_scale, M.get_com(), M.get_unit_inertia()))
        #: The offline context (:meth:`set_state`); stages never use it.
        self.context = self._pristine.Clone()
        self.num_joints = self.plant.num_positions()
        self.position_lower_limits = self.plant.GetPositionLowerLimits()
        self.position_upper_limits = self.plant.GetPositionUpperLimits()
        self.velocity_limits = self.plant.GetVelocityUpperLimits()
        self.torque_limits = (self.plant.GetEffortUpperLimits() if torque_limits is None
                              else np.asarray(torque_limits, dtype=float).copy())
        self.joint_names = [
            self.plant.get_joint(index).name() for index in self.plant.GetJointIndices(instance)
            if self.plant.get_joint(index).num_positions() == 1
        ]
        #: The chain's points, base to flange: the base frame, each joint's frame on its child
        #: link (the joint's centre), the tool frame (:meth:`chain_points`).
        self.chain_frames = [
            ("base", self.plant.GetFrameByName(description.base_frame, instance)),
            *[(f"joint {self.plant.get_joint(index).name()!r}",
               self.plant.get_joint(index).frame_on_child())
              for index in self.plant.GetJointIndices(instance)
              if self.plant.get_joint(index).num_positions() == 1],
            ("hand", self.tool_frame)]
        self._world = self.plant.world_frame()
        self._origin = np.zeros(3)
        self._no_forces = MultibodyForces(self.plant)

    @functools.cached_property
    def chain(self):
        """This arm as a :class:`~drake_coop.robots.arm_chain.ArmChain` (its parameters, link-mass
        errors included: the compiled recursions the control tick uses); one per model, shared by
        the stages (its kernels keep nothing between calls)."""
        from drake_coop.robots.arm_chain import ArmChain

        return ArmChain(self, self._pristine)

    def set_state(self, q: np.ndarray, v: np.ndarray | None = None) -> None:
        """Set the joint positions q_i (and velocities q̇_i) of the offline context.

        With ``v`` omitted the velocities stay as they were. Raises
        :class:`~drake_coop.errors.NonFiniteSignalError` on NaN or infinity (Drake would abort
        the process), ValueError on a wrong number of entries.
        """
        q = np.asarray(q, dtype=float)
        v = None if v is None else np.asarray(v, dtype=float)
        if q.shape != (self.num_joints,) or (v is not None and v.shape != (self.num_joints,)):
            raise ValueError(f"arm model at base {self.X_WB.translation()}: q and v must have "
                             f"{self.num_joints} entries each; got q = {q}, v = {v}")
        if not np.isfinite(q).all() or (v is not None and not np.isfinite(v).all()):
            raise NonFiniteSignalError(f"arm model at base {self.X_WB.translation()}: "
                                       f"non-finite joint state q = {q}, v = {v}")
        self.plant.SetPositions(self.context, q)
        if v is not None:
            self.plant.SetVelocities(self.context, v)

    def chain_points(self, context=None) -> list[tuple[str, np.ndarray]]:
        """(name, position in world) of each of :attr:`chain_frames` at ``context`` (default: the
        offline one): the polyline the arm's links lie along."""
        context = self.context if context is None else context
        return [(name, frame.CalcPoseInWorld(context).translation())
                for name, frame in self.chain_frames]

    def declare_arm_context(self, system: LeafSystem, state: InputPort,
                            positions_only: bool = False) -> CacheEntry:
        """Declare in ``system`` a cache entry holding a context of this arm's plant at the state
        on ``state`` ([q_i; q̇_i], 2n), recomputed only when that input changes; its ``Eval``
        raises :class:`~drake_coop.errors.NonFiniteSignalError` (naming ``system`` and the time)
        on a non-finite state. With ``positions_only`` only q_i is set (the velocities stay 0).
        """
        n = self.num_joints
        plant = self.plant

        def calc(context, value):
            x = state.Eval(context)
            if not np.isfinite(x).all():
                raise NonFiniteSignalError(
                    f"{system.get_name()} at t = {context.get_time():.6g} s: non-finite arm "
                    f"state {x}")
            if positions_only:
                plant.SetPositions(value.get_mutable_value(), x[:n])
            else:
                plant.SetPositionsAndVelocities(value.get_mutable_value(), x)

        return system.DeclareCacheEntry(
            description=f"arm plant context at {state.get_name()}",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(self._pristine.Clone()), calc=calc),
            prerequisites_of_calc={state.ticket()})

    def _at(self, context):
        return self.context if context is None else context

    def tool_pose_matrix(self, context=None) -> np.ndarray:
        """X_WE as a 3 x 4 array [R_i | x_it] (one call: the per-tick path)."""
        return self.tool_frame.CalcPoseInWorld(self._at(context)).GetAsMatrix34()

    def spatial_jacobian(self, context=None) -> np.ndarray:
        """J_i in Drake's order: [ω_i; v_i] = J q̇_i (6 x n; :meth:`jacobian` is the paper's)."""
        return self.plant.CalcJacobianSpatialVelocity(
            self._at(context), JacobianWrtVariable.kV, self.tool_frame, self._origin,
            self._world, self._world)

    def spatial_bias_acceleration(self, context=None) -> np.ndarray:
        """J̇_i q̇_i in Drake's order [α; a] (6; :meth:`bias_acceleration` is the paper's)."""
        return self.plant.CalcBiasSpatialAcceleration(
            self._at(context), JacobianWrtVariable.kV, self.tool_frame, self._origin,
            self._world, self._world).get_coeffs()

    def generalized_gravity_forces(self, context=None) -> np.ndarray:
        """τ_g = −g_i(q_i), Drake's generalized gravity forces (6; the per-tick path)."""
        return self.plant.CalcGravityGeneralizedForces(self._at(context))

    def tool_rotation(self, context=None) -> np.ndarray:
        """R_i: the end-effector frame's orientation in world (3 x 3)."""
        return self.tool_frame.CalcRotationMatrixInWorld(self._at(context)).matrix()

    def tool_pose(self, context=None) -> RigidTransform:
        """X_WE: the end-effector (tool) frame's pose in world; x_it and R_i of the paper."""
        return self.tool_frame.CalcPoseInWorld(self._at(context))

    def jacobian(self, context=None) -> np.ndarray:
        """J_i, eq. (1): [v_i; ω_i] = J_i q̇_i for the tool frame origin, world frame (6 x n)."""
        return jacobian_to_paper(self.spatial_jacobian(context))

    def bias_acceleration(self, context=None) -> np.ndarray:
        """J̇_i q̇_i in paper order [a; α] for the tool frame origin, world frame (6,)."""
        return to_paper(self.spatial_bias_acceleration(context))  # from Drake's [α; a]

    def inertial_torques(self, joint_acceleration: np.ndarray, context=None) -> np.ndarray:
        """M_i q̈_i + C_i q̇_i for the given q̈_i, in one recursive Newton–Euler pass (n)."""
        return self.plant.CalcInverseDynamics(self._at(context), joint_acceleration,
                                              self._no_forces)

    def mass_matrix(self, context=None) -> np.ndarray:
        """M_i(q_i), the arm's joint-space inertia matrix (n x n)."""
        return self.plant.CalcMassMatrix(self._at(context))

    def bias_torques(self, context=None) -> np.ndarray:
        """C_i(q_i, q̇_i) q̇_i, the Coriolis and centrifugal torques (n)."""
        return self.plant.CalcBiasTerm(self._at(context))

    def gravity_torques(self, context=None) -> np.ndarray:
        """g_i(q_i) of eq. (3): the joint torques that balance gravity (n)."""
        return -self.generalized_gravity_forces(context)

    def cartesian_inertia(self, context=None) -> np.ndarray:
        """D_i = (J_i M_i⁻¹ J_iᵀ)⁻¹, the inertia felt at the end-effector, eq. (22)."""
        J = self.jacobian(context)
        return np.linalg.inv(J @ np.linalg.solve(self.mass_matrix(context), J.T))


_built = threading.local()


def shared_arm_model(X_WB: RigidTransform, gravity: float = 9.81, torque_limits=None,
                     link_mass_scale: float = 1.0,
                     description: ArmDescription | None = None,
                     hand: HandMount | None = None) -> ArmModel:
    """The :class:`ArmModel` of these arguments, built once per thread and then shared.

    Parsing the arm's model file costs about 50 ms, twice per cell (the truth and, with model
    errors, the belief), and every run of a process (notebooks, compare, sweep workers) builds
    the same arms again. A model is immutable but for its offline context, which every caller
    sets (:meth:`ArmModel.set_state`) right before it queries it; stages keep their own
    contexts. One cache per thread, so that no two threads share an offline context.
    """
    limits = None if torque_limits is None else tuple(float(x) for x in torque_limits)
    description = ARM_DESCRIPTIONS[DEFAULT_ARM] if description is None else description
    key = (tuple(RigidTransform(X_WB).GetAsMatrix34().ravel()), float(gravity), limits,
           float(link_mass_scale), description, hand)
    cache = getattr(_built, "models", None)
    if cache is None:
        cache = _built.models = {}
    if key not in cache:
        cache[key] = ArmModel(RigidTransform(X_WB), gravity, torque_limits, link_mass_scale,
                              description, hand)
    return cache[key]
