"""Parameter sweeps: many runs of one scenario with some keys varied, on a Dask cluster.

``drake-coop sweep SWEEP.yaml --out DIR`` resolves every run of a sweep file, validates each
before any starts, runs them on Dask distributed (a ``LocalCluster`` of one single-threaded worker
process per core, or the cluster of ``--scheduler``), and records each run as soon as it finishes;
``drake-coop sweep --plot DIR`` draws the recorded metrics against the axes.

The sweep file (YAML, read strictly: an unknown, missing or repeated key, a value of the wrong
kind, a tag is one line ``SWEEP line N: DOTTED.PATH = VALUE: what is allowed``)::

    # What the sweep shows (a comment).
    base: paper               # the paper's scenario; or a scenario file, relative to this one;
                              # or a whole scenario mapping, inline (as drake-coop config prints)
    set:                      # optional: keys set in every run, before the axes
      simulation.duration: 0.6
    axes:                     # one or more
    - key: plant.environment.stiffness        # a dotted key of the scenario ...
      values: [3000, 10000, 30000]
    - key: controller.motion.kp[2]            # ... list items by index; a whole list as a value
      random: {low: 500, high: 900, count: 4} # uniform, rounded to 6 significant digits
    - key: task.squeeze_force
      random: {choices: [5, 10, 20], count: 2}
    - key: controller                         # controller names (drake-coop config --controller)
      values: [HeckCascade, HybridForcePosition]
    seed: 0                   # the random axes' seed; required when there is one
    mode: grid                # optional: grid (every combination, the default) or zip (the
                              # axes' i-th values together; every axis as long)

Numbers are read as YAML 1.2 and Drake read them (``1e4`` is a number); a key with a list index
written in a flow mapping must be quoted (``{key: 'controller.motion.kp[2]', values: [...]}``).
A ``controller`` axis (or ``set`` key) selects the controller by name: the base's own config if
it is of that type (as ``drake-coop compare`` does), else that controller's defaults; keys below
``controller.`` are then set in it. A run's scenario is the base's YAML tree with the keys set,
validated as a scenario file is (:func:`drake_coop.config.scenario.load_scenario`); a run that is not
valid refuses the whole sweep up front (exit 2), naming the run, its axis values and the field.
Runs that resolve to the same scenario are run once. A run is identified by its **run id**, the
first 16 hex digits of the SHA-256 of its resolved scenario's YAML.

The sweep folder ``DIR``:

* ``runs.csv``: one row per finished run, appended and flushed (by the client) as each finishes:
  ``run`` (its index in the sweep), ``run_id``, one column per axis named by its dotted key,
  ``status`` (met, missed, failed or refused), ``commands_met``, ``missed`` (``; ``-separated),
  ``error`` (the diagnosis), the summary's figures per phase flattened (``free.`` and
  ``contact.`` + ``object_position_error_m``, ..., per-arm lists as their largest, ``.met`` the
  phase verdict), ``internal_force_error_N`` (the largest of both phases and every arm), the
  spectral radii (for a design refused as unstable, the radius its refusal names), the
  simulated and wall times (``wall_time_s`` the simulation's own, ``run_wall_s`` the whole task
  in the worker: build, checks, simulation, files), ``seed`` (the sweep's) and ``worker_deaths``
  (how often the worker running it died); ``pandas.read_csv(DIR / "runs.csv")`` reads it
  (:data:`COLUMNS` lists the columns after the axes);
* ``runs/<run id>/``: the run's folder as ``drake-coop run`` writes it (with its own manifest;
  without the two figures with ``--no-figures``; a refused or crashed run: ``summary.json`` with
  the diagnosis and ``scenario.yaml``), its files made in the worker and written by the client
  through :func:`drake_coop.io.folders.prepare_output`, so workers need no shared disk;
* ``sweep.yaml``: the sweep file as given; ``sweep_<metric>.png``: what ``--plot`` drew;
* ``manifest.json``: as :mod:`drake_coop.io.folders` writes it, of kind ``"sweep"``, listing every
  file (rewritten as runs finish, each run's files listed before they are written), and under
  ``"sweep"`` the run count, the axes and their values, and a fingerprint of the resolved runs.

Like a result folder, ``DIR`` must be new, empty, or one drake-coop wrote: an existing sweep of
the same runs (same fingerprint) is **resumed** (the runs already in ``runs.csv`` are skipped,
those that failed or were refused included, a half-written last row dropped), another sweep or
a run folder is replaced only with ``--overwrite`` (only the files its manifest lists are
removed), anything else is refused; the folder's lock (the same as :mod:`drake_coop.io.folders`')
keeps a second sweep or run out. A sweep folder is written in place, not staged and swapped: it
must survive an interruption to be resumed.

The client submits as many runs at a time as the cluster has worker threads, so a worker holds
only the run it runs. A run that raises or is refused is a row with its diagnosis. A worker that
dies mid-run (a crash in compiled code, the OOM killer) costs that run a retry: its nanny restarts
the worker and the scheduler gives the run to a worker again, up to
``distributed.scheduler.allowed-failures`` times (:data:`WORKER_DEATHS_ALLOWED` on the local
cluster), after which the run is a failed row; ``retries=`` (:data:`RETRIES`) covers an exception
that escapes the task. Each worker imports the package once, when it starts (a worker plugin);
the numba kernels come from their disk cache. Each run builds its own diagram (nothing is reused
between the runs of a worker). Worker processes are spawned: a script that calls
:func:`run_sweep` needs the ``if __name__ == "__main__":`` guard.
"""

import contextlib
import copy
import csv
import dataclasses as dc
import functools
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import signal
import tempfile
import threading
import time
import traceback
import uuid
from collections.abc import Iterator
from datetime import UTC, datetime
from pathlib import Path, PurePosixPath
from typing import Any, NoReturn

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump

from drake_coop.config.controllers import controller_name, controller_names, default_config
from drake_coop.config.loader import read_config_text, show
from drake_coop.config.scenario import Scenario, dotted, load_scenario, scenario_tree, scenario_yaml
from drake_coop.errors import ConfigError, OutputError
from drake_coop.io.folders import (
    FolderLock,
    package_version,
    prepare_output,
    read_manifest,
    write_run_data,
)

RUNS_CSV = "runs.csv"
RUNS_FOLDER = "runs"
SWEEP_FILE = "sweep.yaml"
MANIFEST = "manifest.json"
KIND = "sweep"
#: The most runs one sweep resolves to (each is validated up front, about 80 ms a run).
MAX_RUNS = 5000
#: How often the scheduler of the local cluster gives a run to a worker again after the worker
#: running it died (``distributed.scheduler.allowed-failures``).
WORKER_DEATHS_ALLOWED = 2
#: Dask's ``retries=`` of each run: an exception escaping the task (the task itself turns a
#: failing run into a row) is retried this often.
RETRIES = 1
#: How long ``--scheduler`` waits for the cluster and for its first worker (s).
CONNECT_TIMEOUT = 30.0
#: The per-phase figures of a summary that become columns ``free.<name>`` and ``contact.<name>``.
PHASE_FIGURES = ("object_position_error_m", "object_orientation_error_rad",
                 "internal_force_error_N", "internal_moment_error_Nm",
                 "internal_force_commanded_N", "contact_force_N", "contact_force_min_N",
                 "contact_force_commanded_N", "contact_force_error_N")
#: The run-level figures of a summary that become columns of their own name.
RUN_FIGURES = ("closed_loop_spectral_radius", "closed_loop_spectral_radius_path",
               "closed_loop_spectral_radius_end_of_motion", "closed_loop_spectral_radius_final",
               "simulated_time_s", "wall_time_s", "real_time_factor")
#: The columns of runs.csv after ``run``, ``run_id`` and the axes.
COLUMNS = ("status", "commands_met", "missed", "error",
           *(f"{phase}.{name}" for phase in ("free", "contact")
             for name in (*PHASE_FIGURES, "met")),
           "internal_force_error_N", *RUN_FIGURES, "run_wall_s", "seed", "worker_deaths")
#: What ``--plot`` draws by default.
DEFAULT_PLOT_METRICS = ("contact.contact_force_N", "contact.object_position_error_m",
                        "internal_force_error_N", "closed_loop_spectral_radius")
STATUSES = ("met", "missed", "failed", "refused")

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[[0-9]+\])*$")
_KEY_PART = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[([0-9]+)\]")
_STANDARD_TAGS = {f"tag:yaml.org,2002:{kind}" for kind in
                  ("null", "bool", "int", "float", "str", "map", "seq")}
#: What drake_coop.io.folders leaves beside a run folder while it writes one (its lock, staging and
#: aside folders): transient names tolerated in ``runs/``.
_TRANSIENT = re.compile(r"^\..+\.(?:drake-coop\.lock|(?:staging|old)-[0-9]+-[a-z0-9_]{8})$")
_UNSTABLE = re.compile(r"unstable (?P<instant>at the initial hold|held on the commanded path|"
                       r"at the end of the commanded motion).*?one-tick spectral radius "
                       r"(?P<radius>[0-9.eE+-]+)")
#: The summary's name of the radius of each refusal's instant.
_REFUSED_RADIUS = {"at the initial hold": "closed_loop_spectral_radius",
                   "held on the commanded path": "closed_loop_spectral_radius_path",
                   "at the end of the commanded motion":
                       "closed_loop_spectral_radius_end_of_motion"}


# ---------------------------------------------------------------------------------------------
# Dotted keys on a scenario's YAML tree


def parse_key(key: str) -> tuple[str | int, ...]:
    """``"controller.motion.kp[2]"`` -> ``("controller", "motion", "kp", 2)``; ConfigError if
    ``key`` is not a dotted key."""
    if not isinstance(key, str) or not _KEY.match(key):
        raise ConfigError(f"{show(key)}: not a dotted scenario key (e.g. "
                          f"plant.environment.stiffness or controller.motion.kp[2])")
    return tuple(name if name else int(index) for name, index in _KEY_PART.findall(key))


def check_path(tree: dict, path: tuple[str | int, ...]) -> None:
    """ConfigError (``KEY: what is wrong``) unless ``path`` names a value in ``tree``."""
    node = tree
    for depth, part in enumerate(path):
        here = dotted(path[:depth]) or "the scenario"
        if isinstance(part, int):
            if not isinstance(node, list):
                raise ConfigError(f"{dotted(path)}: {here} is not a list")
            if part >= len(node):
                raise ConfigError(f"{dotted(path)}: index {part} out of range ({here} has "
                                  f"{len(node)} items)")
        else:
            if not isinstance(node, dict):
                raise ConfigError(f"{dotted(path)}: {here} is a value, not a mapping")
            if part not in node or part == "_tag":
                keys = ", ".join(key for key in node if key != "_tag")
                tag = node.get("_tag", "").lstrip("!")
                owner = f"{here} ({tag})" if tag else here
                raise ConfigError(f"{dotted(path)}: {owner} has no key {part!r} (it has: "
                                  f"{keys})")
        node = node[part]


def put(tree: dict, path: tuple[str | int, ...], value: Any) -> None:
    """Set the value at ``path`` (which must exist, :func:`check_path`) in ``tree``."""
    check_path(tree, path)
    node = tree
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = copy.deepcopy(value)


def controller_tree(name: str, base: Scenario) -> dict:
    """The YAML tree of the controller ``name``: ``base``'s own config if of that type, else
    that controller's defaults (ConfigError naming the choices for an unknown name)."""
    config = base.controller if controller_name(base.controller) == name \
        else default_config(name)
    return scenario_tree(dc.replace(base, controller=config))["controller"]


def set_scenario_key(scenario: Scenario, key: str, value: Any) -> Scenario:
    """A new, validated scenario: ``scenario`` with the dotted ``key`` set to ``value`` (YAML
    data: numbers, lists, strings, mappings; for ``controller`` a controller's name).
    ConfigError (one line, the key and what is wrong) otherwise."""
    path = parse_key(key)
    tree = scenario_tree(scenario)
    if path == ("controller",):
        if not isinstance(value, str):
            raise ConfigError(f"controller = {show(value)}: must be a controller's name, one "
                              f"of {', '.join(controller_names())}")
        tree["controller"] = controller_tree(value, scenario)
    else:
        put(tree, path, value)
    return _load_run(yaml_dump(tree))


def _load_run(text: str) -> Scenario:
    """A resolved run's scenario; its ConfigError without the source and line of the generated
    text (which the user never saw)."""
    try:
        return load_scenario(text, source="<run>")
    except ConfigError as error:
        raise ConfigError(re.sub(r"^<run>(?: line [0-9]+)?: ", "", str(error))) from None


def run_id(scenario_text: str) -> str:
    """A run's id: the first 16 hex digits of the SHA-256 of its resolved scenario's YAML."""
    return hashlib.sha256(scenario_text.encode()).hexdigest()[:16]


# ---------------------------------------------------------------------------------------------
# The sweep file


@dc.dataclass(frozen=True)
class Axis:
    """One axis: the dotted key, its values (drawn already for a random axis)."""

    key: str
    path: tuple[str | int, ...]
    values: tuple[Any, ...]
    random: bool = False


@dc.dataclass(frozen=True)
class Run:
    """One resolved run: its index in the sweep, its id, its axis values, its scenario's YAML."""

    index: int
    run_id: str
    values: dict[str, Any]
    scenario_text: str


@dc.dataclass
class Sweep:
    """A loaded, resolved and validated sweep file (:func:`load_sweep`)."""

    text: str                   #: the file as given
    source: str                 #: its name, for messages
    base: Scenario
    fixed: dict[str, Any]       #: the ``set`` keys
    axes: list[Axis]
    mode: str
    seed: int | None
    runs: list[Run]
    duplicates: int             #: runs that resolved to the scenario of an earlier one

    @property
    def fingerprint(self) -> str:
        """What a resumed sweep must match: the axes and the resolved runs."""
        content = json.dumps({"axes": [axis.key for axis in self.axes],
                              "runs": [run.run_id for run in self.runs]})
        return hashlib.sha256(content.encode()).hexdigest()[:32]

    def record(self) -> dict:
        """The sweep as the manifest records it (what ``--plot`` reads back)."""
        return {"fingerprint": self.fingerprint, "runs": len(self.runs), "mode": self.mode,
                "seed": self.seed, "axes": [{"key": axis.key, "values": list(axis.values)}
                                            for axis in self.axes]}


def read_sweep(path: str | Path) -> Sweep:
    """Load the sweep file at ``path`` (:func:`load_sweep`; a base file relative to it)."""
    text = read_config_text(path, "sweep")
    return load_sweep(text, source=str(path), base_dir=Path(path).resolve().parent)


def load_sweep(text: str, source: str = "sweep", base_dir: Path | None = None) -> Sweep:
    """Parse a sweep file strictly, resolve and validate every run (see the module docstring);
    a one-line :class:`ConfigError` naming the line, the dotted path (and for a run, its index
    and axis values) otherwise. ``base_dir``: where a base scenario file is looked up."""
    doc = _Document(text, source)
    root = doc.root()
    top = doc.mapping(root, "", required=("base", "axes"),
                      optional=("set", "seed", "mode"))
    mode = "grid"
    if "mode" in top:
        mode = doc.choice(top["mode"], "mode", ("grid", "zip"))
    seed = doc.integer(top["seed"], "seed", minimum=0) if "seed" in top else None
    base = doc.base(top["base"], base_dir or Path.cwd())
    base_tree = scenario_tree(base)
    fixed = doc.fixed(top["set"]) if "set" in top else {}
    axes = doc.axes(top["axes"], seed)
    keys = {key: f"set.{key}" for key in fixed}
    for i, axis in enumerate(axes):
        if axis.key in keys:
            doc.fail(top["axes"].value[i], f"axes[{i}].key", f"{axis.key} is also "
                     f"{keys[axis.key]}; a key is set once", value=axis.key)
        keys[axis.key] = f"axes[{i}]"
    _check_overlaps(doc, top, fixed, axes)
    chosen = "controller" in keys
    named = [(f"set.{key}", key, node) for (key, node) in
             zip(fixed, (key_node for key_node, _ in top["set"].value) if fixed else (),
                 strict=True)]
    named += [(f"axes[{i}].key", axis.key, top["axes"].value[i]) for i, axis in enumerate(axes)]
    for where, key, node in named:
        path = parse_key(key)
        if path == ("controller",) or (chosen and path[0] == "controller"):
            continue  # checked per run, in the controller that run chooses
        try:
            check_path(base_tree, path)
        except ConfigError as error:
            doc.fail(node, where, str(error).split(": ", 1)[1], value=key)
    combinations = _combinations(doc, top["axes"], axes, mode)
    runs, seen, duplicates = [], set(), 0
    for index, values in enumerate(combinations):
        text_of_run = _resolve(source, index, len(combinations), base, base_tree, fixed,
                               axes, values)
        identifier = run_id(text_of_run)
        if identifier in seen:
            duplicates += 1
            continue
        seen.add(identifier)
        runs.append(Run(len(runs), identifier,
                        {axis.key: value for axis, value in zip(axes, values, strict=True)},
                        text_of_run))
    return Sweep(text, source, base, fixed, axes, mode, seed, runs, duplicates)


def _check_overlaps(doc: "_Document", top: dict, fixed: dict, axes: list[Axis]) -> None:
    """A key inside another set key (``controller.motion.kp`` and ``controller.motion.kp[2]``)
    is refused: which one wins would depend on the order (``controller`` itself excepted: a
    controller is chosen first, then keys are set in it)."""
    named = [(f"set.{key}", parse_key(key), top["set"]) for key in fixed] + \
            [(f"axes[{i}].key", axis.path, top["axes"]) for i, axis in enumerate(axes)]
    for (where, path, node), (other, other_path, _) in itertools.permutations(named, 2):
        if other_path != ("controller",) and len(other_path) < len(path) \
                and path[:len(other_path)] == other_path:
            doc.fail(node, where, f"lies inside {other} = {dotted(other_path)}; set one or the "
                     f"other", value=dotted(path))


def _combinations(doc: "_Document", node: yaml.Node, axes: list[Axis],
                  mode: str) -> list[tuple]:
    if mode == "zip":
        lengths = {len(axis.values) for axis in axes}
        if len(lengths) > 1:
            shown = ", ".join(f"axes[{i}] {len(axis.values)}" for i, axis in enumerate(axes))
            doc.fail(node, "axes", f"mode zip needs every axis as long ({shown} values)",
                     value=False)
        combinations = list(zip(*(axis.values for axis in axes), strict=True))
    else:
        count = math.prod(len(axis.values) for axis in axes)
        if count > MAX_RUNS:
            doc.fail(node, "axes", f"{count} runs in the grid; a sweep has at most {MAX_RUNS}",
                     value=False)
        combinations = list(itertools.product(*(axis.values for axis in axes)))
    if len(combinations) > MAX_RUNS:
        doc.fail(node, "axes", f"{len(combinations)} runs; a sweep has at most {MAX_RUNS}",
                 value=False)
    return combinations


def _resolve(source: str, index: int, count: int, base: Scenario, base_tree: dict,
             fixed: dict, axes: list[Axis], values: tuple) -> str:
    """The canonical YAML of one run's scenario; ConfigError naming the run otherwise."""
    assignments = list(fixed.items()) + [(axis.key, value)
                                         for axis, value in zip(axes, values, strict=True)]
    tree = copy.deepcopy(base_tree)
    try:
        for key, value in assignments:  # the controller first: the other keys go into it
            if key == "controller":
                tree["controller"] = controller_tree(value, base)
        for key, value in assignments:
            if key != "controller":
                put(tree, parse_key(key), value)
        return scenario_yaml(_load_run(yaml_dump(tree)))
    except ConfigError as error:
        shown = ", ".join(f"{axis.key} = {_short(value)}"
                          for axis, value in zip(axes, values, strict=True))
        raise ConfigError(f"{source}: run {index + 1} of {count} ({shown}): {error}") from None


def _short(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, str):
        return value
    return show(value)


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader, reading ``1e4`` as a number as YAML 1.2 and Drake do (PyYAML's
    YAML 1.1 rules make it a string)."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789"))


class _Document:
    """The sweep file's PyYAML node tree, read strictly; every refusal one line."""

    def __init__(self, text: str, source: str):
        self.text = text
        self.source = " ".join(str(source).split())

    def fail(self, node: yaml.Node, path: str, detail: str, value: bool | str = True
             ) -> NoReturn:
        shown = self.shown(node) if value is True else value
        where = f"{path} = {shown}" if shown not in (False, "") else path
        line = node.start_mark.line + 1
        raise ConfigError(" ".join(f"{self.source} line {line}: {where}: {detail}".split()))

    def shown(self, node: yaml.Node) -> str:
        if isinstance(node, yaml.CollectionNode) and not node.flow_style:
            return "(a mapping)" if isinstance(node, yaml.MappingNode) else "(a list)"
        raw = self.text[node.start_mark.index:node.end_mark.index]
        return show(" ".join(raw.split()))[1:-1] or "(empty)"

    def root(self) -> yaml.MappingNode:
        try:
            documents = list(yaml.compose_all(self.text, Loader=_Loader))
        except yaml.MarkedYAMLError as error:
            mark = error.problem_mark or error.context_mark
            where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
            problem = " ".join(str(error.problem or error.context or "malformed").split())
            raise ConfigError(f"{self.source}{where}: invalid YAML: {problem}") from None
        except yaml.YAMLError as error:
            raise ConfigError(f"{self.source}: invalid YAML: {' '.join(str(error).split())}") \
                from None
        if len(documents) != 1:
            raise ConfigError(f"{self.source}: must hold exactly one YAML document, holds "
                              f"{len(documents)}")
        root = documents[0]
        if not isinstance(root, yaml.MappingNode):
            self.fail(root, "the root", "must be a mapping with base, axes (and optionally "
                      "set, seed, mode)")
        return root

    def mapping(self, node: yaml.Node, path: str, required: tuple[str, ...],
                optional: tuple[str, ...] = ()) -> dict[str, yaml.Node]:
        """The mapping's values by key: every required key, no unknown or repeated one (keys
        starting with ``_`` are ignored at the root, a place for anchors)."""
        if not isinstance(node, yaml.MappingNode) or node.tag != "tag:yaml.org,2002:map":
            self.fail(node, path or "the root", f"must be a mapping with "
                      f"{', '.join(required + optional)}")
        found: dict[str, yaml.Node] = {}
        lines: dict[str, int] = {}
        for key_node, value_node in node.value:
            key = key_node.value if isinstance(key_node, yaml.ScalarNode) else None
            here = f"{path}.{key}" if path else str(key)
            if not isinstance(key, str) or key_node.tag != "tag:yaml.org,2002:str":
                self.fail(key_node, path or "the root", "keys must be plain names")
            if key in found:
                self.fail(key_node, here, f"given twice (lines {lines[key]} and "
                          f"{key_node.start_mark.line + 1})", value=False)
            if key not in required + optional:
                if not path and key.startswith("_"):
                    continue
                self.fail(key_node, here, f"unknown key; {path or 'the sweep'} takes "
                          f"{', '.join(required + optional)}", value=False)
            found[key] = value_node
            lines[key] = key_node.start_mark.line + 1
        for key in required:
            if key not in found:
                self.fail(node, f"{path}.{key}" if path else key, "missing (required)",
                          value=False)
        return found

    def data(self, node: yaml.Node, path: str) -> Any:
        """Plain YAML data (numbers, strings, booleans, lists, mappings); tags refused."""
        for inner in _walk_nodes(node):
            if inner.tag not in _STANDARD_TAGS:
                self.fail(inner, path, f"the tag {inner.tag} is not allowed in a sweep file's "
                          f"values (only the inline base scenario takes tags)", value=False)
        loader = _Loader("")
        try:
            return loader.construct_document(node)
        except (yaml.YAMLError, ValueError, TypeError) as error:
            self.fail(node, path, f"not plain YAML data ({' '.join(str(error).split())})")
        finally:
            loader.dispose()

    def number(self, node: yaml.Node, path: str) -> float:
        value = self.data(node, path)
        if isinstance(value, bool) or not isinstance(value, (int, float)) \
                or not math.isfinite(value):
            self.fail(node, path, "must be a finite number")
        return float(value)

    def integer(self, node: yaml.Node, path: str, minimum: int) -> int:
        value = self.data(node, path)
        if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
            self.fail(node, path, f"must be an integer >= {minimum}")
        return value

    def choice(self, node: yaml.Node, path: str, choices: tuple[str, ...]) -> str:
        value = self.data(node, path)
        if value not in choices:
            self.fail(node, path, f"must be one of {', '.join(choices)}")
        return value

    def sequence(self, node: yaml.Node, path: str) -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode) or not node.value:
            self.fail(node, path, "must be a non-empty list")
        return node.value

    def key(self, node: yaml.Node, path: str) -> str:
        value = self.data(node, path)
        try:
            parse_key(value)
        except ConfigError:
            self.fail(node, path, "not a dotted scenario key (e.g. plant.environment.stiffness "
                      "or controller.motion.kp[2])")
        return value

    def base(self, node: yaml.Node, base_dir: Path) -> Scenario:
        """``paper``, a scenario file (relative to ``base_dir``) or an inline scenario."""
        if isinstance(node, yaml.MappingNode):
            # The inline mapping's own text, at its own lines and columns: the scenario loader's
            # messages then name this file's lines.
            start, end = node.start_mark, node.end_mark
            text = "\n" * start.line + " " * start.column + self.text[start.index:end.index]
            return _load_base(text, f"{self.source} (base)")
        value = self.data(node, "base")
        if not isinstance(value, str) or not value.strip():
            self.fail(node, "base", "must be paper, a scenario file or a scenario mapping")
        if value == "paper":
            return Scenario()
        path = Path(value) if Path(value).is_absolute() else base_dir / value
        try:
            text = read_config_text(path)
        except ConfigError as error:
            self.fail(node, "base", f"{error}; base is paper, a scenario file (relative to the "
                      f"sweep file) or a scenario mapping")
        return _load_base(text, value)

    def fixed(self, node: yaml.Node) -> dict[str, Any]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, "set", "must be a mapping of dotted scenario keys to values")
        fixed: dict[str, Any] = {}
        for key_node, value_node in node.value:
            key = self.key(key_node, "set")
            if key in fixed:
                self.fail(key_node, f"set.{key}", "given twice", value=False)
            fixed[key] = self.value(value_node, f"set.{key}", key)
        return fixed

    def value(self, node: yaml.Node, path: str, key: str) -> Any:
        value = self.data(node, path)
        if key == "controller" and value not in controller_names():
            self.fail(node, path, f"not a registered controller; one of "
                      f"{', '.join(controller_names())}")
        return value

    def axes(self, node: yaml.Node, seed: int | None) -> list[Axis]:
        axes = []
        for i, item in enumerate(self.sequence(node, "axes")):
            where = f"axes[{i}]"
            fields = self.mapping(item, where, required=("key",), optional=("values", "random"))
            key = self.key(fields["key"], f"{where}.key")
            if ("values" in fields) == ("random" in fields):
                self.fail(item, where, "give either values: [...] or random: {...}",
                          value=False)
            if "values" in fields:
                values = tuple(self.value(value, f"{where}.values[{k}]", key) for k, value in
                               enumerate(self.sequence(fields["values"], f"{where}.values")))
                axes.append(Axis(key, parse_key(key), values))
                continue
            if seed is None:
                self.fail(fields["random"], f"{where}.random", "a random axis needs the "
                          "sweep's seed (seed: an integer >= 0, at the top level)", value=False)
            rng = np.random.default_rng([seed, i])
            axes.append(Axis(key, parse_key(key), self.random(fields["random"], where, key,
                                                              rng), random=True))
        return axes

    def random(self, node: yaml.Node, where: str, key: str, rng) -> tuple[Any, ...]:
        path = f"{where}.random"
        if isinstance(node, yaml.MappingNode) and any(
                isinstance(k, yaml.ScalarNode) and k.value == "choices" for k, _ in node.value):
            fields = self.mapping(node, path, required=("choices", "count"))
            choices = [self.value(value, f"{path}.choices[{k}]", key) for k, value in
                       enumerate(self.sequence(fields["choices"], f"{path}.choices"))]
            count = self.integer(fields["count"], f"{path}.count", minimum=1)
            return tuple(copy.deepcopy(choices[k]) for k in rng.integers(len(choices),
                                                                          size=count))
        fields = self.mapping(node, path, required=("low", "high", "count"))
        low = self.number(fields["low"], f"{path}.low")
        high = self.number(fields["high"], f"{path}.high")
        if not high > low:
            self.fail(fields["high"], f"{path}.high", f"must be greater than low = {low:g}")
        count = self.integer(fields["count"], f"{path}.count", minimum=1)
        if count > MAX_RUNS:
            self.fail(fields["count"], f"{path}.count", f"at most {MAX_RUNS}")
        return tuple(float(f"{value:.6g}") for value in rng.uniform(low, high, size=count))


def _load_base(text: str, source: str) -> Scenario:
    """The base scenario; every refusal names ``source`` (the range checks name only the
    field)."""
    try:
        return load_scenario(text, source=source)
    except ConfigError as error:
        message = str(error)
        if message.startswith(source):
            raise
        raise ConfigError(f"{source}: {message}") from None


def _walk_nodes(node: yaml.Node) -> Iterator[yaml.Node]:
    yield node
    if isinstance(node, yaml.SequenceNode):
        for item in node.value:
            yield from _walk_nodes(item)
    elif isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            yield from _walk_nodes(key)
            yield from _walk_nodes(value)


# ---------------------------------------------------------------------------------------------
# One run, in a Dask worker


@functools.cache
def worker_diagrams():
    """This process's built diagrams (a
    :class:`~drake_coop.diagrams.scenario_diagram.DiagramCache`): the runs a worker is given
    that differ only in the fields a diagram takes from its context (``context_fields``: the
    surface's contact material, the commanded forces, the controller's motion gains) share one
    diagram, built by the first."""
    from drake_coop.diagrams.scenario_diagram import DiagramCache

    return DiagramCache()


def run_task(scenario_text: str, figures: bool = True, die_marker: str | None = None) -> dict:
    """Run one resolved scenario (in a Dask worker) and return what the client records:
    ``{"summary": ..., "files": {name: bytes}, "run_wall_s": ...}``, the files being the run
    folder's (without its manifest). A design the run refuses, or a run that raises, returns a
    summary with ``"status": "refused"`` or ``"failed"`` and the diagnosis.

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
        return {"summary": summary, "run_wall_s": time.perf_counter() - start,
                "files": {"summary.json": _json_bytes(summary),
                          "scenario.yaml": scenario_text.encode()}}

    try:
        scenario = load_scenario(scenario_text)
        try:
            result = run_scenario(scenario, diagrams=worker_diagrams())
        except ConfigError as error:
            return diagnosis({"controller": controller_name(scenario.controller),
                              "status": "refused", "error": str(error), "commands_met": False})
        with tempfile.TemporaryDirectory(prefix="drake-coop-sweep-") as folder:
            write_run_data(result, Path(folder))
            summary = result.summary
            if figures:
                try:
                    run_figures.save_figures(result, Path(folder))
                except Exception as error:  # the run's data are kept; the row says so
                    summary = summary | {"figures_error": _one_line(error)}
            files = {path.name: path.read_bytes() for path in sorted(Path(folder).iterdir())}
        return {"summary": summary, "files": files, "run_wall_s": time.perf_counter() - start}
    except Exception as error:  # a crash in the run itself: the row says where
        return diagnosis({"status": "failed", "commands_met": False, "error": _one_line(error),
                          "traceback": traceback.format_exception(error)[-6:]})


def _json_bytes(data: dict) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode()


def _one_line(error: BaseException) -> str:
    return " ".join(f"{type(error).__name__}: {error}".split())


def summary_row(summary: dict) -> dict[str, Any]:
    """The runs.csv columns :data:`COLUMNS` of a run's summary (see the module docstring)."""
    row: dict[str, Any] = {
        "status": summary.get("status"), "commands_met": bool(summary.get("commands_met")),
        "missed": "; ".join(summary.get("missed") or []),
        "error": " ".join(str(summary["error"]).split()) if summary.get("error") else ""}
    if summary.get("figures_error"):
        row["error"] = "; ".join(filter(None, [row["error"], summary["figures_error"]]))
    internal = []
    for phase in ("free", "contact"):
        figures = summary.get(phase) or {}
        for name in PHASE_FIGURES:
            value = figures.get(name)
            if isinstance(value, list):
                value = max(value) if value else None
            row[f"{phase}.{name}"] = value
        if figures.get("internal_force_error_N"):
            internal.extend(figures["internal_force_error_N"])
        row[f"{phase}.met"] = figures.get("verdicts", {}).get("met") if figures else None
    row["internal_force_error_N"] = max(internal) if internal else None
    for name in RUN_FIGURES:
        row[name] = summary.get(name)
    unstable = _UNSTABLE.search(row["error"]) if row["status"] == "refused" else None
    if unstable:  # the radius the refusal names, where the run would have reported it
        row[_REFUSED_RADIUS[unstable["instant"]]] = float(unstable["radius"].rstrip("."))
    return row


def _killed_summary(error: BaseException) -> dict:
    return {"status": "failed", "commands_met": False,
            "error": f"the run's worker died each time it ran it ({_one_line(error)})"}


# ---------------------------------------------------------------------------------------------
# The sweep folder


class SweepFolder:
    """The sweep folder ``DIR``, checked and locked (see the module docstring): what is done
    (``runs.csv``), what it holds (the manifest's files), and how a finished run is recorded."""

    def __init__(self, path: Path, given: str, lock: FolderLock):
        self.path = path
        self.given = given
        self._lock = lock
        self.files: set[str] = set()
        self.record: dict = {}
        self.created = datetime.now(UTC).isoformat(timespec="seconds")
        self.columns: list[str] = []
        self.done: dict[str, dict] = {}  #: run id -> its row in runs.csv
        self._start: tuple[Sweep, list[str]] | None = None  #: what begin() writes
        self._created: list[Path] = []  #: parent folders created, removed if never begun

    # --- opening

    @classmethod
    def open(cls, out_dir: Path | str, sweep: Sweep | None, overwrite: bool = False
             ) -> "SweepFolder":
        """Check ``out_dir`` (refusing what :mod:`drake_coop.io.folders` refuses), take its lock,
        and resume, replace or start the sweep there (``sweep`` None: open an existing sweep
        folder, for ``--plot``). ConfigError ``--out DIR: ...`` having changed nothing."""
        given = str(out_dir)
        option = "--out" if sweep is not None else "--plot"
        path = _resolve_target(out_dir, f"{option} {given}")
        not_a_sweep = ConfigError(f"--plot {given}: not a sweep folder (it has no {MANIFEST} "
                                  f"of kind sweep); name the --out folder of drake-coop sweep")
        try:
            state, _ = _inspect(path, f"{option} {given}")  # refused before anything is made
        except ConfigError:
            if sweep is None:
                raise not_a_sweep from None
            raise
        if sweep is None and state != "sweep":
            raise not_a_sweep
        created = [folder for folder in (path.parent, *path.parent.parents)
                   if not folder.exists()]
        if created:
            try:
                path.parent.mkdir(parents=True, exist_ok=True)
            except OSError as error:
                raise ConfigError(f"{option} {given}: cannot create the folder "
                                  f"{created[-1]} ({error.strerror}); name a folder you can "
                                  f"write to") from None
        folder = cls(path, given, FolderLock.acquire(path, f"{option} {given}"))
        try:
            state, manifest = _inspect(path, f"{option} {given}")  # again, under the lock
            if sweep is None:
                folder._load(manifest)
            elif state == "sweep" and not overwrite:
                if manifest["sweep"].get("fingerprint") != sweep.fingerprint:
                    raise ConfigError(
                        f"--out {given}: holds another sweep (its runs differ from those of "
                        f"{sweep.source}; it is recorded in {given}/{SWEEP_FILE}); pass "
                        f"--overwrite to replace it, or name another folder")
                folder._load(manifest)
            elif state in ("sweep", "result") and not overwrite:
                raise ConfigError(f"--out {given}: exists (pass --overwrite to replace it)")
            else:  # written by begin(), once the cluster is there
                folder._start = (sweep, manifest["files"] if manifest else [])
                folder._created = created
        except BaseException:
            folder.close()
            raise
        return folder

    def begin(self) -> None:
        """Write the new sweep's files (of a sweep not resumed): the replaced folder's listed
        files removed, ``sweep.yaml``, the header of ``runs.csv``, the manifest."""
        if self._start is None:
            return
        (sweep, old_files), self._start = self._start, None
        self._created = []
        _remove_listed(self.path, old_files)
        self.path.mkdir(exist_ok=True)
        self.record = sweep.record()
        self.columns = ["run", "run_id", *(axis.key for axis in sweep.axes), *COLUMNS]
        self.files = {SWEEP_FILE, RUNS_CSV}
        self.write_manifest()  # first: a folder with a manifest is never taken for the user's
        (self.path / SWEEP_FILE).write_text(sweep.text)
        _replace_text(self.path / RUNS_CSV, _csv_line(self.columns))

    def _load(self, manifest: dict) -> None:
        self.record = manifest["sweep"]
        self.created = manifest.get("created", self.created)
        self.files = {name for name in manifest["files"] if (self.path / name).is_file()}
        csv_path = self.path / RUNS_CSV
        if csv_path.is_file():
            text = csv_path.read_text()
            if text and not text.endswith("\n"):  # a row cut short by a kill: dropped
                text = text[:text.rfind("\n") + 1]
                _replace_text(csv_path, text)
            reader = csv.DictReader(io.StringIO(text))
            self.columns = list(reader.fieldnames or [])
            self.done = {row["run_id"]: row for row in reader if row.get("run_id")}

    # --- writing

    def write_manifest(self) -> None:
        """``manifest.json`` (drake_coop.io.folders' format, kind "sweep"), listing every file."""
        manifest = {"drake_coop": package_version(), "kind": KIND, "created": self.created,
                    "files": sorted(self.files), "sweep": self.record}
        _replace_text(self.path / MANIFEST, json.dumps(manifest, indent=2) + "\n")

    def add_files(self, names: list[str]) -> None:
        self.files.update(names)
        self.write_manifest()

    def record_run(self, run: Run, row: dict, files: dict[str, bytes]) -> str | None:
        """Record a finished run: its files listed in the manifest, its run folder written
        (drake_coop.io.folders), then its row appended to runs.csv and synced. Returns what went
        wrong writing the run folder (then also in the row's error), else None."""

        folder = f"{RUNS_FOLDER}/{run.run_id}"
        self.add_files([f"{folder}/{name}" for name in (*files, MANIFEST)])
        problem = None

        def write(staging: Path) -> None:
            for name, data in files.items():
                (staging / name).write_bytes(data)

        try:
            with prepare_output(self.path / folder, overwrite=True) as target:
                target.write_with(write, rescue=write)
        except (ConfigError, OutputError) as error:
            problem = f"run folder not written: {error}"
            row = row | {"error": "; ".join(filter(None, [row.get("error"), problem]))}
        line = _csv_line([_cell(row.get(column)) for column in self.columns])
        with open(self.path / RUNS_CSV, "a", encoding="utf-8") as file:
            file.write(line)
            file.flush()
            os.fsync(file.fileno())
        self.done[run.run_id] = row
        return problem

    def write_file(self, name: str, write) -> Path:
        """Write a file of the sweep folder (``write(path)`` into a temporary name, renamed into
        place), listed in the manifest first."""
        self.add_files([name])
        temporary = self.path / f".{name}.{os.getpid()}.tmp"
        try:
            write(temporary)
            os.replace(temporary, self.path / name)
        finally:
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()
        return self.path / name

    def close(self) -> None:
        """Release the lock; remove the parent folders created for a sweep never begun."""
        if self._lock is None:
            return
        lock, self._lock = self._lock, None
        lock.release()
        for created in sorted(self._created, key=lambda folder: len(folder.parts),
                              reverse=True):
            with contextlib.suppress(OSError):
                created.rmdir()

    def __enter__(self) -> "SweepFolder":
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _csv_line(cells: list) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def _cell(value: Any) -> Any:
    """A value as runs.csv holds it: numbers and booleans as Python writes them, None empty,
    lists and mappings as JSON."""
    if value is None:
        return ""
    if isinstance(value, (list, dict)):
        return json.dumps(value)
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return value


def _replace_text(path: Path, text: str) -> None:
    """Write ``path`` atomically (a temporary name beside it, synced, renamed)."""
    temporary = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(temporary, "w", encoding="utf-8") as file:
            file.write(text)
            file.flush()
            os.fsync(file.fileno())
        os.replace(temporary, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            temporary.unlink()


def _resolve_target(out_dir: Path | str, option: str) -> Path:
    """``out_dir`` absolute, its parent resolved; refuses the filesystem root, the working
    directory, the home directory, a folder containing either, and a path below a file."""
    absolute = Path(os.path.abspath(out_dir))
    if absolute.name == "":
        raise ConfigError(f"{option}: is the filesystem root; name a new folder")
    path = absolute.parent.resolve() / absolute.name
    protected = {Path.cwd().resolve(): "the working directory"}
    with contextlib.suppress(RuntimeError, KeyError, OSError):
        protected[Path.home().resolve()] = "the home directory"
    for folder, name in protected.items():
        if path == folder or path in folder.parents:
            what = name if path == folder else f"a folder containing {name}"
            raise ConfigError(f"{option}: is {what}; name a new folder for the sweep")
    for parent in path.parents:
        if parent.exists() and not parent.is_dir():
            raise ConfigError(f"{option}: {parent} is a file; name a folder for the sweep")
    return path


def _inspect(path: Path, option: str) -> tuple[str, dict | None]:
    """What ``path`` is: "new" (missing or empty), "sweep" (a sweep folder: its manifest) or
    "result" (a run or comparison folder of drake_coop.io.folders: its manifest); refuses anything
    else, and a drake-coop folder holding what drake-coop did not write."""

    if path.is_symlink():
        raise ConfigError(f"{option}: is a symbolic link; name the folder itself, or a new one")
    if not path.exists():
        return "new", None
    if not path.is_dir():
        raise ConfigError(f"{option}: is a file, not a folder; name a new or empty folder")
    if os.path.ismount(path):
        raise ConfigError(f"{option}: is a mount point; name a new folder inside it")
    try:
        entries = os.listdir(path)
    except OSError as error:
        raise ConfigError(f"{option}: cannot read the folder ({error.strerror})") from None
    if not entries:
        return "new", None
    manifest = _read_sweep_manifest(path)
    state = "sweep"
    if manifest is None:
        manifest, state = read_manifest(path), "result"
    if manifest is None:
        raise ConfigError(f"{option}: is a folder that drake-coop did not write (it has no "
                          f"{MANIFEST}); name a new or empty folder (--overwrite replaces "
                          f"only drake-coop result folders)")
    extra = _unlisted(path, manifest["files"])
    if extra:
        shown = ", ".join(extra[:5]) + (f" and {len(extra) - 5} more" if len(extra) > 5 else "")
        raise ConfigError(f"{option}: is a drake-coop result folder but holds what drake-coop "
                          f"did not write ({shown}); move that out, or name another folder")
    return state, manifest


def _read_sweep_manifest(folder: Path) -> dict | None:
    """``folder``'s manifest if it is a valid one of kind "sweep", else None."""
    path = folder / MANIFEST
    if path.is_symlink() or not path.is_file():
        return None
    try:
        manifest = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return None
    if not (isinstance(manifest, dict) and manifest.get("kind") == KIND
            and isinstance(manifest.get("files"), list)
            and isinstance(manifest.get("sweep"), dict)
            and isinstance(manifest["sweep"].get("axes"), list)):
        return None
    for name in manifest["files"]:
        if not (isinstance(name, str) and name and not PurePosixPath(name).is_absolute()
                and ".." not in PurePosixPath(name).parts and name != MANIFEST):
            return None
    return manifest


def _unlisted(folder: Path, files: list[str]) -> list[str]:
    """What ``folder`` holds beyond the listed files (symbolic links not followed), less the
    transient names drake_coop leaves while writing (a killed writer's included)."""
    listed = set(files) | {MANIFEST}
    folders = {parent.as_posix() for name in files for parent in PurePosixPath(name).parents}
    extra = []

    def walk(directory: Path, prefix: str) -> None:
        for entry in sorted(os.scandir(directory), key=lambda entry: entry.name):
            relative = prefix + entry.name
            is_folder = entry.is_dir(follow_symlinks=False)
            if _TRANSIENT.match(entry.name) or re.match(r"^\..+\.[0-9]+\.tmp$", entry.name):
                continue
            if is_folder and relative in folders:
                walk(Path(entry.path), relative + "/")
            elif is_folder or relative not in listed:
                extra.append(relative + ("/" if is_folder else ""))

    walk(folder, "")
    return extra


def _remove_listed(folder: Path, files: list[str]) -> None:
    """Remove the listed files and the manifest, then the folders left empty."""
    for name in files:
        with contextlib.suppress(OSError):
            (folder / name).unlink()
    with contextlib.suppress(OSError):
        (folder / MANIFEST).unlink()
    parents = {parent for name in files for parent in PurePosixPath(name).parents
               if parent != PurePosixPath(".")}
    for parent in sorted(parents, key=lambda parent: len(parent.parts), reverse=True):
        with contextlib.suppress(OSError):
            (folder / parent).rmdir()


# ---------------------------------------------------------------------------------------------
# Running on Dask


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


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None
                ) -> Iterator[tuple[Any, str]]:
    """A Dask ``Client`` and a description of its cluster: a ``LocalCluster`` of ``workers``
    single-threaded worker processes (default: one per core), or the cluster whose scheduler is
    at ``scheduler`` (an address ``tcp://HOST:PORT``, or a scheduler file). Each worker imports
    the package when it starts. ConfigError if the cluster cannot be reached or used."""
    import dask
    from distributed import Client, LocalCluster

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
            option = f"--scheduler {scheduler}"
            try:
                if Path(scheduler).is_file():
                    client = Client(scheduler_file=scheduler, timeout=CONNECT_TIMEOUT)
                else:
                    client = Client(scheduler, timeout=CONNECT_TIMEOUT)
            except (OSError, TimeoutError, ValueError) as error:
                raise ConfigError(f"{option}: cannot connect ({_one_line(error)}); give the "
                                  f"address of a running Dask scheduler, tcp://HOST:PORT, or "
                                  f"its scheduler file") from None
            stack.enter_context(client)
            try:
                client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
            except (TimeoutError, OSError) as error:
                raise ConfigError(f"{option}: no worker joined the cluster within "
                                  f"{CONNECT_TIMEOUT:g} s ({_one_line(error)})") from None
            count = len(client.scheduler_info()["workers"])
            where = f"the cluster at {client.scheduler.address} ({count} workers)"
        try:
            client.register_plugin(_preload_plugin(ignore_interrupt=scheduler is None))
        except Exception as error:
            raise ConfigError(f"the workers cannot import drake_coop ({_one_line(error)}); "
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
    rows: list[dict]            #: the rows written now, in the order they finished
    counts: dict[str, int]      #: status -> rows, over the whole runs.csv
    elapsed_s: float            #: from the first submission to the last row
    duplicates: int = 0         #: combinations that resolved to an earlier run's scenario


def run_sweep(sweep: Sweep, out_dir: Path | str, *, scheduler: str | None = None,
              workers: int | None = None, overwrite: bool = False, progress: bool = True,
              figures: bool = True, client=None, _die: dict[str, str] | None = None,
              _stop_after: int | None = None) -> SweepOutcome:
    """Run every run of ``sweep`` not yet recorded in ``out_dir`` on a Dask cluster (see the
    module docstring and :func:`dask_client`; or on ``client``, a Dask ``Client`` the caller
    holds, e.g. from :func:`dask_client`) and record each as it finishes.

    Test hooks: ``_die`` maps run ids to marker files (:func:`run_task`: that run's worker dies
    once); ``_stop_after`` raises ``KeyboardInterrupt`` once that many rows are written, as an
    interruption would.
    """
    if workers is not None and workers < 1:
        raise ConfigError(f"--workers = {workers}: must be >= 1")
    if workers is not None and scheduler is not None:
        raise ConfigError("--workers: sets the size of the local cluster; with --scheduler the "
                          "cluster's own workers run the sweep")
    with SweepFolder.open(out_dir, sweep, overwrite) as folder:
        pending = [run for run in sweep.runs if run.run_id not in folder.done]
        skipped = len(sweep.runs) - len(pending)
        if not pending:
            return SweepOutcome(folder.path, "no cluster (nothing to run)", len(sweep.runs),
                                skipped, [], _counts(folder), 0.0, sweep.duplicates)
        with contextlib.ExitStack() as stack:
            if client is None:
                client, where = stack.enter_context(dask_client(scheduler, workers))
            else:
                where = f"the cluster at {client.scheduler.address}"
            folder.begin()
            rows, elapsed = _run_pending(client, sweep, folder, pending, progress, figures,
                                         _die or {}, _stop_after)
        return SweepOutcome(folder.path, where, len(sweep.runs), skipped, rows,
                            _counts(folder), elapsed, sweep.duplicates)


def _counts(folder: SweepFolder) -> dict[str, int]:
    counts = dict.fromkeys(STATUSES, 0)
    for row in folder.done.values():
        counts[row.get("status") or "failed"] = counts.get(row.get("status") or "failed", 0) + 1
    return counts


def _run_pending(client, sweep: Sweep, folder: SweepFolder, pending: list[Run], progress: bool,
                 figures: bool, die: dict[str, str], stop_after: int | None
                 ) -> tuple[list[dict], float]:
    """Submit the runs, as many at a time as the cluster has worker threads (so a worker holds
    only the run it runs: a worker that dies costs that run alone a retry, and the bar's
    running count is exact), and record each as it finishes."""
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
            future = client.submit(run_task, run.scenario_text, figures, die.get(run.run_id),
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
            "error": _one_line(error) if error is not None
            else f"the run was {future.status} by the cluster"}
        outcome = {"summary": summary, "run_wall_s": None,
                   "files": {"summary.json": _json_bytes(summary),
                             "scenario.yaml": run.scenario_text.encode()}}
    summary = outcome["summary"]
    row = {"run": run.index, "run_id": run.run_id,
           **{key: value for key, value in run.values.items()}, **summary_row(summary),
           "run_wall_s": outcome["run_wall_s"], "seed": sweep.seed, "worker_deaths": deaths}
    folder.record_run(run, row, outcome["files"])
    return folder.done[run.run_id]


# ---------------------------------------------------------------------------------------------
# Figures


def plot_sweep(out_dir: Path | str, metrics: list[str] | None = None,
               layout: str = "auto") -> list[Path]:
    """Write ``DIR/sweep_<metric>.png`` for each metric (default :data:`DEFAULT_PLOT_METRICS`),
    listed in the sweep folder's manifest; returns their paths. See :func:`sweep_figure`."""
    import pandas

    metrics = list(DEFAULT_PLOT_METRICS if metrics is None else metrics)
    with SweepFolder.open(out_dir, None) as folder:
        if not (folder.path / RUNS_CSV).is_file():
            raise ConfigError(f"--plot {out_dir}: has no {RUNS_CSV}")
        frame = pandas.read_csv(folder.path / RUNS_CSV)
        unknown = [metric for metric in metrics if metric not in frame.columns]
        if unknown or not metrics:
            numeric = [column for column in frame.columns if column in COLUMNS
                       and column not in ("status", "missed", "error")]
            raise ConfigError(f"--metrics {','.join(metrics)}: "
                              f"{'no metric named' if not metrics else unknown[0] + ' is not'}"
                              f" a column of {RUNS_CSV}; one of {', '.join(numeric)}")
        paths = []
        for metric in metrics:
            figure = sweep_figure(frame, folder.record["axes"], metric, layout)
            paths.append(folder.write_file(
                f"sweep_{metric}.png",
                lambda path, figure=figure: figure.savefig(path, dpi=110, format="png")))
        return paths


def sweep_figure(frame, axes: list[dict], metric: str, layout: str = "auto"):
    """One metric of a sweep's runs (a ``pandas.DataFrame`` of runs.csv) against its axes
    (``[{"key", "values"}]`` as the manifest records them), as a matplotlib ``Figure``.

    ``layout`` "lines": the metric against the first axis, one line per value of the second (if
    any); "heatmap": over the first two axes; "auto": lines unless the second axis has more than
    six values. Further axes are folded into the median. Runs that met their commands are
    filled markers, those that missed hollow; failed runs and refused ones (an unstable sampled
    loop, an infeasible task) have no figures and are marked by x (failed) and + (refused) at
    the bottom of a line plot, hatched cells in a heat map.
    """
    from matplotlib.figure import Figure

    if layout not in ("auto", "lines", "heatmap"):
        raise ConfigError(f"--layout {layout}: must be auto, lines or heatmap")
    if layout == "auto":
        layout = "heatmap" if len(axes) >= 2 and len(axes[1]["values"]) > 6 else "lines"
    if layout == "heatmap" and len(axes) < 2:
        raise ConfigError("--layout heatmap: needs a sweep of two axes or more")
    figure = Figure(figsize=(7.5, 5.0))
    ax = figure.subplots()
    others = [axis["key"] for axis in axes[2:]]
    if layout == "heatmap":
        _heatmap(figure, ax, frame, axes[0], axes[1], metric)
        title = f"{metric}\nover {axes[0]['key']} and {axes[1]['key']}"
    else:
        _lines(ax, frame, axes[0], axes[1] if len(axes) > 1 else None, metric)
        title = f"{metric}\nagainst {axes[0]['key']}" + (
            f", one line per {axes[1]['key']}" if len(axes) > 1 else "")
    if others:
        title += f" (median over {', '.join(others)})"
    ax.set_title(title, fontsize=10)
    figure.tight_layout()
    return figure


def _axis_positions(frame, axis: dict) -> tuple[np.ndarray, list[float], list[str], bool]:
    """Each row's position along ``axis``, the positions and labels of the axis's distinct
    values, and whether it is numeric (a numeric axis is placed by value, any other by the index
    of the value, in the order the sweep gave them)."""
    values = [json.loads(text) for text in
              dict.fromkeys(json.dumps(value) for value in axis["values"])]
    labels = [_short(value) for value in values]
    column = frame[axis["key"]]
    if _is_numeric(axis):
        return column.astype(float).to_numpy(), [float(value) for value in values], labels, True
    index = {str(_cell(value)): k for k, value in enumerate(values)}
    rows = np.array([index.get(str(cell), np.nan) for cell in column], dtype=float)
    return rows, [float(k) for k in range(len(values))], labels, False


def _is_numeric(axis: dict) -> bool:
    return all(isinstance(value, (int, float)) and not isinstance(value, bool)
               for value in axis["values"])


def _kinds(frame) -> dict[str, np.ndarray]:
    status = frame["status"].astype(str).to_numpy()
    return {kind: status == kind for kind in STATUSES}


def _metric(frame, metric: str) -> np.ndarray:
    return np.asarray(frame[metric].astype(float).to_numpy(), dtype=float)


def _log_scale(values: np.ndarray, metric: str) -> bool:
    """Whether ``values`` (positive, over two decades or more) are better seen on a log scale;
    never a spectral radius (read against 1)."""
    shown = values[np.isfinite(values)]
    return bool(len(shown) and np.all(shown > 0) and shown.max() / shown.min() >= 100
                and not metric.startswith("closed_loop_spectral_radius"))


def _lines(ax, frame, x_axis: dict, group_axis: dict | None, metric: str) -> None:
    from matplotlib.lines import Line2D

    x, x_points, x_labels, numeric = _axis_positions(frame, x_axis)
    y = _metric(frame, metric)
    kinds = _kinds(frame)
    radius = metric.startswith("closed_loop_spectral_radius")
    if group_axis is not None:
        group, points, labels, _ = _axis_positions(frame, group_axis)
        groups = [(f"{group_axis['key']} = {label}", group == point)
                  for point, label in zip(points, labels, strict=True)]
    else:
        groups = [(None, np.ones(len(frame), dtype=bool))]
    bottom = ax.get_xaxis_transform()  # x in data, y in axes coordinates
    for k, (label, members) in enumerate(groups):
        color = f"C{k % 10}"
        ran = members & (kinds["met"] | kinds["missed"]) & np.isfinite(y)
        xs = np.unique(x[ran])
        ax.plot(xs, [np.median(y[ran & (x == value)]) for value in xs], "-", color=color,
                label=label)
        for kind, face in (("met", color), ("missed", "none")):
            chosen = ran & kinds[kind]
            ax.plot(x[chosen], y[chosen], "o", color=color, markerfacecolor=face,
                    linestyle="none")
        # A design refused as unstable has the radius its refusal names: drawn where it is.
        named = members & kinds["refused"] & np.isfinite(y) if radius else \
            np.zeros(len(frame), dtype=bool)
        ax.plot(x[named], y[named], "+", color=color, markersize=11, linestyle="none")
        for kind, marker in (("failed", "x"), ("refused", "+")):
            chosen = members & kinds[kind] & ~named
            ax.plot(x[chosen], np.full(int(chosen.sum()), 0.03), marker, color=color,
                    markersize=11, linestyle="none", transform=bottom, clip_on=False)
    if radius:
        ax.axhline(1.0, color="k", linewidth=0.8, linestyle="--")
    grey = "0.3"
    handles = [Line2D([], [], marker="o", color=grey, linestyle="none", label="met"),
               Line2D([], [], marker="o", color=grey, markerfacecolor="none",
                      linestyle="none", label="missed"),
               Line2D([], [], marker="x", color=grey, linestyle="none", markersize=9,
                      label="failed (at the bottom)"),
               Line2D([], [], marker="+", color=grey, linestyle="none", markersize=10,
                      label="refused: unstable or infeasible")]
    group_handles = [handle for handle in ax.get_lines() if handle.get_label()
                     and not handle.get_label().startswith("_")]
    ax.legend(handles=group_handles + handles, fontsize=8, loc="best")
    ax.set_xlabel(x_axis["key"])
    ax.set_ylabel(metric)
    if numeric:
        if min(x_points) > 0 and max(x_points) / min(x_points) >= 10:
            ax.set_xscale("log")
        if len(x_points) <= 12:
            ax.set_xticks(x_points, x_labels)
            ax.minorticks_off()
    else:
        ax.set_xticks(x_points, x_labels, rotation=20 if len(x_points) > 4 else 0)
    if _log_scale(y, metric):
        ax.set_yscale("log")
    ax.grid(True, alpha=0.3)


def _heatmap(figure, ax, frame, x_axis: dict, y_axis: dict, metric: str) -> None:
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    x, x_points, x_labels, _ = _axis_positions(frame, x_axis)
    y, y_points, y_labels, _ = _axis_positions(frame, y_axis)
    values = _metric(frame, metric)
    kinds = _kinds(frame)
    ran = (kinds["met"] | kinds["missed"]) & np.isfinite(values)
    if metric.startswith("closed_loop_spectral_radius"):
        ran |= kinds["refused"] & np.isfinite(values)  # the radius a refusal names
    grid = np.full((len(y_points), len(x_points)), np.nan)
    marks, refused = {}, set()
    for i, y_point in enumerate(y_points):
        for j, x_point in enumerate(x_points):
            cell = (x == x_point) & (y == y_point)
            if (cell & ran).any():
                grid[i, j] = np.median(values[cell & ran])
                if (cell & ran & kinds["refused"]).any():
                    refused.add((i, j))
            elif cell.any():
                marks[(i, j)] = "failed" if (cell & kinds["failed"]).any() else "refused"
    norm = None
    if _log_scale(grid.ravel(), metric):
        shown = grid[np.isfinite(grid)]
        norm = LogNorm(vmin=shown.min(), vmax=shown.max())
    image = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis", norm=norm)
    figure.colorbar(image, ax=ax, label=metric)
    for (i, j), kind in marks.items():
        ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="0.4",
                               hatch="xx" if kind == "failed" else "//", linewidth=0))
        ax.text(j, i, kind, ha="center", va="center", fontsize=8, color="0.1",
                backgroundcolor="w")
    if grid.size <= 100:
        for (i, j), value in np.ndenumerate(grid):
            if np.isfinite(value):
                red, green, blue, _ = image.cmap(image.norm(value))
                light = 0.299 * red + 0.587 * green + 0.114 * blue > 0.5
                ax.text(j, i, f"{value:.4g}" + ("\nrefused" if (i, j) in refused else ""),
                        ha="center", va="center", fontsize=7, color="k" if light else "w")
    ax.set_xticks(range(len(x_points)), x_labels, rotation=20 if len(x_points) > 4 else 0)
    ax.set_yticks(range(len(y_points)), y_labels)
    ax.set_xlabel(x_axis["key"])
    ax.set_ylabel(y_axis["key"])


def describe(outcome: SweepOutcome) -> str:
    """What ``drake-coop sweep`` prints at the end."""
    counts = ", ".join(f"{outcome.counts.get(status, 0)} {status}" for status in STATUSES)
    now = len(outcome.rows)
    lines = [f"sweep: {outcome.total} runs in {outcome.out}/ ({counts})"]
    if outcome.duplicates:
        lines.append(f"  {outcome.duplicates} combinations of the axes gave the scenario of an "
                     f"earlier run, and were run once")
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
    lines.append(f"  table: {outcome.out / RUNS_CSV}; run folders: "
                 f"{outcome.out / RUNS_FOLDER}/<run id>/")
    return "\n".join(lines)
