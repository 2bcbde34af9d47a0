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
"""


import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import LinearBushingRollPitchYaw
from pydrake.systems.framework import LeafSystem, ValueProducer

from drake_coop.errors import NonFiniteSignalError
from drake_coop.jit import kernel
from drake_coop.spatial import ANG, DRAKE_ANG, DRAKE_LIN, LIN, SPATIAL_SIZE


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
    its sensor's bushing); ``<arm>_sensor_rotation`` is R_WA of the sensor's frame (the hand's
    tool frame; 9, row-major), for faults that act in the sensor's frame. The plant's context at
    the input state is a cache entry of this system's context (its prerequisite: the input), so
    the plant's kinematics are computed once per state for all sensors, and nothing is kept
    outside Drake's ``Context``. The bushings are evaluated with the plant's *default* parameters
    (the scenario's): a parameter changed in a diagram context's plant
    (``SetForceStiffnessConstants``, a randomized mass) is not seen by the sensors, which cannot
    read another system's context; change the plant config instead.
    """

    def __init__(self, plant: MultibodyPlant, bushings: dict[str, LinearBushingRollPitchYaw],
                 name: str = "force_torque_sensors"):
        super().__init__()
        self.set_name(name)
        self._plant = plant
        self._state = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._plant_context = self.DeclareCacheEntry(
            description="the plant's context at the input state",
            value_producer=ValueProducer(
                allocate=lambda: AbstractValue.Make(plant.CreateDefaultContext()),
                calc=self._calc_plant_context),
            prerequisites_of_calc={self._state.ticket()})
        for arm, bushing in bushings.items():
            self.DeclareVectorOutputPort(
                f"{arm}_measured_wrench", SPATIAL_SIZE,
                lambda context, output, bushing=bushing: self._calc_wrench(bushing, context,
                                                                           output),
                prerequisites_of_calc={self._plant_context.ticket()})
            self.DeclareVectorOutputPort(
                f"{arm}_sensor_rotation", 9,
                lambda context, output, bushing=bushing: output.SetFromVector(
                    bushing.frameA().CalcRotationMatrixInWorld(
                        self._plant_context.Eval(context)).matrix().reshape(-1)),
                prerequisites_of_calc={self._plant_context.ticket()})

    def _calc_plant_context(self, context, value) -> None:
        state = self._state.Eval(context)
        if not np.isfinite(state).all():  # Drake would abort on a NaN state
            raise NonFiniteSignalError(
                f"{self.get_name()}: the plant state is not finite at "
                f"t = {context.get_time():.6g} s (the simulation diverged before this read)")
        self._plant.SetPositionsAndVelocities(value.get_mutable_value(), state)

    def _calc_wrench(self, bushing, context, output) -> None:
        plant_context = self._plant_context.Eval(context)
        _measured_wrench(bushing.frameA().CalcRotationMatrixInWorld(plant_context).matrix(),
                         bushing.CalcBushingSpatialForceOnFrameA(plant_context).get_coeffs(),
                         output.get_mutable_value())


@kernel
def _measured_wrench(R_WA, F_A_A, wrench):
    """h_i = −[R_WA f; R_WA τ] (paper order) from the bushing's spatial force [τ; f] on the hand
    (Drake's order), in A: each half rotated into world and negated, the halves swapped."""
    f, tau = DRAKE_LIN, DRAKE_ANG
    for i in range(3):
        wrench[LIN + i] = -(R_WA[i, 0] * F_A_A[f] + R_WA[i, 1] * F_A_A[f + 1]
                            + R_WA[i, 2] * F_A_A[f + 2])
        wrench[ANG + i] = -(R_WA[i, 0] * F_A_A[tau] + R_WA[i, 1] * F_A_A[tau + 1]
                            + R_WA[i, 2] * F_A_A[tau + 2])
