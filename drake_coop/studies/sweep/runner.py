"""Running a sweep on Dask: the cluster, the task each worker runs, retries, the outcome.

:func:`run_sweep` opens the sweep folder (:class:`~drake_coop.studies.sweep.folder.SweepFolder`),
gets a cluster (:func:`dask_client`: a ``LocalCluster`` or the cluster of ``--scheduler``),
submits the runs not yet recorded, as many at a time as the cluster has worker threads, and
records each as it finishes; :func:`run_task` is what a worker runs, sharing the diagrams it
built between its runs (:func:`worker_diagrams`); :func:`describe` is what ``drake-coop sweep``
prints at the end.
"""

import contextlib
import dataclasses as dc
import functools
import json
import logging
import math
import os
import re
import signal
import socket
import struct
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from drake_coop.config.controllers import controller_name
from drake_coop.config.messages import one_line
from drake_coop.config.scenario import load_scenario
from drake_coop.errors import ConfigError
from drake_coop.io.folders import write_run_data
from drake_coop.io.style import check_format
from drake_coop.studies.sweep.folder import RUNS_FOLDER, SweepFolder
from drake_coop.studies.sweep.spec import Run, Sweep
from drake_coop.studies.sweep.table import RUNS_CSV, STATUSES, sort_rows, summary_row

#: How often the scheduler of the local cluster gives a run to a worker again after the worker
#: running it died (``distributed.scheduler.allowed-failures``).
WORKER_DEATHS_ALLOWED = 2
#: Dask's ``retries=`` of each run: an exception escaping the task (the task itself turns a
#: failing run into a row) is retried this often.
RETRIES = 1
#: How long ``--scheduler`` waits for the cluster and for its first worker by default (s;
#: ``--connect-timeout``).
CONNECT_TIMEOUT = 20.0
#: The most worker processes of a local cluster, per core of the machine.
WORKERS_PER_CORE = 4
#: The largest handshake a Dask scheduler sends when a client connects (bytes).
_HANDSHAKE_BYTES = 1 << 16


@functools.cache
def worker_diagrams():
    """This process's built diagrams (a
    :class:`~drake_coop.diagrams.scenario_diagram.DiagramCache`): the runs a worker is given
    that differ only in the fields a diagram takes from its context (``context_fields``: the
    surface's contact material, the commanded forces, the controller's motion gains) share one
    diagram, built by the first."""
    from drake_coop.diagrams.scenario_diagram import DiagramCache

    return DiagramCache()


def run_task(scenario_text: str, figures: bool = False, die_marker: str | None = None,
             figure_format: str = "png") -> dict:
    """Run one resolved scenario (in a Dask worker) and return what the client records:
    ``{"summary": ..., "files": {name: bytes}, "run_wall_s": ..., "timings": ...}``, the files
    being the run folder's data (without its manifest; with ``figures``, also its figures in
    ``figure_format``), ``timings`` the wall time (s) of each part of the task: the run's own
    (:attr:`~drake_coop.results.RunResult.timings`), then ``figures`` and ``files``. A design the
    run refuses, or a run that raises, returns a summary with ``"status": "refused"`` or
    ``"failed"`` and the diagnosis.

    ``die_marker`` is a test hook: if that file does not exist yet, the task creates it and ends
    its worker process at once (``os._exit``), as a crash in compiled code would.
    """
    if die_marker is not None and not os.path.exists(die_marker):
        Path(die_marker).write_text(f"{os.getpid()}\n")
        os._exit(70)
    start = time.perf_counter()
    from drake_coop.io import figures as run_figures
    from drake_coop.run import run_scenario

    def diagnosis(summary: dict) -> dict:
        return {"summary": summary, "run_wall_s": time.perf_counter() - start, "timings": {},
                "files": {"summary.json": _json_bytes(summary),
                          "scenario.yaml": scenario_text.encode()}}

    try:
        scenario = load_scenario(scenario_text)
        try:
            result = run_scenario(scenario, diagrams=worker_diagrams())
        except ConfigError as error:
            return diagnosis({"controller": controller_name(scenario.controller),
                              "status": "refused", "error": str(error), "commands_met": False})
        timings = dict(result.timings)
        with tempfile.TemporaryDirectory(prefix="drake-coop-sweep-") as folder:
            mark = time.perf_counter()
            write_run_data(result, Path(folder), scenario_text=scenario_text)
            summary = result.summary
            if figures:
                drawn = time.perf_counter()
                try:
                    run_figures.save_figures(result, Path(folder), figure_format)
                except Exception as error:  # the run's data are kept; the row says so
                    summary = summary | {"figures_error": one_line(error)}
                timings["figures"] = time.perf_counter() - drawn
            files = {path.name: path.read_bytes() for path in sorted(Path(folder).iterdir())}
            timings["files"] = time.perf_counter() - mark - timings.get("figures", 0.0)
        return {"summary": summary, "files": files, "run_wall_s": time.perf_counter() - start,
                "timings": timings}
    except Exception as error:  # a crash in the run itself: the row says where
        return diagnosis({"status": "failed", "commands_met": False, "error": one_line(error),
                          "traceback": traceback.format_exception(error)[-6:]})


def _json_bytes(data: dict) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode()


def _killed_summary(error: BaseException) -> dict:
    return {"status": "failed", "commands_met": False,
            "error": f"the run's worker died each time it ran it ({one_line(error)})"}


def _preload_plugin(ignore_interrupt: bool):
    from distributed.diagnostics.plugin import WorkerPlugin

    class Preload(WorkerPlugin):
        """Imports what a run needs once, when a worker (or its restarted process) starts; a
        worker of the local cluster also ignores SIGINT (a Ctrl-C in the terminal reaches every
        process of the group: the client then closes the cluster, which ends its workers)."""

        name = "drake-coop-preload"

        def setup(self, worker) -> None:
            import drake_coop.io.figures  # noqa: F401
            import drake_coop.io.folders  # noqa: F401
            import drake_coop.run  # noqa: F401

            if ignore_interrupt and threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return Preload()


def max_workers() -> int:
    """The most worker processes of a local cluster on this machine."""
    return WORKERS_PER_CORE * (os.cpu_count() or 1)


def check_workers(workers: int | None) -> None:
    """ConfigError unless ``workers`` (``--workers``) is None or within 1 and
    :func:`max_workers`."""
    if workers is None:
        return
    if workers < 1:
        raise ConfigError(f"--workers = {workers}: must be >= 1")
    if workers > max_workers():
        raise ConfigError(f"--workers = {workers}: at most {max_workers()} on this machine "
                          f"({WORKERS_PER_CORE} per core, {os.cpu_count() or 1} cores)")


def check_options(scheduler: str | None = None, workers: int | None = None,
                  connect_timeout: float = CONNECT_TIMEOUT, figure_format: str = "png") -> None:
    """The options of :func:`run_sweep` that are checked before anything is read or written:
    ``figure_format`` one of :data:`~drake_coop.io.style.FORMATS`, ``workers`` within 1 and
    :func:`max_workers` and not given with a ``scheduler``, ``connect_timeout`` a number of
    seconds > 0. A one-line ConfigError naming the option otherwise."""
    check_format(figure_format)
    check_workers(workers)
    if not (math.isfinite(connect_timeout) and connect_timeout > 0):
        raise ConfigError(f"--connect-timeout = {connect_timeout:g}: must be a number of "
                          f"seconds > 0")
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers: sets the size of the local cluster; with --scheduler the "
                          "cluster's own workers run the sweep")


def scheduler_address(scheduler: str, timeout: float) -> str:
    """The address of the Dask scheduler ``--scheduler`` names (an address ``tcp://HOST:PORT``
    or ``HOST:PORT``, or a scheduler file: JSON with its ``address``), checked before any work:
    a TCP address must accept a connection and send a Dask handshake within ``timeout`` s.
    ConfigError in one line otherwise (a scheduler file that is not JSON with an address, a
    service that is not a Dask scheduler, nothing there)."""
    option = f"--scheduler {one_line(scheduler, escape=True)}"
    address = scheduler
    if "://" not in scheduler and not Path(scheduler).exists() \
            and re.fullmatch(r"[\w.\-]+:[0-9]+|\[[0-9a-fA-F:]+\]:[0-9]+", scheduler):
        address = f"tcp://{scheduler}"  # HOST:PORT, as Dask takes it
    if "://" not in address:
        path = Path(scheduler)
        try:
            if path.stat().st_size > _HANDSHAKE_BYTES:
                raise ValueError(f"{path.stat().st_size} bytes, more than a scheduler file's")
            content = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise ConfigError(f"{option}: no such scheduler file, nor an address; give "
                              f"tcp://HOST:PORT of a running Dask scheduler, or its scheduler "
                              f"file") from None
        except (OSError, UnicodeDecodeError, ValueError) as error:
            raise ConfigError(f"{option}: not a Dask scheduler file ({one_line(error)}); a "
                              f"scheduler file is the JSON that dask scheduler --scheduler-file "
                              f"writes, with its address") from None
        address = content.get("address") if isinstance(content, dict) else None
        if not isinstance(address, str) or "://" not in address:
            raise ConfigError(f"{option}: not a Dask scheduler file (no \"address\": "
                              f"\"tcp://HOST:PORT\" in it); a scheduler file is the JSON that "
                              f"dask scheduler --scheduler-file writes")
        option = f"{option} (address {one_line(address, escape=True)})"
    scheme, _, rest = address.partition("://")
    if scheme != "tcp":
        return address  # another protocol (tls, ws): the client's own timeout applies
    host, _, port = rest.rpartition(":")
    host = host.strip("[]")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ConfigError(f"{option}: not an address tcp://HOST:PORT")
    _probe(host, int(port), timeout, option)
    return address


def _probe(host: str, port: int, timeout: float, option: str) -> None:
    """Connect to ``host:port`` and read what a Dask scheduler sends first (the length of its
    handshake, then the handshake); ConfigError if nothing, or anything else, comes within
    ``timeout`` s."""
    deadline = time.monotonic() + timeout

    def receive(connection: socket.socket, count: int) -> bytes:
        data = b""
        while len(data) < count:
            connection.settimeout(max(deadline - time.monotonic(), 1e-3))
            chunk = connection.recv(count - len(data))
            if not chunk:
                raise ConfigError(f"{option}: not a Dask scheduler (it closed the connection "
                                  f"without a handshake)")
            data += chunk
        return data

    try:
        with socket.create_connection((host, port), timeout=timeout) as connection:
            (length,) = struct.unpack("<Q", receive(connection, 8))
            if not 0 < length <= _HANDSHAKE_BYTES:
                raise ConfigError(f"{option}: not a Dask scheduler (it sent something that is "
                                  f"not a Dask handshake)")
            if b"pickle-protocol" not in receive(connection, length):
                raise ConfigError(f"{option}: not a Dask scheduler (its handshake is not "
                                  f"Dask's)")
    except TimeoutError:
        raise ConfigError(f"{option}: no Dask scheduler answered within {timeout:g} s (a "
                          f"service that is not Dask, or none); give the address of a running "
                          f"Dask scheduler, or a longer --connect-timeout") from None
    except OSError as error:
        raise ConfigError(f"{option}: cannot connect ({error.strerror or one_line(error)}); "
                          f"give the address of a running Dask scheduler, tcp://HOST:PORT, or "
                          f"its scheduler file") from None


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None,
                connect_timeout: float = CONNECT_TIMEOUT) -> Iterator[tuple[Any, str]]:
    """A Dask ``Client`` and a description of its cluster: a ``LocalCluster`` of ``workers``
    single-threaded worker processes (default: one per core; at most :func:`max_workers`), or
    the cluster whose scheduler is at ``scheduler`` (an address ``tcp://HOST:PORT``, or a
    scheduler file; checked first, :func:`scheduler_address`), reached and joined by a worker
    within ``connect_timeout`` s. Each worker imports the package when it starts. ConfigError
    if the cluster cannot be reached or used."""
    import dask
    from distributed import Client, LocalCluster

    check_workers(workers)
    if not (math.isfinite(connect_timeout) and connect_timeout > 0):
        raise ConfigError(f"--connect-timeout = {connect_timeout:g}: must be a number of "
                          f"seconds > 0")

    with contextlib.ExitStack() as stack:
        if scheduler is None:
            workers = workers or os.cpu_count() or 1
            with dask.config.set({"distributed.scheduler.allowed-failures":
                                  WORKER_DEATHS_ALLOWED}):
                cluster = stack.enter_context(LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None, silence_logs=logging.ERROR))
            client = stack.enter_context(Client(cluster))
            where = f"a local cluster of {workers} worker process{'es' * (workers != 1)}"
        else:
            option = f"--scheduler {one_line(scheduler, escape=True)}"
            address = scheduler_address(scheduler, connect_timeout)
            try:
                client = Client(address, timeout=connect_timeout)
            except Exception as error:  # whatever the client raises: one line
                raise ConfigError(f"{option}: cannot connect ({one_line(error)}); give the "
                                  f"address of a running Dask scheduler, tcp://HOST:PORT, or "
                                  f"its scheduler file") from None
            stack.enter_context(client)
            try:
                client.wait_for_workers(1, timeout=connect_timeout)
            except (TimeoutError, OSError) as error:
                raise ConfigError(f"{option}: no worker joined the cluster within "
                                  f"{connect_timeout:g} s ({one_line(error)})") from None
            count = len(client.scheduler_info()["workers"])
            where = f"the cluster at {client.scheduler.address} ({count} workers)"
        try:
            client.register_plugin(_preload_plugin(ignore_interrupt=scheduler is None))
        except Exception as error:
            raise ConfigError(f"the workers cannot import drake_coop ({one_line(error)}); "
                              f"start them from this package's environment") from None
        yield client, where


def _worker_deaths(client, keys: list[str]) -> dict[str, int]:
    """How often a worker died running each task (the scheduler's count), {} if unknown."""
    def suspicious(dask_scheduler, keys):  # runs on the scheduler (pickled by value)
        tasks = dask_scheduler.tasks
        return {key: tasks[key].suspicious for key in keys if key in tasks}

    try:
        return client.run_on_scheduler(suspicious, keys=keys)
    except Exception:
        return {}


@dc.dataclass
class SweepOutcome:
    """What :func:`run_sweep` did."""

    out: Path
    where: str                  #: the cluster, in words
    total: int                  #: runs in the sweep
    skipped: int                #: already in runs.csv (resumed)
    #: the rows written now, in the order they finished, each with its task's ``timings``
    #: (:func:`run_task`; not a column of runs.csv)
    rows: list[dict]
    counts: dict[str, int]      #: status -> rows, over the whole runs.csv
    elapsed_s: float            #: from the first submission to the last row
    duplicates: int = 0         #: combinations that resolved to an earlier run's scenario
    #: run id -> why its recorded row was run again (its run folder missing or damaged)
    stale: dict[str, str] = dc.field(default_factory=dict)
    #: run id -> the rescue folder of a run whose run folder could not be written now (None:
    #: its files were lost); such a run is a failed row, and run again by a resume
    rescued: dict[str, Path | None] = dc.field(default_factory=dict)


def run_sweep(sweep: Sweep, out_dir: Path | str, *, scheduler: str | None = None,
              workers: int | None = None, overwrite: bool = False, progress: bool = True,
              figures: bool = False, figure_format: str = "png", client=None,
              connect_timeout: float = CONNECT_TIMEOUT, _die: dict[str, str] | None = None,
              _stop_after: int | None = None) -> SweepOutcome:
    """Run every run of ``sweep`` not yet recorded in ``out_dir`` (nor recorded with a run
    folder missing or damaged) on a Dask cluster (see :mod:`drake_coop.studies.sweep` and
    :func:`dask_client`; or on ``client``, a Dask ``Client`` the caller holds, e.g. from
    :func:`dask_client`) and record each as it finishes. A run folder holds the run's data
    (its logs, summary and scenario); with ``figures`` also its figures, in ``figure_format``
    (without, ``drake-coop figures RUN_FOLDER`` draws them later from the logs).

    Test hooks: ``_die`` maps run ids to marker files (:func:`run_task`: that run's worker dies
    once); ``_stop_after`` raises ``KeyboardInterrupt`` once that many rows are written, as an
    interruption would.
    """
    check_options(scheduler, workers, connect_timeout, figure_format)
    with SweepFolder.open(out_dir, sweep, overwrite) as folder:
        pending = [run for run in sweep.runs if run.run_id not in folder.done]
        skipped = len(sweep.runs) - len(pending)
        if not pending:
            return SweepOutcome(folder.path, "no cluster (nothing to run)", len(sweep.runs),
                                skipped, [], _counts(folder), 0.0, sweep.duplicates)
        with contextlib.ExitStack() as stack:
            if client is None:
                client, where = stack.enter_context(dask_client(scheduler, workers,
                                                                connect_timeout))
            else:
                where = f"the cluster at {client.scheduler.address}"
            folder.begin()
            rows, elapsed = _run_pending(client, sweep, folder, pending, progress,
                                         figure_format if figures else None, _die or {},
                                         _stop_after)
        sort_rows(folder.path / RUNS_CSV)  # appended as they finished; in run order at the end
        return SweepOutcome(folder.path, where, len(sweep.runs), skipped, rows,
                            _counts(folder), elapsed, sweep.duplicates, dict(folder.stale),
                            dict(folder.rescued))


def _counts(folder: SweepFolder) -> dict[str, int]:
    counts = dict.fromkeys(STATUSES, 0)
    for row in folder.done.values():
        counts[row.get("status") or "failed"] = counts.get(row.get("status") or "failed", 0) + 1
    return counts


def _run_pending(client, sweep: Sweep, folder: SweepFolder, pending: list[Run], progress: bool,
                 figure_format: str | None, die: dict[str, str], stop_after: int | None
                 ) -> tuple[list[dict], float]:
    """Submit the runs (their figures in ``figure_format``, none if None), as many at a time
    as the cluster has worker threads (so a worker holds only the run it runs: a worker that
    dies costs that run alone a retry, and the bar's running count is exact), and record each
    as it finishes."""
    from distributed import as_completed
    from tqdm import tqdm

    token = uuid.uuid4().hex[:8]
    start = time.perf_counter()
    queue = list(pending)
    in_flight: dict = {}
    done = as_completed()

    def submit_more() -> None:
        try:
            capacity = max(1, sum(client.nthreads().values()))
        except Exception:
            capacity = 1
        while queue and len(in_flight) < capacity:
            run = queue.pop(0)
            future = client.submit(run_task, run.scenario_text, figure_format is not None,
                                   die.get(run.run_id), figure_format or "png",
                                   key=f"drake-coop-run-{run.run_id}-{token}", pure=False,
                                   retries=RETRIES)
            in_flight[future] = run
            done.add(future)

    rows: list[dict] = []
    counts = _counts(folder)
    bar = tqdm(total=len(sweep.runs), initial=len(sweep.runs) - len(pending), unit="run",
               desc="sweep", disable=not progress, dynamic_ncols=True, smoothing=0.1)
    try:
        submit_more()
        while in_flight or queue:
            batch = done.next_batch(block=False)
            if not batch:
                _show_progress(bar, len(in_flight), counts)
                time.sleep(0.1)
                submit_more()  # workers may have joined
                continue
            deaths = _worker_deaths(client, [future.key for future in batch])
            for future in batch:
                run = in_flight.pop(future)
                row = _row(sweep, run, future, deaths.get(future.key), folder)
                future.release()
                rows.append(row)
                counts[row["status"]] = counts.get(row["status"], 0) + 1
                bar.update(1)
                if stop_after is not None and len(rows) >= stop_after:
                    raise KeyboardInterrupt(f"test hook: stopped after {len(rows)} rows")
            submit_more()
            _show_progress(bar, len(in_flight), counts)
    finally:
        bar.close()
        if in_flight:
            client.cancel(list(in_flight))
    return rows, time.perf_counter() - start


def _show_progress(bar, running: int, counts: dict[str, int]) -> None:
    """The bar's postfix: the failed and refused rows so far, the runs running now."""
    text = (f"failed {counts.get('failed', 0)}, refused {counts.get('refused', 0)}, "
            f"running {running}")
    if not bar.disable and text != getattr(bar, "postfix", None):
        bar.set_postfix_str(text, refresh=True)


def _row(sweep: Sweep, run: Run, future, deaths: int | None, folder: SweepFolder) -> dict:
    """The run's outcome recorded: its run folder and its row (returned)."""
    if future.status == "finished":
        outcome = future.result()
    else:
        error = future.exception() if future.status == "error" else None
        summary = _killed_summary(error) if type(error).__name__ == "KilledWorker" else {
            "status": "failed", "commands_met": False,
            "error": one_line(error) if error is not None
            else f"the run was {future.status} by the cluster"}
        outcome = {"summary": summary, "run_wall_s": None,
                   "files": {"summary.json": _json_bytes(summary),
                             "scenario.yaml": run.scenario_text.encode()}}
    summary = outcome["summary"]
    row = {"run": run.index, "run_id": run.run_id,
           **{key: value for key, value in run.values.items()}, **summary_row(summary),
           "run_wall_s": outcome["run_wall_s"], "seed": sweep.seed, "worker_deaths": deaths}
    recorded = folder.record_run(run, row, outcome["files"])
    return recorded | {"timings": outcome.get("timings", {})}


def describe(outcome: SweepOutcome) -> str:
    """What ``drake-coop sweep`` prints at the end."""
    counts = ", ".join(f"{outcome.counts.get(status, 0)} {status}" for status in STATUSES)
    now = len(outcome.rows)
    lines = [f"sweep: {outcome.total} runs in {outcome.out}/ ({counts})"]
    if outcome.duplicates:
        lines.append(f"  {outcome.duplicates} combinations of the axes gave the scenario of an "
                     f"earlier run, and were run once")
    if outcome.stale:
        shown = "; ".join(f"{identifier}: {why}" for identifier, why in
                          list(outcome.stale.items())[:5])
        more = f" and {len(outcome.stale) - 5} more" if len(outcome.stale) > 5 else ""
        several = len(outcome.stale) != 1
        lines.append(f"  {len(outcome.stale)} recorded run{'s' * several} ran again, "
                     f"{'their run folders' if several else 'its run folder'} missing or "
                     f"damaged ({shown}{more})")
    if outcome.skipped:
        lines.append(f"  {outcome.skipped} already recorded (resumed), {now} ran now")
    if now:
        rate = now / outcome.elapsed_s if outcome.elapsed_s > 0 else math.nan
        lines.append(f"  {now} ran on {outcome.where} in {outcome.elapsed_s:.1f} s "
                     f"({rate:.2f} runs/s)")
    for row in outcome.rows:
        if row.get("status") in ("failed", "refused"):
            lines.append(f"  run {row['run']} ({row['run_id']}) {row['status']}: "
                         f"{row.get('error')}")
    if outcome.rescued:
        several = len(outcome.rescued) != 1
        lines.append(f"  {len(outcome.rescued)} run folder{'s' * several} could not be "
                     f"written (failed, {'each' if several else 'the'} row naming where its "
                     f"files are saved); the same command runs "
                     f"{'them' if several else 'it'} again")
    lines.append(f"  table: {outcome.out / RUNS_CSV}; run folders: "
                 f"{outcome.out / RUNS_FOLDER}/<run id>/"
                 + (f" ({len(outcome.rescued)} saved elsewhere instead, named above)"
                    if outcome.rescued else ""))
    return "\n".join(lines)
