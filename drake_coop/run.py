"""Simulate a scenario: build its diagram, check it, run Drake's Simulator, measure the run.

:func:`run_scenario` builds the scenario's diagram (the cell, the task, the chosen controller:
:mod:`drake_coop.diagrams.scenario_diagram`), refuses a sampled closed loop that is unstable at
the start, held at ``simulation.path_checks`` poses along the commanded path or held at its end
(:func:`prepare_run`), simulates it with Drake's ``Simulator``
(configured from the plant's modes, :mod:`drake_coop.diagrams.integration`), and returns the logged
signals with the figures of merit and their verdicts (:mod:`drake_coop.results`). A run that
fails (a non-finite signal, a torque beyond its limit for too long, a diverging integrator) keeps
what was logged up to then and is marked ``failed`` with the diagnosis. The same function serves
the CLI, the notebooks, the tests and ``drake-coop compare``; :mod:`drake_coop.io.folders` writes
the result files.
"""

import collections
import dataclasses as dc
import math
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator, SimulatorConfig

from drake_coop.config.keys import dotted, scenario_tree, show_value, tree_differences, value_at
from drake_coop.config.scenario import Scenario, validate_scenario
from drake_coop.diagrams.integration import resolve_simulator_config
from drake_coop.diagrams.scenario_diagram import (
    DiagramCache,
    ScenarioDiagram,
    build_diagram,
    derived_signals,
)
from drake_coop.results import RunResult, missed_commands, summarize
from drake_coop.stability.checks import check_before_run
from drake_coop.stability.holds import (
    FINAL_HOLD_TOLERANCE,
    deterministic,
    diagnose_loop,
    final_hold_stable,
)
from drake_coop.stability.multipliers import closed_loop_multipliers, spectral_radius

#: Simulated time per Simulator.AdvanceTo call (s), the progress granularity.
PROGRESS_CHUNK = 0.01
#: A failed run is diagnosed at a snapshot of the diagram taken every SNAPSHOT_PERIOD (s),
#: the older of the last two: 50–100 ms before the failure. (A context clone costs about 0.75 ms.)
SNAPSHOT_PERIOD = 0.05


@dc.dataclass
class PreparedRun:
    """A scenario built and checked, ready to simulate (:func:`prepare_run`)."""

    built: ScenarioDiagram
    simulator_config: SimulatorConfig
    radius: float                 #: one-tick spectral radius at the initial hold
    end_radius: float | None      #: the same held at the end of the commanded motion
    #: (t, ρ) held at each of ``simulation.path_checks`` poses along the commanded path
    path_radii: list = dc.field(default_factory=list)
    #: each check's ``{"check", "s", "served", "computed"}`` (:func:`check_before_run`)
    check_timings: list = dc.field(default_factory=list)
    prepare_s: float = 0.0        #: wall time of :func:`prepare_run`


def prepare_run(scenario: Scenario, meshcat=None, check_path: bool = True,
                monitor: bool = False, diagrams: DiagramCache | None = None) -> PreparedRun:
    """Everything before the simulation: validate, build, check the sampled loop's stability.

    Raises :class:`~drake_coop.errors.ConfigError` on bad input. A loop that is unstable at the
    initial hold or (with ``check_path``) held along the commanded path — at
    ``simulation.path_checks`` poses inside it (:func:`path_check_times`) and at its end, each
    with the squeeze commanded there held in the sensors (:func:`held_radius`) — is refused with
    its cause: each field where ``scenario`` differs from the paper's scenario is put back to the
    paper's value, one at a time, and the message names those that make the loop stable again
    (:func:`stability_causes`).

    The loop is checked without the sensors' noise, quantization and drop-outs
    (:func:`deterministic`): they are disturbances and non-smooth maps that a linearization
    cannot see (quantization has no slope), and what they do is what the run measures. Bias,
    drift, the drives' faults and the model errors are in the checked loop.

    With ``diagrams`` (and no ``meshcat``) the diagrams come from that cache, built once per
    structure (:class:`~drake_coop.diagrams.scenario_diagram.DiagramCache`).
    """
    start = time.perf_counter()
    validate_scenario(scenario)
    cached = diagrams is not None and meshcat is None
    built = (diagrams.build(scenario, monitor=monitor) if cached
             else build_diagram(scenario, meshcat=meshcat, monitor=monitor))
    period = built.controller.period
    simulator_config = resolve_simulator_config(built.diagram, period,
                                                scenario.simulation.simulator,
                                                context=built.create_context())
    checked = deterministic(scenario)
    checked_built = built if checked is scenario else (
        diagrams.build(checked) if cached else build_diagram(checked))
    timings: list = []
    radius, path_radii, end_radius = check_before_run(checked_built, simulator_config,
                                                      check_path, timings)
    return PreparedRun(built, simulator_config, radius, end_radius, path_radii, timings,
                       time.perf_counter() - start)


def active_faults(scenario: Scenario) -> list[str]:
    """Every fault field of ``scenario`` that differs from none, as ``faults.x.y = value``."""
    ours = scenario_tree(scenario)["faults"]
    none = scenario_tree(Scenario())["faults"]
    return [f"faults.{dotted(path)} = {show_value(value_at(ours, path))}"
            for path in tree_differences(ours, none) if path != ("seed",)]


def run_scenario(scenario: Scenario, progress: bool = False,
                 analyze_final_hold: bool = True, meshcat=None,
                 record: bool = False, check_path: bool = True,
                 prepared: PreparedRun | None = None, monitor: bool = False,
                 diagrams: DiagramCache | None = None) -> RunResult:
    """Build, check and simulate ``scenario``; ``progress`` shows a progress bar on stderr.

    Raises :class:`~drake_coop.errors.ConfigError` (before simulating) on bad input, including a
    sampled closed loop that is unstable at the start or, with ``check_path``, held along the
    commanded path or at its end (:func:`prepare_run`; pass its result as ``prepared`` to skip
    that work). With ``analyze_final_hold`` the summary also holds the loop's spectral
    radius at the end of the run (in contact, commands constant).
    With a ``meshcat`` the run is drawn there live; with ``record`` (a Meshcat of its own if none
    is given) it is also recorded, and ``replay_html`` holds the self-contained replay.

    The result's ``status`` is ``met`` (every command met, :func:`drake_coop.results.commands_met`),
    ``missed`` (the run finished, some command was not met: the summary's verdicts say which) or
    ``failed`` (the run stopped early; ``error`` holds the diagnosis).
    With ``monitor`` (HeckCascade only) the paper's Lyapunov functions are logged too
    (:mod:`drake_coop.systems.lyapunov_monitor`; ``build_diagram(monitor=True)``).
    ``diagrams``: a cache to build from (:func:`prepare_run`).
    """
    if record and meshcat is None:
        from pydrake.geometry import Meshcat

        meshcat = Meshcat()
    if prepared is None:
        prepared = prepare_run(scenario, meshcat=meshcat, check_path=check_path,
                               monitor=monitor, diagrams=diagrams)
    built, simulator_config = prepared.built, prepared.simulator_config
    radius, end_radius = prepared.radius, prepared.end_radius
    period = built.controller.period
    simulator = Simulator(built.diagram, built.create_context())
    ApplySimulatorConfig(simulator_config, simulator)
    duration = scenario.simulation.duration
    bar = _progress_bar(duration) if progress else None
    status, error = "running", None
    if record:
        built.visualizer.StartRecording(False)
    start = time.perf_counter()
    snapshots = collections.deque(maxlen=2)  # contexts at recent ticks, for a diagnosis
    chunks_per_snapshot = max(1, round(SNAPSHOT_PERIOD / PROGRESS_CHUNK))
    try:
        simulator.Initialize()
        t = 0.0
        chunk = 0
        while t < duration - 1e-12:
            if chunk % chunks_per_snapshot == 0:
                snapshots.append(simulator.get_context().Clone())
            chunk += 1
            t = min(duration, t + PROGRESS_CHUNK)
            simulator.AdvanceTo(t)
            if bar is not None:
                bar.update(round(simulator.get_context().get_time() * 1000) - bar.n)
        status = "finished"
    except (RuntimeError, ValueError, ArithmeticError) as failure:
        status = "failed"
        error = f"{type(failure).__name__}: {failure}"
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - start
    if status == "failed" and snapshots:
        error += " — " + diagnose_loop(built, snapshots[0], period, simulator_config)
        if deterministic(scenario) is not scenario and radius is not None:
            error += (f"; the checks before the run hold the loop without the sensors' noise, "
                      f"quantization and drop-outs (one-tick spectral radius {radius:.4f} at the "
                      f"start), which then drove it from there")
    if status == "failed" and active_faults(scenario):
        error += " — with the faults " + ", ".join(active_faults(scenario))
    context = simulator.get_context()
    replay = None
    if record:
        built.visualizer.StopRecording()
        built.visualizer.PublishRecording()
        replay = meshcat.StaticHtml()
    # The loop at the end of the task (commands constant, in contact): a fixed point again.
    final_radius = None
    mark = time.perf_counter()
    if status == "finished" and analyze_final_hold:
        final_radius = spectral_radius(
            closed_loop_multipliers(built.diagram, context, period, simulator_config))
    final_hold_s, mark = time.perf_counter() - mark, time.perf_counter()
    logs = collect_logs(built, context)
    summary = summarize(scenario, logs)
    reached = float(context.get_time())
    missed = missed_commands(summary)
    if final_radius is not None and not final_hold_stable(final_radius, built.entry):
        # The commands may be met at the end, but a loop that is unstable there will not keep
        # them (a 60 N squeeze: ρ = 1.00075 in contact, the tilt about x_w grows at 0.75 rad/s
        # once noise excites it): not "met".
        missed.append(f"final_hold.closed_loop_stable (one-tick spectral radius "
                      f"{final_radius:.6f} > 1 + {FINAL_HOLD_TOLERANCE:g})")
    if status == "finished":
        status = "met" if not missed else "missed"
    summary.update(
        status=status, error=error, commands_met=status == "met",
        missed=missed if status == "missed" else [],
        simulated_time_s=reached, wall_time_s=wall,
        real_time_factor=reached / wall if wall > 0 else math.nan,
        closed_loop_spectral_radius=radius,
        closed_loop_spectral_radius_end_of_motion=end_radius,
        closed_loop_spectral_radius_path=(max(r for _, r in prepared.path_radii)
                                          if prepared.path_radii else None),
        closed_loop_path_times_s=[t for t, _ in prepared.path_radii],
        closed_loop_spectral_radius_final=final_radius,
        integrator={"scheme": simulator_config.integration_scheme,
                    "step_s": simulator_config.max_step_size,
                    "error_control": simulator_config.use_error_control},
    )
    timings = {"prepare": prepared.prepare_s, "checks": prepared.check_timings,
               "simulation": wall, "final_hold": final_hold_s,
               "logs": time.perf_counter() - mark}
    return RunResult(scenario, status, error, reached, wall, logs, summary, replay, timings)


def _progress_bar(duration: float):
    from tqdm import tqdm

    return tqdm(total=round(duration * 1000), unit=" simulated ms", desc="simulating", leave=False)


def collect_logs(built: ScenarioDiagram, context) -> dict[str, np.ndarray]:
    """Every logged signal of ``built`` at ``context`` (a Simulator's), with the derived ones:
    "time" (N,) and each signal (N, size)."""
    logs = {}
    for name, logger in built.loggers.items():
        log = logger.FindLog(context)
        logs.setdefault("time", log.sample_times().copy())
        logs[name] = log.data().T.copy()
    n = min(len(data) for data in logs.values())  # a failed run may leave one sample short
    logs = {name: data[:n] for name, data in logs.items()}
    return logs | derived_signals(built, logs)
