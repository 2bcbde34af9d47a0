"""Benchmark: ``drake-coop sweep``'s throughput on 1 and on 2 workers, and where a run's time goes.

    .venv/bin/python benchmarks/sweep_benchmark.py [--runs 8] [--duration 0.6] [--figures]
                                                   [--json]

Two sweeps of ``--runs`` short runs of the paper's scenario (the simulation ``--duration`` s
long): one over the surface's stiffness ``plant.environment.stiffness`` (3e3-3e4 N/m: the
checks at the initial hold and along the path are served from the worker's memo after the
first run, the check pressed into the surface at the end of the motion is computed), one over
the squeeze ``task.squeeze_force`` (8-12 N: every check computed, the squeeze being in each held
loop). Each runs on a local Dask cluster of 1, then of 2 single-threaded worker processes
(:func:`drake_coop.studies.sweep.dask_client`), each time into a fresh temporary folder. Before
the clock starts, each worker runs one run of another structure (a logging period of 2 ms), so
that first-use costs (imports, numba's cache) are not counted while the sweep's own diagram is
built, and its checks computed, within the timed runs, once per worker; the cluster's start-up
is timed apart.

For each sweep and worker count it prints the runs per second (from the first submission to the
last row written) and, per run (the mean over its runs), where the time goes: the simulation
(``wall_time_s``), each check before it (at the initial hold, along the path, at the end of the
motion: its time and how many of its radii were computed, the rest served), the rest of the
preparation (validating, serving or building the diagram, the integrator's step), the loop's
radius at the end of the run (the final hold), the logs collected and judged, the figures (with
``--figures``), the run folder's files, the rest of the task, and what Dask and the client add
(the worker time per run, elapsed x workers / runs, less the task's). The work around the
simulation is the task's time less the simulation's; its ratio to the simulation's is printed
for each sweep on 1 worker. Then the scaling (runs/s on 2 workers over runs/s on 1) against a
plain CPU-bound loop in 1 and 2 processes (what this machine's cores allow), and, in this
process, the time to build a run's diagram against the time a worker's
:class:`~drake_coop.diagrams.scenario_diagram.DiagramCache` takes to serve it. ``--json``
prints the same as JSON.
"""

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path

from drake_coop.studies import sweep as sweeps

#: The sweeps: name -> (axis key, the values of ``runs`` runs as a function of k in [0, 1]).
SWEEPS = {"stiffness": ("plant.environment.stiffness", lambda k: 3e3 * 10.0 ** k),
          "squeeze": ("task.squeeze_force", lambda k: 8.0 + 4.0 * k)}
#: The parts of a task's time, in the order they are printed.
PARTS = ("simulation", "initial hold", "path", "end of motion", "prepare (rest)",
         "final hold", "logs", "figures", "files", "task (rest)", "dask+client")


def _sweep_text(key: str, values, duration: float) -> str:
    listed = ", ".join(f"{value:.6g}" for value in values)
    return (f"base: paper\nset:\n  simulation.duration: {duration}\n"
            f"axes:\n- key: {key}\n  values: [{listed}]\n")


def load(name: str, runs: int, duration: float) -> sweeps.Sweep:
    key, value = SWEEPS[name]
    values = [value(k / max(1, runs - 1)) for k in range(runs)]
    return sweeps.load_sweep(_sweep_text(key, values, duration), f"benchmark ({name})")


def _warm_up(client, text: str) -> None:
    """One run of another structure on each worker, pinned to it, before the clock starts."""
    from drake_coop.config.scenario import load_scenario, scenario_yaml

    scenario = load_scenario(text)
    scenario.simulation.log_period = 0.002
    other = scenario_yaml(scenario)
    workers = list(client.scheduler_info()["workers"])
    futures = [client.submit(sweeps.run_task, other, workers=[address],
                             allow_other_workers=False, pure=False) for address in workers]
    client.gather(futures)


def breakdown(row: dict) -> dict[str, float]:
    """A finished run's task time by part (s; :data:`PARTS` less Dask), from its row's
    ``timings`` (:func:`~drake_coop.studies.sweep.run_task`)."""
    timings = row["timings"]
    parts = {"simulation": timings["simulation"]}
    checks = {entry["check"]: entry for entry in timings["checks"]}
    for name in ("initial hold", "path", "end of motion"):
        parts[name] = checks[name]["s"] if name in checks else 0.0
    parts["prepare (rest)"] = timings["prepare"] - sum(entry["s"] for entry in checks.values())
    for name in ("final hold", "logs", "figures", "files"):
        parts[name] = timings.get(name.replace(" ", "_"), 0.0)
    parts["task (rest)"] = row["run_wall_s"] - sum(parts.values())
    return parts


def computed_radii(row: dict) -> dict[str, int]:
    """How many radii each check of a run computed (the others were served)."""
    return {entry["check"]: entry["computed"] for entry in row["timings"]["checks"]}


def measure(sweep: sweeps.Sweep, workers: int, figures: bool) -> dict:
    """One sweep on a local cluster of ``workers`` processes: its timings (see the docstring)."""
    start = time.perf_counter()
    with sweeps.dask_client(None, workers) as (client, _):
        startup = time.perf_counter() - start
        _warm_up(client, sweep.runs[0].scenario_text)
        with tempfile.TemporaryDirectory(prefix="drake-coop-sweep-benchmark-") as folder:
            outcome = sweeps.run_sweep(sweep, Path(folder) / "sweep", client=client,
                                       progress=False, figures=figures)
    rows = outcome.rows
    runs = len(rows)
    per_run = outcome.elapsed_s * workers / runs
    parts = {name: statistics.mean(breakdown(row)[name] for row in rows)
             for name in PARTS[:-1]}
    task = statistics.mean(row["run_wall_s"] for row in rows)
    parts["dask+client"] = per_run - task
    computed = {name: sum(computed_radii(row).get(name, 0) for row in rows)
                for name in ("initial hold", "path", "end of motion")}
    around = task - parts["simulation"]
    return {"workers": workers, "runs": runs, "startup_s": startup,
            "elapsed_s": outcome.elapsed_s, "runs_per_s": runs / outcome.elapsed_s,
            "statuses": sorted({row["status"] for row in rows}), "parts_s": parts,
            "radii_computed": computed, "task_s": task, "worker_time_per_run_s": per_run,
            "around_simulation_s": around, "around_over_simulation": around /
            parts["simulation"]}


def build_costs(sweep: sweeps.Sweep, repeats: int = 3) -> dict:
    """The best of ``repeats`` times to build a run's diagram fresh and to serve it from a cache
    holding the diagram of another run, and how many structures the sweep's runs have."""
    from drake_coop.config.scenario import load_scenario
    from drake_coop.diagrams.scenario_diagram import DiagramCache, build_diagram, structure_key

    scenarios = [load_scenario(run.scenario_text) for run in sweep.runs]
    cache = DiagramCache()
    cache.build(scenarios[0])
    fresh, reused = [], []
    for k in range(repeats):
        scenario = scenarios[(k + 1) % len(scenarios)]
        start = time.perf_counter()
        build_diagram(scenario)
        fresh.append(time.perf_counter() - start)
        start = time.perf_counter()
        cache.build(scenario)
        reused.append(time.perf_counter() - start)
    return {"build_s": min(fresh), "reused_s": min(reused),
            "structures": len({structure_key(scenario) for scenario in scenarios})}


def _spin(_: int) -> float:
    start = time.perf_counter()
    total = 0
    for k in range(15_000_000):
        total += k
    return time.perf_counter() - start


def cpu_scaling() -> float:
    """Work per second of 2 processes running a CPU-bound loop, over that of 1."""
    context = multiprocessing.get_context("spawn")
    with context.Pool(2) as pool:
        pool.map(_spin, [0, 0])  # start both
        one = _spin(0)
        two = max(pool.map(_spin, [0, 1]))
    return 2 * one / two


def _print_sweep(name: str, sweep: sweeps.Sweep, results: list[dict]) -> None:
    key = SWEEPS[name][0]
    print(f"\nsweep over {key} ({len(sweep.runs)} runs)")
    header = ("workers", "start-up (s)", "elapsed (s)", "runs/s", "task/run (s)",
              "around the simulation (s)", "around / simulation")
    lines = [header] + [(str(r["workers"]), f"{r['startup_s']:.2f}", f"{r['elapsed_s']:.2f}",
                         f"{r['runs_per_s']:.3f}", f"{r['task_s']:.3f}",
                         f"{r['around_simulation_s']:.3f}",
                         f"{r['around_over_simulation']:.2f}") for r in results]
    _table(lines)
    print("per run (s), mean over the runs; checks: radii computed over all runs (the rest "
          "served)")
    lines = [("part", *(f"{r['workers']} worker{'s' * (r['workers'] != 1)}" for r in results))]
    for part in PARTS:
        computed = results[0]["radii_computed"].get(part)
        label = part if computed is None else (
            f"check: {part} ({', '.join(str(r['radii_computed'][part]) for r in results)} "
            f"computed)")
        lines.append((label, *(f"{r['parts_s'][part]:.3f}" for r in results)))
    _table(lines)
    statuses = sorted({status for result in results for status in result["statuses"]})
    print(f"scaling 2 workers / 1 worker: {results[1]['scaling']:.2f}x; statuses: "
          f"{', '.join(statuses)}")


def _table(lines) -> None:
    widths = [max(len(line[k]) for line in lines) for k in range(len(lines[0]))]
    for line in lines:
        print("  ".join(cell.ljust(width) if k == 0 else cell.rjust(width)
                        for k, (cell, width) in enumerate(zip(line, widths, strict=True))))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs in each sweep")
    parser.add_argument("--duration", type=float, default=0.6, help="simulated s per run")
    parser.add_argument("--figures", action="store_true",
                        help="run folders with fig3/fig4 (drake-coop sweep --figures)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args()
    loaded = {name: load(name, args.runs, args.duration) for name in SWEEPS}
    report = {"runs": args.runs, "duration_s": args.duration, "figures": args.figures,
              "cpu_count": os.cpu_count(),
              "sweeps": {name: [measure(sweep, workers, args.figures) for workers in (1, 2)]
                         for name, sweep in loaded.items()}}
    for results in report["sweeps"].values():
        results[1]["scaling"] = results[1]["runs_per_s"] / results[0]["runs_per_s"]
    report["cpu_scaling"] = cpu_scaling()
    report["diagram"] = build_costs(loaded["squeeze"])
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{args.runs} runs of {args.duration:g} s simulated per sweep, run folders "
          f"{'with' if args.figures else 'without'} figures, {os.cpu_count()} cores")
    for name, results in report["sweeps"].items():
        _print_sweep(name, loaded[name], results)
    print(f"\na CPU-bound loop in 2 processes / 1 on this machine: {report['cpu_scaling']:.2f}x")
    diagram = report["diagram"]
    print(f"a run's diagram: built {diagram['build_s']:.3f} s, served by a worker's cache "
          f"{diagram['reused_s'] * 1e3:.2f} ms ({diagram['structures']} structure"
          f"{'s' * (diagram['structures'] != 1)} among a sweep's {args.runs} runs: each worker "
          f"builds that many)")


if __name__ == "__main__":
    main()
