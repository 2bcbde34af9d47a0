"""The cost of a run's figures in a cold process, as ``drake-coop run`` pays it.

    .venv/bin/python benchmarks/figure_benchmark.py [--repeats 5] [--format png] [--run DIR]
    .venv/bin/python benchmarks/figure_benchmark.py --overlap 2

A run folder (``--run DIR``, as ``drake-coop run`` writes it; by default the paper scenario is
run once here, with the Lyapunov monitor, into a temporary folder) is drawn in fresh interpreters,
``--repeats`` times: each first imports what a run has imported before it draws (pydrake,
``drake_coop.run``) and loads the logs, then times the import of matplotlib (its ``Figure`` and
the Agg backend), of the figures module, and each figure of
:func:`drake_coop.io.figures.save_figures` built and written in ``--format``. Prints the best of
the repeats per step (wall time, and the process's CPU time, which other work on the machine's
cores disturbs less) and their total, the figures' part of a cold ``drake-coop run``.

``--overlap ROUNDS`` measures instead whether importing matplotlib in a thread while the paper's
run simulates saves time: per round, a fresh interpreter runs the scenario and then imports
matplotlib, and another imports it in a thread started with the run; each prints the wall time
from the run's start to both done.
"""

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

PROBE = r"""
import json, sys, time
from pathlib import Path
import numpy as np
import drake_coop.run  # noqa: F401  (imported by a run before its figures)
from drake_coop.config.scenario import load_scenario
from drake_coop.results import RunResult

folder, figure_format = Path(sys.argv[1]), sys.argv[2]
with np.load(folder / "log.npz") as log:
    logs = {name.replace(".", "/") if name.startswith("arm") else name: log[name]
            for name in log.files}
scenario = load_scenario((folder / "scenario.yaml").read_text())
result = RunResult(scenario, "met", None, 0.0, 0.0, logs, {})
times = {}
clocks = (time.perf_counter, time.process_time)
start = [clock() for clock in clocks]
import matplotlib.backends.backend_agg, matplotlib.figure  # noqa: E401
times["import matplotlib"] = [clock() - s for clock, s in zip(clocks, start)]
start = [clock() for clock in clocks]
from drake_coop.io import figures, style
times["import figures module"] = [clock() - s for clock, s in zip(clocks, start)]
makers = [("fig3", figures.figure_3), ("fig4", figures.figure_4)]
if figures.has_lyapunov(logs):
    makers.append(("Lyapunov", figures.figure_lyapunov))
out = Path(sys.argv[3])
for name, make in makers:
    start = [clock() for clock in clocks]
    figure = make(result)
    built = [clock() for clock in clocks]
    style.save_figure(figure, out / f"{name}.{figure_format}", figure_format)
    times[f"{name}: build"] = [b - s for b, s in zip(built, start)]
    times[f"{name}: write {figure_format}"] = [clock() - b for clock, b in zip(clocks, built)]
print(json.dumps(times))
"""


OVERLAP_PROBE = r"""
import sys, threading, time
from drake_coop.config.scenario import Scenario
from drake_coop.run import run_scenario

def load_matplotlib():
    import matplotlib.backends.backend_agg, matplotlib.figure  # noqa: E401, F401

thread = threading.Thread(target=load_matplotlib) if sys.argv[1] == "thread" else None
start = time.perf_counter()
if thread is not None:
    thread.start()
run_scenario(Scenario())
if thread is None:
    load_matplotlib()
else:
    thread.join()
print(time.perf_counter() - start)
"""


def overlap(rounds: int) -> None:
    """Print, per round, the wall time of the paper's run and matplotlib's import one after the
    other and overlapped (each a fresh interpreter, the two alternated)."""
    print("the paper's run and matplotlib's import (wall s): one after the other, overlapped")
    for round_ in range(rounds):
        seconds = [float(subprocess.run([sys.executable, "-c", OVERLAP_PROBE, mode], check=True,
                                        capture_output=True, text=True).stdout.split()[-1])
                   for mode in ("after", "thread")]
        print(f"  round {round_ + 1}: {seconds[0]:.2f}  {seconds[1]:.2f}")


def paper_run(folder: Path) -> Path:
    """The paper scenario, run once with the monitor; its logs and scenario written."""
    from drake_coop.config.scenario import Scenario
    from drake_coop.io.folders import write_run_data
    from drake_coop.run import run_scenario

    folder.mkdir(parents=True, exist_ok=True)
    write_run_data(run_scenario(Scenario(), monitor=True), folder)
    return folder


def measure(folder: Path, figure_format: str, repeats: int) -> dict[str, list[float]]:
    """Best of ``repeats`` fresh interpreters, per step: [wall s, CPU s] (the CPU time of the
    process, which another process on the same cores slows less)."""
    best: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as out:
        for _ in range(repeats):
            output = subprocess.run([sys.executable, "-c", PROBE, str(folder), figure_format,
                                     out], check=True, capture_output=True, text=True).stdout
            for step, seconds in json.loads(output.strip().splitlines()[-1]).items():
                best[step] = [min(a, b) for a, b in zip(best.get(step, seconds), seconds,
                                                        strict=True)]
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--format", default="png", choices=("png", "pdf", "svg"))
    parser.add_argument("--run", help="a run folder (default: the paper scenario, run here)")
    parser.add_argument("--overlap", type=int, metavar="ROUNDS",
                        help="measure importing matplotlib in a thread during the run instead")
    args = parser.parse_args()
    if args.overlap:
        overlap(args.overlap)
        return
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(args.run) if args.run else paper_run(Path(tmp) / "paper")
        best = measure(folder, args.format, args.repeats)
    total = "total: the figures of a cold drake-coop run"
    width = max(len(total), *(len(step) for step in best))
    print(f"figures of a cold run, {args.format}, best of {args.repeats} fresh processes "
          f"(wall s, CPU s):")
    for step, (wall, cpu) in best.items():
        print(f"  {step:{width}s} {wall:6.3f} {cpu:6.3f}")
    print(f"  {total:{width}s} {sum(w for w, _ in best.values()):6.3f} "
          f"{sum(c for _, c in best.values()):6.3f}")


if __name__ == "__main__":
    main()
