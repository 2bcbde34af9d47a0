"""The shared machinery of the two impedance stages: a frame that follows a leader.

Both impedances of the paper integrate a *follower* motion (x_ir behind x_id, eq. (12); x_od behind
x_oc, eq. (16)) under D ë + B ė + S e = w (:mod:`drake_coop.math.impedance`). ``ImpedanceStage``
holds the follower's pose and twist as discrete state, outputs them with the acceleration the law
gives at the current inputs (direct feed-through, so the next stage sees no extra tick of delay),
and advances them once per period by a semi-implicit Euler step. A subclass says what leads
(:meth:`leader_vector`) and what wrench drives the error (:meth:`wrench`).

D, B, S are a numeric parameter of the stage's context (108 entries: D, B, S row-major), so a
built diagram is re-tuned by :meth:`ImpedanceStage.set_impedance` on its context; D⁻¹ is a cache
entry computed from it.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import (
    BasicVector,
    LeafSystem,
    NumericParameterIndex,
    ValueProducer,
)

from drake_coop.math.impedance import (
    ERRORS_SIZE,
    LAW_OK,
    follower_law,
    integrate_follower,
    law_failure,
)
from drake_coop.math.jit import kernel
from drake_coop.math.signals import (
    ACCELERATION,
    FOLLOWER_STATE_NAMES,
    FOLLOWER_STATE_SIZE,
    MOTION_R,
    MOTION_SIZE,
    POSITION,
    ROTATION,
    TWIST,
    unpack_motion,
)

#: The follower state: [p (3); R (9, row-major); twist (6)], the first 18 entries of a motion.
STATE_SIZE = FOLLOWER_STATE_SIZE


class ImpedanceStage(LeafSystem):
    """A follower motion integrated under D ë + B ė + S e = w behind a leader (a base class).

    The state is [p (3); R (9, row-major); twist (6)]; the output port ``output_name`` carries the
    follower's motion (24, :mod:`drake_coop.math.signals`) with its acceleration. A subclass defines
    ``leader_vector(context)`` -> the leader's motion 24-vector and
    ``wrench(context, leader, state)`` -> w (6), given that vector and the follower state.
    """

    def __init__(self, *, inertia, damping, stiffness, initial_motion: np.ndarray,
                 period: float, output_name: str):
        super().__init__()
        self._impedance = ImpedanceParameter(self, inertia=inertia, damping=damping,
                                             stiffness=stiffness)
        self._period = period
        self._state_index = self.DeclareDiscreteState(
            np.array(initial_motion, dtype=float)[:STATE_SIZE])
        self._errors = np.empty(ERRORS_SIZE)
        self._follower_output = self.DeclareVectorOutputPort(
            output_name, BasicVector(MOTION_SIZE), self._calc_follower,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.xd_ticket(),
                                   self.all_parameters_ticket()},
        )
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)

    def rotation_states(self) -> list[tuple]:
        """Where the state holds a rotation matrix: [(discrete state group, first entry)], R
        (9, row-major); :func:`drake_coop.stability.multipliers.closed_loop_multipliers` perturbs it
        on SO(3)."""
        return [(self._state_index, MOTION_R)]

    def state_names(self) -> dict[int, tuple[str, ...]]:
        """The name of each entry of each discrete state group
        (:meth:`drake_coop.stability.multipliers.PeriodMap.coordinate_names`)."""
        return {int(self._state_index): FOLLOWER_STATE_NAMES}

    def impedance(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D, B, S) of the law in ``context`` (6 x 6 each)."""
        return self._impedance.get(context)

    def set_impedance(self, context, *, inertia, damping, stiffness) -> None:
        """Set D, B, S of the law (6 x 6 each) in this stage's ``context``."""
        self._impedance.set(context, inertia=inertia, damping=damping, stiffness=stiffness)

    def set_follower(self, context, motion: np.ndarray) -> None:
        """Set the follower's pose and twist in ``context`` to those of ``motion`` (24)."""
        context.get_mutable_discrete_state(self._state_index).SetFromVector(
            np.asarray(motion, dtype=float)[:STATE_SIZE])

    def follower_state(self, context):
        """The follower's (p, R, twist) at ``context``."""
        p, R, twist, _ = unpack_motion(self._state(context))
        return p, R, twist

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._state_index).get_value()

    def _calc_follower(self, context, output):
        state = self._state(context)
        leader = self.leader_vector(context)
        inverse_inertia, damping, stiffness = self._impedance.law(context)
        status = follower_motion(leader, state, inverse_inertia, damping,
                                 stiffness, self.wrench(context, leader, state),
                                 output.get_mutable_value(), self._errors)
        if status != LAW_OK:
            error = law_failure(status, leader[ROTATION], state[ROTATION])
            raise type(error)(
                f"{self.get_name()} at t = {context.get_time():.6g} s: {error}") from error

    def _update(self, context, discrete_state):
        acceleration = self._follower_output.Eval(context)[ACCELERATION]
        integrate_follower(self._state(context), acceleration, self._period,
                           discrete_state.get_mutable_vector(self._state_index).get_mutable_value())


class ImpedanceParameter:
    """D, B, S of an impedance law as one numeric parameter of a system's context (108 entries,
    row-major), and (D⁻¹, B, S) as a cache entry computed from it: the one place the impedance
    stages and the object impedance keep their matrices."""

    def __init__(self, system: LeafSystem, *, inertia, damping, stiffness):
        np.linalg.inv(inertia)  # LinAlgError when built rather than at the first tick
        self.index = system.DeclareNumericParameter(BasicVector(_pack(inertia, damping,
                                                                       stiffness)))
        self._law = system.DeclareCacheEntry(
            description="D⁻¹, B, S of the impedance law",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make((np.eye(6), np.eye(6), np.eye(6))),
                calc=self._calc_law),
            prerequisites_of_calc={
                system.numeric_parameter_ticket(NumericParameterIndex(self.index))})

    def ticket(self):
        """The dependency ticket of (D⁻¹, B, S)."""
        return self._law.ticket()

    def get(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D, B, S) in ``context`` (6 x 6 each, copies)."""
        values = context.get_numeric_parameter(self.index).get_value()
        return tuple(values[36 * k:36 * k + 36].reshape(6, 6).copy() for k in range(3))

    def set(self, context, *, inertia, damping, stiffness) -> None:
        """Set D, B, S (6 x 6 each) in ``context``."""
        np.linalg.inv(inertia)  # LinAlgError now rather than at the next tick
        context.get_mutable_numeric_parameter(self.index).SetFromVector(
            _pack(inertia, damping, stiffness))

    def law(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(D⁻¹, B, S) in ``context`` (the cache entry; do not modify)."""
        return self._law.Eval(context)

    def _calc_law(self, context, value) -> None:
        inertia, damping, stiffness = self.get(context)
        value.set_value((np.linalg.inv(inertia), damping, stiffness))


def _pack(inertia, damping, stiffness) -> np.ndarray:
    matrices = [np.asarray(m, dtype=float) for m in (inertia, damping, stiffness)]
    for matrix in matrices:
        if matrix.shape != (6, 6):
            raise ValueError(f"an impedance matrix must be 6 x 6; got shape {matrix.shape}")
    return np.concatenate([matrix.reshape(36) for matrix in matrices])


@kernel
def follower_motion(leader, state, inverse_inertia, damping, stiffness, wrench, out, errors):
    """:func:`~drake_coop.math.impedance.follower_law` on a follower state (18): writes the
    follower's motion (24: the state, then its acceleration) into ``out``; returns the law's
    status."""
    rotation = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            rotation[i, j] = state[MOTION_R + 3 * i + j]
    out[:STATE_SIZE] = state
    return follower_law(leader, state[POSITION], rotation, state[TWIST], inverse_inertia,
                        damping, stiffness, wrench, out[ACCELERATION], errors)
