"""Benchmark: ``drake-coop sweep``'s throughput on 1 and on 2 workers, in one invocation.

    .venv/bin/python benchmarks/sweep_benchmark.py [--runs 8] [--duration 0.6] [--no-figures]
                                                   [--json]

A sweep of ``--runs`` short runs of the paper's scenario (``task.squeeze_force`` varied, the
simulation ``--duration`` s long) runs on a local Dask cluster of 1, then of 2 single-threaded
worker processes (:func:`drake_coop.studies.sweep.dask_client`), each time into a fresh
temporary folder.
Before the clock starts, each worker runs one run of its own, so that first-use costs (imports,
numba's cache, Drake's first build) are not counted; the cluster's start-up is timed apart.

For each worker count it prints the runs per second (from the first submission to the last row
written), and the overhead per run: the worker time per run (elapsed x workers / runs) less the
run's own simulation (the mean ``wall_time_s``), split into what the task spends outside the
simulation (building the diagram, the stability checks, the figures and files:
``run_wall_s - wall_time_s``) and what Dask and the client add (the rest: scheduling, moving the
run folder's bytes, writing it). Then the scaling ratio (runs/s on 2 workers over runs/s on 1) and,
for reference, the same ratio for a plain CPU-bound loop in 1 and 2 processes: what this machine's
cores allow. Last, in this process, what reusing a built diagram saves a run: the time to build
a run's diagram (:func:`~drake_coop.diagrams.scenario_diagram.build_diagram`) against the time a
worker's :class:`~drake_coop.diagrams.scenario_diagram.DiagramCache` takes to serve it from one
built before (the sweep's runs differ in ``task.squeeze_force`` only, a field a diagram takes from
its context: each worker builds one diagram for them all). ``--json`` prints the same as JSON.
"""

import argparse
import json
import multiprocessing
import os
import statistics
import tempfile
import time
from pathlib import Path

import pandas

from drake_coop.studies import sweep as sweeps


def _sweep_text(runs: int, duration: float) -> str:
    forces = ", ".join(f"{8.0 + 4.0 * k / max(1, runs - 1):.3f}" for k in range(runs))
    return (f"base: paper\nset:\n  simulation.duration: {duration}\n"
            f"axes:\n- key: task.squeeze_force\n  values: [{forces}]\n")


def _warm_up(client, text: str) -> None:
    """One run on each worker, pinned to it, before the clock starts."""
    workers = list(client.scheduler_info()["workers"])
    futures = [client.submit(sweeps.run_task, text, False, workers=[address],
                             allow_other_workers=False, pure=False) for address in workers]
    client.gather(futures)


def measure(sweep: sweeps.Sweep, workers: int, figures: bool) -> dict:
    """One sweep on a local cluster of ``workers`` processes: its timings (see the docstring)."""
    start = time.perf_counter()
    with sweeps.dask_client(None, workers) as (client, _):
        startup = time.perf_counter() - start
        _warm_up(client, sweep.runs[0].scenario_text)
        with tempfile.TemporaryDirectory(prefix="drake-coop-sweep-benchmark-") as folder:
            outcome = sweeps.run_sweep(sweep, Path(folder) / "sweep", client=client,
                                       progress=False, figures=figures)
            rows = pandas.read_csv(Path(folder) / "sweep" / "runs.csv")
    runs = len(rows)
    simulation = float(rows["wall_time_s"].mean())
    task = float(rows["run_wall_s"].mean())
    per_run = outcome.elapsed_s * workers / runs
    return {"workers": workers, "runs": runs, "startup_s": startup,
            "elapsed_s": outcome.elapsed_s, "runs_per_s": runs / outcome.elapsed_s,
            "statuses": sorted(set(rows["status"])),
            "mean_simulation_wall_s": simulation, "mean_task_wall_s": task,
            "worker_time_per_run_s": per_run, "overhead_per_run_s": per_run - simulation,
            "task_overhead_per_run_s": task - simulation,
            "dask_overhead_per_run_s": per_run - task}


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8, help="runs in the sweep")
    parser.add_argument("--duration", type=float, default=0.6, help="simulated s per run")
    parser.add_argument("--no-figures", action="store_true",
                        help="run folders without fig3/fig4 (drake-coop sweep --no-figures)")
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args()
    sweep = sweeps.load_sweep(_sweep_text(args.runs, args.duration), "benchmark")
    results = [measure(sweep, workers, not args.no_figures) for workers in (1, 2)]
    report = {"runs": args.runs, "duration_s": args.duration, "figures": not args.no_figures,
              "cpu_count": os.cpu_count(), "results": results,
              "scaling": results[1]["runs_per_s"] / results[0]["runs_per_s"],
              "cpu_scaling": cpu_scaling(), "diagram": build_costs(sweep)}
    if args.json:
        print(json.dumps(report, indent=2))
        return
    print(f"{args.runs} runs of {args.duration:g} s simulated, run folders "
          f"{'with' if report['figures'] else 'without'} figures, {os.cpu_count()} cores")
    header = ("workers", "start-up (s)", "elapsed (s)", "runs/s", "simulation/run (s)",
              "task/run (s)", "overhead/run (s)", "of it: in the task", "of it: dask+client")
    lines = [header]
    for result in results:
        lines.append((str(result["workers"]), f"{result['startup_s']:.2f}",
                      f"{result['elapsed_s']:.2f}", f"{result['runs_per_s']:.3f}",
                      f"{result['mean_simulation_wall_s']:.3f}",
                      f"{result['mean_task_wall_s']:.3f}", f"{result['overhead_per_run_s']:.3f}",
                      f"{result['task_overhead_per_run_s']:.3f}",
                      f"{result['dask_overhead_per_run_s']:.3f}"))
    widths = [max(len(line[k]) for line in lines) for k in range(len(header))]
    for line in lines:
        print("  ".join(cell.rjust(width) for cell, width in zip(line, widths, strict=True)))
    print(f"scaling 2 workers / 1 worker: {report['scaling']:.2f}x "
          f"(a CPU-bound loop in 2 processes / 1 on this machine: {report['cpu_scaling']:.2f}x)")
    print("statuses: " + ", ".join(sorted({status for result in results
                                           for status in result["statuses"]})))
    print(f"mean over runs; per-run overhead = elapsed x workers / runs - simulation "
          f"({statistics.mean(r['overhead_per_run_s'] for r in results):.3f} s on average)")
    diagram = report["diagram"]
    print(f"a run's diagram: built {diagram['build_s']:.3f} s, served by a worker's cache "
          f"{diagram['reused_s'] * 1e3:.2f} ms ({diagram['structures']} structure"
          f"{'s' * (diagram['structures'] != 1)} among the {args.runs} runs: each worker builds "
          f"that many)")


if __name__ == "__main__":
    main()
