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

from pydrake.common.yaml import yaml_dump, yaml_load_data

from drake_coop.config.controllers import controller_name, controller_names, default_config
from drake_coop.config.messages import show
from drake_coop.config.scenario import Scenario, load_scenario, scenario_yaml
from drake_coop.errors import ConfigError

_KEY = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[[0-9]+\])*$")
_KEY_PART = re.compile(r"\.?([A-Za-z_][A-Za-z0-9_]*)|\[([0-9]+)\]")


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


def load_tree(tree: dict) -> Scenario:
    """The validated scenario of a tree built here (:func:`set_scenario_key`); its
    ConfigError without the source and line of the generated text (which the user never
    saw)."""
    try:
        return load_scenario(yaml_dump(tree), source="<run>")
    except ConfigError as error:
        raise ConfigError(re.sub(r"^<run>(?: line [0-9]+)?: ", "", str(error))) from None
