"""Parameter sweeps: many runs of one scenario with some keys varied, on a Dask cluster.

``drake-coop sweep SWEEP.yaml --out DIR`` resolves every run of a sweep file, validates each
before any starts, runs them on Dask distributed (a ``LocalCluster`` of one single-threaded worker
process per core, or the cluster of ``--scheduler``), and records each run as soon as it finishes;
``drake-coop sweep --plot DIR`` draws the recorded metrics against the axes (a damaged
``summary.json``, which gives the internal errors' bounds, refused in one line naming it).

The sweep file (YAML, read strictly: an unknown, missing or repeated key, a value of the wrong
kind, a tag is one line ``SWEEP line N: DOTTED.PATH = VALUE: what is allowed``)::

    # What the sweep shows (a comment).
    base: paper               # the paper's scenario (or three_arm); or a scenario file,
                              # relative to this one (complete, or itself with base: and only
                              # what differs); or a whole scenario mapping, inline (as
                              # drake-coop config prints)
    set:                      # optional: keys set in every run, before the axes
      simulation.duration: 0.6
    axes:                     # one or more
    - key: plant.environment.stiffness        # a dotted key of the scenario ...
      values: [3000, 10000, 30000]
    - key: controller.motion.kp[2]            # ... list items by index; a whole list as a value
      random: {low: 500, high: 900, count: 4} # uniform, rounded to 6 significant digits;
                                              # count 1 to MAX_RUNS, of random choices too
    - key: task.squeeze_force
      random: {choices: [5, 10, 20], count: 2}
    - key: controller                         # controller names (drake-coop config --controller)
      values: [HeckCascade, HybridForcePosition]
    seed: 0                   # the random axes' seed; required when there is one
    mode: grid                # optional: grid (every combination, the default) or zip (the
                              # axes' i-th values together; every axis as long)

Numbers and booleans are read as YAML 1.2 reads them (``1e4`` is a number); a plain value that
YAML 1.1 (PyYAML's and Drake's reading of a scenario file) reads otherwise is refused, naming the
form: a leading 0 (``010``: 8 in YAML 1.1, 10 in 1.2), a sexagesimal number (``1:30``: 90 in YAML
1.1), a binary one (``0b11``), ``_`` in a number (``1_000``), ``yes``, ``no``, ``on`` and ``off``;
quoted, each is a string. A value holds at most :data:`~drake_coop.studies.sweep.spec.
MAX_VALUE_NODES` values once its aliases are expanded (the bound of a scenario file's list;
nested aliases are refused at once). A key with a list index written in a flow mapping must be
quoted (``{key: 'controller.motion.kp[2]', values: [...]}``).
A ``controller`` axis (or ``set`` key) selects the controller by name: the base's own config if
it is of that type (as ``drake-coop compare`` does), else that controller's defaults; keys below
``controller.`` are then set in it. A run's scenario is the base's YAML tree with the keys set,
validated as a scenario file is (:func:`drake_coop.config.scenario.load_scenario`); a run that is
not valid refuses the whole sweep up front (exit 2), naming the run, its axis values and the field.
Runs that resolve to the same scenario are run once. A run is identified by its **run id**, the
first 16 hex digits of the SHA-256 of its resolved scenario's YAML.

The sweep folder ``DIR``:

* ``runs.csv``: one row per finished run, appended and flushed (by the client) as each finishes:
  ``run`` (its index in the sweep), ``run_id``, one column per axis named by its dotted key,
  ``status`` (met, missed, failed or refused; failed also for a run whose run folder could not be
  written), ``commands_met``, ``missed`` (``; ``-separated), ``error`` (the diagnosis; for a run
  folder not written, where its files were saved instead), the summary's figures per phase flattened
  (``free.`` and ``contact.`` + ``object_position_error_m``, ..., per-arm lists as their largest,
  ``.met`` the phase verdict), ``internal_force_error_N`` (the largest of both phases and every
  arm), the spectral radii (for a design refused as unstable, the radius its refusal names), the
  simulated and wall times (``wall_time_s`` the simulation's own, ``run_wall_s`` the whole task in
  the worker: build, checks, simulation, files), ``seed`` (the sweep's) and ``worker_deaths`` (how
  often the worker running it died), and for runs whose task is a sequence of segments each
  segment's figures and verdict (``segment.<name>.`` + the same figures,
  ``tangential_position_error_m``, ``.met``; the flat phases' columns stay empty);
  ``pandas.read_csv(DIR / "runs.csv")`` reads it (:data:`COLUMNS` lists the columns after the
  axes);
* ``runs/<run id>/``: the run's data as ``drake-coop run`` writes them (``log.npz``,
  ``summary.json``, ``scenario.yaml``, its own manifest; the figures only with ``--figures``, else
  ``drake-coop figures DIR/runs/<run id>`` draws them from the logs; a refused or crashed run:
  ``summary.json`` with the diagnosis and ``scenario.yaml``), its files made in the worker and
  written by the client through :func:`drake_coop.io.folders.prepare_output`, so workers need
  no shared disk;
* ``sweep.yaml``: the sweep file as given; ``sweep_<metric>.png`` (``.pdf``, ``.svg`` with
  ``--figure-format``): what ``--plot`` drew;
* ``manifest.json``: as :mod:`drake_coop.io.manifests` writes it, of kind ``"sweep"``, listing every
  file (rewritten as runs finish, each run's files listed before they are written and taken out
  again if its run folder could not be written), and under ``"sweep"`` the run count, the axes
  and their values, and a fingerprint of the resolved runs.

A run folder that cannot be written (a full disk) is saved in a rescue folder
(:func:`drake_coop.io.folders.save_rescue`: ``<tempdir>/drake-coop-rescue-<time>-<pid>/``), its
row is failed and names it, and the sweep goes on; ``drake-coop sweep`` then exits 1, its summary
naming each such run and its rescue folder. If the sweep folder's own files (``runs.csv``, the
manifest) cannot be written, the sweep stops (:class:`~drake_coop.errors.OutputError`, exit 1)
naming where the run's files were saved.

Like a result folder, ``DIR`` must be new, empty, or one drake-coop wrote: an existing sweep of the
same runs (same fingerprint) is **resumed**: the runs already in ``runs.csv`` are skipped, those
that failed or were refused included, a half-written last row dropped; a row whose run folder is
missing or damaged (no valid manifest, a file its manifest lists missing, a ``summary.json`` that is
not a run's summary, a ``scenario.yaml`` not the run's) is taken out of the table, its listed files
out of the folder, and the run runs again; a table damaged otherwise (a line whose cells are not the
header's count, a run id not of this sweep or given twice, an unknown status) is refused, naming its
line (exit 2, the table left as it is: correct or delete that line). Another sweep or a run folder
is replaced only with ``--overwrite`` (only the files its manifest lists are removed), anything else
is refused; the folder's lock (the same as :mod:`drake_coop.io.safety`') keeps a second sweep or run
out. A sweep folder is written in place, not staged and swapped: it must survive an interruption to
be resumed.

``--scheduler`` is checked before any work: a scheduler file must be JSON with its ``address``,
and a TCP address must send a Dask scheduler's handshake within ``--connect-timeout`` s
(:data:`CONNECT_TIMEOUT` by default); anything else is refused in one line (exit 2). A local
cluster has at most :data:`~drake_coop.studies.sweep.runner.WORKERS_PER_CORE` workers a core.

The client submits as many runs at a time as the cluster has worker threads, so a worker holds
only the run it runs. A run that raises or is refused is a row with its diagnosis. A worker that
dies mid-run (a crash in compiled code, the OOM killer) costs that run a retry: its nanny restarts
the worker and the scheduler gives the run to a worker again, up to
``distributed.scheduler.allowed-failures`` times (:data:`WORKER_DEATHS_ALLOWED` on the local
cluster), after which the run is a failed row; ``retries=`` (:data:`RETRIES`) covers an exception
that escapes the task. Each worker imports the package once, when it starts (a worker plugin);
the numba kernels come from their disk cache. A worker keeps the diagrams it built
(:func:`worker_diagrams`): its runs that differ only in what a diagram takes from its context
share one. Worker processes are spawned: a script that calls
:func:`run_sweep` needs the ``if __name__ == "__main__":`` guard.

The package's modules, one concern each: :mod:`~drake_coop.studies.sweep.spec` (the sweep file
and its runs), :mod:`~drake_coop.studies.sweep.table` (``runs.csv``),
:mod:`~drake_coop.studies.sweep.folder` (the sweep folder and its resumption),
:mod:`~drake_coop.studies.sweep.runner` (Dask: the cluster, the workers' task, retries) and
:mod:`~drake_coop.studies.sweep.plots` (``--plot``); the names below are theirs. The dotted
scenario keys are :mod:`drake_coop.config.keys`'.
"""

from drake_coop.io.manifests import MANIFEST
from drake_coop.studies.sweep.folder import KIND, RUNS_FOLDER, SWEEP_FILE, SweepFolder
from drake_coop.studies.sweep.plots import (
    DEFAULT_PLOT_METRICS,
    check_plot,
    plot_sweep,
    sweep_figure,
)
from drake_coop.studies.sweep.runner import (
    CONNECT_TIMEOUT,
    RETRIES,
    WORKER_DEATHS_ALLOWED,
    WORKERS_PER_CORE,
    SweepOutcome,
    check_options,
    dask_client,
    describe,
    run_sweep,
    run_task,
    worker_diagrams,
)
from drake_coop.studies.sweep.spec import (
    MAX_RUNS,
    Axis,
    Run,
    Sweep,
    load_sweep,
    read_sweep,
    run_id,
)
from drake_coop.studies.sweep.table import (
    COLUMNS,
    PHASE_FIGURES,
    RUN_FIGURES,
    RUNS_CSV,
    STATUSES,
    summary_row,
)

__all__ = [
    "COLUMNS", "CONNECT_TIMEOUT", "DEFAULT_PLOT_METRICS", "KIND", "MANIFEST", "MAX_RUNS",
    "PHASE_FIGURES", "RETRIES", "RUNS_CSV", "RUNS_FOLDER", "RUN_FIGURES", "STATUSES",
    "SWEEP_FILE", "WORKERS_PER_CORE", "WORKER_DEATHS_ALLOWED", "Axis", "Run", "Sweep",
    "SweepFolder", "SweepOutcome", "check_options", "check_plot",
    "dask_client", "describe", "load_sweep", "plot_sweep", "read_sweep", "run_id", "run_sweep",
    "run_task", "summary_row", "sweep_figure", "worker_diagrams",
]
