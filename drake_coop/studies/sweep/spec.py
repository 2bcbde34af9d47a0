"""The sweep file: its strict reading, its axes, and the runs it resolves to.

:func:`read_sweep` and :func:`load_sweep` read a sweep file (the format is in
:mod:`drake_coop.studies.sweep`) into a :class:`Sweep`: every axis drawn (a random axis from the
sweep's seed), every run's scenario resolved (:mod:`drake_coop.config.keys`) and validated, the
runs that resolve to the same scenario kept once. The YAML is read from PyYAML's node tree, so
that every refusal names the line and the dotted path (:class:`_Document`).
"""

import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import re
import sys
from pathlib import Path
from typing import Any, NoReturn

import numpy as np
import yaml

from drake_coop.config.controllers import controller_names
from drake_coop.config.keys import (
    check_path,
    controller_tree,
    dotted,
    load_tree,
    parse_key,
    put,
    scenario_tree,
)
from drake_coop.config.loader import read_config_text
from drake_coop.config.messages import show
from drake_coop.config.scenario import BASES, Scenario, load_scenario, scenario_yaml
from drake_coop.config.schema import MAX_LIST_LENGTH
from drake_coop.config.tasks import named_task
from drake_coop.errors import ConfigError

#: The keys a sweep chooses before the others, which are then set in what they chose: a
#: controller by its name, a task by its name or file (``drake_coop.config.tasks.named_task``).
CHOSEN_FIRST = (("controller",), ("task",))
#: The most runs one sweep resolves to (each is validated up front, about 80 ms a run).
MAX_RUNS = 5000

_STANDARD_TAGS = {f"tag:yaml.org,2002:{kind}" for kind in
                  ("null", "bool", "int", "float", "str", "map", "seq")}
#: The most values (scalars, lists and mappings, each counted) one value of a sweep file holds
#: once its aliases are expanded: the scenario loader's bound of a list.
MAX_VALUE_NODES = MAX_LIST_LENGTH
#: Plain scalars that YAML 1.1 (PyYAML, Drake's loader) and YAML 1.2 read differently, and why.
_AMBIGUOUS = (
    (re.compile(r"[-+]?0[0-9_]+"), "int",
     "a number with a leading 0, which YAML 1.1 reads as octal (010 is 8) and YAML 1.2 as "
     "decimal; write it without the leading 0"),
    (re.compile(r"[-+]?[0-9][0-9_]*(:[0-5]?[0-9])+(\.[0-9_]*)?"), "int float",
     "a sexagesimal number, which YAML 1.1 reads in base 60 (1:30 is 90) and YAML 1.2 as a "
     "string; write the number itself"),
    (re.compile(r"[-+]?0b[01_]+"), "int",
     "a binary number, which YAML 1.2 reads as a string; write it in decimal"),
    (re.compile(r".*_.*"), "int float",
     "a number with _ in it, which YAML 1.2 reads as a string; write it without"),
    (re.compile(r"(?i)yes|no|on|off|y|n"), "bool",
     "YAML 1.1 reads it as a boolean, YAML 1.2 as a string; write true or false"),
)


def run_id(scenario_text: str) -> str:
    """A run's id: the first 16 hex digits of the SHA-256 of its resolved scenario's YAML."""
    return hashlib.sha256(scenario_text.encode()).hexdigest()[:16]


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
    segments: tuple[str, ...] = ()  #: the names of its task's segments (none: one motion)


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
    def segments(self) -> tuple[str, ...]:
        """The names of the runs' task segments, each once, in the order they first appear."""
        return tuple(dict.fromkeys(name for run in self.runs for name in run.segments))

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
    """Parse a sweep file strictly, resolve and validate every run (the format is in
    :mod:`drake_coop.studies.sweep`); a one-line :class:`ConfigError` naming the line, the
    dotted path (and for a run, its index and axis values) otherwise. ``base_dir``: where a base
    scenario file is looked up."""
    doc = _Document(text, source, base_dir or Path.cwd())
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
    chosen = {name for name in ("controller", "task") if name in keys}
    named = [(f"set.{key}", key, node) for (key, node) in
             zip(fixed, (key_node for key_node, _ in top["set"].value) if fixed else (),
                 strict=True)]
    named += [(f"axes[{i}].key", axis.key, top["axes"].value[i]) for i, axis in enumerate(axes)]
    for where, key, node in named:
        path = parse_key(key)
        if path in CHOSEN_FIRST or path[0] in chosen:
            continue  # checked per run, in the controller or the task that run chooses
        try:
            check_path(base_tree, path)
        except ConfigError as error:
            doc.fail(node, where, str(error).split(": ", 1)[1], value=key)
    combinations = _combinations(doc, top["axes"], axes, mode)
    runs, seen, duplicates = [], set(), 0
    for index, values in enumerate(combinations):
        text_of_run, segments = _resolve(source, index, len(combinations), base, base_tree,
                                         fixed, axes, values, doc.base_dir)
        identifier = run_id(text_of_run)
        if identifier in seen:
            duplicates += 1
            continue
        seen.add(identifier)
        runs.append(Run(len(runs), identifier,
                        {axis.key: value for axis, value in zip(axes, values, strict=True)},
                        text_of_run, segments))
    return Sweep(text, source, base, fixed, axes, mode, seed, runs, duplicates)


def _check_overlaps(doc: "_Document", top: dict, fixed: dict, axes: list[Axis]) -> None:
    """A key inside another set key (``controller.motion.kp`` and ``controller.motion.kp[2]``)
    is refused: which one wins would depend on the order (``controller`` and ``task`` themselves
    excepted: a controller or a task is chosen first, then keys are set in it)."""
    named = [(f"set.{key}", parse_key(key), top["set"]) for key in fixed] + \
            [(f"axes[{i}].key", axis.path, top["axes"]) for i, axis in enumerate(axes)]
    for (where, path, node), (other, other_path, _) in itertools.permutations(named, 2):
        if other_path not in CHOSEN_FIRST and len(other_path) < len(path) \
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
             fixed: dict, axes: list[Axis], values: tuple,
             base_dir: Path | None = None) -> tuple[str, tuple[str, ...]]:
    """The canonical YAML of one run's scenario and the names of its task's segments;
    ConfigError naming the run otherwise."""
    assignments = list(fixed.items()) + [(axis.key, value)
                                         for axis, value in zip(axes, values, strict=True)]
    tree = copy.deepcopy(base_tree)
    try:
        for key, value in assignments:  # the controller and the task first: the other keys
            if key == "controller":      # go into them
                tree["controller"] = controller_tree(value, base)
            elif key == "task":
                task, duration = named_task(value, "task", base_dir)
                task_tree = scenario_tree(Scenario(task=task))
                tree["task"] = task_tree["task"]
                tree["simulation"]["duration"] = duration
        for key, value in assignments:
            if key not in ("controller", "task"):
                put(tree, parse_key(key), value)
        scenario = load_tree(tree)
        return (scenario_yaml(scenario),
                tuple(segment.name for segment in scenario.task.segments))
    except ConfigError as error:
        shown = ", ".join(f"{axis.key} = {short(value)}"
                          for axis, value in zip(axes, values, strict=True))
        raise ConfigError(f"{source}: run {index + 1} of {count} ({shown}): {error}") from None


def short(value: Any) -> str:
    """``value`` as a message or a figure label shows it: floats as ``%g``, strings bare."""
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

    def __init__(self, text: str, source: str, base_dir: Path):
        self.text = text
        self.source = " ".join(str(source).split())
        self.base_dir = base_dir  #: where a scenario file the sweep names is looked up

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
        except RecursionError:
            raise ConfigError(f"{self.source}: nested too deeply") from None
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
        """Plain YAML data (numbers, strings, booleans, lists, mappings), checked first
        (:meth:`check_data`)."""
        self.check_data(node, path)
        loader = _Loader("")
        try:
            return loader.construct_document(node)
        except (yaml.YAMLError, ValueError, TypeError) as error:
            self.fail(node, path, f"not plain YAML data ({' '.join(str(error).split())})")
        except RecursionError:
            self.fail(node, path, "nested too deeply", value=False)
        finally:
            loader.dispose()

    def check_data(self, node: yaml.Node, path: str) -> None:
        """Refuse, in a value: a tag; a plain scalar that YAML 1.1 and 1.2 read differently
        (:data:`_AMBIGUOUS`); an alias of a list or mapping inside itself; more than
        :data:`MAX_VALUE_NODES` values once the aliases are expanded (each aliased node counted
        once per use, each visited once, as the scenario loader walks them)."""
        sizes: dict[int, int] = {}
        open_nodes: set[int] = set()

        def visit(inner: yaml.Node) -> int:
            known = sizes.get(id(inner))
            if known is not None:
                return known
            if id(inner) in open_nodes:
                self.fail(inner, path, "an alias of a list or mapping inside itself",
                          value=False)
            if inner.tag not in _STANDARD_TAGS:
                self.fail(inner, path, f"the tag {inner.tag} is not allowed in a sweep file's "
                          f"values (only the inline base scenario takes tags)", value=False)
            if isinstance(inner, yaml.ScalarNode):
                self.check_scalar(inner, path)
                size = 1
            else:
                open_nodes.add(id(inner))
                children = (inner.value if isinstance(inner, yaml.SequenceNode)
                            else [child for pair in inner.value for child in pair])
                size = 1
                for child in children:
                    size += visit(child)
                    if size > MAX_VALUE_NODES:
                        self.fail(inner, path, f"holds more than {MAX_VALUE_NODES} values once "
                                  f"its aliases are expanded; a value of a sweep file holds at "
                                  f"most {MAX_VALUE_NODES}")
                open_nodes.discard(id(inner))
            sizes[id(inner)] = size
            return size

        try:
            visit(node)
        except RecursionError:
            self.fail(node, path, "nested too deeply", value=False)

    def check_scalar(self, node: yaml.ScalarNode, path: str) -> None:
        """A plain scalar that YAML 1.1 (as PyYAML and Drake read a file) and YAML 1.2 read
        differently is refused, naming the form; quoted, it is a string."""
        if node.style is not None:
            return
        kind = node.tag.rsplit(":", 1)[-1]
        for pattern, kinds, why in _AMBIGUOUS:
            if kind in kinds.split() and pattern.fullmatch(node.value):
                self.fail(node, path, f"{why} (or quote it, for a string)")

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

    def count(self, node: yaml.Node, path: str) -> int:
        """A random axis's count of draws: an integer within 1 and :data:`MAX_RUNS`."""
        value = self.data(node, path)
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= MAX_RUNS:
            self.fail(node, path, f"must be an integer within 1 and {MAX_RUNS} (a sweep has "
                      f"at most {MAX_RUNS} runs)")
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
        """A named scenario (``paper``, ``three_arm``: :data:`~drake_coop.config.scenario.
        BASES`), a scenario file (relative to ``base_dir``; complete or partial) or an inline
        scenario."""
        if isinstance(node, yaml.MappingNode):
            # The inline mapping's own text, at its own lines and columns: the scenario loader's
            # messages then name this file's lines.
            start, end = node.start_mark, node.end_mark
            text = "\n" * start.line + " " * start.column + self.text[start.index:end.index]
            return _load_base(text, f"{self.source} (base)", base_dir)
        value = self.data(node, "base")
        if not isinstance(value, str) or not value.strip():
            self.fail(node, "base", "must be paper, a scenario file or a scenario mapping")
        if value in BASES:
            return BASES[value]()
        path = Path(value) if Path(value).is_absolute() else base_dir / value
        try:
            read_config_text(path)
        except ConfigError as error:
            self.fail(node, "base", f"{error}; base is {', '.join(BASES)}, a scenario file "
                      f"(relative to the sweep file) or a scenario mapping")
        return _load_base(path, value)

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
        if key == "task":
            try:
                named_task(value, path, self.base_dir)
            except ConfigError as error:
                message = str(error)
                prefixes = [f"{path} = {shown}: " for shown in (show(value), repr(value))]
                self.fail(node, path, next((message.removeprefix(prefix) for prefix in prefixes
                                            if message.startswith(prefix)), message))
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
            count = self.count(fields["count"], f"{path}.count")
            return tuple(copy.deepcopy(choices[k]) for k in rng.integers(len(choices),
                                                                          size=count))
        fields = self.mapping(node, path, required=("low", "high", "count"))
        low = self.number(fields["low"], f"{path}.low")
        high = self.number(fields["high"], f"{path}.high")
        if not high > low:
            self.fail(fields["high"], f"{path}.high", f"must be greater than low = {low:g}")
        if not math.isfinite(high - low):
            self.fail(fields["high"], f"{path}.high", f"must be less than "
                      f"{sys.float_info.max:g} above low = {low:g} (the widest range drawn "
                      f"from)")
        count = self.count(fields["count"], f"{path}.count")
        return tuple(float(f"{value:.6g}") for value in rng.uniform(low, high, size=count))


def _load_base(text: str | Path, source: str, base_dir: Path | None = None) -> Scenario:
    """The base scenario, from its text (whose own ``base:`` file is relative to ``base_dir``,
    the sweep file's folder) or its file; every refusal names ``source`` (the range checks name
    only the field)."""
    try:
        return load_scenario(text, source=source, base_dir=base_dir)
    except ConfigError as error:
        message = str(error)
        if message.startswith(source):
            raise
        raise ConfigError(f"{source}: {message}") from None

