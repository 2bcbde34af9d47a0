"""A torque holder's tick against a discrete plant's step (drake_coop.systems.ticks)."""

import numpy as np
import pytest
from pydrake.multibody.plant import AddMultibodyPlant, MultibodyPlantConfig
from pydrake.multibody.tree import PrismaticJoint, SpatialInertia
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder, LeafSystem

from drake_coop.systems.ticks import declare_periodic_tick

MASS, STEP = 2.0, 1e-3


class _Push(LeafSystem):
    """Holds the force f = 1 + t (N) of its last tick on a slider."""

    def __init__(self, before_plant_step: bool):
        super().__init__()
        self.DeclareVectorInputPort("state", 2)
        force = self.DeclareDiscreteState(np.zeros(1))
        self.DeclareStateOutputPort("force", force)
        declare_periodic_tick(self, STEP, self._update, before_plant_step)

    def _update(self, context, discrete_state):
        discrete_state.set_value(0, [1.0 + context.get_time()])


def _slider_velocity(before_plant_step: bool, ticks: int, sampled: bool = False) -> float:
    builder = DiagramBuilder()
    plant, _ = AddMultibodyPlant(MultibodyPlantConfig(
        time_step=STEP, discrete_contact_approximation="sap", use_sampled_output_ports=sampled),
        builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, 0.0])
    body = plant.AddRigidBody("slider", SpatialInertia.SolidSphereWithMass(MASS, 0.1))
    joint = plant.AddJoint(PrismaticJoint("x", plant.world_frame(), body.body_frame(),
                                          [1.0, 0.0, 0.0]))
    plant.AddJointActuator("push", joint)
    plant.Finalize()
    push = builder.AddSystem(_Push(before_plant_step))
    builder.Connect(plant.get_state_output_port(), push.get_input_port())
    builder.Connect(push.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    simulator.AdvanceTo(ticks * STEP)
    return float(plant.GetVelocities(plant.GetMyContextFromRoot(simulator.get_context()))[0])


@pytest.mark.parametrize("ticks", [1, 5])
def test_a_tick_before_the_plant_step_is_applied_by_that_step(ticks):
    """Before the step, the step from t_k applies the force of the tick at t_k, 1 + t_k; as a
    plain discrete update it applies the one held from t_(k-1) (0 at the first step)."""
    times = STEP * np.arange(ticks)
    assert _slider_velocity(True, ticks) == pytest.approx(
        STEP * np.sum(1.0 + times) / MASS, rel=1e-12)
    assert _slider_velocity(False, ticks) == pytest.approx(
        STEP * np.sum(np.concatenate(([0.0], 1.0 + times[:-1]))) / MASS, rel=1e-12)


def test_a_sampled_plant_steps_together_with_the_ticks():
    """With sampled output ports the plant steps as an unrestricted update as well, at the same
    time as the tick, and applies the force held from the tick before: why the discrete cell
    takes live ports (drake_coop.config.plant)."""
    times = STEP * np.arange(5)
    assert _slider_velocity(True, 5, sampled=True) == pytest.approx(
        STEP * np.sum(np.concatenate(([0.0], 1.0 + times[:-1]))) / MASS, rel=1e-12)
