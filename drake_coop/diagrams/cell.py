"""The cell: n arms tightly grasping one ball above a compliant surface, and no controller.

It is the station every controller, test, notebook and benchmark builds on (as Drake's
``examples/hardware_sim`` and the manipulation course's ``MakeHardwareStation``: the station holds
the hardware and exports ports; what drives it is chosen elsewhere, here by the scenario's
controller config, :mod:`drake_coop.diagrams.controllers`). :func:`add_cell` adds to a
``DiagramBuilder``

* a continuous-time ``MultibodyPlant`` (and its ``SceneGraph``) with n >= 2 human-sized arms
  welded at their bases, the ball as a free body and the surface welded at its height;
* the tight grasp of the paper's section II: each hand's tool frame is joined to its grasp frame
  on the ball by a stiff ``LinearBushingRollPitchYaw`` — the hand's 6-axis force/torque sensor;
* :class:`~drake_coop.systems.ForceTorqueSensors`, whose ``<arm>_measured_wrench`` outputs are
  each h_i, the wrench the hand exerts on the ball ([f; μ], world, about the tool frame origin);
* compliant point contact between ball and surface, a spring–damper in the normal like model (19)
  (see :class:`~drake_coop.config.EnvironmentConfig` for how Drake's contact parameters are set).

Why continuous time: a stiff bushing is integrated explicitly by Drake's discrete solvers (stable
only up to about 1e3–1e4 N/m at 1 ms), while a rigid weld constraint reports its wrench on no port
and diverged with the full J_iᵀ h_i feed-forward of eq. (6). A continuous plant is stable from 1e3
to at least 1e7 N/m with that feed-forward (the README's "Integrating the stiff grasp";
``tests/test_plant.py`` holds the cell with it). Which integrator, and why:
:mod:`drake_coop.integration`.

The plant's default context is the consistent initial state (see
:mod:`drake_coop.initial_conditions`): joint positions that hold the ball at its configured pose,
all at rest, the ball already hanging in its sensors. The configuration is validated and the
inverse kinematics solved before anything is added to the builder.
"""

import dataclasses as dc

import numpy as np
from pydrake.geometry import AddContactMaterial, ProximityProperties, RoleAssign, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    LinearBushingRollPitchYaw,
    ModelInstanceIndex,
    RigidBody,
)
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort

from drake_coop import models
from drake_coop.arm_model import ArmModel
from drake_coop.config import PlantConfig, grasp_damping, grasp_frame_pose, validate_plant_config
from drake_coop.initial_conditions import InitialState, solve_initial_state
from drake_coop.systems.wrench_sensor import ForceTorqueSensors


@dc.dataclass
class ArmHandles:
    """One arm in the cooperative plant and what a controller needs of it."""

    name: str
    model_instance: ModelInstanceIndex
    tool_frame: Frame        #: the end-effector frame T_i (the sensor's origin)
    grasp_frame: Frame       #: the ball's frame that the tool frame is held to
    X_OG: RigidTransform     #: grasp frame in the ball frame
    bushing: LinearBushingRollPitchYaw  #: its F/T sensor's element
    model: ArmModel          #: the controller's own model of this arm, welded at the same base
    initial_positions: np.ndarray


@dc.dataclass
class Cell:
    """What :func:`add_cell` added, with the ports a controller connects to.

    The ports are the cell's whole interface to a controller: per arm its state, its measured
    wrench and its actuation input; the ball's state; the contact wrench on the ball (measured,
    e.g. by a force plate under the surface). ``arms[i].model`` is the controller's own model of
    arm i (a separate plant; :class:`~drake_coop.arm_model.ArmModel`), ``arms[i].X_OG`` its grasp.
    """

    config: PlantConfig
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arms: list[ArmHandles]
    ball: RigidBody
    initial_state: InitialState
    sensors: ForceTorqueSensors  #: every hand's F/T sensor, one system

    def actuation_input_port(self, i: int) -> InputPort:
        """Joint torques τ_i of arm i (6)."""
        return self.plant.get_actuation_input_port(self.arms[i].model_instance)

    def applied_torque_output_port(self, i: int) -> OutputPort:
        """The joint torques the plant applies to arm i (6): its actuation input, as applied."""
        return self.plant.get_net_actuation_output_port(self.arms[i].model_instance)

    def arm_state_output_port(self, i: int) -> OutputPort:
        """[q_i; q̇_i] of arm i (12)."""
        return self.plant.get_state_output_port(self.arms[i].model_instance)

    def measured_wrench_output_port(self, i: int) -> OutputPort:
        """h_i of arm i (6): [f; μ] the hand exerts on the ball, world, about the tool origin."""
        return self.sensors.GetOutputPort(f"{self.arms[i].name}_measured_wrench")

    def ball_state_output_port(self) -> OutputPort:
        """The ball's free-body state [quaternion; position; ω; v] (13), Drake's order."""
        return self.plant.get_state_output_port(self.ball.model_instance())

    def ball_contact_wrench_output_port(self) -> OutputPort:
        """The contact wrench on the ball, [τ; f] in world about its centre (6, Drake's order).

        The plant's generalized contact forces on the ball's free body: f is the force the
        surface exerts on the ball (up, the reaction to the paper's h_ext).
        """
        return self.plant.get_generalized_contact_forces_output_port(self.ball.model_instance())

    def rest_at(self, plant_context, X_WO: RigidTransform) -> InitialState:
        """Put the cell, in ``plant_context``, at rest holding the ball at X_WO: the joint
        positions from the inverse kinematics of every grasp, the ball preloaded by its weight
        (as the default context is at ``ball.initial_pose``); returns that state."""
        state = solve_initial_state(self.config, [arm.model for arm in self.arms], X_WO)
        for arm, q in zip(self.arms, state.arm_positions, strict=True):
            self.plant.SetPositions(plant_context, arm.model_instance, q)
        self.plant.SetFreeBodyPose(plant_context, self.ball, state.ball_pose)
        self.plant.SetVelocities(plant_context, np.zeros(self.plant.num_velocities()))
        return state

    @property
    def surface_normal(self) -> np.ndarray:
        """n: the environment surface's unit normal in world, out of the surface (3)."""
        return surface_normal(self.config)

    def contact_results_output_port(self) -> OutputPort:
        """Drake's ``ContactResults`` (ball–surface point contact)."""
        return self.plant.get_contact_results_output_port()


def surface_pose(config: PlantConfig) -> RigidTransform:
    """X_WS: the surface frame in world, welded level at ``environment.height``, z out of it."""
    return RigidTransform([0.0, 0.0, config.environment.height])


def surface_normal(config: PlantConfig) -> np.ndarray:
    """n: the surface's unit normal in world, out of it (the contact direction of model (19))."""
    X_WS = surface_pose(config)
    return X_WS.rotation().matrix()[:, 2].copy()


def _contact_properties(config: PlantConfig) -> ProximityProperties:
    env = config.environment
    properties = ProximityProperties()
    AddContactMaterial(
        dissipation=env.damping / env.damping_reference_force,
        point_stiffness=2.0 * env.stiffness,  # ball and surface in series give env.stiffness
        friction=CoulombFriction(env.friction, env.friction),
        properties=properties,
    )
    return properties


def _assign_contact_properties(plant, scene_graph, body, properties) -> None:
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        scene_graph.AssignRole(plant.get_source_id(), geometry_id, properties, RoleAssign.kReplace)


def add_cell(builder: DiagramBuilder, config: PlantConfig) -> Cell:
    """Add the cell of ``config`` to ``builder``; see the module docstring.

    Raises :class:`~drake_coop.config.ConfigError` (before touching ``builder``) if the
    configuration is invalid or an arm cannot hold its grasp.
    """
    validate_plant_config(config)
    arm_models = [ArmModel(arm.base_pose.GetDeterministicValue(), config.gravity)
                  for arm in config.arms]
    initial_state = solve_initial_state(config, arm_models)

    plant, scene_graph = AddMultibodyPlant(
        MultibodyPlantConfig(time_step=0.0, contact_model="point"), builder
    )
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -config.gravity])

    instances = []
    for arm, model in zip(config.arms, arm_models, strict=True):
        (instance,) = models.make_parser(plant, arm.name).AddModels(url=models.ARM_URL)
        plant.WeldFrames(
            plant.world_frame(), plant.GetFrameByName(models.BASE_LINK, instance), model.X_WB
        )
        instances.append(instance)

    (ball_instance,) = models.make_parser(plant).AddModelsFromString(
        models.ball_sdf(config.ball.radius, config.ball.mass), "sdf"
    )
    ball = plant.GetBodyByName(models.BALL_BODY, ball_instance)
    (surface_instance,) = models.make_parser(plant).AddModels(url=models.SURFACE_URL)
    surface = plant.GetBodyByName(models.SURFACE_BODY, surface_instance)
    plant.WeldFrames(
        plant.world_frame(), surface.body_frame(),
        surface_pose(config),
    )
    contact = _contact_properties(config)
    for body in (ball, surface):
        _assign_contact_properties(plant, scene_graph, body, contact)

    grasp = config.grasp
    translational_damping, rotational_damping = grasp_damping(config)
    grasp_frames, bushings, X_OGs = [], [], []
    for arm, instance in zip(config.arms, instances, strict=True):
        X_OG = grasp_frame_pose(arm)
        grasp_frame = plant.AddFrame(FixedOffsetFrame(f"{arm.name}_grasp", ball.body_frame(), X_OG))
        bushing = plant.AddForceElement(LinearBushingRollPitchYaw(
            plant.GetFrameByName(models.TOOL_FRAME, instance), grasp_frame,
            np.full(3, grasp.rotational_stiffness), np.full(3, rotational_damping),
            np.full(3, grasp.translational_stiffness), np.full(3, translational_damping),
        ))
        grasp_frames.append(grasp_frame)
        bushings.append(bushing)
        X_OGs.append(X_OG)
    plant.Finalize()

    for instance, q in zip(instances, initial_state.arm_positions, strict=True):
        plant.SetDefaultPositions(instance, q)
    plant.SetDefaultFloatingBaseBodyPose(ball, initial_state.ball_pose)

    sensors = builder.AddSystem(ForceTorqueSensors(
        plant, {arm.name: bushing for arm, bushing in zip(config.arms, bushings, strict=True)}))
    builder.Connect(plant.get_state_output_port(), sensors.get_input_port())
    arms = []
    for i, arm in enumerate(config.arms):
        arms.append(ArmHandles(
            name=arm.name, model_instance=instances[i],
            tool_frame=plant.GetFrameByName(models.TOOL_FRAME, instances[i]),
            grasp_frame=grasp_frames[i], X_OG=X_OGs[i], bushing=bushings[i],
            model=arm_models[i], initial_positions=initial_state.arm_positions[i],
        ))
    return Cell(config, plant, scene_graph, arms, ball, initial_state, sensors)
