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
  (see :class:`~drake_coop.config.plant.EnvironmentConfig` for how Drake's contact parameters are
  set).

Two formulations (``plant.formulation``). Continuous (the default): a stiff bushing is integrated
explicitly by Drake's discrete solvers (stable only up to about 1e3–1e4 N/m at 1 ms), while a
continuous plant is stable from 1e3 to at least 1e7 N/m with the full J_iᵀ h_i feed-forward of eq.
(6) (docs/cell.md, "Integrating the stiff grasp"; ``tests/diagrams/test_plant.py`` holds the cell
with it); which integrator, and why: :mod:`drake_coop.diagrams.integration`. Discrete (Drake's
SAP solver, ``time_step`` > 0): each sensor is a hexapod of compliant distance constraints
(:class:`~drake_coop.systems.wrench_sensor.HexapodSensor`), which SAP treats implicitly at any
stiffness, with the same ports; the surface's damping is SAP's relaxation time
(:func:`contact_relaxation_time`), and its friction acts.

The plant's default context is the consistent initial state (see
:mod:`drake_coop.robots.initial_conditions`): joint positions that hold the ball at its configured
pose, all at rest, the ball already hanging in its sensors. The configuration is validated and the
inverse kinematics solved before anything is added to the builder.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake.geometry import AddContactMaterial, ProximityProperties, RoleAssign, SceneGraph
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
)
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    Frame,
    JointActuatorIndex,
    LinearBushingRollPitchYaw,
    ModelInstanceIndex,
    RigidBody,
)
from pydrake.systems.framework import DiagramBuilder, InputPort, OutputPort
from pydrake.systems.primitives import Saturation

from drake_coop import models
from drake_coop.config.faults import (
    ActuationFaults,
    FaultsConfig,
    ModelErrors,
    believed_plant,
    dropout_table,
    noise_table,
)
from drake_coop.config.plant import (
    PlantConfig,
    arm_description,
    grasp_damping,
    grasp_frame_pose,
    hand_mount,
    is_discrete,
    torque_limits,
)
from drake_coop.robots.arm_model import ArmModel, shared_arm_model
from drake_coop.robots.descriptions import add_arm
from drake_coop.robots.initial_conditions import InitialState, solve_initial_state
from drake_coop.systems.drive_faults import TorqueDelay, TorqueRateLimiter
from drake_coop.systems.sensor_faults import SensorFaultInjector
from drake_coop.systems.wrench_sensor import ForceTorqueSensors, HexapodSensor, add_hexapod


@dc.dataclass
class ArmHandles:
    """One arm in the cooperative plant and what a controller needs of it."""

    name: str
    model_instance: ModelInstanceIndex
    tool_frame: Frame        #: the end-effector frame T_i (the sensor's origin)
    grasp_frame: Frame       #: the ball's frame that the tool frame is held to
    X_OG: RigidTransform     #: grasp frame in the ball frame
    #: its F/T sensor's element: a bushing, or on a discrete plant a hexapod of constraints
    bushing: LinearBushingRollPitchYaw | HexapodSensor
    model: ArmModel          #: the controller's own model of this arm, welded at the same base
    initial_positions: np.ndarray


@dc.dataclass
class ArmBelief:
    """One arm as the controller's model has it (:attr:`Cell.model`)."""

    name: str
    model: ArmModel          #: the controller's model of this arm, welded at its base
    X_OG: RigidTransform     #: where the controller believes the hand grasps the ball
    initial_positions: np.ndarray  #: the joints at the start (measured: the truth)


@dc.dataclass
class CellModel:
    """The cell as a controller models it: the truth, unless the scenario's model errors
    (:class:`~drake_coop.config.faults.ModelErrors`) say otherwise. Controllers take every model
    quantity from here and every signal from the cell's ports."""

    config: PlantConfig      #: the plant as believed (ball mass, grasp points, surface height)
    arms: list[ArmBelief]
    ball_inertia: np.ndarray  #: the ball's rotational inertia as believed (3 x 3, ball frame)


@dc.dataclass
class Cell:
    """What :func:`add_cell` added, with the ports a controller connects to.

    The ports are the cell's whole interface to a controller: per arm its state, its measured
    wrench and its actuation input; the ball's state; the contact wrench on the ball (measured,
    e.g. by a force plate under the surface). ``arms[i]`` is the truth (what the judges of a run
    use); :attr:`model` is what the controllers believe (:class:`CellModel`). With sensor faults
    the measured wrench is what the faulty sensor reports and :meth:`true_wrench_output_port`
    the wrench itself; with actuation faults the actuation input goes through the faulty drives.
    Every arm's torque is saturated at its torque limits (``torque_limits_Nm``, or its model
    file's), for every controller.
    """

    config: PlantConfig
    plant: MultibodyPlant
    scene_graph: SceneGraph
    arms: list[ArmHandles]
    ball: RigidBody
    initial_state: InitialState
    sensors: ForceTorqueSensors  #: every hand's F/T sensor, one system
    model: CellModel
    faults: FaultsConfig
    _measured: list[OutputPort]
    _actuation: list[InputPort]

    def actuation_input_port(self, i: int) -> InputPort:
        """Joint torques τ_i of arm i (6), as commanded: through the drives' faults, if any, and
        saturated at the arm's torque limits."""
        return self._actuation[i]

    def applied_torque_output_port(self, i: int) -> OutputPort:
        """The joint torques the plant applies to arm i (6): its actuation input, as applied."""
        return self.plant.get_net_actuation_output_port(self.arms[i].model_instance)

    def arm_state_output_port(self, i: int) -> OutputPort:
        """[q_i; q̇_i] of arm i (12)."""
        return self.plant.get_state_output_port(self.arms[i].model_instance)

    def measured_wrench_output_port(self, i: int) -> OutputPort:
        """h_i of arm i (6) as its sensor reports it: [f; μ] the hand exerts on the ball, world,
        about the tool origin (with the scenario's sensor faults, if any)."""
        return self._measured[i]

    def true_wrench_output_port(self, i: int) -> OutputPort:
        """h_i of arm i (6) as it is: what a fault-free sensor reports (for judging a run)."""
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

    def rest_at(self, plant_context, X_WO: RigidTransform,
                grasp_wrenches=None) -> InitialState:
        """Put the cell, in ``plant_context``, at rest holding the ball at X_WO: the joint
        positions from the inverse kinematics of every grasp, the ball preloaded by its weight
        (as the default context is at ``ball.initial_pose``), and with ``grasp_wrenches`` (h_i
        per arm, [f; μ] world) the sensors loaded by those too
        (:func:`~drake_coop.robots.initial_conditions.loaded_grasp_pose`); returns that state."""
        state = solve_initial_state(self.config, [arm.model for arm in self.arms], X_WO,
                                    grasp_wrenches)
        for arm, q in zip(self.arms, state.arm_positions, strict=True):
            self.plant.SetPositions(plant_context, arm.model_instance, q)
        self.plant.SetFreeBodyPose(plant_context, self.ball, state.ball_pose)
        self.plant.SetVelocities(plant_context, np.zeros(self.plant.num_velocities()))
        return state

    def set_contact_material(self, scene_graph_context, config: PlantConfig) -> None:
        """Give the ball and the surface, in ``scene_graph_context`` (the cell's SceneGraph's),
        the contact material of ``config.environment``: its stiffness, damping and friction. The
        plant reads the geometries' proximity properties from the context at every evaluation,
        so a built cell's contact law is its context's (what :func:`add_cell` assigns is the
        default)."""
        properties = _contact_properties(config)
        for body in (self.ball, self.plant.GetBodyByName(models.SURFACE_BODY)):
            _assign_contact_properties(self.plant, self.scene_graph, body, properties,
                                       scene_graph_context)

    @property
    def ticks_before_plant_step(self) -> bool:
        """Whether the systems that hold the arms' torques tick before the plant's step at the
        same time (:mod:`drake_coop.systems.ticks`): on the discrete cell, so that its step applies
        the torque of the tick it starts at, as the continuous cell does."""
        return is_discrete(self.config)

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
    # SAP's dissipation: a relaxation time τ per geometry, the pair's the sum, its damping
    # τ k with k the pair's stiffness: 2 τ env.stiffness = env.damping (the continuous plant's
    # Hunt-Crossley dissipation above is ignored by SAP, and τ by the continuous plant).
    properties.AddProperty("material", "relaxation_time", contact_relaxation_time(config))
    return properties


def contact_relaxation_time(config: PlantConfig) -> float:
    """τ (s) of each of the ball's and the surface's geometries: the discrete plant's surface
    damping is then ``environment.damping`` (:func:`_contact_properties`)."""
    env = config.environment
    return env.damping / (2.0 * env.stiffness)


def add_ball_and_surface(plant: MultibodyPlant, scene_graph: SceneGraph,
                         config: PlantConfig) -> tuple[RigidBody, RigidBody]:
    """Add ``config``'s ball (a free body) and its surface (welded at
    ``environment.height``) to ``plant``, their contact material ``config.environment``'s
    (:func:`contact_relaxation_time`); the (ball, surface) bodies."""
    (ball_instance,) = models.make_parser(plant).AddModelsFromString(
        models.ball_sdf(config.ball.radius, config.ball.mass), "sdf")
    ball = plant.GetBodyByName(models.BALL_BODY, ball_instance)
    (surface_instance,) = models.make_parser(plant).AddModels(url=models.SURFACE_URL)
    surface = plant.GetBodyByName(models.SURFACE_BODY, surface_instance)
    plant.WeldFrames(plant.world_frame(), surface.body_frame(), surface_pose(config))
    contact = _contact_properties(config)
    for body in (ball, surface):
        _assign_contact_properties(plant, scene_graph, body, contact)
    return ball, surface


def _assign_contact_properties(plant, scene_graph, body, properties, context=None) -> None:
    """Replace ``body``'s collision geometries' proximity properties: in the SceneGraph's
    model, or in its ``context``."""
    where = () if context is None else (context,)
    for geometry_id in plant.GetCollisionGeometriesForBody(body):
        scene_graph.AssignRole(*where, plant.get_source_id(), geometry_id, properties,
                               RoleAssign.kReplace)


def add_cell(builder: DiagramBuilder, config: PlantConfig, faults: FaultsConfig | None = None,
             period: float | None = None, duration: float | None = None) -> Cell:
    """Add the cell of ``config`` to ``builder``; see the module docstring.

    ``faults`` (:mod:`drake_coop.config.faults`; none by default) are applied in the sensors, the
    drives and the controllers' model; sensor and drive faults tick every ``period`` (the
    control period, s) and random ones are drawn for ``duration`` s.
    ``config`` and ``faults`` are trusted to be valid (:func:`~drake_coop.config.plant.
    validate_plant_config`, :func:`~drake_coop.config.faults.validate_faults`; a scenario's
    entry points validate it once, :func:`~drake_coop.config.scenario.validate_scenario`).
    Raises :class:`~drake_coop.robots.initial_conditions.UnreachableGraspError` (before touching
    ``builder``) if an arm cannot hold its grasp.
    """
    faults = FaultsConfig() if faults is None else faults
    timed = faults.sensors.active() or faults.actuation.active()
    if timed and (period is None or duration is None):
        raise ValueError("add_cell: sensor and drive faults need the control period and the "
                         "duration")
    arm_models = [shared_arm_model(arm.base_pose.GetDeterministicValue(), config.gravity,
                                   torque_limits(arm),
                                   description=arm_description(config, arm),
                                   hand=hand_mount(config, arm))
                  for arm in config.arms]
    initial_state = solve_initial_state(config, arm_models)

    plant, scene_graph = AddMultibodyPlant(config.formulation, builder)
    plant.mutable_gravity_field().set_gravity_vector([0.0, 0.0, -config.gravity])

    instances = []
    for arm, model in zip(config.arms, arm_models, strict=True):
        instance = add_arm(plant, model.description, model.X_WB, scope=arm.name,
                           hand=model.hand)
        actuators = [plant.get_mutable_joint_actuator(JointActuatorIndex(k))
                     for k in range(plant.num_actuators())]
        for actuator, limit in zip([a for a in actuators if a.model_instance() == instance],
                                   model.torque_limits, strict=True):
            actuator.set_effort_limit(limit)
        instances.append(instance)

    ball, _ = add_ball_and_surface(plant, scene_graph, config)

    grasp = config.grasp
    translational_damping, rotational_damping = grasp_damping(config)
    grasp_frames, bushings, X_OGs = [], [], []
    for arm, model, instance in zip(config.arms, arm_models, instances, strict=True):
        X_OG = grasp_frame_pose(arm)
        grasp_frame = plant.AddFrame(FixedOffsetFrame(f"{arm.name}_grasp", ball.body_frame(), X_OG))
        tool_frame = plant.GetFrameByName(model.description.tool_frame, instance)
        if is_discrete(config):  # constraints, which the discrete solver treats implicitly
            bushing = add_hexapod(plant, tool_frame, grasp_frame, grasp.translational_stiffness,
                                  grasp.rotational_stiffness, translational_damping,
                                  rotational_damping)
        else:
            bushing = plant.AddForceElement(LinearBushingRollPitchYaw(
                tool_frame, grasp_frame,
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
        plant, {arm.name: bushing for arm, bushing in zip(config.arms, bushings, strict=True)},
        {arm.name: model for arm, model in zip(config.arms, arm_models, strict=True)}))
    builder.Connect(plant.get_state_output_port(), sensors.get_input_port())
    arms = []
    for i, arm in enumerate(config.arms):
        arms.append(ArmHandles(
            name=arm.name, model_instance=instances[i],
            tool_frame=plant.GetFrameByName(arm_models[i].description.tool_frame,
                                            instances[i]),
            grasp_frame=grasp_frames[i], X_OG=X_OGs[i], bushing=bushings[i],
            model=arm_models[i], initial_positions=initial_state.arm_positions[i],
        ))
    names = [arm.name for arm in config.arms]
    measured = _add_sensor_faults(builder, sensors, names, faults, period, duration)
    actuation = [_add_drive(builder, plant, arm, faults.actuation, period) for arm in arms]
    return Cell(config, plant, scene_graph, arms, ball, initial_state, sensors,
                _cell_model(config, faults.model, arms), faults, measured, actuation)


def _cell_model(config: PlantConfig, errors: ModelErrors, arms: list[ArmHandles]) -> CellModel:
    """What the controllers believe: the truth, or the truth with ``errors``."""
    believed = believed_plant(config, errors)
    inertia = 0.4 * believed.ball.mass * believed.ball.radius**2 * errors.ball_inertia_scale
    beliefs = []
    for arm, arm_config, true in zip(believed.arms, config.arms, arms, strict=True):
        model = true.model
        if errors.link_mass_scale != 1.0:
            model = shared_arm_model(true.model.X_WB, config.gravity,
                                     torque_limits(arm_config),
                                     link_mass_scale=errors.link_mass_scale,
                                     description=true.model.description,
                                     hand=true.model.hand)
        beliefs.append(ArmBelief(arm.name, model, grasp_frame_pose(arm),
                                 true.initial_positions))
    return CellModel(believed, beliefs, inertia * np.eye(3))


def _add_sensor_faults(builder, sensors, names, faults: FaultsConfig, period, duration):
    """The measured-wrench ports the controllers read: the sensors' own, or through a
    :class:`SensorFaultInjector`."""
    if not faults.sensors.active():
        return [sensors.GetOutputPort(f"{name}_measured_wrench") for name in names]
    sensor = faults.sensors
    ticks = int(math.ceil(duration / period)) + 2
    sigma = [sensor.noise_force_N] * 3 + [sensor.noise_moment_Nm] * 3
    injector = builder.AddSystem(SensorFaultInjector(
        names, period,
        offset=list(sensor.bias_force_N) + list(sensor.bias_moment_Nm),
        drift=list(sensor.drift_force_N_per_s) + list(sensor.drift_moment_Nm_per_s),
        quantization=[sensor.quantization_force_N] * 3 + [sensor.quantization_moment_Nm] * 3,
        noise=noise_table(sigma, ticks, len(names), faults.seed),
        dropped=dropout_table(sensor.dropout_rate_hz, sensor.dropout_ticks, ticks, len(names),
                              period, faults.seed)))
    for name in names:
        builder.Connect(sensors.GetOutputPort(f"{name}_measured_wrench"),
                        injector.GetInputPort(f"{name}_true_wrench"))
        builder.Connect(sensors.GetOutputPort(f"{name}_sensor_rotation"),
                        injector.GetInputPort(f"{name}_sensor_rotation"))
    return [injector.GetOutputPort(f"{name}_measured_wrench") for name in names]


def _add_drive(builder, plant, arm: ArmHandles, actuation: ActuationFaults, period) -> InputPort:
    """Arm ``arm``'s drive: [delay →] [rate limit →] saturation → the plant; its input."""
    limits = arm.model.torque_limits
    saturation = builder.AddNamedSystem(f"{arm.name}_drive_saturation",
                                        Saturation(-limits, limits))
    builder.Connect(saturation.get_output_port(),
                    plant.get_actuation_input_port(arm.model_instance))
    head = saturation.get_input_port()
    size = len(limits)
    if actuation.torque_rate_limit_Nm_per_s > 0:
        limiter = builder.AddSystem(TorqueRateLimiter(
            size, actuation.torque_rate_limit_Nm_per_s, period, f"{arm.name}_torque_rate_limit"))
        builder.Connect(limiter.get_output_port(), head)
        head = limiter.get_input_port()
    if actuation.delay_ticks > 0:
        delay = builder.AddSystem(TorqueDelay(size, actuation.delay_ticks, period,
                                              f"{arm.name}_torque_delay"))
        builder.Connect(delay.get_output_port(), head)
        head = delay.get_input_port()
    return head
