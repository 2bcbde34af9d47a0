"""Dotted keys on a scenario's YAML tree: ``controller.motion.kp[2]`` names a value of
:func:`scenario_tree`, and :func:`set_scenario_key` sets one and validates the result.

The tree is a scenario's YAML read back as plain data (tags as ``_tag`` keys, as Drake's
``yaml_load_data`` reads them); a path into it is a tuple of names and list indices
(``("controller", "motion", "kp", 2)``), :func:`dotted` writes it as its key and
:func:`parse_key` reads it back. Setting ``controller`` to a controller's name chooses that
controller (:func:`scenario_for`).
"""

import copy
import re
from typing import Any

import yaml
from pydrake.common.yaml import yaml_dump, yaml_load_data

from drake_coop.config.controllers import controller_name, controller_names, default_config
from drake_coop.config.loader import compose
from drake_coop.config.messages import cut, one_line, show
from drake_coop.config.scenario import Scenario, load_scenario, read_scenario, scenario_yaml
from drake_coop.config.schema import MAP, SEQ
from drake_coop.errors import ConfigError

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[[0-9]+\])*$")
_KEY_PART = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[([0-9]+)\]")
_CONSTRUCTOR = yaml.constructor.SafeConstructor()


def scenario_tree(scenario: Scenario) -> dict:
    """The plain YAML tree of ``scenario`` (tags as ``_tag`` keys, as Drake's yaml_load_data
    reads them); ``yaml_dump`` writes it back."""
    return yaml_load_data(scenario_yaml(scenario))


def dotted(path: tuple[str | int, ...]) -> str:
    """A path into a scenario's tree as its dotted key: ``("controller", "motion", "kp", 2)``
    -> ``"controller.motion.kp[2]"``."""
    return "".join(f"[{part}]" if isinstance(part, int) else f".{part}"
                   for part in path).lstrip(".")


def tree_differences(ours, theirs, path: tuple = ()) -> list[tuple]:
    """The paths of the leaves where two scenario trees (:func:`scenario_tree`) differ (a list
    of numbers is a leaf; lists of mappings of the same length are compared item by item, and
    of different lengths, another number of arms, not at all)."""
    if isinstance(ours, dict) and isinstance(theirs, dict) and \
            ours.get("_tag") == theirs.get("_tag"):
        return [found for key in ours if key in theirs and key != "_tag"
                for found in tree_differences(ours[key], theirs[key], path + (key,))]
    if isinstance(ours, list) and any(isinstance(item, dict) for item in ours):
        if not isinstance(theirs, list) or len(ours) != len(theirs):
            return []
        return [found for i, (a, b) in enumerate(zip(ours, theirs, strict=True))
                for found in tree_differences(a, b, path + (i,))]
    return [] if ours == theirs else [path]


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


def value_at(tree, path: tuple[str | int, ...]):
    """The value at ``path`` (a tuple of keys) of a scenario's tree (:func:`scenario_tree`)."""
    for key in path:
        tree = tree[key]
    return tree


def show_value(value) -> str:
    """A field's value in words: numbers as ``%g``, lists of numbers in brackets."""
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list) and all(isinstance(item, (int, float)) for item in value):
        return "[" + ", ".join(f"{item:g}" for item in value) + "]"
    return show(value)


def put(tree: dict, path: tuple[str | int, ...], value: Any) -> None:
    """Set the value at ``path`` (which must exist, :func:`check_path`) in ``tree``."""
    check_path(tree, path)
    node = tree
    for part in path[:-1]:
        node = node[part]
    node[path[-1]] = copy.deepcopy(value)


def scenario_for(scenario: Scenario, name: str) -> Scenario:
    """``scenario`` with the controller ``name``: its own config if it is of that type, else that
    controller's defaults (ConfigError naming the choices for an unknown name)."""
    variant = copy.deepcopy(scenario)
    if controller_name(scenario.controller) != name:
        variant.controller = default_config(name)
    return variant


def controller_tree(name: str, base: Scenario) -> dict:
    """The YAML tree of the controller ``name`` as :func:`scenario_for` chooses it for
    ``base``."""
    return scenario_tree(scenario_for(base, name))["controller"]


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
    return load_tree(tree)


def parse_setting(setting: str) -> tuple[str, Any]:
    """``"KEY=VALUE"`` (``drake-coop --set``) -> (KEY, VALUE read as YAML, as data of
    :func:`scenario_tree`: a tag on a mapping as its ``_tag`` key): ``task.contact_force=3``,
    ``plant.arms[1].grasp_point=[0, 0.1, 0]``, ``plant.ball.initial_pose.rotation=!Rpy {deg: [0,
    0, 10]}``. ConfigError naming the setting if KEY is not a dotted key or VALUE not YAML."""
    key, equals, text = setting.partition("=")
    key = key.strip()
    label = f"--set {cut(one_line(setting, escape=True))}"
    if not equals:
        raise ConfigError(f"{label}: must be KEY=VALUE (e.g. task.contact_force=3)")
    try:
        parse_key(key)
    except ConfigError as error:
        raise ConfigError(f"{label}: {error}") from None
    try:
        node = compose(text if text.strip() else "null", label)
    except ConfigError as error:
        raise ConfigError(f"{label}: {str(error).removeprefix(label).lstrip(' :')}") from None
    return key, _data(node, label)


def _data(node: yaml.Node, label: str) -> Any:
    """Plain data of a composed YAML value; a tag on a mapping as its ``_tag`` key."""
    if isinstance(node, yaml.MappingNode):
        tree = {}
        for key_node, value_node in node.value:
            key = _data(key_node, label)
            if not isinstance(key, str):
                raise ConfigError(f"{label}: a key must be a string")
            tree[key] = _data(value_node, label)
        if node.tag != MAP:
            tree["_tag"] = node.tag
        return tree
    if isinstance(node, yaml.SequenceNode):
        if node.tag != SEQ:
            raise ConfigError(f"{label}: the tag {node.tag} is not allowed on a list")
        return [_data(item, label) for item in node.value]
    construct = _CONSTRUCTOR.yaml_constructors.get(node.tag)
    if node.tag.startswith("!") or construct is None:
        raise ConfigError(f"{label}: the tag {node.tag} is not allowed here (a tag selects a "
                          f"mapping's type: !Rpy {{deg: [0, 0, 10]}})")
    try:
        return construct(_CONSTRUCTOR, node)
    except Exception:
        raise ConfigError(f"{label}: {cut(node.value)} is not a valid {node.tag}") from None


def _merged(old: Any, new: Any) -> Any:
    """``new`` set over ``old``: a mapping's keys merge into a mapping of the same tag (or any
    tag, when ``new`` names none); anything else replaces ``old``."""
    if isinstance(old, dict) and isinstance(new, dict) and new.get("_tag", old.get("_tag")) == \
            old.get("_tag"):
        merged = copy.deepcopy(old)
        for key, value in new.items():
            merged[key] = _merged(old[key], value) if key in old else value
        return merged
    return copy.deepcopy(new)


def set_scenario_keys(scenario: Scenario, settings: list[tuple[str, Any]]) -> Scenario:
    """A new, validated scenario: ``scenario`` with each (dotted key, value) of ``settings``
    set in turn (:func:`parse_setting`'s data). A value replaces what is at its key, except a
    mapping, whose keys merge into the mapping there when it has the same tag (or names none);
    ``controller`` takes a controller's name or a mapping tagged with it (``!ObjectImpedance
    {rate: 500}``), which starts from that controller's config (:func:`scenario_for`). The
    result is checked as a complete file is (:func:`load_tree`); ConfigError, one line naming
    the key and what is wrong, otherwise (a key that is not there lists the keys that are)."""
    tree = scenario_tree(scenario)
    for key, value in settings:
        path = parse_key(key)
        if path == ("controller",):
            name = value.get("_tag", tree["controller"]["_tag"])[1:] \
                if isinstance(value, dict) else value
            if not isinstance(name, str) or name not in controller_names():
                raise ConfigError(f"controller = {show(name or value)}: must be a controller's "
                                  f"name (or a mapping tagged with it), one of "
                                  f"{', '.join(controller_names())}")
            chosen = controller_tree(name, load_tree(tree, validate=False))
            tree["controller"] = _merged(chosen, value) if isinstance(value, dict) else chosen
            continue
        try:
            check_path(tree, path)
        except ConfigError as error:
            raise ConfigError(f"--set {key}: {str(error).split(': ', 1)[1]}") from None
        if len(path) > 1 and path[0] == "task" and path[1] != "segments" \
                and tree["task"].get("segments"):
            raise ConfigError(f"--set {key}: not used by a task of segments (task.segments "
                              f"states the task; set a segment's key, e.g. "
                              f"task.segments[1].contact)")
        put(tree, path, _merged(value_at(tree, path), value))
    return load_tree(tree)


def load_tree(tree: dict, validate: bool = True) -> Scenario:
    """The validated scenario of a tree built here (:func:`set_scenario_key`; read strictly but
    not range-checked unless ``validate``); its ConfigError without the source and line of the
    generated text (which the user never saw)."""
    try:
        if not validate:
            return read_scenario(yaml_dump(tree), source="<run>")
        return load_scenario(yaml_dump(tree), source="<run>")
    except ConfigError as error:
        raise ConfigError(re.sub(r"^<run>(?: line [0-9]+)?: ", "", str(error))) from None
