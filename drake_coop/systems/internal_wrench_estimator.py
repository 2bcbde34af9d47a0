"""The internal wrench estimator: measured wrenches h -> internal wrenches h_I (section II-C).

h_I = (I − (J_oᵀ)^# J_oᵀ) h with the object Jacobian J_o(p) of the *actual* grasp geometry: the
virtual sticks p_i = R_i p_i^E from each end-effector's actual orientation R_i (forward
kinematics of the arm's own model, :meth:`~drake_coop.robots.arm_chain.ArmChain.tool_pose`) and the
constant stick p_i^E from the end-effector to the object's centre in the end-effector frame
(:func:`drake_coop.math.cooperative_kinematics.split_wrenches`).
It also reports h_o = J_oᵀ h, the net wrench the grasp exerts on the object.
"""

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_coop.errors import NonFiniteSignalError
from drake_coop.math.cooperative_kinematics import split_wrenches_into
from drake_coop.math.jit import kernel
from drake_coop.math.so3 import rotate
from drake_coop.math.spatial import SPATIAL_SIZE
from drake_coop.robots.arm_model import ArmModel


class InternalWrenchEstimator(LeafSystem):
    """Splits the measured wrenches of all arms and reports each arm's internal part.

    .. pydrake_system::

        name: InternalWrenchEstimator
        input_ports:
        - arm1_state
        - arm1_measured_wrench
        - ...
        - armN_measured_wrench
        output_ports:
        - wrench_split

    ``wrench_split`` is [h_I1; …; h_In; h_o] (6n + 6): each arm's internal wrench h_Ii
    ([f; μ], world), then h_o = J_oᵀ h, the net wrench the grasp exerts on the object about its
    centre. (The builder splits it with a C++ ``Demultiplexer``, so that handing each arm its part
    costs no Python.) ``arms`` maps each arm's name to (its ArmModel, X_OE: its grasp in the
    object frame).
    """

    def __init__(self, arms: dict[str, tuple[ArmModel, RigidTransform]],
                 name: str = "internal_wrench_estimator"):
        super().__init__()
        self.set_name(name)
        self._chains = [model.chain for model, _ in arms.values()]
        self._joints = [model.num_joints for model, _ in arms.values()]
        # p_i^E: from the end-effector's origin to the object's, in the end-effector frame.
        self._sticks_E = np.array([X_OE.inverse().translation() for _, X_OE in arms.values()])
        self._states, self._wrenches = [], []
        for arm, (model, _) in arms.items():
            self._states.append(self.DeclareVectorInputPort(f"{arm}_state", 2 * model.num_joints))
            self._wrenches.append(self.DeclareVectorInputPort(f"{arm}_measured_wrench",
                                                              SPATIAL_SIZE))
        count = len(arms)
        self._count = count
        self._rotations = np.empty((count, 3, 3))
        self._pose = np.empty((3, 4))
        self._sticks = np.empty((count, 3))
        self._h = np.empty(SPATIAL_SIZE * count)
        self._motion_inducing = np.empty(SPATIAL_SIZE * count)
        self.DeclareVectorOutputPort(
            "wrench_split", BasicVector(SPATIAL_SIZE * (count + 1)), self._calc_split,
            prerequisites_of_calc={self.all_input_ports_ticket()},
        )

    def _calc_split(self, context, output):
        for i, (chain, n, state, wrench) in enumerate(
                zip(self._chains, self._joints, self._states, self._wrenches, strict=True)):
            q = state.Eval(context)[:n]
            if not np.isfinite(q).all():
                raise NonFiniteSignalError(
                    f"{self.get_name()} at t = {context.get_time():.6g} s: non-finite arm "
                    f"state {q}")
            chain.tool_pose(q, self._pose)
            self._rotations[i] = self._pose[:, :3]
            self._h[SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)] = wrench.Eval(context)
        _estimate(self._h, self._rotations, self._sticks_E, self._sticks, self._motion_inducing,
                  output.get_mutable_value())


def internal_wrenches_of(arms: dict[str, tuple[ArmModel, RigidTransform]],
                         states: list[np.ndarray], wrenches: list[np.ndarray]) -> np.ndarray:
    """The estimator's law on N samples, outside a simulation: h_I of every arm (N, 6n).

    ``arms`` as for :class:`InternalWrenchEstimator`; ``states[i]`` (N, 2n_i) and
    ``wrenches[i]`` (N, 6) are arm i's logged [q_i; q̇_i] and h_i. The same computation as the
    system's, so it gives the same numbers for the same samples.
    """
    models = [model for model, _ in arms.values()]
    chains = [model.chain for model in models]
    pose = np.empty((3, 4))
    sticks_E = np.array([X_OE.inverse().translation() for _, X_OE in arms.values()])
    count, samples = len(models), len(states[0])
    rotations, sticks = np.empty((count, 3, 3)), np.empty((count, 3))
    size = SPATIAL_SIZE * count
    h, motion_inducing, split = np.empty(size), np.empty(size), np.empty(size + SPATIAL_SIZE)
    internal = np.empty((samples, size))
    for k in range(samples):
        for i, model in enumerate(models):
            chains[i].tool_pose(np.ascontiguousarray(states[i][k, :model.num_joints]), pose)
            rotations[i] = pose[:, :3]
            h[SPATIAL_SIZE * i:SPATIAL_SIZE * (i + 1)] = wrenches[i][k]
        _estimate(h, rotations, sticks_E, sticks, motion_inducing, split)
        internal[k] = split[:size]
    return internal


@kernel
def _estimate(wrenches, rotations, sticks_E, sticks, motion_inducing, split):
    """split = [h_I; h_o] from the wrenches h, the end-effector rotations R_i and the sticks
    p_i^E (p_i = R_i p_i^E is written into ``sticks``)."""
    count = sticks.shape[0]
    for i in range(count):
        sticks[i] = rotate(rotations[i], sticks_E[i])
    size = SPATIAL_SIZE * count
    split_wrenches_into(wrenches, sticks, motion_inducing, split[:size], split[size:])
