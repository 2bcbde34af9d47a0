"""The whole experiment in one YAML file: the cell, the controller, the task, the simulation.

``controller`` is any registered controller's config, written with its YAML tag
(``controller: !HeckCascade {...}``, :mod:`drake_coop.config.controllers`); ``simulation``
holds Drake's own ``SimulatorConfig``.

:class:`Scenario`'s defaults are the paper's simulation study (section VI): two human-sized arms
hold the 0.1 m / 0.1 kg ball; over 0–0.5 s it moves 5 cm down onto the surface at z = 0.4 m while
turning 20° about y_w, touching down at 0.1 m/s, and is squeezed with 10 N of internal force
(ramped over 0–0.2 s); from 0.5 s a 5 N contact force is commanded (ramped over 0.5–0.7 s).
Gains: K_p = 700, K_v = 30, S_i0 = 100, B_i0 = 1, D_o = 0.1, B_o − ΣB_env = 6.28,
S_o − ΣS_env = 98.70 (all times I_6).

:func:`load_scenario` reads YAML text or a file (a ``pathlib.Path``) strictly: a complete one
(every key present, no unknown key) or a partial one that starts with ``base: paper`` (a scenario
of :data:`BASES`, or another file) and states only what differs (:func:`read_scenario`);
:func:`validate_scenario` checks ranges and the paper's stability conditions before anything is
built, raising :class:`~drake_coop.errors.ConfigError` with the field and its allowed range.
"""

import copy
import dataclasses as dc
import math
import re
import typing
from pathlib import Path

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import SimulatorConfig

from drake_coop.config.controllers import (
    CONFIGS,
    ControllerConfig,
    HeckCascade,
    controller_name,
    validate_controller,
)
from drake_coop.config.faults import FaultsConfig, validate_faults
from drake_coop.config.loader import compose, load_typed, read_config_text
from drake_coop.config.messages import cut, one_line, show
from drake_coop.config.objects import check_object
from drake_coop.config.plant import (
    COMMANDED_FORCE_LIMITS,
    PlantConfig,
    require_commanded_force,
    validate_plant_config,
)
from drake_coop.config.schema import KEEPS_DEFAULT
from drake_coop.config.segments import (
    PlannedSegment,
    SegmentConfig,
    motion_span,
    plan_segments,
    validate_segments,
)
from drake_coop.config.validation import require_nonnegative, require_positive, require_vector
from drake_coop.errors import ConfigError
from drake_coop.math.cooperative_kinematics import squeeze_shares
from drake_coop.math.trajectories import MAX_END_RATE

#: The shortest fixed step a run may need (s): below it a simulated second takes over a million
#: plant steps (the paper's cell takes 1/6 ms; a 1e7 N/m grasp about 26 µs).
MIN_STEP_S = 1e-6


@dc.dataclass
class TaskConfig:
    """The commanded task (see :mod:`drake_coop.systems.commanded_task`); times in s.

    The object starts at ``plant.ball.initial_pose`` and moves to ``final_position`` while
    turning by ``rotation_deg`` about ``rotation_axis`` (world) over [motion_start, motion_end];
    ``squeeze_force`` (N, total internal force) ramps over [squeeze_start, squeeze_end];
    ``contact_force`` (N) over [contact_start, contact_end]. Each is at most the force that
    deflects the grasp sensors (its share per arm) or the surface by a tenth of the ball's
    radius (:func:`~drake_coop.config.plant.require_commanded_force`; 5000 N and 100 N in the
    paper's cell); a segment's forces likewise.

    ``touchdown_speed`` (m/s): the object origin's speed along the path as the motion ends (at
    ``motion_end``, where the path meets the surface), after which the command holds still. The
    motion follows the quintic s(t) of :func:`drake_coop.math.trajectories.quintic_profile` with the
    end rate v̂ = touchdown_speed · (motion_end − motion_start) / path length (the rotation on
    the same s); 0 is the minimum-jerk profile, landing at rest. s is monotone only for
    0 ≤ v̂ ≤ 2.5, so the speed is at most 2.5 times the path's average speed
    (:func:`motion_end_rate`; a turn in place, with no path, must give 0; a hold ignores it).

    Why 0.1 m/s. The paper's object "makes contact with the environment" at t = 0.5 s "at
    nonzero velocity" (section VI; the transients of its Figs. 3–4 are the damping of (19) at
    that impact), but its speed is not given. The default is the path's average speed,
    5 cm / 0.5 s = 0.1 m/s (v̂ = 1, s = 6τ³ − 8τ⁴ + 3τ⁵): the arrival of a motion that covers its
    path at its own average pace, with no choice of ours beyond the paper's distance and time.
    (At touchdown x_oc stops and (21) brings x_od to rest critically damped: x_od passes the
    surface by up to v / (e ω) = 1.2 mm, so the contact force peaks near 11 N before the
    commanded ramp; docs/results.md, "The touchdown".)

    ``segments``: a task of segments instead (:mod:`drake_coop.config.segments`; each states
    its duration, the pose, the squeeze and the contact force at its end, and its timing law).
    When it is given, the task is its segments and the keys above are not used; left out (or
    ``[]``), the task is the one motion above.
    """

    final_position: list[float] = dc.field(default_factory=lambda: [0.35, 0.0, 0.5])
    rotation_axis: list[float] = dc.field(default_factory=lambda: [0.0, 1.0, 0.0])
    rotation_deg: float = 20.0
    motion_start: float = 0.0
    motion_end: float = 0.5
    touchdown_speed: float = 0.1
    squeeze_force: float = 10.0
    squeeze_start: float = 0.0
    squeeze_end: float = 0.2
    contact_force: float = 5.0
    contact_start: float = 0.5
    contact_end: float = 0.7
    segments: list[SegmentConfig] = dc.field(default_factory=list,
                                             metadata={KEEPS_DEFAULT: True})


def task_plan(scenario: "Scenario") -> list[PlannedSegment] | None:
    """The scenario's segments resolved (:func:`~drake_coop.config.segments.plan_segments`), or
    None for a task of one motion (no ``task.segments``)."""
    if not scenario.task.segments:
        return None
    return plan_segments(scenario.task, scenario.plant)


def motion_window(scenario: "Scenario") -> tuple[float, float]:
    """(start, end) of the commanded motion (s): ``task.motion_start`` and ``task.motion_end``,
    or for a task of segments 0 and the end of the last segment that moves."""
    plan = task_plan(scenario)
    if plan is None:
        return scenario.task.motion_start, scenario.task.motion_end
    return motion_span(plan)


def contact_hold_time(scenario: "Scenario") -> float | None:
    """When, after the end of the commanded motion, the task commands its contact force held
    at the pose it ends at (s): for one motion ``task.contact_end`` (the run's end if that comes
    first); for segments, the end of the motion if a contact force is commanded then, else the
    end of the later segment commanding the most (None: no contact force commanded there)."""
    task = scenario.task
    plan = task_plan(scenario)
    if plan is None:
        if task.contact_force <= 0:
            return None
        return max(task.motion_end, min(task.contact_end, scenario.simulation.duration))
    end = motion_window(scenario)[1]
    later = [segment for segment in plan if segment.end >= end - 1e-12]
    if later and later[0].contact_to > 0:
        return min(later[0].end, scenario.simulation.duration)
    strongest = max(later, key=lambda segment: segment.contact_to, default=None)
    if strongest is None or strongest.contact_to <= 0:
        return None
    return min(strongest.end, scenario.simulation.duration)


def hold_task(scenario: "Scenario", position) -> TaskConfig:
    """A task of one motion that holds the object still at ``position`` (3, no turn), with the
    squeeze and the contact force ``scenario``'s task commands at the end of its motion (for
    segments: the squeeze of the segment the motion ends in, the contact force held after it,
    :func:`contact_hold_time`, on the paper's ramps); the task of a loop checked held there."""
    if not scenario.task.segments:
        task = copy.deepcopy(scenario.task)
        task.final_position, task.rotation_deg = [float(x) for x in position], 0.0
        return task
    plan = task_plan(scenario)
    end = motion_window(scenario)[1]
    squeeze = next(segment for segment in plan if segment.end >= end - 1e-12).squeeze_to
    time = contact_hold_time(scenario)
    contact = 0.0 if time is None else next(
        segment for segment in plan if segment.end >= time - 1e-12).contact_to
    return TaskConfig(final_position=[float(x) for x in position], rotation_deg=0.0,
                      squeeze_force=squeeze, contact_force=contact)


def default_simulator_config() -> SimulatorConfig:
    """The plant's integrator: semi-explicit Euler at a fixed step derived from the plant's
    fastest mode (``max_step_size: 0``,
    :func:`drake_coop.diagrams.integration.resolve_simulator_config`)."""
    return SimulatorConfig(integration_scheme="semi_explicit_euler", max_step_size=0.0,
                           accuracy=1e-3, use_error_control=False, target_realtime_rate=0.0,
                           publish_every_time_step=False)


@dc.dataclass
class SimulationConfig:
    """How long to simulate (s), how often to log (s), Drake's ``SimulatorConfig``, and how many
    poses along the path the run checks the closed loop at before simulating.

    ``simulator.max_step_size: 0`` means the step is derived from the plant's modes: for a
    fixed-step explicit scheme the largest divisor of the control period that is stable on the
    stiff grasp; for an error-controlled scheme, steps up to the control period at
    ``simulator.accuracy``. A nonzero step is used as given (and refused if unstable).
    """

    duration: float = 1.0
    log_period: float = 1e-3
    simulator: SimulatorConfig = dc.field(default_factory=default_simulator_config)
    #: Poses inside the commanded motion, evenly spaced, at which the run checks the loop held
    #: (with the squeeze commanded there) before simulating, besides the start and the end of
    #: the motion (:func:`drake_coop.run.prepare_run`): 0 to MAX_PATH_CHECKS, each costs one
    #: spectral radius (about 0.2 s).
    path_checks: int = 2


#: At most this many path checks (:attr:`SimulationConfig.path_checks`).
MAX_PATH_CHECKS = 20
#: The latest time (s) a scenario may name, for the task's phases and the duration: past it the
#: ramps' quintics overflow (their values turn NaN from about 1e30 s), and no control task lasts
#: 11 days.
MAX_TIME_S = 1e6
#: The finest accuracy an error-controlled integrator may be asked for: finer, its steps shrink
#: towards round-off and a run does not end.
MIN_ACCURACY = 1e-8
#: The shortest phase of the task (s): its ramp's polynomial needs a segment Drake accepts
#: (a phase of 1e-300 s aborted the process inside PiecewisePolynomial).
MIN_PHASE_S = 1e-6
#: With sensor faults, the noise and drop-out schedule is drawn for every tick and sensor before
#: the run: FAULT_SCHEDULE_BYTES each while it is drawn (measured: 49 kept, 96 at the peak), at
#: most MAX_FAULT_SCHEDULE_BYTES for a run (the loop it checks, without the noise, has a table of
#: its own when a bias or drift remains).
FAULT_SCHEDULE_BYTES = 96
MAX_FAULT_SCHEDULE_BYTES = 256 * 2**20


@dc.dataclass
class Scenario:
    """Everything about one run; the defaults are the paper's section VI."""

    plant: PlantConfig = dc.field(default_factory=PlantConfig)
    controller: ControllerConfig = dc.field(default_factory=HeckCascade)
    task: TaskConfig = dc.field(default_factory=TaskConfig)
    simulation: SimulationConfig = dc.field(default_factory=SimulationConfig)
    faults: FaultsConfig = dc.field(default_factory=FaultsConfig)


def scenario_yaml(scenario: Scenario) -> str:
    """The YAML text of ``scenario`` (what ``drake-coop config`` prints).

    The controller is always written with its tag; Drake's yaml leaves the tag of a Union's
    first type out (and reads an untagged mapping as that type), so it is added here.
    """
    text = yaml_dump_typed(scenario, schema=_schema())
    if type(scenario.controller) is next(iter(CONFIGS)):
        tag = controller_name(scenario.controller)
        text = text.replace("\ncontroller:\n", f"\ncontroller: !{tag}\n", 1)
    return text


def load_scenario(text: str | Path, source: str | None = None,
                  base_dir: Path | None = None) -> Scenario:
    """A validated :class:`Scenario` from YAML ``text`` (a ``str``) or from the scenario file at
    a ``pathlib.Path`` (read by :func:`~drake_coop.config.loader.read_config_text`; messages
    name the file, as ``source`` does for text): read strictly (:func:`read_scenario`), then
    :func:`validate_scenario`. ``base_dir``: where a text's ``base:`` file is looked up (the
    folder of the file the text came from; the working directory if None)."""
    scenario = read_scenario(text, source, base_dir=base_dir)
    validate_scenario(scenario)
    return scenario


#: Added to the refusal of a missing key in a complete scenario file.
MISSING_HINT = (" (a file that starts with base: paper states only what differs from the "
                "paper's scenario)")
#: Added to the refusal of a missing key in a list item of a partial file.
WHOLE_ITEMS_HINT = " (a list is given whole, every item with every key, also after base:)"
#: How deep partial files may stand on one another (``base: other.yaml``).
MAX_BASE_DEPTH = 8
#: Text that may hold a ``base`` key at its root.
_BASE_KEY = re.compile(r"""(?:^|[{,])\s*["']?base["']?\s*:""", re.MULTILINE)


def read_scenario(text: str | Path, source: str | None = None, base_dir: Path | None = None,
                  _bases: tuple[Path, ...] = ()) -> Scenario:
    """Parse YAML text (or the file at a Path) strictly into a :class:`Scenario`, not yet
    range-checked (:func:`load_scenario` is this and :func:`validate_scenario`).

    A complete scenario states every key, no unknown or repeated key, every value of its type
    and finite (:func:`drake_coop.config.loader.load_typed`). A partial one starts with
    ``base:``, a scenario of :data:`BASES` (``paper``, ``three_arm``) or a scenario file (a path
    relative to this file's folder, or for text to ``base_dir``, by default the working
    directory; it may be partial
    too), and states only what differs from it: a mapping's keys merge into the base's, a list
    replaces the base's list (its items given whole), a controller's tag other than the base's
    starts from that controller's defaults. Every key stated is checked as in a complete file.
    """
    path = text
    if isinstance(text, Path):
        source = str(path) if source is None else source
        text = read_config_text(path)
        folder = path.resolve().parent
    else:
        source = "scenario" if source is None else source
        folder = Path.cwd() if base_dir is None else Path(base_dir)
        if not isinstance(text, str):
            raise TypeError(f"load_scenario takes YAML text (a str) or a pathlib.Path, not "
                            f"{type(text).__name__}")
        if not text.strip():
            raise ConfigError(f"{source}: the scenario file is empty (drake-coop config prints "
                              f"one)")
        stripped = text.strip()
        if not _bases and "\n" not in stripped and ": " not in stripped \
                and stripped.endswith((".yaml", ".yml")):
            raise ConfigError(f"{source}: {show(stripped)} is a file name, not YAML text; pass "
                              f"pathlib.Path({stripped!r}) to read the file")
    schema = _schema()
    base_key = base_value = None
    if _BASE_KEY.search(text):  # (a complete file is composed once, by load_typed)
        base_key, base_value = _base_nodes(compose(text, source))
    if base_key is None:
        loaded = load_typed(text, schema, source, missing_hint=MISSING_HINT)
    else:
        from_file = isinstance(path, Path) or bool(_bases)  # a base file's text, read here
        relative = ("this file's folder" if from_file else f"{folder}" if base_dir is not None
                    else "the working directory")
        base = _base_scenario(base_value, text, source, folder, _bases, relative)
        # The key is renamed, at the same line: a root key starting with _ is ignored.
        text = text[:base_key.start_mark.index] + "_base" + text[base_key.end_mark.index:]
        loaded = load_typed(
            text, schema, source, allow_missing=True, whole_items=True,
            missing_hint=WHOLE_ITEMS_HINT,
            defaults=base if schema is Scenario else schema(**_fields_of(base)))
    return Scenario(**_fields_of(loaded))


def _fields_of(scenario) -> dict:
    return {field.name: getattr(scenario, field.name) for field in dc.fields(Scenario)}


def _base_nodes(root) -> tuple:
    """The key and value nodes of the root's ``base`` entry, or (None, None)."""
    if not isinstance(root, yaml.MappingNode):
        return None, None
    for key, value in root.value:
        if isinstance(key, yaml.ScalarNode) and key.tag.endswith(":str") and key.value == "base":
            return key, value
    return None, None


def _base_scenario(node, text: str, source: str, base_dir: Path, bases: tuple[Path, ...],
                   relative: str) -> Scenario:
    """The scenario a partial file's ``base`` names (:func:`read_scenario`)."""
    where = f"{source} line {node.start_mark.line + 1}: base"
    allowed = f"must be one of {', '.join(BASES)} or a scenario file (relative to {relative})"
    if not isinstance(node, yaml.ScalarNode) or not node.tag.endswith(":str") \
            or not node.value.strip():
        shown = text[node.start_mark.index:node.end_mark.index]
        raise ConfigError(f"{where} = {show(' '.join(shown.split()))[1:-1] or '(empty)'}: "
                          f"{allowed}")
    value = node.value
    if value in BASES:
        return BASES[value]()
    shown = f"{where} = {cut(one_line(value, escape=True))}"
    try:
        path = Path(value) if Path(value).is_absolute() else base_dir / value
        resolved = path.resolve()
    except (OSError, ValueError, RuntimeError) as error:
        raise ConfigError(one_line(f"{shown}: {allowed} ({error})", escape=True)) from None
    if resolved in bases or len(bases) >= MAX_BASE_DEPTH:
        raise ConfigError(f"{shown}: the bases stand on one another in a circle, or more than "
                          f"{MAX_BASE_DEPTH} deep")
    try:
        text_of_base = read_config_text(path)
    except ConfigError as error:
        raise ConfigError(f"{shown}: {allowed}; {error}") from None
    return read_scenario(text_of_base, str(path), resolved.parent, bases + (resolved,))


def _schema() -> type:
    """The YAML schema of a scenario: :class:`Scenario`, its ``controller`` any controller
    registered *now* (a controller registered after this module was imported, e.g. in a
    notebook, is read and written with its tag too)."""
    registered = tuple(CONFIGS)
    if registered == typing.get_args(ControllerConfig):
        return Scenario
    fields = []
    for field in dc.fields(Scenario):
        kind = typing.Union[registered] if field.name == "controller" else field.type  # noqa: UP007
        fields.append((field.name, kind, dc.field(default_factory=field.default_factory)))
    return dc.make_dataclass("Scenario", fields)


#: A run is judged over this window at the end of each phase (s): the free motion's
#: [motion_end − SUMMARY_WINDOW, motion_end] and the contact phase's [duration −
#: SUMMARY_WINDOW, duration] (:func:`drake_coop.results.summarize`).
SUMMARY_WINDOW = 0.05
#: The least share of its push towards the centre that each hand must be able to exert as
#: internal force when a squeeze is commanded (:func:`~drake_coop.math.cooperative_kinematics.
#: squeeze_shares`: 1 for opposed hands, 0 for two hands at one point).
MIN_SQUEEZE_SHARE = 0.5
#: Each judged window holds at least this many logged samples.
MIN_WINDOW_SAMPLES = 5

def motion_end_rate(scenario: Scenario) -> float:
    """v̂ of the motion profile: ``task.touchdown_speed`` times the motion's duration over the
    path's length (from ``plant.ball.initial_pose`` to ``task.final_position``); 0 when the
    speed is 0. ConfigError, naming ``task.touchdown_speed`` and its allowed range, when v̂ is
    outside [0, :data:`~drake_coop.math.trajectories.MAX_END_RATE`] (s would not be monotone) or a
    speed is asked of a path of zero length that turns (a turn in place has no path speed).

    A task that neither moves nor turns (a hold: zero path, ``rotation_deg`` 0) has no motion to
    arrive with, so its speed is ignored (v̂ = 0) rather than refused: the default speed would
    otherwise refuse every hold made from :class:`Scenario` by moving ``final_position`` onto the
    start, as :func:`drake_coop.run.rebuilt_end_of_motion_radius` does."""
    task = scenario.task
    speed = task.touchdown_speed
    if not isinstance(speed, (int, float)) or not math.isfinite(speed) or speed < 0:
        raise ConfigError(f"task.touchdown_speed = {show(speed)}: must be a finite speed >= 0 "
                          f"m/s")
    if speed == 0:
        return 0.0
    start = scenario.plant.ball.initial_pose.GetDeterministicValue().translation()
    length = float(np.linalg.norm(np.asarray(task.final_position, dtype=float) - start))
    duration = task.motion_end - task.motion_start
    if length < 1e-9 and task.rotation_deg == 0:
        return 0.0
    if length < 1e-9:
        raise ConfigError(f"task.touchdown_speed = {show(speed)}: must be 0, the path has zero "
                          f"length (task.final_position is plant.ball.initial_pose's position; "
                          f"the task only turns, by task.rotation_deg = {show(task.rotation_deg)})")
    rate = speed * duration / length
    if rate > MAX_END_RATE:
        highest = MAX_END_RATE * length / duration
        raise ConfigError(f"task.touchdown_speed = {show(speed)}: must be within [0, "
                          f"{highest:.4g}] m/s ({MAX_END_RATE:g} times the path's average speed "
                          f"{length:.4g} m / {duration:.4g} s; faster, the motion profile would "
                          f"overshoot and come back)")
    return rate


SCHEMES = ("semi_explicit_euler", "runge_kutta3", "implicit_euler", "radau3",
           "velocity_implicit_euler")


def validate_scenario(scenario: Scenario) -> None:
    """Raise :class:`ConfigError` (field and allowed range) if ``scenario`` cannot be run.

    First every field is checked to be of its type as a file would give it
    (:func:`~drake_coop.config.objects.check_object`: nothing built in Python is converted).

    The geometric checks that need the arms' models (reach along the task, singular or
    near-singular configurations, L and L̃ regular) run when the diagram is built, still before
    any simulation (:func:`drake_coop.diagrams.scenario_diagram.check_task_feasible`).
    """
    check_object(scenario, Scenario, "", fields=dc.fields(_schema()))  # registered controllers
    validate_plant_config(scenario.plant, typed=True)
    validate_controller(scenario.controller, "controller")
    validate_faults(scenario.faults)
    step = scenario.plant.formulation.time_step
    if step > 0:
        ticks = 1.0 / (scenario.controller.rate * step)
        if abs(ticks - round(ticks)) > 1e-9 * ticks or round(ticks) < 1:
            raise ConfigError(
                f"plant.formulation.time_step = {step:g}: must divide the control period "
                f"1 / controller.rate = {1.0 / scenario.controller.rate:g} s (the discrete "
                f"plant steps between the controllers' ticks)")

    task, simulation = scenario.task, scenario.simulation
    require_positive("simulation.duration", simulation.duration)
    flat = [] if task.segments else [
        (f"task.{phase}_{end}", getattr(task, f"{phase}_{end}"))
        for phase in ("motion", "squeeze", "contact") for end in ("start", "end")]
    for field, value in [("simulation.duration", simulation.duration)] + flat:
        if isinstance(value, (int, float)) and value > MAX_TIME_S:
            raise ConfigError(f"{field} = {show(value)}: must be at most {MAX_TIME_S:g} s")
    if scenario.faults.sensors.active():
        arms, rate = len(scenario.plant.arms), scenario.controller.rate
        size = (math.ceil(simulation.duration * rate) + 2) * arms * FAULT_SCHEDULE_BYTES
        if size > MAX_FAULT_SCHEDULE_BYTES:
            longest = math.floor(
                (MAX_FAULT_SCHEDULE_BYTES // (arms * FAULT_SCHEDULE_BYTES) - 3) / rate)
            raise ConfigError(
                f"simulation.duration = {show(simulation.duration)}: with sensor faults at most "
                f"{longest} s at controller.rate = {rate:g} Hz with {arms} arms (their noise and "
                f"drop-outs are drawn for every tick and sensor before the run, "
                f"{size / 2**20:.0f} MiB for this one; at most "
                f"{MAX_FAULT_SCHEDULE_BYTES / 2**20:.0f} MiB)")
    require_positive("simulation.log_period", simulation.log_period)
    period, longest = 1.0 / scenario.controller.rate, SUMMARY_WINDOW / MIN_WINDOW_SAMPLES
    if not period - 1e-12 <= simulation.log_period <= longest + 1e-12:
        # Finer than a control tick logs the discrete signals twice; coarser leaves the judged
        # windows without samples.
        raise ConfigError(f"simulation.log_period = {simulation.log_period:g}: must be within "
                          f"[{period:g}, {longest:g}] s (from one control period, 1 / "
                          f"controller.rate, to {MIN_WINDOW_SAMPLES} samples per judged "
                          f"{SUMMARY_WINDOW:g} s window)")
    if not 0 <= simulation.path_checks <= MAX_PATH_CHECKS:
        raise ConfigError(f"simulation.path_checks = {simulation.path_checks}: must be an "
                          f"integer within [0, {MAX_PATH_CHECKS}] (poses along the commanded path "
                          f"checked before the run, about 0.2 s each)")
    simulator = simulation.simulator
    if simulator.integration_scheme not in SCHEMES:
        raise ConfigError(f"simulation.simulator.integration_scheme = "
                          f"{show(simulator.integration_scheme)}: must be one of {SCHEMES}")
    require_nonnegative("simulation.simulator.max_step_size", simulator.max_step_size)
    if 0.0 < simulator.max_step_size < MIN_STEP_S:
        raise ConfigError(f"simulation.simulator.max_step_size = {show(simulator.max_step_size)}: "
                          f"must be 0 (derived from the plant) or at least {MIN_STEP_S:g} s")
    require_positive("simulation.simulator.accuracy", simulator.accuracy)
    if not MIN_ACCURACY <= simulator.accuracy <= 1.0:
        raise ConfigError(f"simulation.simulator.accuracy = {show(simulator.accuracy)}: must be "
                          f"within [{MIN_ACCURACY:g}, 1] (an error-controlled integrator's "
                          f"relative accuracy)")
    require_nonnegative("simulation.simulator.target_realtime_rate",
                         simulator.target_realtime_rate)
    if simulator.start_time != 0.0:
        raise ConfigError(f"simulation.simulator.start_time = {show(simulator.start_time)}: "
                          f"must be 0 (the task's times count from the start of the run)")
    if task.segments:
        _validate_segment_task(scenario)
        return
    require_vector("task.final_position", task.final_position, 3)
    axis = require_vector("task.rotation_axis", task.rotation_axis, 3)
    if np.linalg.norm(axis) < 1e-9:
        raise ConfigError("task.rotation_axis: must not be zero")
    if not math.isfinite(task.rotation_deg) or abs(task.rotation_deg) >= 90.0:
        # The angle/axis error ξ and L of (8)–(9) hold only for |θ| < 90°; see the feasibility
        # check for the margin kept along the whole task.
        raise ConfigError(f"task.rotation_deg = {show(task.rotation_deg)}: must be within "
                          f"(-90, 90) deg (the angle/axis error needs |θ| < 90°)")
    for name in ("squeeze_force", "contact_force"):
        value = getattr(task, name)
        if not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
            raise ConfigError(f"task.{name} = {show(value)}: must be a finite force >= 0 N")
        require_commanded_force(f"task.{name}", value,
                                COMMANDED_FORCE_LIMITS[name.partition("_")[0]], scenario.plant)
    for phase in ("motion", "squeeze", "contact"):
        start = getattr(task, f"{phase}_start")
        end = getattr(task, f"{phase}_end")
        require_nonnegative(f"task.{phase}_start", start)
        require_nonnegative(f"task.{phase}_end", end)
        if not end - start >= MIN_PHASE_S:  # Drake's trajectories abort on shorter segments
            raise ConfigError(f"task.{phase}_end = {end}: must be later than "
                              f"task.{phase}_start = {start}, by at least {MIN_PHASE_S:g} s")
    motion_end_rate(scenario)
    if task.squeeze_force > 0:
        _require_squeeze_grasps(scenario, f"task.squeeze_force = {task.squeeze_force:g} N")
    if task.contact_start < task.motion_end:
        raise ConfigError(f"task.contact_start = {task.contact_start}: the contact force can "
                          f"only be commanded once the motion has ended (task.motion_end = "
                          f"{task.motion_end})")
    if simulation.duration <= task.motion_end:
        raise ConfigError(f"simulation.duration = {simulation.duration:g}: must be longer than "
                          f"task.motion_end = {task.motion_end:g} (the free-motion phase)")
    bottom = task.final_position[2] - scenario.plant.ball.radius
    height = scenario.plant.environment.height
    if bottom < height - 1e-9:
        raise ConfigError(f"task.final_position: the ball's lowest point would be at z = "
                          f"{bottom:.4g} m, below the surface at {height} m; command the "
                          f"position at first touch and the force with task.contact_force")
    if task.contact_force > 0 and bottom > height + 1e-6:
        raise ConfigError(f"task.contact_force = {task.contact_force} N needs the ball on the "
                          f"surface at the end of the motion: task.final_position[2] must be "
                          f"{height + scenario.plant.ball.radius} m (it is "
                          f"{task.final_position[2]} m)")


def _validate_segment_task(scenario: Scenario) -> None:
    """The checks of a task of segments (:func:`~drake_coop.config.segments.validate_segments`)
    and the squeeze's grasp check of :func:`validate_scenario`."""
    flat = TaskConfig()
    for field in dc.fields(TaskConfig):
        if field.name == "segments":
            continue
        value = getattr(scenario.task, field.name)
        if not _same_value(value, getattr(flat, field.name)):
            raise ConfigError(f"task.{field.name} = {show(value)}: a task of segments does not "
                              f"use it (task.segments states the task); leave it out, or state "
                              f"it in a segment")
    plan = validate_segments(scenario.task, scenario.plant, scenario.simulation.duration)
    for segment in plan:
        if segment.end > MAX_TIME_S:
            raise ConfigError(f"{segment.field}: ends at {segment.end:g} s, must end by "
                              f"{MAX_TIME_S:g} s")
    squeezes = [segment for segment in plan if segment.squeeze_to > 0]
    if squeezes:
        _require_squeeze_grasps(scenario, f"{squeezes[0].field}.squeeze.force = "
                                          f"{squeezes[0].squeeze_to:g} N")


def _same_value(a, b) -> bool:
    """Whether two config values (numbers or lists of numbers) are equal."""
    try:
        return bool(np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float)))
    except (TypeError, ValueError):
        return a == b


def _require_squeeze_grasps(scenario: Scenario, what: str) -> None:
    shares = squeeze_shares([-np.asarray(arm.grasp_point, dtype=float)
                             for arm in scenario.plant.arms])
    weakest = int(np.argmin(shares))
    if shares[weakest] < MIN_SQUEEZE_SHARE:
        raise ConfigError(
            f"plant.arms[{weakest}].grasp_point = "
            f"{show(scenario.plant.arms[weakest].grasp_point)}: this hand can exert only "
            f"{shares[weakest]:.0%} of its push as internal force (the rest moves the ball), "
            f"at least {MIN_SQUEEZE_SHARE:.0%} is needed for {what}; place the grasps so they "
            f"oppose each other")


def three_arm_scenario() -> Scenario:
    """The paper's task with three arms, 120° apart around the ball's equator
    (:func:`ring_scenario` of 3): the squeeze is the paper's 10 N of total internal force, now
    shared by three hands."""
    return ring_scenario(3)


def ring_scenario(count: int) -> Scenario:
    """The paper's task with ``count`` arms evenly around the ball's equator, the first at −90°.

    Each base stands 0.45 m from the ball's start, 0.25 m above it, facing it.
    """
    from drake_coop.config.plant import ArmConfig, world_pose

    scenario = Scenario()
    ball = np.asarray(scenario.plant.ball.initial_pose.translation, dtype=float)
    arms = []
    for i, angle in enumerate(np.radians(-90.0 + 360.0 * np.arange(count) / count)):
        direction = np.array([math.cos(angle), math.sin(angle), 0.0])
        arms.append(ArmConfig(
            name=f"arm{i + 1}",
            base_pose=world_pose(ball + 0.45 * direction + [0.0, 0.0, 0.25],
                                 [0.0, 0.0, math.degrees(angle) + 180.0]),
            grasp_point=list(scenario.plant.ball.radius * direction),
            initial_guess_deg=[0.0, 60.0, -90.0, 0.0, 30.0, 0.0]))
    scenario.plant.arms = arms
    return scenario


#: The scenarios a partial scenario file may name as its ``base`` (:func:`read_scenario`).
BASES = {"paper": Scenario, "three_arm": three_arm_scenario}

