"""The whole diagram of a scenario: the cell, the task's commands, the chosen controller, loggers.

:func:`build_diagram` validates the scenario, adds the cell (:mod:`drake_coop.diagrams.cell`),
the commands (the paper's :class:`~drake_coop.systems.CommandedTask`, or input ports with
``export_commands``), checks that every arm reaches its grasp along the commanded path, adds the
scenario's controller through the registry (:mod:`drake_coop.diagrams.controllers`), and logs
with Drake's ``VectorLogSink`` at ``simulation.log_period``:

* the cell's signals, the same for every controller: ``ball_state``, ``ball_contact_wrench``, and
  per arm ``<arm>.state``, ``<arm>.measured_wrench``, ``<arm>.joint_torque`` (the plant's net
  actuation);
* the commands: ``commanded_motion``, ``commanded_contact_wrench``,
  ``desired_internal_wrenches``;
* the controller's own signals (:attr:`ControllerParts.signals`),

all through one ``VectorLogSink`` (:func:`add_signal_loggers`; :attr:`ScenarioDiagram.loggers`
gives each signal's part by name).

:func:`derived_signals` adds what is computed from those logs after the run, the same for every
controller: ``internal_wrenches``, h_I of every arm split from the measured wrenches (section
II-C) by the internal wrench estimator's law (:func:`~drake_coop.systems.internal_wrench_estimator
.internal_wrenches_of`) at each logged sample — the instrument every controller is measured by,
at no cost per control tick.

A built diagram serves every scenario that differs from its own only in the numbers its systems
take from their context (:func:`context_fields`: the surface's contact material, the commanded
squeeze and contact force, :data:`CONTEXT_FIELDS`, and the controller's own: the motion gains
K_p, K_v, the object impedance's M_d, D_d, K_d): :meth:`ScenarioDiagram.for_scenario` gives it
for such a scenario and :meth:`ScenarioDiagram.create_context` the contexts that hold them, and
a :class:`DiagramCache` keeps built diagrams for reuse (a sweep's workers: build once per
structure, not per run).
"""

import collections
import copy
import dataclasses as dc
import math
import re
import threading

import numpy as np
from pydrake.math import RigidTransform
from pydrake.systems.framework import Context, Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer, PassThrough, VectorLogSink
from pydrake.trajectories import PiecewisePolynomial

from drake_coop.config.controllers import controller_name
from drake_coop.config.faults import believed_plant
from drake_coop.config.keys import dotted, scenario_tree, tree_differences
from drake_coop.config.scenario import (
    Scenario,
    motion_end_rate,
    motion_window,
    scenario_yaml,
    task_plan,
)
from drake_coop.diagrams.cell import Cell, add_cell
from drake_coop.diagrams.controllers import Commands, Controller, ControllerParts, lookup
from drake_coop.diagrams.logs import log_at_ticks
from drake_coop.math.signals import MOTION_SIZE, motion_pose
from drake_coop.math.trajectories import minimum_jerk, quintic_between, quintic_profile
from drake_coop.robots.initial_conditions import require_clear, solve_arm_inverse_kinematics
from drake_coop.systems.commanded_task import CommandedTask, SegmentedTask
from drake_coop.systems.internal_wrench_estimator import internal_wrenches_of
from drake_coop.systems.lyapunov_monitor import OUTPUTS as LYAPUNOV_OUTPUTS
from drake_coop.systems.lyapunov_monitor import add_lyapunov_monitor

#: Number of poses along the commanded path checked for reach before building.
FEASIBILITY_SAMPLES = 11

#: The scenario's fields outside the controller that a built diagram takes from its context,
#: not from its systems (:func:`context_fields` adds the controller's): the surface's contact
#: material (the SceneGraph context's proximity properties of the ball and the surface,
#: :meth:`Cell.set_contact_material`) and the commanded squeeze and contact force (the
#: CommandedTask's numeric parameter, :meth:`CommandedTask.set_forces`). Nothing else in the
#: diagram depends on them: the controllers' environment model is their own config's
#: (``controller.environment_model``), and the start, where the integrator's step is derived
#: and the arms' feasibility is checked, has no squeeze and no contact.
CONTEXT_FIELDS = ("plant.environment.stiffness", "plant.environment.damping",
                  "plant.environment.damping_reference_force", "plant.environment.friction",
                  "task.squeeze_force", "task.contact_force")

#: The simulation's settings no system is built from: the integrator (applied to the Simulator),
#: the path checks' count and, unless a fault draws its schedule for it, the duration. Like the
#: context fields, they may differ between the scenarios one built diagram serves.
RUN_SETTINGS = ("simulation.simulator", "simulation.path_checks", "simulation.duration")


@dc.dataclass
class ScenarioDiagram:
    """The built diagram, its cell, its controller's parts, and the loggers by signal name."""

    scenario: Scenario
    diagram: Diagram
    cell: Cell
    controller: ControllerParts
    #: the controller's registry entry (:class:`~drake_coop.diagrams.controllers.Controller`):
    #: what the stability checks ask of it, looked up once, when the diagram is built
    entry: Controller
    #: None when the commands are exported input ports
    task: CommandedTask | SegmentedTask | None
    loggers: dict[str, "SignalLogger"]  #: by signal name (one Drake logger for them all)
    visualizer: object = None  #: the MeshcatVisualizer, when built with a Meshcat
    #: the :class:`~drake_coop.systems.lyapunov_monitor.LyapunovMonitor`, when built with
    #: ``monitor`` under a controller that carries it (its registry entry's
    #: ``lyapunov_stages``: the HeckCascade); None otherwise
    monitor: object = None
    #: what the stability checks keep of this diagram's held loops, by name (their
    #: :class:`~drake_coop.stability.multipliers.RadiusMemo`): one dict for the diagram and
    #: every scenario it serves (:meth:`for_scenario`)
    memos: dict = dc.field(default_factory=dict, repr=False, compare=False)

    def create_context(self) -> Context:
        """A new context of :attr:`diagram` in its default state holding :attr:`scenario`'s
        :func:`context_fields`: what every run, check and hold of this scenario starts from."""
        context = self.diagram.CreateDefaultContext()
        cell = self.cell
        cell.set_contact_material(cell.scene_graph.GetMyMutableContextFromRoot(context),
                                  self.scenario.plant)
        if self.task is not None:
            self._set_forces(self.task.GetMyMutableContextFromRoot(context))
        if self.controller.configure is not None:
            self.controller.configure(context, self.scenario.controller)
        return context

    def create_task_context(self) -> Context:
        """A context of :attr:`task` alone holding :attr:`scenario`'s commanded forces."""
        if self.task is None:
            raise ValueError("a diagram built with export_commands has no CommandedTask")
        context = self.task.CreateDefaultContext()
        self._set_forces(context)
        return context

    def _set_forces(self, task_context) -> None:
        task = self.scenario.task
        if task.segments:  # a segmented task's forces are its own (rebuilt when they change)
            return
        self.task.set_forces(task_context, task.squeeze_force, task.contact_force)

    def for_scenario(self, scenario: Scenario) -> "ScenarioDiagram":
        """This diagram serving ``scenario``: the same systems, ``scenario`` in every context
        :meth:`create_context` makes. ``scenario`` (trusted to be valid, as for
        :func:`build_diagram`) may differ from the one the diagram was built for only in
        :func:`context_fields` and :data:`RUN_SETTINGS` (ValueError naming the fields that
        differ otherwise)."""
        monitor = self.monitor is not None
        if structure_key(scenario, monitor) != structure_key(self.scenario, monitor):
            differing = [dotted(path) for path in tree_differences(
                scenario_tree(structure_of(scenario, monitor)),
                scenario_tree(structure_of(self.scenario, monitor)))]
            raise ValueError(f"this diagram cannot serve that scenario: it differs in "
                             f"{', '.join(differing) or 'the number of arms'}, and only "
                             f"{', '.join(context_fields(self.scenario, monitor))} and the "
                             f"simulation's settings may differ")
        return self._serving(scenario)

    def _serving(self, scenario: Scenario) -> "ScenarioDiagram":
        """:meth:`for_scenario` for a validated ``scenario`` of this structure."""
        cell = dc.replace(self.cell, config=scenario.plant, model=dc.replace(
            self.cell.model, config=believed_plant(scenario.plant, scenario.faults.model)))
        return dc.replace(self, scenario=scenario, cell=cell)


def context_fields(scenario: Scenario, monitor: bool = False) -> tuple[str, ...]:
    """The dotted fields of ``scenario`` that its built diagram takes from its context:
    :data:`CONTEXT_FIELDS` and its controller's (the registry's ``context_fields``, set by its
    parts' ``configure``), the latter not under a Lyapunov monitor (``monitor``, for a controller
    that carries it: it takes the controller's gains when it is built)."""
    controller = lookup(scenario.controller)
    own = () if monitor and controller.lyapunov_stages is not None else tuple(
        f"controller.{field}" for field in controller.context_fields)
    return CONTEXT_FIELDS + own


def structure_of(scenario: Scenario, monitor: bool = False) -> Scenario:
    """``scenario`` with its :func:`context_fields` and :data:`RUN_SETTINGS` at the paper's
    values (the controller's at its defaults): what its diagram is built from."""
    structure = copy.deepcopy(scenario)
    reference = Scenario()
    reference.controller = type(scenario.controller)()
    timed = scenario.faults.sensors.active() or scenario.faults.actuation.active()
    settings = tuple(field for field in RUN_SETTINGS
                     if not (timed and field == "simulation.duration"))
    for field in context_fields(scenario, monitor) + settings:
        *owners, name = field.split(".")
        ours, theirs = structure, reference
        for owner in owners:
            ours, theirs = getattr(ours, owner), getattr(theirs, owner)
        setattr(ours, name, copy.deepcopy(getattr(theirs, name)))
    return structure


def structure_key(scenario: Scenario, monitor: bool = False) -> str:
    """The YAML of :func:`structure_of`: scenarios with the same key are served by one built
    diagram (:meth:`ScenarioDiagram.for_scenario`; built with ``monitor``, if so)."""
    return scenario_yaml(structure_of(scenario, monitor))


class DiagramCache:
    """Built diagrams kept for reuse, the ``size`` most recently used: :meth:`build` of a
    scenario whose :func:`structure_key` matches one kept gives that diagram for it
    (:meth:`ScenarioDiagram.for_scenario`), else builds one (:func:`build_diagram`). A built
    diagram's systems keep work buffers, so a diagram serves one thread at a time: each
    thread has its own cache. ``hits`` and ``builds`` count what it did."""

    def __init__(self, size: int = 4):
        self.size = size
        self._local = threading.local()

    def _kept(self) -> collections.OrderedDict:
        if not hasattr(self._local, "kept"):
            self._local.kept = collections.OrderedDict()
            self._local.hits = self._local.builds = 0
        return self._local.kept

    @property
    def hits(self) -> int:
        """Builds served by a kept diagram, in this thread."""
        self._kept()
        return self._local.hits

    @property
    def builds(self) -> int:
        """Diagrams built, in this thread."""
        self._kept()
        return self._local.builds

    def build(self, scenario: Scenario, monitor: bool = False) -> ScenarioDiagram:
        """The diagram of ``scenario`` (as :func:`build_diagram` builds it, with ``monitor``)."""
        kept = self._kept()
        key = (structure_key(scenario, monitor), monitor)
        if key in kept:
            kept.move_to_end(key)
            self._local.hits += 1
            return kept[key]._serving(scenario)
        built = build_diagram(scenario, monitor=monitor)
        self._local.builds += 1
        kept[key] = built
        while len(kept) > self.size:
            kept.popitem(last=False)
        return built


def make_commanded_task(scenario: Scenario, grasps: dict[str, RigidTransform],
                        surface_normal) -> CommandedTask | SegmentedTask:
    """The commanded task from ``scenario.task``: for one motion (the paper's), the motion on the
    quintic profile that arrives at ``task.touchdown_speed``
    (:func:`~drake_coop.config.scenario.motion_end_rate`), the squeeze and the contact force on
    minimum-jerk ramps; for segments, :func:`make_segmented_task`."""
    task = scenario.task
    if task.segments:
        return make_segmented_task(scenario, grasps, surface_normal)
    end_rate = motion_end_rate(scenario)
    return CommandedTask(
        X_WO_start=scenario.plant.ball.initial_pose.GetDeterministicValue(),
        final_position=task.final_position,
        rotation_axis=task.rotation_axis,
        rotation_angle=math.radians(task.rotation_deg),
        motion_profile=quintic_profile(task.motion_start, task.motion_end, end_rate),
        grasps=grasps,
        squeeze_force=task.squeeze_force,
        squeeze_profile=minimum_jerk(task.squeeze_start, task.squeeze_end),
        contact_normal=surface_normal,
        contact_force=task.contact_force,
        contact_profile=minimum_jerk(task.contact_start, task.contact_end),
    )


def make_segmented_task(scenario: Scenario, grasps: dict[str, RigidTransform],
                        surface_normal) -> SegmentedTask:
    """The :class:`SegmentedTask` of ``scenario.task.segments``: each segment's motion on the
    quintic between its start and end rates (:func:`~drake_coop.math.trajectories.
    quintic_between`; minimum jerk when both are 0), each change of the squeeze or the contact
    force on a minimum-jerk ramp over its segment's first ``ramp`` s."""
    plan = task_plan(scenario)
    profiles, squeeze, contact = [], [], []
    for segment in plan:
        if segment.moves:
            profiles.append(quintic_between(segment.start, segment.end, segment.start_rate,
                                            segment.end_rate))
        else:
            profiles.append(PiecewisePolynomial(np.zeros((1, 1))))
        if segment.squeeze_to != segment.squeeze_from:
            squeeze.append((segment.start, minimum_jerk(segment.start, segment.squeeze_ramp_end),
                            segment.squeeze_from, segment.squeeze_to))
        if segment.contact_to != segment.contact_from:
            contact.append((segment.start, minimum_jerk(segment.start, segment.contact_ramp_end),
                            segment.contact_from, segment.contact_to))
    return SegmentedTask(
        segment_starts=[segment.start for segment in plan],
        segment_poses=[(segment.p_start, segment.R_start, segment.dp, segment.rotation)
                       for segment in plan],
        motion_profiles=profiles, grasps=grasps, squeeze_ramps=squeeze,
        contact_normal=surface_normal, contact_ramps=contact)


def check_task_feasible(scenario: Scenario, cell: Cell, task: CommandedTask) -> None:
    """Every arm reaches its grasp, away from singularities, its links clear of the surface and
    the ball (:func:`~drake_coop.robots.initial_conditions.require_clear`), all along the
    commanded path.

    Solves the IK at FEASIBILITY_SAMPLES poses of x_oc(t) over the motion, each from the
    previous solution; raises :class:`~drake_coop.robots.initial_conditions.UnreachableGraspError`
    naming the arm and the time.
    """
    context = task.CreateDefaultContext()
    port = task.GetOutputPort("commanded_motion")
    plan = task_plan(scenario)
    if plan is None:
        times = np.linspace(*motion_window(scenario), FEASIBILITY_SAMPLES)
    else:  # each moving segment's start, end and poses between
        times = np.unique(np.concatenate([[0.0]] + [
            np.linspace(segment.start, segment.end, FEASIBILITY_SAMPLES)
            for segment in plan if segment.moves]))
    positions = [arm.initial_positions for arm in cell.arms]
    for t in times:
        context.SetTime(t)
        X_WO = motion_pose(port.Eval(context))
        for i, arm in enumerate(cell.arms):
            label = f"task at t = {t:.3g} s, arms[{i}] ({arm.name!r})"
            positions[i] = solve_arm_inverse_kinematics(arm.model, X_WO @ arm.X_OG,
                                                        positions[i], label=label)
            require_clear(arm.model, positions[i], scenario.plant, X_WO, label)


def command_sizes(count: int) -> dict[str, int]:
    """The command signals of a cell of ``count`` arms: name -> size.

    With ``export_commands`` they are the diagram's input ports, otherwise the CommandedTask of
    ``scenario.task`` drives them.
    """
    return {"commanded_motion": MOTION_SIZE, "commanded_contact_wrench": 6,
            "desired_internal_wrenches": 6 * count}


def build_diagram(scenario: Scenario, export_commands: bool = False, meshcat=None,
                  tuning=None, monitor: bool = False) -> ScenarioDiagram:
    """Check the task is feasible and build the whole diagram of ``scenario``.

    ``scenario`` is trusted to be valid, as Drake's builders trust their configs: it comes from
    :func:`~drake_coop.config.scenario.load_scenario`, or an entry point
    (:func:`~drake_coop.run.prepare_run`, :func:`~drake_coop.stability.conditions.check_scenario`)
    has called :func:`~drake_coop.config.scenario.validate_scenario` on it.

    With ``export_commands`` the diagram has no CommandedTask: its input ports
    ``commanded_motion`` (x_oc, 24, :mod:`drake_coop.math.signals`), ``commanded_contact_wrench``
    (h_ext,c, 6) and ``desired_internal_wrenches`` (h_Iid of every arm, 6n) take the commands
    from outside (a user's own trajectory sources, a planner, ...); their values at t = 0 must
    agree with the initial state (the ball at rest at ``plant.ball.initial_pose``, no squeeze).
    With a ``meshcat`` (``pydrake.geometry.Meshcat``) the cell and its contact force are drawn
    there (:mod:`drake_coop.diagrams.visualization`). ``tuning`` (what the controller's registry
    entry's ``tuning`` gave of an earlier build) builds the controller with it, through the
    entry's ``add_tuned``: the same gains at another pose.
    With ``monitor`` and a controller that carries the paper's Lyapunov monitor (its registry
    entry's ``lyapunov_stages``: the HeckCascade) a
    :class:`~drake_coop.systems.lyapunov_monitor.LyapunovMonitor` is added and its outputs logged
    as ``V1``, ``V1_dot``, ``V2``, ``V2_dot``, ``V2_dot_26`` (one entry per arm), ``V3``,
    ``V3_dot``; under any other controller (the paper's functions are the cascade's) no monitor
    is added and nothing more is logged (:attr:`ScenarioDiagram.monitor` is None).
    """
    builder = DiagramBuilder()
    cell = add_cell(builder, scenario.plant, scenario.faults, period=1.0 / scenario.controller.rate,
                    duration=scenario.simulation.duration)
    # The commands pass through C++ PassThrough systems: from the task, or from exported inputs.
    passes = {name: builder.AddNamedSystem(f"{name}_command", PassThrough(size))
              for name, size in command_sizes(len(cell.arms)).items()}
    task = None
    if export_commands:
        for name, system in passes.items():
            builder.ExportInput(system.get_input_port(), name)
    else:
        task = builder.AddSystem(make_commanded_task(
            scenario, {arm.name: arm.X_OG for arm in cell.model.arms}, cell.surface_normal))
        check_task_feasible(scenario, cell, task)
        for name, system in passes.items():
            builder.Connect(task.GetOutputPort(name), system.get_input_port())
    commands = Commands(**{name: system.get_output_port() for name, system in passes.items()})
    controller = lookup(scenario.controller)
    if tuning is None:
        parts = controller.add(builder, cell, commands, scenario.controller)
    elif controller.add_tuned is None:
        raise ValueError(f"{controller_name(scenario.controller)} has no tuning to build with")
    else:
        parts = controller.add_tuned(builder, cell, commands, scenario.controller, tuning)
    if controller.context_fields and parts.configure is None:
        raise ValueError(f"{controller_name(scenario.controller)} names context fields "
                         f"{controller.context_fields} but its parts have no configure")

    logged = {name: getattr(commands, name) for name in command_sizes(len(cell.arms))}
    logged.update(ball_state=cell.ball_state_output_port(),
                  ball_contact_wrench=cell.ball_contact_wrench_output_port())
    for i, arm in enumerate(cell.arms):
        logged[f"{arm.name}.measured_wrench"] = cell.measured_wrench_output_port(i)
        if scenario.faults.sensors.active():  # what the sensor reported is not the wrench
            logged[f"{arm.name}.true_wrench"] = cell.true_wrench_output_port(i)
        logged[f"{arm.name}.state"] = cell.arm_state_output_port(i)
        logged[f"{arm.name}.joint_torque"] = cell.applied_torque_output_port(i)
    for name, port in parts.signals.items():
        if not LOG_NAME.fullmatch(name):
            raise ValueError(f"controller signal {name!r}: a log name is an identifier, or an "
                             f"arm's name and one joined by a dot (arm1.reference_motion)")
        if name in logged or name in DERIVED_SIGNALS:
            raise ValueError(f"controller signal {name!r} clashes with a cell or task signal")
        logged[name] = port
    lyapunov = None
    if monitor and controller.lyapunov_stages is not None:
        lyapunov = add_lyapunov_monitor(builder, cell, controller.lyapunov_stages(parts),
                                        commands)
        for name in LYAPUNOV_OUTPUTS:
            logged[name] = lyapunov.GetOutputPort(name)
    loggers = add_signal_loggers(builder, logged, scenario.simulation.log_period)
    visualizer = None
    if meshcat is not None:
        from drake_coop.diagrams.visualization import add_meshcat

        visualizer = add_meshcat(builder, cell, meshcat)
    return ScenarioDiagram(scenario, builder.Build(), cell, parts, controller, task, loggers,
                           visualizer, lyapunov)



class SignalLogger:
    """One named signal's part of the diagram's one ``VectorLogSink``
    (:func:`add_signal_loggers`); :meth:`FindLog` gives its log like the sink's own."""

    def __init__(self, sink: VectorLogSink, rows: slice):
        self.sink = sink
        self.rows = rows

    def FindLog(self, context) -> "SignalLog":  # noqa: N802 (the VectorLogSink method's name)
        return SignalLog(self.sink.FindLog(context), self.rows)


class SignalLog:
    """A signal's rows of a ``VectorLog``: ``data()`` (size x N) and ``sample_times()`` (N)."""

    def __init__(self, log, rows: slice):
        self._log = log
        self._rows = rows

    def data(self) -> np.ndarray:
        return self._log.data()[self._rows]

    def sample_times(self) -> np.ndarray:
        return self._log.sample_times()

    def num_samples(self) -> int:
        return self._log.num_samples()


def add_signal_loggers(builder: DiagramBuilder, ports: dict, period: float
                       ) -> dict[str, SignalLogger]:
    """Log every port of ``ports`` (name -> OutputPort) every ``period`` s with one Drake
    ``VectorLogSink`` behind a ``Multiplexer`` (both C++): a sink per signal cost the
    simulation about 8 % more (each is a system whose events the simulator visits at every
    integration step, six per tick). Returns the signals' loggers by name."""
    sizes = [port.size() for port in ports.values()]
    multiplexer = builder.AddNamedSystem("logged_signals", Multiplexer(sizes))
    for i, port in enumerate(ports.values()):
        builder.Connect(port, multiplexer.get_input_port(i))
    sink = log_at_ticks(multiplexer.get_output_port(), builder, period)
    sink.set_name("log")
    loggers, start = {}, 0
    for name, size in zip(ports, sizes, strict=True):
        loggers[name] = SignalLogger(sink, slice(start, start + size))
        start += size
    return loggers


#: What a logged signal's name is: ``commanded_motion``, or per arm ``arm1.state`` (the same
#: names in :attr:`~drake_coop.results.RunResult.logs` and in a run folder's ``log.npz``).
LOG_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*)?")
#: The signals :func:`derived_signals` computes from the logs after a run.
DERIVED_SIGNALS = ("internal_wrenches",)


def derived_signals(built: ScenarioDiagram, logs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The signals computed from a run's logged cell signals (see the module docstring)."""
    arms = built.cell.arms
    true = "true_wrench" if built.scenario.faults.sensors.active() else "measured_wrench"
    return {"internal_wrenches": internal_wrenches_of(
        {arm.name: (arm.model, arm.X_OG) for arm in arms},
        [logs[f"{arm.name}.state"] for arm in arms],
        [logs[f"{arm.name}.{true}"] for arm in arms])}
