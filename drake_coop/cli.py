"""The ``drake-coop`` command line.

    drake-coop run [SCENARIO.yaml] [--set KEY=VALUE ...] --out DIR [--overwrite] [--no-progress]
                   [--meshcat] [--replay] [--no-monitor] [--figure-format png|pdf|svg]
        Runs a scenario (the paper's section VI when no file is given) and writes log.npz,
        log.csv (the logs as a table, drake_coop.diagrams.logs), summary.json, scenario.yaml,
        fig3_object_motion.png and fig4_forces.png into DIR (and,
        for the cascade, the paper's Lyapunov functions: log.npz's V1...V3, fig_lyapunov.png);
        --meshcat shows it live in the browser and keeps it there (replayable) until Ctrl-C
        (--no-wait: not), --replay adds replay.html (a Meshcat replay).
    drake-coop compare [SCENARIO.yaml] [--set KEY=VALUE ...] --out DIR [--controllers NAME,...]
                       [--workers N] [--figure-format png|pdf|svg]
        Runs the scenario's cell and task under every registered controller (or the named
        ones) in parallel, writes DIR/<controller>/ (run folders), DIR/comparison.json and
        DIR/comparison.png, and prints a table.
    drake-coop sweep SWEEP.yaml --out DIR [--scheduler ADDRESS] [--connect-timeout S]
                     [--workers N] [--figures] [--figure-format png|pdf|svg]
        Runs every combination of a sweep file's axes (dotted scenario keys) on Dask (a local
        cluster, one worker per core, or an existing one), appends each finished run to
        DIR/runs.csv with its run folder in DIR/runs/ (its logs, summary and scenario; with
        --figures also fig3/fig4, else drawn on request by drake-coop figures DIR/runs/ID); the
        same command resumes an interrupted sweep (:mod:`drake_coop.studies.sweep`). Exits 0
        when every run is recorded with its run folder (a run that failed or was refused is a
        row, its diagnosis in it), 1 when a run folder or the sweep folder could not be written
        (the message names where the files were saved), 2 on bad input.
    drake-coop sweep --plot DIR [--metrics COLUMN,...] [--layout auto|lines|heatmap]
                     [--figure-format png|pdf|svg]
        Draws DIR/sweep_<metric>.png: each metric against the sweep's axes. ``--plot`` without
        DIR, given with a sweep file and --out, draws them once that sweep has run.

    --figure-format writes every figure of the command as PNG (200 dpi, the default), PDF or
    SVG; the file names take its extension, and the folder's manifest.json lists them.
    drake-coop check [SCENARIO.yaml] [--set KEY=VALUE ...] [--samples K]
        Checks the paper's conditions (Propositions 1-2, Remark 2, Lemma 3) and the sampled
        loop's stability at the start, at K poses along the commanded path and at the end of the
        motion; prints a table, exits 0 when every condition holds, 1 otherwise.
    drake-coop modes [SCENARIO.yaml] [--task NAME|FILE] [--set KEY=VALUE ...]
                     [--hold initial|path|end|final] [--time T] [--count N]
        Prints the dominant modes of the sampled loop held where the run's checks hold it
        (at the start, the default; on the commanded pose of time T; at the end of the motion;
        or at the run's own state at T, its end by default): each multiplier, its pole and the
        states its eigenvector moves most (:mod:`drake_coop.stability.modes`).
    drake-coop figures RUN_FOLDER [--figure-format png|pdf|svg]
        Draws a run folder's figures again from its logs (Fig. 3, Fig. 4, the Lyapunov
        functions), replacing the ones it held, and prints their paths.
    drake-coop config [SCENARIO.yaml] [--set KEY=VALUE ...] [--controller NAME | --plant]
        Prints the full default scenario (or the file's, a partial one expanded) as YAML (with
        that controller), to copy and edit; --plant prints the plant alone, the file ``demo``
        reads.
    drake-coop demo [PLANT.yaml] [--duration 1.0] [--controller GravityCompensationHold]
        The plant alone holding the ball: prints the wrenches the sensors measure.

A scenario file may be complete (every key, as ``drake-coop config`` prints it) or start with
``base: paper`` (or ``base: three_arm``, or ``base: other.yaml``) and state only what differs
(:func:`drake_coop.config.scenario.read_scenario`). ``--set KEY=VALUE`` (run, compare, check,
config; repeatable) sets a dotted key (``task.contact_force``, ``plant.arms[1].base_pose``, the
keys of a sweep's axes) after the file, VALUE read as YAML, tags included
(:func:`drake_coop.config.keys.set_scenario_keys`); the result is checked as a file is.

Exit status: 0 when the run met every command (the summary's verdicts), 3 when it finished but
missed some (the missed ones are printed and in summary.json's "missed"), 1 when it failed (a
non-finite signal, a torque limit: it writes what it logged, marked failed), 2 on bad input. Bad
input (a malformed file, a value out of range, a grasp no arm can reach, a design whose sampled
loop is unstable) prints one line naming the field by its dotted path and what is allowed, and
exits before anything is simulated or written. Ctrl-C stops any command with one line and exit
status 130, leaving no half-written result folder.
"""

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_coop.config.controllers import controller_names, default_config
from drake_coop.config.keys import parse_setting, set_scenario_keys
from drake_coop.config.loader import read_config_text
from drake_coop.config.plant import PlantConfig, load_plant_config
from drake_coop.config.scenario import (
    Scenario,
    load_scenario,
    read_scenario,
    scenario_yaml,
    validate_scenario,
)
from drake_coop.config.tasks import task_names, with_task
from drake_coop.diagrams.controllers import lookup
from drake_coop.diagrams.hold import build_hold_diagram
from drake_coop.diagrams.integration import grasp_simulator_config
from drake_coop.errors import ConfigError, OutputError
from drake_coop.io.folders import prepare_output
from drake_coop.io.safety import cleanup_on_signals
from drake_coop.io.style import DEFAULT_FORMAT, FORMATS, PNG_DPI
from drake_coop.run import run_scenario
from drake_coop.stability.holds import acceptable_radius
from drake_coop.stability.multipliers import initial_spectral_radius

#: What ``drake-coop --help`` ends with.
EXAMPLES = """examples:
  drake-coop run --out out/paper                      the paper's section VI, on defaults
  drake-coop run my.yaml --out out/mine --set task.contact_force=3
  drake-coop config > my.yaml                         every key of the default scenario
  drake-coop compare --out out/compare                every controller on the paper's task
  drake-coop sweep sweeps/stiffness_mismatch.yaml --out out/sweep
  drake-coop sweep --plot out/sweep                   the sweep's figures
  drake-coop figures out/paper --figure-format pdf    a run's figures again, as PDF
  drake-coop check                                    the paper's stability conditions
  drake-coop modes --hold end                         what the loop's radius is made of there

exit status: 0 every command met, 3 some missed, 1 failed, 2 bad input, 130 interrupted
(drake-coop COMMAND --help for each command's options)"""

#: The longest ``drake-coop demo`` (simulated s).
MAX_DEMO_DURATION = 600.0
#: The most modes ``drake-coop modes`` prints.
MAX_MODES = 50
#: Exit statuses of ``drake-coop``; 130 after Ctrl-C (128 + SIGINT, as a shell reports it).
EXIT_MET, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_MISSED, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def _load_scenario(path: str | None, settings: list[str] | None = None,
                   task: str | None = None) -> Scenario:
    """The scenario of the file at ``path`` (the paper's when None), with the task ``task``
    names in place of its own (``--task``), then each ``--set KEY=VALUE`` of ``settings``
    applied, then validated."""
    if not settings and task is None:
        return Scenario() if path is None else load_scenario(Path(path), source=path)
    scenario = Scenario() if path is None else read_scenario(Path(path), source=path)
    if task is not None:
        scenario = with_task(scenario, task)
    if not settings:
        validate_scenario(scenario)
        return scenario
    return set_scenario_keys(scenario, [parse_setting(setting) for setting in settings])


def run(args) -> int:
    """``drake-coop run``: simulate, write the results, print the summary."""
    scenario = _load_scenario(args.scenario, args.set, args.task)
    # The target is checked, locked and probed before anything is simulated; a signal still
    # cleans up what the run left beside it (drake_coop.io.safety).
    with cleanup_on_signals(), prepare_output(args.out, args.overwrite) as target:
        meshcat = None
        if args.meshcat:
            from pydrake.geometry import StartMeshcat

            meshcat = StartMeshcat()
            print(f"Meshcat: {meshcat.web_url()} (open it in a browser to watch)")
        result = run_scenario(scenario, progress=not args.no_progress, meshcat=meshcat,
                              record=args.replay or args.meshcat, monitor=not args.no_monitor)
        out = target.write(result, args.figure_format)
    summary = result.summary
    print(f"{result.status}: {result.simulated_time:.3f} s simulated in {result.wall_time:.2f} s "
          f"(real-time factor {summary['real_time_factor']:.2f}); results in {out}/")
    phases = [(phase, summary.get(phase)) for phase in ("free", "contact")]
    if "segments" in summary:
        phases = [(segment["name"], segment["figures"]) for segment in summary["segments"]]
    width = max(8, *(len(name) for name, _ in phases))
    for phase, figures in phases:
        if figures is None:
            continue
        if "tangential_position_error_m" in figures:
            friction = (f", friction {figures['friction_force_mean_N']:.3f} N mean "
                        f"({figures['friction_to_normal']:.3f} of the normal force)"
                        if result.scenario.plant.environment.friction > 0 else "")
            print(f"  {phase:{width}s} sliding: tangential error "
                  f"{figures['tangential_position_error_m']:.2e} m, normal force error "
                  f"{figures['contact_force_error_N']:.2e} N{friction}")
        print(f"  {phase:{width}s} position error {figures['object_position_error_m']:.2e} m, "
              f"orientation error {figures['object_orientation_error_rad']:.2e} rad, "
              f"internal force error {max(figures['internal_force_error_N']):.2e} N, "
              f"contact force {figures['contact_force_min_N']:.4f}–"
              f"{figures['contact_force_N']:.4f} N (commanded "
              f"{round(figures['contact_force_commanded_N'], 3) + 0.0:.3f} N)")
    if result.status == "met":
        print("  commands met")
        status = EXIT_MET
    elif result.status == "missed":
        print(f"  commands missed: {', '.join(summary['missed'])}")
        status = EXIT_MISSED
    else:
        print(f"drake-coop: run failed: {result.error}", file=sys.stderr)
        status = EXIT_FAILED
    if meshcat is not None and not args.no_wait:
        _serve(meshcat)
    return status


def _serve(meshcat) -> None:
    """Keep ``meshcat``'s server (and the recording it holds, replayable from its controls) up
    until Ctrl-C."""
    print(f"Meshcat keeps the run at {meshcat.web_url()}; Ctrl-C ends it", flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass


def compare(args) -> int:
    """``drake-coop compare``: every controller on the scenario's cell and task."""
    from drake_coop.studies.compare import compare_controllers, comparison_table, progress_line

    scenario = _load_scenario(args.scenario, args.set, args.task)
    names = None
    if args.controllers is not None:
        names = [name.strip() for name in args.controllers.split(",") if name.strip()]
    with cleanup_on_signals():
        summaries = compare_controllers(
            scenario, Path(args.out), names, workers=args.workers, overwrite=args.overwrite,
            figure_format=args.figure_format,
            progress=lambda *done: print(f"compare: {progress_line(*done)}", file=sys.stderr,
                                         flush=True))
    print(comparison_table(summaries))
    print(f"\nresults in {args.out}/ (comparison.json, comparison.{args.figure_format}, one "
          f"folder per controller)")
    return 0


def sweep(args) -> int:
    """``drake-coop sweep``: many runs of a scenario with keys varied, on Dask; or ``--plot``."""
    from drake_coop.studies import sweep as sweeps

    metrics = None if args.metrics is None else [
        metric.strip() for metric in args.metrics.split(",") if metric.strip()]
    plot_after = args.plot == ""  # --plot without DIR, with a sweep to run: its folder
    if args.plot is not None and not plot_after:
        if args.sweep is not None or args.out is not None:
            raise ConfigError("--plot DIR: draws the figures of a sweep folder; give neither a "
                              "sweep file nor --out with it (with them, --plot alone draws "
                              "the sweep's figures once it has run)")
        for path in sweeps.plot_sweep(args.plot, metrics, args.layout or "auto",
                                      args.figure_format):
            print(path)
        return EXIT_MET
    if plot_after and (args.sweep is None or args.out is None):
        raise ConfigError("--plot without DIR: draws the figures of the sweep it runs; give a "
                          "sweep file and --out DIR with it, or --plot DIR alone")
    if args.sweep is None or args.out is None:
        raise ConfigError("drake-coop sweep: give a sweep file and --out DIR (or --plot DIR)")
    if args.figures and args.no_figures:
        raise ConfigError("--figures with --no-figures: give one (run folders hold no figures "
                          "unless --figures is given)")
    for option, value in (("--metrics", args.metrics), ("--layout", args.layout)):
        if value is not None and not plot_after:
            raise ConfigError(f"{option}: chooses what --plot draws; give --plot with it (or "
                              f"--plot DIR alone, for a sweep that has run)")
    if args.connect_timeout is None:
        args.connect_timeout = sweeps.CONNECT_TIMEOUT
    sweeps.check_options(args.scheduler, args.workers, args.connect_timeout, args.figure_format)
    loaded = sweeps.read_sweep(args.sweep)
    if plot_after:
        sweeps.check_plot(loaded, metrics, args.layout or "auto")
    try:
        with cleanup_on_signals():
            outcome = sweeps.run_sweep(loaded, args.out, scheduler=args.scheduler,
                                       workers=args.workers, overwrite=args.overwrite,
                                       progress=not args.no_progress,
                                       figures=args.figures,
                                       connect_timeout=args.connect_timeout,
                                       figure_format=args.figure_format)
    except KeyboardInterrupt:
        print(f"drake-coop: sweep interrupted; the runs finished so far are in {args.out}/"
              f"runs.csv, and the same command resumes it", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(sweeps.describe(outcome))
    if plot_after:
        for path in sweeps.plot_sweep(args.out, metrics, args.layout or "auto",
                                      args.figure_format):
            print(path)
    return EXIT_FAILED if outcome.rescued else EXIT_MET


def check(args) -> int:
    """``drake-coop check``: the paper's stability conditions for a scenario, as a table; 0 when
    every condition holds, 1 otherwise (:mod:`drake_coop.stability.conditions`)."""
    from drake_coop.stability.conditions import all_passed, check_scenario, format_table

    scenario = _load_scenario(args.scenario, args.set, args.task)
    conditions = check_scenario(scenario, samples=args.samples)
    print(format_table(conditions))
    return EXIT_MET if all_passed(conditions) else EXIT_FAILED


def modes(args) -> int:
    """``drake-coop modes``: the dominant modes of a held loop
    (:mod:`drake_coop.stability.modes`)."""
    from drake_coop.stability.modes import format_modes, held_loop_modes

    if not 1 <= args.count <= MAX_MODES:
        raise ConfigError(f"--count = {args.count}: must be within [1, {MAX_MODES}]")
    if args.time is not None and not math.isfinite(args.time):
        raise ConfigError(f"--time = {args.time}: must be a finite time (s)")
    if args.hold == "path" and args.time is None:
        raise ConfigError("--hold path: give --time, the time of the commanded pose (s)")
    if args.time is not None and args.hold not in ("path", "final"):
        raise ConfigError(f"--time: only --hold path or final takes a time, not --hold "
                          f"{args.hold}")
    scenario = _load_scenario(args.scenario, args.set, args.task)
    if args.time is not None and not 0.0 <= args.time <= scenario.simulation.duration:
        raise ConfigError(f"--time = {args.time:g}: must be within [0, simulation.duration = "
                          f"{scenario.simulation.duration:g}] s")
    print(format_modes(held_loop_modes(scenario, args.hold, args.time, args.count)))
    return EXIT_MET


def _load_plant(path: str | None) -> PlantConfig:
    if path is None:
        return PlantConfig()
    return load_plant_config(read_config_text(path, "plant configuration"), source=path)


def demo(config: PlantConfig, duration: float, controller: str) -> None:
    """Hold the ball for ``duration`` s and print what the force/torque sensors measure."""
    hold = build_hold_diagram(config, default_config(controller))
    simulator_config = grasp_simulator_config(hold.diagram, hold.controller.period)
    radius = initial_spectral_radius(hold.diagram, hold.controller.period, simulator_config)
    if not acceptable_radius(radius, lookup(default_config(controller))):
        raise ConfigError(f"the sampled closed loop of {controller} holding the ball is unstable: "
                          f"one-tick spectral radius {radius:.4f}, must be below 1; a softer or "
                          f"better damped grasp, or a lighter ball, is needed")
    simulator = Simulator(hold.diagram)
    ApplySimulatorConfig(simulator_config, simulator)
    grasp = config.grasp
    print(f"{len(config.arms)} arms hold a {config.ball.mass} kg ball of radius "
          f"{config.ball.radius} m through F/T sensors of {grasp.translational_stiffness:g} N/m "
          f"and {grasp.rotational_stiffness:g} N m/rad; controller: {controller} at "
          f"{1e-3 / hold.controller.period:g} kHz")
    print(f"integrator: {simulator_config.integration_scheme}, step "
          f"{simulator_config.max_step_size * 1e6:.1f} us")
    simulator.Initialize()
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start

    context = simulator.get_context()
    logs = [logger.FindLog(context) for logger in hold.wrench_loggers]
    times = logs[0].sample_times()
    print("\nmeasured wrench h_i = [f; mu] the hand exerts on the ball (world frame, N and N m)")
    print(f"{'t (s)':>6} {'arm':>6} " + " ".join(f"{name:>10}" for name in
                                              ("f_x", "f_y", "f_z", "mu_x", "mu_y", "mu_z")))
    for t in np.linspace(0.0, duration, 5):
        k = int(np.argmin(np.abs(times - t)))
        for arm, log in zip(config.arms, logs, strict=True):
            print(f"{times[k]:6.3f} {arm.name:>6} "
                  + " ".join(f"{value:10.6f}" for value in log.data()[:, k]))
    total = sum(log.data()[:, -1] for log in logs)
    weight = config.ball.mass * config.gravity
    print(f"\nat t = {times[-1]:.3f} s: sum of f_z = {total[2]:.6f} N, ball weight m g = "
          f"{weight:.6f} N (difference {total[2] - weight:.2e} N)")
    plant_context = hold.cell.plant.GetMyContextFromRoot(context)
    drift = np.linalg.norm(hold.cell.ball.EvalPoseInWorld(plant_context).translation()
                           - hold.cell.initial_state.ball_pose.translation())
    print(f"ball moved {drift:.2e} m; real-time factor {duration / wall:.2f}x "
          f"({duration} s simulated in {wall:.2f} s)")


def _add_set(parser) -> None:
    parser.add_argument("--task", metavar="NAME|FILE",
                        help="the task to run instead of the scenario's own: paper, a shipped "
                             f"task ({', '.join(task_names()[1:])}) or a scenario file's (its "
                             "task and simulation.duration); before --set")
    parser.add_argument("--set", action="append", metavar="KEY=VALUE",
                        help="set a dotted scenario key after the file, VALUE as YAML "
                             "(task.contact_force=3, plant.arms[1].grasp_point=[0,0.1,0], "
                             "'plant.ball.initial_pose.rotation=!Rpy {deg: [0,0,10]}'); "
                             "repeatable")


def _figure_format_option(parser) -> None:
    parser.add_argument("--figure-format", choices=FORMATS, default=DEFAULT_FORMAT,
                        help=f"the figures' file format (default {DEFAULT_FORMAT}; png at "
                             f"{PNG_DPI} dpi)")


def main(argv: list[str] | None = None) -> int:
    """The ``drake-coop`` entry point; returns the exit status (0 ok, 1 failed run, 2 bad input)."""
    parser = argparse.ArgumentParser(
        prog="drake-coop", description="Cooperative manipulation on Drake: run, compare, sweep "
        "and check the internal and external impedance cascade (Heck et al.).",
        epilog=EXAMPLES, formatter_class=argparse.RawDescriptionHelpFormatter)
    commands = parser.add_subparsers(dest="command", required=True)
    run_parser = commands.add_parser("run", help="run a scenario and write its results")
    run_parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper's)")
    _add_set(run_parser)
    run_parser.add_argument("--out", required=True, help="output folder")
    run_parser.add_argument("--overwrite", action="store_true",
                            help="replace an existing output folder")
    run_parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    run_parser.add_argument("--no-monitor", action="store_true",
                            help="without the paper's Lyapunov functions (the cascade's V1-V3, "
                                 "logged and drawn; they cost about 10-12 %% of the simulation)")
    run_parser.add_argument("--meshcat", action="store_true",
                            help="show the run live in Meshcat (prints the URL) and keep it there, "
                                 "replayable, until Ctrl-C; implies --replay")
    run_parser.add_argument("--no-wait", action="store_true",
                            help="with --meshcat: end when the run is written (the server goes "
                                 "with it)")
    run_parser.add_argument("--replay", action="store_true",
                            help="also write replay.html, a self-contained Meshcat replay")
    _figure_format_option(run_parser)
    compare_parser = commands.add_parser(
        "compare", help="run the scenario under every controller and compare them")
    compare_parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper's)")
    _add_set(compare_parser)
    compare_parser.add_argument("--out", required=True, help="output folder")
    compare_parser.add_argument("--controllers",
                                help=f"comma-separated, of {','.join(controller_names())}")
    compare_parser.add_argument("--workers", type=int,
                                help="parallel processes (default: one per core)")
    compare_parser.add_argument("--overwrite", action="store_true",
                                help="replace an existing output folder")
    _figure_format_option(compare_parser)
    sweep_parser = commands.add_parser(
        "sweep", help="run a sweep file's runs on Dask into DIR/runs.csv, or --plot DIR")
    sweep_parser.add_argument("sweep", nargs="?",
                              help="sweep YAML (drake_coop.studies.sweep, sweeps/)")
    sweep_parser.add_argument("--out", help="the sweep folder (the same again resumes it)")
    sweep_parser.add_argument("--scheduler",
                              help="a Dask scheduler, tcp://HOST:PORT or its scheduler file "
                                   "(default: a local cluster)")
    sweep_parser.add_argument("--connect-timeout", type=float, default=None, metavar="SECONDS",
                              help="with --scheduler: how long to wait for the scheduler and "
                                   "its first worker (default 20)")
    sweep_parser.add_argument("--workers", type=int,
                              help="worker processes of the local cluster (default: one per "
                                   "core)")
    sweep_parser.add_argument("--overwrite", action="store_true",
                              help="replace an existing sweep or result folder")
    sweep_parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    sweep_parser.add_argument("--figures", action="store_true",
                              help="draw each run folder's fig3/fig4 in its worker (by "
                                   "default a run folder holds the data, and drake-coop "
                                   "figures RUN_FOLDER draws them from its logs)")
    sweep_parser.add_argument("--no-figures", action="store_true",
                              help="run folders without figures (the default)")
    sweep_parser.add_argument("--plot", metavar="DIR", nargs="?", const="",
                              help="draw DIR/sweep_<metric>.png (or --figure-format) of a "
                                   "sweep folder instead; without DIR, with a sweep file and "
                                   "--out, draw them once the sweep has run")
    sweep_parser.add_argument("--metrics", help="with --plot: comma-separated runs.csv columns")
    sweep_parser.add_argument("--layout", choices=("auto", "lines", "heatmap"),
                              help="with --plot: lines against the first axis, or a heat map "
                                   "over the first two (default auto)")
    _figure_format_option(sweep_parser)
    check_parser = commands.add_parser(
        "check", help="check the paper's stability conditions for a scenario (a table)")
    check_parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper's)")
    _add_set(check_parser)
    check_parser.add_argument("--samples", type=int, default=4,
                              help="poses along the commanded path where the sampled loop is "
                                   "checked (default 4, ~0.3 s each)")
    modes_parser = commands.add_parser(
        "modes", help="the dominant modes of the sampled loop held where a check holds it")
    modes_parser.add_argument("scenario", nargs="?", help="scenario YAML (default: the paper's)")
    _add_set(modes_parser)
    modes_parser.add_argument("--hold", choices=("initial", "path", "end", "final"),
                              default="initial",
                              help="where: the start (default), the commanded pose of --time "
                                   "(the squeeze of then in the sensors), the end of the motion "
                                   "(pressing as its check does), or the run's own state at "
                                   "--time (default: its end, the final hold)")
    modes_parser.add_argument("--time", type=float, help="s (with --hold path or final)")
    modes_parser.add_argument("--count", type=int, default=3,
                              help=f"how many modes, largest |μ| first (default 3, at most "
                                   f"{MAX_MODES})")
    demo_parser = commands.add_parser("demo", help="hold the ball and print the measured wrenches")
    demo_parser.add_argument("config", nargs="?", help="plant configuration YAML (default: paper)")
    demo_parser.add_argument("--duration", type=float, default=1.0, help="simulated seconds")
    demo_parser.add_argument("--controller", choices=controller_names(),
                             default="GravityCompensationHold",
                             help="any registered controller, holding the initial pose")
    figures_parser = commands.add_parser(
        "figures", help="draw a run folder's figures again from its logs (any format)")
    figures_parser.add_argument("folder", help="a run folder drake-coop run wrote")
    _figure_format_option(figures_parser)
    config_parser = commands.add_parser("config", help="print the full default scenario as YAML")
    config_parser.add_argument("scenario", nargs="?",
                               help="scenario YAML to print in full (default: the paper's)")
    _add_set(config_parser)
    config_choice = config_parser.add_mutually_exclusive_group()
    config_choice.add_argument("--controller", choices=controller_names(),
                               help="with this controller's default config")
    config_choice.add_argument("--plant", action="store_true",
                               help="only the plant (the file drake-coop demo reads)")
    args = parser.parse_args(argv)
    try:
        if args.command == "config" and args.plant:
            if args.scenario is not None or args.set or args.task:
                raise ConfigError("drake-coop config --plant: prints the default plant; give "
                                  "neither a scenario file nor --set or --task with it")
            print(yaml_dump_typed(PlantConfig()), end="")
        elif args.command == "config":
            scenario = _load_scenario(args.scenario, task=args.task)
            if args.controller:
                scenario.controller = default_config(args.controller)
            if args.set:
                scenario = set_scenario_keys(scenario, [parse_setting(setting)
                                                        for setting in args.set])
            print(scenario_yaml(scenario), end="")
        elif args.command == "compare":
            return compare(args)
        elif args.command == "sweep":
            return sweep(args)
        elif args.command == "check":
            return check(args)
        elif args.command == "modes":
            return modes(args)
        elif args.command == "run":
            return run(args)
        elif args.command == "figures":
            from drake_coop.io.runs import redraw_figures

            for path in redraw_figures(args.folder, args.figure_format):
                print(path)
        else:
            if not 0 < args.duration <= MAX_DEMO_DURATION:
                raise ConfigError(f"--duration = {args.duration:g}: must be within (0, "
                                  f"{MAX_DEMO_DURATION:g}] s")
            demo(_load_plant(args.config), args.duration, args.controller)
    except ConfigError as error:
        print(f"drake-coop: error: {error}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OutputError as error:  # the results could not be written; the message says where
        print(f"drake-coop: error: {error}", file=sys.stderr)  # they were rescued to
        return EXIT_FAILED
    except KeyboardInterrupt:  # a result folder being written is removed on the way out
        print(f"drake-coop: {args.command} interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except OSError as error:  # standard output closed or full, a file system failing
        return _os_error(error)
    try:
        sys.stdout.flush()
    except OSError as error:
        return _os_error(error)
    return EXIT_MET


def _os_error(error: OSError) -> int:
    """One line for an I/O failure (the file it names, or standard output), exit status 1."""
    _quiet_stdout()
    where = f"{error.filename}: " if error.filename else "cannot write the output: "
    print(f"drake-coop: error: {where}{error.strerror or error}", file=sys.stderr)
    return EXIT_FAILED


def _quiet_stdout() -> None:
    """Point standard output at /dev/null, so that the interpreter's last flush of what could not
    be written raises nothing more."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":
    sys.exit(main())
