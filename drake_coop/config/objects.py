"""Checking a configuration built in Python against the schema a file is read with.

A file is checked node by node before Drake builds it (:mod:`drake_coop.config.loader`); an object
built in Python (``Scenario()``, then ``scenario.task.contact_force = 3.0``) skips that walk, and a
dataclass takes whatever it is given. :func:`check_object` walks such an object against the same
schema (the dataclasses' annotations) and refuses, in one line naming the dotted path, anything a
file could not have given: a section set to None, a list of dicts where the arms' dataclasses
belong, the string ``"false"`` for a bool, 2.5 or True for an integer, a string for a number, a
non-finite number. Nothing is converted: a value is used as given or refused.

Drake's bound structs (``SimulatorConfig``, ``MultibodyPlantConfig``, ``schema.Transform``) check
their own fields' types when they are set; here they need only be of their type.
"""

import collections.abc
import dataclasses as dc
import math
import typing
from pathlib import Path

import numpy as np

from drake_coop.config.messages import show
from drake_coop.config.schema import fields_of, is_union, optional_of
from drake_coop.config.validation import is_number
from drake_coop.errors import ConfigError


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _refuse(path: str, value, what: str) -> typing.NoReturn:
    raise ConfigError(f"{path} = {show(value)}: {what}")


def _type_name(schema: object) -> str:
    return getattr(schema, "__name__", str(schema))


def _a(name: str) -> str:
    return f"an {name}" if name[:1].lower() in "aeiou" else f"a {name}"


def check_object(value, schema: object, path: str, fields=None) -> None:
    """Raise :class:`ConfigError` naming the dotted ``path`` of the first part of ``value`` that
    is not of ``schema`` as a file would give it (see the module docstring). ``fields``, for a
    dataclass ``schema``, replaces its own (``dataclasses.fields`` of a schema that widens a
    field's type, as the scenario's controller takes every controller registered now)."""
    inner = optional_of(schema)
    if inner is not None:
        if value is not None:
            check_object(value, inner, path)
        return
    if is_union(schema):
        if value is None and type(None) in typing.get_args(schema):
            return  # a union with null (Union[A, B, None])
        members = [member for member in typing.get_args(schema)
                   if isinstance(member, type) and member is not type(None)]
        for member in members:
            if fields_of(member) is not None and isinstance(value, member):
                check_object(value, member, path)
                return
        if any(fields_of(member) is None for member in members):
            # a value of no struct member is read as the first member, as a file's untagged one
            check_object(value, members[0], path)
            return
        _refuse(path, value, f"must be one of {', '.join(_type_name(m) for m in members)} "
                             f"(it is {_a(type(value).__name__)})")
    origin = typing.get_origin(schema)
    if schema is float:
        if not is_number(value):
            _refuse(path, value, "must be a number")
        if not math.isfinite(value):
            _refuse(path, value, "must be a finite number")
    elif schema is int:
        if not (isinstance(value, (int, np.integer)) and not isinstance(value, bool)):
            _refuse(path, value, "must be an integer")
    elif schema is bool:
        if not isinstance(value, (bool, np.bool_)):
            _refuse(path, value, "must be True or False")
    elif schema is str:
        if not isinstance(value, str):
            _refuse(path, value, "must be a string")
    elif schema is Path:
        if not isinstance(value, (str, Path)):
            _refuse(path, value, "must be a string (a path)")
    elif origin in (list, typing.List):  # noqa: UP006
        _check_sequence(value, typing.get_args(schema)[0], path)
    elif origin in (dict, collections.abc.Mapping):
        if not isinstance(value, dict):
            _refuse(path, value, f"must be a dict (it is {_a(type(value).__name__)})")
        for key, item in value.items():
            if not isinstance(key, str):
                _refuse(path, key, "its keys must be strings")
            check_object(item, typing.get_args(schema)[1], _join(path, key))
    elif isinstance(schema, type) and fields_of(schema) is not None:
        if not isinstance(value, schema):
            _refuse(path or "the configuration", value,
                    f"must be {_a(_type_name(schema))} (it is {_a(type(value).__name__)})")
        if dc.is_dataclass(schema):
            for field in dc.fields(schema) if fields is None else fields:
                check_object(getattr(value, field.name), field.type, _join(path, field.name))
    else:
        raise TypeError(f"{path}: the schema type {schema} is not supported")


def _check_sequence(value, item_schema: object, path: str) -> None:
    """A list (or tuple, or a 1-D array of numbers) whose items are each of ``item_schema``."""
    if isinstance(value, np.ndarray) and item_schema is float:
        if value.ndim != 1:
            _refuse(path, value, "must be a list of numbers")
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        _refuse(path, value, f"must be a list (it is {_a(type(value).__name__)})")
    for i, item in enumerate(value):
        check_object(item, item_schema, f"{path}[{i}]")


__all__ = ["check_object"]
