"""Benchmarks: every speed figure docs/benchmarks.md states (real time, cost per arm and per
stage, the work around a run, cold starts), measured in one run and printed next to the goals.

    .venv/bin/python benchmarks/speed_benchmark.py [--repeats 3] [--json] [--quick]
    .venv/bin/python benchmarks/speed_benchmark.py --table-from saved.json

1. Real-time factor (simulated s / wall s of ``Simulator.AdvanceTo`` alone: build, checks and
   ``Initialize`` excluded) of the paper scenario (``Scenario()``: full cascade, 1 kHz, 2 arms),
   of the same with 3 arms (``three_arm_scenario``) and with 4 arms (placed as that helper
   places three: bases 0.45 m out and 0.25 m up, evenly around the ball's equator, the first at
   -90°); each cell built and checked by ``prepare_run`` (a refused cell is reported as such),
   simulated for ``simulation.duration`` with the integrator ``run_scenario`` would use. The cost
   per added arm is the difference in µs per control tick, 2 -> 3 and 3 -> 4 arms (the step the
   plant's modes allow shrinks with the arms: steps per tick are printed).
2. µs per tick of the paper's cell held still by Drake's C++ ``InverseDynamicsController``
   (``JointInverseDynamicsHold``) and by the Python ``GravityCompensationHold``
   (``build_hold_diagram``, as ``plant_benchmark.py``), and of the plant alone: the cell with no
   controller, its actuation inputs fixed to the holding torques at the initial state
   (g_i(q_i) + J_iᵀ h_i), integrated with the paper scenario's step; the ratio cascade / C++ hold.
3. Each stage's µs per tick (``plant_benchmark.stage_tick_times``: the stage alone, inputs fixed
   to their values at t = 0.6 s) and the residual: the cascade's µs per tick minus the plant alone
   minus all stages (Drake's framework, event dispatch, the loggers, the ports' plumbing).
4. In a warm process (after one full run of ``run_scenario(Scenario())`` in it): the wall time of
   each phase of ``run_scenario(Scenario())``, by wrapping the functions ``run.py`` (and
   ``build_diagram``) call with timers, nested (only in this process; the package is not changed;
   "(rest)" is a call's time outside the wrapped calls inside it).
   The work around the run is the whole call minus ``Simulator.AdvanceTo``. Phases are those of
   the repetition with the least work around the run.
5. Cold processes: ``drake-coop run --out <tmp>/paper --overwrite`` (the paper scenario, figures,
   the Lyapunov monitor on as the CLI's default), wall time from the parent; the same run
   instrumented (the CLI's ``main`` called in a fresh interpreter with timers on imports,
   ``run_scenario``, the data files, the figures and the folder's commit; the CLI has no
   ``--no-figures``); and ``python -c "import drake_coop.run"``, also with Python's bytecode
   cached in a temporary ``PYTHONPYCACHEPREFIX`` (an environment with PYTHONDONTWRITEBYTECODE
   compiles drake_coop's sources in every process).

Every figure is the best of ``--repeats`` (default 3) measured in this run; only the goals are
constants. The simulations of 1. and 2. are taken in turn, one of each per round, so that the
machine's drift (its speed changes by up to 2× within minutes) is not in their ratios.
``--json`` prints one JSON object on stdout and nothing else (progress goes to stderr);
``--table-from`` prints the table of such a JSON again. ``--quick`` (for the test) shortens
everything: 0.05 s simulated per cell, a five times faster task for the phases and the cold
run, one repetition, no plain ``drake-coop run`` beside the instrumented one; its figures are
not the stated ones. The machine's timing varies from run to run: compare the figures of one run.
"""

import argparse
import collections
import contextlib
import dataclasses as dc
import importlib
import importlib.util
import json
import os
import shutil
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path
from unittest import mock

from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder

import drake_coop
from drake_coop import run as run_module
from drake_coop.config.controllers import GravityCompensationHold, JointInverseDynamicsHold
from drake_coop.config.plant import PlantConfig
from drake_coop.config.scenario import Scenario, ring_scenario, scenario_yaml
from drake_coop.diagrams import scenario_diagram
from drake_coop.diagrams.cell import add_cell
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config, resolve_simulator_config
from drake_coop.errors import ConfigError
from drake_coop.stability import checks as checks_module
from drake_coop.stability import holds as holds_module
from drake_coop.stability import multipliers as analysis

cell_module = importlib.import_module("drake_coop.diagrams.cell")

#: The speed goals docs/benchmarks.md states.
GOAL_PAPER_RTF = 5.0          #: the paper scenario, real-time factor, at least
GOAL_THREE_ARMS_RTF = 3.5     #: three arms, real-time factor, at least
GOAL_RATIO_TO_CXX_HOLD = 1.3  #: the cascade's cost / the C++ hold's, at most
GOAL_AROUND_RUN_S = 0.2       #: the work around a run in a warm process (s), at most
GOAL_COLD_RUN_S = 1.5         #: a cold ``drake-coop run`` of the paper scenario (s), at most

ARM_COUNTS = (2, 3, 4)
#: Simulated seconds per cell in ``--quick``.
QUICK_DURATION = 0.05
#: Simulated seconds of each diagram run untimed before its timed simulations.
WARM_UP_S = 0.01
#: Repetitions of each stage's work per measurement (``stage_tick_times``), full and quick.
STAGE_REPEATS, QUICK_STAGE_REPEATS = 2000, 200


def _plant_benchmark():
    """``benchmarks/plant_benchmark.py`` as a module (it is a script beside this one)."""
    path = Path(__file__).resolve().parent / "plant_benchmark.py"
    spec = importlib.util.spec_from_file_location("plant_benchmark", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_STARTED = time.perf_counter()


def _log(text: str) -> None:
    print(f"[{time.perf_counter() - _STARTED:6.1f} s] {text}", file=sys.stderr, flush=True)


# ---------------------------------------------------------------------------------------------
# 1-2. Simulation alone


def cell_scenario(count: int) -> Scenario:
    """The paper's task with ``count`` arms: 2 the paper's own cell, more
    :func:`drake_coop.config.scenario.ring_scenario` (3: ``three_arm_scenario``)."""
    return Scenario() if count == 2 else ring_scenario(count)


def quick_scenario(scenario: Scenario) -> Scenario:
    """``scenario`` with its task five times faster and 0.2 s long (``--quick`` only)."""
    task = scenario.task
    for name in ("motion_start", "motion_end", "squeeze_start", "squeeze_end", "contact_start",
                 "contact_end"):
        setattr(task, name, getattr(task, name) / 5.0)
    scenario.simulation.duration = 0.2
    return scenario


@dc.dataclass
class Timing:
    """The best of some simulations of one diagram."""

    wall_s: float           #: wall time of AdvanceTo(duration)
    duration_s: float       #: simulated time
    rate_hz: float          #: control ticks per simulated second
    steps: int              #: integrator steps taken

    @property
    def real_time_factor(self) -> float:
        return self.duration_s / self.wall_s

    @property
    def us_per_tick(self) -> float:
        return self.wall_s / (self.duration_s * self.rate_hz) * 1e6

    @property
    def steps_per_tick(self) -> float:
        return self.steps / (self.duration_s * self.rate_hz)


@dc.dataclass
class SimulationTimer:
    """One timed simulation of a diagram: a fresh Simulator (the diagram's default context),
    Initialize, then AdvanceTo(duration) timed alone (:meth:`once`); the first call is an
    untimed WARM_UP_S of it (numba's kernels loaded, Drake's and Python's first-call costs paid)
    and returns None."""

    diagram: object
    simulator_config: object
    duration: float
    rate: float
    fix_inputs: object = None
    warm: bool = False

    def once(self) -> Timing | None:
        simulator = Simulator(self.diagram)
        ApplySimulatorConfig(self.simulator_config, simulator)
        if self.fix_inputs is not None:
            self.fix_inputs(simulator.get_mutable_context())
        simulator.Initialize()
        if not self.warm:
            self.warm = True
            simulator.AdvanceTo(min(WARM_UP_S, self.duration))
            return None
        start = time.perf_counter()
        simulator.AdvanceTo(self.duration)
        wall = time.perf_counter() - start
        return Timing(wall, self.duration, self.rate,
                      simulator.get_integrator().get_num_steps_taken())


def interleaved_best(timers: dict, repeats: int) -> dict:
    """{name: the best Timing of ``repeats``}, the timers taken in turn, one run of each per
    round (after a warm-up round): this machine's speed drifts by up to 2× within minutes, and
    taking each cell's repeats back to back would put that drift into the ratios between cells."""
    best = {}
    for _ in range(repeats + 1):
        for name, timer in timers.items():
            timing = timer.once()
            if timing is not None and (name not in best or timing.wall_s < best[name].wall_s):
                best[name] = timing
    return best


def cascade_cells(duration: float | None, checked: bool):
    """{arms: SimulationTimer or the refusal's message} and the paper cell's simulator config.

    ``checked``: each cell through ``prepare_run`` (validation, reach, the ρ checks), else only
    built and its step derived (``--quick``)."""
    timings, paper_config = {}, None
    for count in ARM_COUNTS:
        scenario = cell_scenario(count)
        _log(f"  cascade, {count} arms: building")
        try:
            if checked:
                prepared = run_module.prepare_run(scenario)
                built, config = prepared.built, prepared.simulator_config
            else:
                built = scenario_diagram.build_diagram(scenario)
                config = resolve_simulator_config(built.diagram, built.controller.period,
                                                  scenario.simulation.simulator)
        except ConfigError as refused:
            timings[count] = f"refused: {refused}"
            continue
        if count == 2:
            paper_config = config
        span = scenario.simulation.duration if duration is None else duration
        timings[count] = SimulationTimer(built.diagram, config, span, scenario.controller.rate)
    return timings, paper_config


def hold_timing(controller, duration: float, rate: float) -> SimulationTimer:
    """The paper's cell held still by ``controller`` (``build_hold_diagram``, its loggers on),
    with the step derived from the diagram's modes (as ``plant_benchmark.py``)."""
    hold = build_hold_diagram(PlantConfig(), controller)
    config = grasp_simulator_config(hold.diagram, 1.0 / rate, "semi_explicit_euler")
    return SimulationTimer(hold.diagram, config, duration, rate)


def plant_alone_timing(simulator_config, duration: float, rate: float) -> SimulationTimer:
    """The cell alone (no controller, no loggers), each arm's actuation input fixed to
    g_i(q_i) + J_iᵀ h_i at the initial state, with the paper scenario's integrator."""
    builder = DiagramBuilder()
    cell = add_cell(builder, PlantConfig())
    for i, arm in enumerate(cell.arms):
        builder.ExportInput(cell.actuation_input_port(i), f"{arm.name}_actuation")
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    torques = []
    for i, arm in enumerate(cell.arms):
        port = cell.measured_wrench_output_port(i)
        wrench = port.Eval(port.get_system().GetMyContextFromRoot(context))
        arm.model.set_state(arm.initial_positions)
        torques.append(arm.model.gravity_torques() + arm.model.jacobian().T @ wrench)

    def fix_inputs(root):
        for i, torque in enumerate(torques):
            diagram.get_input_port(i).FixValue(root, torque)

    return SimulationTimer(diagram, simulator_config, duration, rate, fix_inputs)


# ---------------------------------------------------------------------------------------------
# 4. The work around a run, phase by phase


class PhaseTimer:
    """Inclusive wall time of wrapped calls, by their nesting path ("a/b/c")."""

    def __init__(self):
        self.stack: list[str] = []
        self.inclusive: dict[str, float] = collections.defaultdict(float)
        self.returned: dict[str, object] = {}  #: the last value each label's call returned

    def wrap(self, label: str, function):
        def timed(*args, **kwargs):
            self.stack.append(label)
            path = "/".join(self.stack)
            start = time.perf_counter()
            try:
                self.returned[label] = function(*args, **kwargs)
                return self.returned[label]
            finally:
                self.inclusive[path] += time.perf_counter() - start
                self.stack.pop()
        return timed

    def tree(self) -> dict[str, float]:
        """Every path's inclusive time, and for each path with children a "(rest)" child: its
        time outside them (so the children of a path add up to it)."""
        out = dict(self.inclusive)
        for path, total in self.inclusive.items():
            children = [t for p, t in self.inclusive.items()
                        if p.startswith(path + "/") and "/" not in p[len(path) + 1:]]
            if children:
                out[f"{path}/(rest)"] = total - sum(children)
        return out


#: Labels of the wrapped calls; SIMULATION is the simulation itself.
SIMULATION = "simulation (Simulator.AdvanceTo)"
LINEARIZATION = "one-tick map by finite differences"


@contextlib.contextmanager
def instrumented(timer: PhaseTimer):
    """The callees of run.py, of the holds and of build_diagram wrapped with ``timer`` (restored
    on exit)."""
    def controller_lookup(original):
        def lookup(config):
            controller = original(config)
            return dc.replace(controller, add=timer.wrap("controller stages", controller.add))
        return lookup

    class TimedSimulator(Simulator):
        Initialize = timer.wrap("Simulator.Initialize", Simulator.Initialize)
        AdvanceTo = timer.wrap(SIMULATION, Simulator.AdvanceTo)

    patches = [
        (run_module, "prepare_run", "prepare_run"),
        (run_module, "build_diagram", "build_diagram"),
        (holds_module, "build_diagram", "build_diagram"),
        (run_module, "validate_scenario", "validate_scenario"),
        (scenario_diagram, "add_cell", "add_cell (plant)"),
        (cell_module, "solve_initial_state", "initial-state IK"),
        (cell_module, "ArmModel", "controllers' arm models (ArmModel)"),
        (cell_module, "ForceTorqueSensors", "ForceTorqueSensors"),
        (scenario_diagram, "check_task_feasible", "feasibility IK (task path)"),
        (run_module, "resolve_simulator_config", "integrator step derivation"),
        (holds_module, "resolve_simulator_config", "integrator step derivation"),
        (checks_module, "check_closed_loop_stable", "initial rho check"),
        (checks_module, "check_path_stable", "path rho checks"),
        (checks_module, "check_end_of_motion_stable", "end-of-motion rho check"),
        (holds_module, "initial_spectral_radius", LINEARIZATION),
        (run_module, "closed_loop_multipliers", "final hold rho check"),
        (run_module, "collect_logs", "collect logs (+ derived signals)"),
        (run_module, "summarize", "summary (figures of merit)"),
    ]
    with contextlib.ExitStack() as stack:
        for module, name, label in patches:
            stack.enter_context(mock.patch.object(module, name,
                                                  timer.wrap(label, getattr(module, name))))
        stack.enter_context(mock.patch.object(scenario_diagram, "lookup",
                                              controller_lookup(scenario_diagram.lookup)))
        stack.enter_context(mock.patch.object(run_module, "Simulator", TimedSimulator))
        yield


def around_run(scenario_of, repeats: int, warm_up: bool = True) -> dict:
    """Phases of ``run_scenario(scenario_of())`` in this process, after a first untimed run
    (``warm_up``): the repetition with the least work around the simulation."""
    if warm_up:
        _log("  warm-up run_scenario")
        run_module.run_scenario(scenario_of())
    best = None
    for _ in range(repeats):
        timer = PhaseTimer()
        with instrumented(timer):
            result = timer.wrap("run_scenario", run_module.run_scenario)(scenario_of())
        tree = {path.removeprefix("run_scenario/"): t for path, t in timer.tree().items()}
        total = tree.pop("run_scenario")
        simulation = tree.get(SIMULATION, 0.0)
        diagram = timer.returned["build_diagram"].diagram
        context = diagram.CreateDefaultContext()
        rotations, quaternions = analysis._charts(diagram, context)
        #  the coordinates a ρ check differences: the state on its manifold
        # (stability/multipliers.py)
        states = (analysis._state_vector(context).size - 6 * len(rotations)
                  - len(quaternions))
        measured = {"total_s": total - simulation, "run_scenario_s": total,
                    "simulation_s": simulation, "status": result.status,
                    "linearized_states": states, "phases_s": tree}
        if best is None or measured["total_s"] < best["total_s"]:
            best = measured
        _log(f"  run_scenario: {total:.3f} s, around the simulation {total - simulation:.3f} s")
    return best


# ---------------------------------------------------------------------------------------------
# 5. Cold processes

#: A fresh interpreter running ``drake-coop``'s ``main`` with timers; argv: JSON out, CLI args.
COLD_PROBE = textwrap.dedent("""
    import json, sys, time
    start = time.perf_counter()
    import drake_coop.cli as cli
    from drake_coop.io import folders as outputs
    imported = time.perf_counter()
    spent = dict(run_scenario_s=0.0, simulation_s=0.0, write_s=0.0, run_data_s=0.0,
                 commit_s=0.0)
    def timed(key, function, wall=False):
        def wrapper(*args, **kwargs):
            begin = time.perf_counter()
            try:
                result = function(*args, **kwargs)
            finally:
                spent[key] += time.perf_counter() - begin
            if wall:
                spent["simulation_s"] += result.wall_time
            return result
        return wrapper
    cli.run_scenario = timed("run_scenario_s", cli.run_scenario, wall=True)
    outputs.write_run_data = timed("run_data_s", outputs.write_run_data)
    outputs.OutputTarget.write = timed("write_s", outputs.OutputTarget.write)
    outputs.OutputTarget._commit = timed("commit_s", outputs.OutputTarget._commit)
    status = cli.main(sys.argv[2:])
    spent.update(imports_s=imported - start, main_s=time.perf_counter() - imported,
                 exit_status=status)
    with open(sys.argv[1], "w") as out:
        json.dump(spent, out)
""")


def _cli() -> str:
    beside = Path(sys.executable).parent / "drake-coop"
    found = str(beside) if beside.exists() else shutil.which("drake-coop")
    if found is None:
        raise RuntimeError("drake-coop is not installed beside this Python nor on PATH")
    return found


def _timed_process(command: list[str], allowed=(0,), env=None) -> float:
    start = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - start
    if done.returncode not in allowed:
        raise RuntimeError(f"{' '.join(command)} exited {done.returncode}:\n{done.stderr[-2000:]}")
    return wall


def _numba_stamp() -> str | None:
    """The hash of the package's sources its numba cache was kept for (``drake_coop.math.jit``): it
    changes when a process finds the sources changed and drops the cache, and that process then
    compiles the kernels again (about 10 s)."""
    stamp = Path(drake_coop.__file__).resolve().parent / "__pycache__" / "numba_sources.sha256"
    try:
        return stamp.read_text()
    except OSError:
        return None


def _best_cold(measure, repeats: int) -> tuple[object, int]:
    """Best of ``repeats`` calls of ``measure`` (returning (wall, payload)), leaving out those
    during which numba's cache was dropped (unless all were); and how many were."""
    runs = []
    for _ in range(repeats):
        before = _numba_stamp()
        wall, payload = measure()
        runs.append((_numba_stamp() != before, wall, payload))
    recompiled = sum(flag for flag, _, _ in runs)
    kept = [run for run in runs if not run[0]] or runs
    _, wall, payload = min(kept, key=lambda run: run[1])
    return (wall, payload), recompiled


def cold_runs(scenario_text: str | None, repeats: int, instrumented_only: bool = False) -> dict:
    """Best of ``repeats`` of each cold process (see the module docstring, 5.).

    A repetition during which numba's cache was dropped (a change
    to the package's sources, :func:`_numba_stamp`) pays the kernels' compilation: it is left
    out of the best unless every repetition was, and ``recompiled_numba`` counts them.

    ``import_drake_coop_run_bytecode_s`` is the import with Python's bytecode cached (in a
    temporary PYTHONPYCACHEPREFIX, filled by one untimed import first): the environment may set
    PYTHONDONTWRITEBYTECODE, and then every cold process compiles drake_coop's sources again.
    With ``instrumented_only`` (``--quick``) neither the plain ``drake-coop run`` (its figure is
    then the instrumented process's wall time) nor the bytecode-cached import (None) is run.
    """
    statuses = (0, 3)  # met, missed (a --quick task): the run finished and wrote its folder
    with tempfile.TemporaryDirectory(prefix="speed_benchmark_") as tmp:
        arguments = []
        if scenario_text is not None:
            path = Path(tmp) / "scenario.yaml"
            path.write_text(scenario_text)
            arguments = [str(path)]
        run_args = ["run", *arguments, "--out", f"{tmp}/paper", "--overwrite"]
        run_s, recompiled = None, {"drake_coop_run": 0}
        if not instrumented_only:
            _log(f"  cold drake-coop run x {repeats}")
            cli = [_cli(), *run_args]
            (run_s, _), recompiled["drake_coop_run"] = _best_cold(
                lambda: (_timed_process(cli, statuses), None), repeats)
        _log(f"  cold import drake_coop.run x {repeats}")
        importing = [sys.executable, "-c", "import drake_coop.run"]
        import_s = min(_timed_process(importing) for _ in range(repeats))
        import_bytecode_s = None
        if not instrumented_only:
            _log(f"  cold import drake_coop.run, bytecode cached, x {repeats}")
            cached = {name: value for name, value in os.environ.items()
                      if name != "PYTHONDONTWRITEBYTECODE"}
            cached["PYTHONPYCACHEPREFIX"] = str(Path(tmp) / "pycache")
            _timed_process(importing, env=cached)
            import_bytecode_s = min(_timed_process(importing, env=cached)
                                    for _ in range(repeats))
        _log(f"  cold drake-coop run, instrumented x {repeats}")
        probe_json = Path(tmp) / "probe.json"

        def instrumented_run():
            wall = _timed_process([sys.executable, "-c", COLD_PROBE, str(probe_json), *run_args],
                                  statuses)
            return wall, json.loads(probe_json.read_text()) | {"process_s": wall}

        (_, probe), recompiled["instrumented"] = _best_cold(instrumented_run, repeats)
    figures = probe["write_s"] - probe["run_data_s"] - probe["commit_s"]
    return {
        "drake_coop_run_s": probe["process_s"] if run_s is None else run_s,
        "import_drake_coop_run_s": import_s,
        "import_drake_coop_run_bytecode_s": import_bytecode_s,
        "python_dont_write_bytecode": bool(os.environ.get("PYTHONDONTWRITEBYTECODE")),
        "recompiled_numba": recompiled,
        "instrumented": {
            "process_s": probe["process_s"],
            "interpreter_start_s": probe["process_s"] - probe["imports_s"] - probe["main_s"],
            "imports_s": probe["imports_s"],
            "run_scenario_s": probe["run_scenario_s"],
            "simulation_s": probe["simulation_s"],
            "around_simulation_s": probe["run_scenario_s"] - probe["simulation_s"],
            "write_data_s": probe["run_data_s"],
            "figures_s": figures,
            "commit_s": probe["commit_s"],
            "cli_rest_s": probe["main_s"] - probe["run_scenario_s"] - probe["write_s"],
        },
    }


# ---------------------------------------------------------------------------------------------


def measure(repeats: int, quick: bool) -> dict:
    load_at_start = os.getloadavg()[0]
    duration = QUICK_DURATION if quick else None
    paper = Scenario()
    rate = paper.controller.rate
    span = paper.simulation.duration if duration is None else duration

    _log("1-2. cascade cells, holds and the plant alone, taken in turn")
    cells, paper_config = cascade_cells(duration, checked=not quick)
    if not isinstance(cells[2], SimulationTimer):
        raise RuntimeError(f"the paper scenario itself was {cells[2]}")
    timers = {count: timer for count, timer in cells.items()
              if isinstance(timer, SimulationTimer)}
    timers.update(cxx=hold_timing(JointInverseDynamicsHold(), span, rate),
                  python=hold_timing(GravityCompensationHold(), span, rate),
                  plant=plant_alone_timing(paper_config, span, rate))
    _log(f"  {len(timers)} diagrams x {repeats} rounds of {span:g} s")
    best = interleaved_best(timers, repeats)
    cells = {count: best.get(count, cell) for count, cell in cells.items()}
    cxx, python, plant = best["cxx"], best["python"], best["plant"]

    _log("3. stages")
    stage_tick_times = _plant_benchmark().stage_tick_times
    runs = [stage_tick_times(QUICK_STAGE_REPEATS if quick else STAGE_REPEATS)
            for _ in range(repeats)]
    stages = {stage: min(run[stage] for run in runs) for stage in runs[0]}
    stages_total = sum(t * (len(paper.plant.arms) if "per arm" in s else 1)
                       for s, t in stages.items())

    _log("4. around the run (warm)")
    scenario_of = (lambda: quick_scenario(Scenario())) if quick else Scenario
    around = around_run(scenario_of, repeats, warm_up=not quick)  # quick: warm from 1-3

    _log("5. cold processes")
    cold = cold_runs(scenario_yaml(quick_scenario(Scenario())) if quick else None, repeats,
                     instrumented_only=quick)

    def arms(count, attribute):
        cell = cells[count]
        return getattr(cell, attribute) if isinstance(cell, Timing) else None

    def difference(a, b):
        return None if a is None or b is None else b - a

    cascade = cells[2].us_per_tick
    measured = {
        "config": {"repeats": repeats, "quick": quick, "simulated_s": span,
                   "control_rate_hz": rate, "stage_repeats": QUICK_STAGE_REPEATS if quick
                   else STAGE_REPEATS, "cores": os.cpu_count(),
                   # the machine's 1-minute load average: others' work slows every figure
                   "load_average": [load_at_start, os.getloadavg()[0]]},
        "real_time_factor": {f"cascade_{n}_arms": arms(n, "real_time_factor")
                             for n in ARM_COUNTS},
        "us_per_tick": {
            **{f"cascade_{n}_arms": arms(n, "us_per_tick") for n in ARM_COUNTS},
            "cxx_inverse_dynamics_hold": cxx.us_per_tick,
            "python_gravity_compensation_hold": python.us_per_tick,
            "plant_alone": plant.us_per_tick,
        },
        "steps_per_tick": {
            **{f"cascade_{n}_arms": arms(n, "steps_per_tick") for n in ARM_COUNTS},
            "cxx_inverse_dynamics_hold": cxx.steps_per_tick,
            "python_gravity_compensation_hold": python.steps_per_tick,
            "plant_alone": plant.steps_per_tick,
        },
        "refused": {f"cascade_{n}_arms": cells[n] for n in ARM_COUNTS
                    if not isinstance(cells[n], Timing)},
        "cost_per_added_arm_us_per_tick": {
            "2_to_3": difference(arms(2, "us_per_tick"), arms(3, "us_per_tick")),
            "3_to_4": difference(arms(3, "us_per_tick"), arms(4, "us_per_tick")),
        },
        "ratio_cascade_to_cxx_hold": cascade / cxx.us_per_tick,
        "ratio_cascade_to_python_hold": cascade / python.us_per_tick,
        "stages_us_per_tick": stages,
        "stages_total_us_per_tick": stages_total,
        "residual_us_per_tick": cascade - plant.us_per_tick - stages_total,
        "around_run": around,
        "cold": cold,
    }
    goals = [
        ("paper_real_time_factor", ">=", GOAL_PAPER_RTF, arms(2, "real_time_factor")),
        ("three_arms_real_time_factor", ">=", GOAL_THREE_ARMS_RTF, arms(3, "real_time_factor")),
        ("ratio_cascade_to_cxx_hold", "<=", GOAL_RATIO_TO_CXX_HOLD,
         measured["ratio_cascade_to_cxx_hold"]),
        ("around_run_warm_s", "<=", GOAL_AROUND_RUN_S, around["total_s"]),
        ("cold_drake_coop_run_s", "<=", GOAL_COLD_RUN_S, cold["drake_coop_run_s"]),
    ]
    measured["goals"] = {
        name: {"goal": goal, "sense": sense, "measured": value,
               "met": None if value is None else
               bool(value >= goal if sense == ">=" else value <= goal)}
        for name, sense, goal, value in goals}
    return measured


def _row(label: str, value, unit: str = "", width: int = 58) -> str:
    if value is None:
        shown = "-"
    elif isinstance(value, str):
        shown = value
    else:
        shown = f"{value:.3f}" if abs(value) < 10 else f"{value:.1f}"
    return f"  {label:<{width}} {shown:>10} {unit}".rstrip()


def print_table(m: dict) -> None:
    config = m["config"]
    print(f"Speed benchmark: best of {config['repeats']}, {config['simulated_s']:g} s "
          f"simulated per cell, {config['control_rate_hz']:g} Hz control"
          f"{', QUICK (not the stated figures)' if config['quick'] else ''}")
    if "load_average" in config:
        start, end = config["load_average"]
        print(f"(load average {start:.2f} at the start, {end:.2f} at the end, "
              f"{config['cores']} cores)")
    print("\n1. Cascade (paper scenario's controller), simulation alone:")
    print(f"  {'cell':<28} {'real-time factor':>16} {'us per tick':>12} {'steps per tick':>15}")
    for n in ARM_COUNTS:
        key = f"cascade_{n}_arms"
        rtf, us, steps = (m["real_time_factor"][key], m["us_per_tick"][key],
                          m["steps_per_tick"][key])
        if rtf is None:
            print(f"  {n} arms: {m['refused'][key]}")
            continue
        label = f"{n} arms" + (" (Scenario())" if n == 2 else
                               " (three_arm_scenario)" if n == 3 else " (ring)")
        print(f"  {label:<28} {rtf:>15.2f}x {us:>12.1f} {steps:>15.1f}")
    per_arm = m["cost_per_added_arm_us_per_tick"]
    print(_row("cost per added arm, 2 -> 3 arms", per_arm["2_to_3"], "us per tick"))
    print(_row("cost per added arm, 3 -> 4 arms", per_arm["3_to_4"], "us per tick"))

    print("\n2. The same cell (2 arms), us per tick:")
    us, steps = m["us_per_tick"], m["steps_per_tick"]
    for key, label in (("cascade_2_arms", "full cascade (paper scenario)"),
                       ("cxx_inverse_dynamics_hold",
                        "hold, JointInverseDynamicsHold (C++ InverseDynamicsController)"),
                       ("python_gravity_compensation_hold",
                        "hold, GravityCompensationHold (Python)"),
                       ("plant_alone", "plant alone, constant holding torques")):
        print(_row(f"{label}", us[key], f"us  ({steps[key]:.0f} steps per tick)", 66))
    print(_row("ratio cascade / C++ hold", m["ratio_cascade_to_cxx_hold"], "", 66))
    print(_row("ratio cascade / Python hold", m["ratio_cascade_to_python_hold"], "", 66))

    print("\n3. Stages, us per tick (the stage alone, inputs fixed at t = 0.6 s):")
    for stage, t in m["stages_us_per_tick"].items():
        print(_row(stage, t, "us"))
    print(_row("all stages, 2 arms", m["stages_total_us_per_tick"], "us"))
    print(_row("residual: cascade - plant alone - stages", m["residual_us_per_tick"],
               "us  (framework, events, loggers)"))

    around = m["around_run"]
    print(f"\n4. run_scenario(Scenario()) in a warm process, phases (s; status "
          f"{around['status']}):")
    for path, t in sorted(around["phases_s"].items(), key=lambda item: _phase_order(item[0])):
        depth = path.count("/")
        print(_row("  " * depth + path.rsplit("/", 1)[-1], t, "s", 58))
    ticks = around["linearized_states"] + 1
    check = around["phases_s"].get(f"prepare_run/initial rho check/{LINEARIZATION}")
    print(f"  (a rho check simulates {ticks} single control ticks, one per state coordinate "
          f"and one more"
          + ("" if check is None else f": {check / ticks * 1e3:.2f} ms each at the start") + ")")
    print(_row("whole run_scenario", around["run_scenario_s"], "s"))
    print(_row("work around the simulation (run_scenario - AdvanceTo)", around["total_s"], "s"))

    cold = m["cold"]
    probe = cold["instrumented"]
    print("\n5. Cold processes (s):")
    print(_row("drake-coop run --out <tmp>/paper --overwrite (wall)", cold["drake_coop_run_s"],
               "s" + ("  (--quick: the instrumented run's)" if config["quick"] else "")))
    print(_row('python -c "import drake_coop.run"', cold["import_drake_coop_run_s"], "s"))
    print(_row("  bytecode cached" + (" (PYTHONDONTWRITEBYTECODE is set)"
                                      if cold["python_dont_write_bytecode"] else ""),
               cold["import_drake_coop_run_bytecode_s"], "s"))
    print("  the same run instrumented (drake_coop.cli.main in a fresh interpreter):")
    for key, label in (("process_s", "whole process"),
                       ("interpreter_start_s", "interpreter start"),
                       ("imports_s", "import drake_coop.cli"),
                       ("run_scenario_s", "run_scenario (monitor on)"),
                       ("simulation_s", "  of which the simulation"),
                       ("around_simulation_s", "  of which around it (build, checks, IK)"),
                       ("write_data_s", "log.npz, summary.json, scenario.yaml"),
                       ("figures_s", "figures (fig3, fig4, Lyapunov)"),
                       ("commit_s", "manifest, sync, swap into place"),
                       ("cli_rest_s", "rest of the CLI")):
        print(_row("  " + label, probe[key], "s"))
    recompiled = cold["recompiled_numba"]
    if any(recompiled.values()):
        print(f"  repetitions during which numba's cache was dropped (sources changed) and that "
              f"recompiled, left out: {recompiled}")

    print("\nGoals:")
    names = {"paper_real_time_factor": "paper scenario real-time factor",
             "three_arms_real_time_factor": "three arms real-time factor",
             "ratio_cascade_to_cxx_hold": "cascade / C++ hold cost",
             "around_run_warm_s": "work around a run, warm process (s)",
             "cold_drake_coop_run_s": "cold drake-coop run, figures included (s)"}
    for name, goal in m["goals"].items():
        verdict = "-" if goal["met"] is None else "met" if goal["met"] else "NOT met"
        measured = "-" if goal["measured"] is None else f"{goal['measured']:.3f}"
        print(f"  {names[name]:<44} {goal['sense']} {goal['goal']:<5g} measured {measured:>8}"
              f"  {verdict}")


def _phase_order(path: str):
    """Phases in the order run.py calls them, "(rest)" last among siblings."""
    order = ["prepare_run", "build_diagram", "validate_scenario", "add_cell (plant)",
             "controllers' arm models (ArmModel)", "initial-state IK", "ForceTorqueSensors",
             "feasibility IK (task path)", "controller stages", "integrator step derivation",
             "initial rho check", "path rho checks", "end-of-motion rho check", LINEARIZATION,
             "Simulator.Initialize", SIMULATION, "final hold rho check",
             "collect logs (+ derived signals)", "summary (figures of merit)", "(rest)"]
    return [order.index(part) if part in order else len(order) for part in path.split("/")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=None,
                        help="best of this many of each figure (default 3; 1 with --quick)")
    parser.add_argument("--json", action="store_true",
                        help="print one JSON object on stdout, nothing else")
    parser.add_argument("--quick", action="store_true",
                        help="a tiny configuration for tests (its figures are not the stated ones)")
    parser.add_argument("--table-from", metavar="JSON",
                        help="print the table of a JSON saved from --json (nothing measured)")
    args = parser.parse_args()
    if args.table_from:
        print_table(json.loads(Path(args.table_from).read_text()))
        return
    repeats = args.repeats or (1 if args.quick else 3)
    if repeats < 1:
        parser.error("--repeats must be at least 1")
    if args.json:
        # Anything written to stdout while measuring (also by C++) goes to stderr.
        sys.stdout.flush()
        saved = os.dup(1)
        os.dup2(2, 1)
        try:
            measured = measure(repeats, args.quick)
        finally:
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
        json.dump(measured, sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print_table(measure(repeats, args.quick))


if __name__ == "__main__":
    main()
