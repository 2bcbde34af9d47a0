"""The 6-axis force/torque sensor through which a hand holds the object (the tight grasp).

In the plant, each hand's tool frame E and the ball's grasp frame G are joined by a stiff
``LinearBushingRollPitchYaw``: that spring–damper *is* the sensor element, and its force is what
the sensor measures. :class:`ForceTorqueSensor` reads it and reports

    h_i = [f_i; μ_i] — the wrench that end-effector i exerts on the object,

the paper's sign (eqs. (3) and (5): the arm feels −h_i, the object +h_i), in the paper's order
(force first), expressed in the world frame, with the moment taken about the tool frame origin
(the sensor's own origin, the point whose velocity J_i maps q̇_i to). It is exactly the bushing's
wrench on the hand, negated, so the feed-forward J_iᵀ h_i of eq. (6) cancels the load the sensor
puts on the arm.
"""


import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import LinearBushingRollPitchYaw
from pydrake.systems.framework import LeafSystem

from drake_coop.errors import NonFiniteSignalError
from drake_coop.jit import NOT_FINITE, UNCHANGED, WRONG_SIZE, kernel, store_state


class ForceTorqueSensor(LeafSystem):
    """Measures the wrench h_i a hand exerts on the object through its grasp sensor.

    .. pydrake_system::

        name: ForceTorqueSensor
        input_ports:
        - plant_state
        output_ports:
        - measured_wrench

    ``plant_state`` is the full state of the cooperative plant; ``measured_wrench`` is h_i (6),
    [f; μ] in world, about the tool frame origin. The sensor evaluates the bushing on a scratch
    context of ``plant`` (default parameters); the sensors of one plant can share one
    :class:`PlantScratch`, so that the plant's kinematics are computed once per state for all.
    """

    def __init__(self, plant: MultibodyPlant, bushing: LinearBushingRollPitchYaw,
                 scratch: "PlantScratch | None" = None):
        super().__init__()
        self._bushing = bushing
        self._frame = bushing.frameA()
        self._scratch = scratch or PlantScratch(plant)
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self.DeclareVectorOutputPort(
            "measured_wrench", 6, self._calc_wrench,
            prerequisites_of_calc={self._state.ticket()},
        )

    def _calc_wrench(self, context, output):
        state = self._state.Eval(context)
        scratch = self._scratch.context_at(state)
        if scratch is None:
            raise NonFiniteSignalError(
                f"{self.get_name()}: the plant state is not finite at "
                f"t = {context.get_time():.6g} s (the simulation diverged before this read)"
            )
        _measured_wrench(self._frame.CalcRotationMatrixInWorld(scratch).matrix(),
                         self._bushing.CalcBushingSpatialForceOnFrameA(scratch).get_coeffs(),
                         output.get_mutable_value())


@kernel
def _measured_wrench(R_WA, F_A_A, wrench):
    """h_i = −[R_WA f; R_WA τ] from the bushing's spatial force [τ; f] on the hand, in A."""
    for i in range(3):
        wrench[i] = -(R_WA[i, 0] * F_A_A[3] + R_WA[i, 1] * F_A_A[4] + R_WA[i, 2] * F_A_A[5])
        wrench[3 + i] = -(R_WA[i, 0] * F_A_A[0] + R_WA[i, 1] * F_A_A[1] + R_WA[i, 2] * F_A_A[2])


class PlantScratch:
    """A scratch context of a plant, set to a given state only when that state changes."""

    def __init__(self, plant: MultibodyPlant):
        self._plant = plant
        self._context = plant.CreateDefaultContext()
        self._state = plant.GetPositionsAndVelocities(self._context)
        self._keep = np.empty(0)

    def context_at(self, state: np.ndarray):
        """The scratch context holding ``state`` (the plant's full [q; v]); None if ``state`` is
        not finite."""
        change = store_state(self._state, self._state.shape[0], state, self._keep)
        if change == NOT_FINITE:
            return None
        if change == WRONG_SIZE:
            raise ValueError(f"a plant state has {self._state.shape[0]} entries; got {state}")
        if change != UNCHANGED:
            self._plant.SetPositionsAndVelocities(self._context, self._state)
        return self._context
