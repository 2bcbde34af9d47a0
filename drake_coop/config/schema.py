"""Checking PyYAML's node tree of a configuration file against a schema (the dataclasses and
Drake's bound structs that ``pydrake.common.yaml.yaml_load_typed`` reads), as
:func:`drake_coop.config.loader.load_typed` describes: the schema's types as Drake's yaml reads them
(``Optional``, ``Union`` and its tags, fields, vector sizes; :func:`expected` words what a value
must be) and :class:`Walk`, which walks the tree in document order and raises a one-line
:class:`~drake_coop.errors.ConfigError` at the first problem (:data:`MAX_STRING_LENGTH` and
:data:`MAX_LIST_LENGTH` bound strings and lists)."""

import collections.abc
import dataclasses as dc
import functools
import math
import re
import types
import typing
import unicodedata
from pathlib import Path

import numpy as np
import yaml
from pydrake.common import pretty_class_name

from drake_coop.config.messages import SHOWN_LENGTH, cut, one_line
from drake_coop.errors import ConfigError

#: The longest string value (characters); Drake's bound strings are not meant for more.
MAX_STRING_LENGTH = 200
#: The most items in a list or vector.
MAX_LIST_LENGTH = 1000

_YAML = "tag:yaml.org,2002:"
_NULL, _BOOL, _INT, _FLOAT, _STR = (_YAML + kind
                                    for kind in ("null", "bool", "int", "float", "str"))
MAP, SEQ, _MERGE, _VALUE = (_YAML + kind for kind in ("map", "seq", "merge", "value"))
#: The tags PyYAML gives plain scalars it reads as something else than data (``=``, ``<<``,
#: dates): not a tag the user wrote, so a value of the wrong type rather than a refused tag.
_IMPLICIT_ONLY = {_VALUE, _MERGE, _YAML + "timestamp"}
_PLAIN_SCALAR_TAGS = {_NULL, _BOOL, _INT, _FLOAT, _STR, _YAML + "timestamp"}
_SCALAR_TAGS = {_NULL: type(None), _BOOL: bool, _INT: int, _FLOAT: float, _STR: str}
_PRIMITIVES = (bool, int, float, str, Path)
_CONSTRUCTOR = yaml.constructor.SafeConstructor()


# ---------------------------------------------------------------------------------------------
# The schema's types, as Drake's yaml reads them


def is_union(schema: object) -> bool:
    return typing.get_origin(schema) in (typing.Union, types.UnionType)


def optional_of(schema: object) -> object | None:
    """T if ``schema`` is ``Optional[T]`` (as Drake decides it), else None."""
    args = typing.get_args(schema)
    if is_union(schema) and len(args) == 2 and args[1] is type(None):
        return args[0]
    return None


def fields_of(schema: type) -> dict[str, object] | None:
    """Field name -> type of a dataclass or of a bound struct with ``__fields__``, else None."""
    if dc.is_dataclass(schema):
        return {field.name: field.type for field in dc.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if isinstance(schema, type) and isinstance(fields, tuple):
        return {field.name: field.type for field in fields}
    return None


#: The metadata key of a dataclass field that a file may leave out (it keeps its default):
#: ``dc.field(default=..., metadata={KEEPS_DEFAULT: True})``. For fields whose default is what
#: every file that does not state them means (an arm's model, the plant's formulation).
KEEPS_DEFAULT = "keeps_default"


def keeps_default(schema: type, name: str) -> bool:
    """Whether field ``name`` of ``schema`` may be left out of a file (:data:`KEEPS_DEFAULT`)."""
    return dc.is_dataclass(schema) and any(
        field.name == name and field.metadata.get(KEEPS_DEFAULT, False)
        for field in dc.fields(schema))


def _tag_name(schema: object) -> str:
    """The YAML tag that selects ``schema`` in a Union (Drake: its pretty name, no template)."""
    return "!" + pretty_class_name(schema).split("[", 1)[0]


def _union_tags(schema: object) -> dict[str, object]:
    """Tag -> member, for the members of a Union that a tag may select (structs)."""
    tags = {}
    for member in typing.get_args(schema):
        if isinstance(member, type) and fields_of(member) is not None:
            tag = _tag_name(member)
            if not tag.startswith("!_"):  # Drake's placeholders that refuse to be selected
                tags[tag] = member
    return tags


def _uses_vector(schema: object) -> bool:
    return schema is np.ndarray or any(_uses_vector(arg) for arg in typing.get_args(schema))


@functools.cache
def _vector_sizes(struct: type, name: str) -> frozenset[int] | None:
    """The sizes a bound struct's vector field accepts (Drake's Eigen vectors have a fixed size
    the schema's ``np.ndarray`` does not say), found by trying; None if any size will do."""
    try:
        instance = struct()
    except Exception:
        return None
    accepted = set()
    for size in range(8):
        try:
            setattr(instance, name, np.zeros(size))
        except Exception:
            continue
        accepted.add(size)
    return frozenset(accepted) if 0 < len(accepted) < 8 else None


def _count(sizes: frozenset[int]) -> str:
    return " or ".join(str(size) for size in sorted(sizes))


def expected(schema: object, sizes: frozenset[int] | None = None) -> str:
    """What a value of ``schema`` must be, for messages ("a number", "a list of 3 numbers")."""
    inner = optional_of(schema)
    if inner is not None:
        return f"{expected(inner, sizes)}, or null"
    if is_union(schema):
        first = typing.get_args(schema)[0]
        tags = ", ".join(_union_tags(schema))
        tagged = f"a mapping tagged one of {tags}"
        return tagged if fields_of(first) is not None else f"{expected(first, sizes)}, or {tagged}"
    words = {float: "a number", int: "an integer", bool: "true or false", str: "a string",
             Path: "a string (a path)"}
    if schema in words:
        return words[schema]
    if schema is np.ndarray:
        return f"a list of {_count(sizes)} numbers" if sizes else "a list of numbers"
    if typing.get_origin(schema) in (list, typing.List):  # noqa: UP006
        return "a list"
    fields = fields_of(schema) if isinstance(schema, type) else None
    if fields is not None:
        return f"a mapping with keys {', '.join(fields) or '(none)'}"
    return "a mapping"


# ---------------------------------------------------------------------------------------------
# The walk over the node tree


def _tag_text(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def line(node: yaml.Node) -> int:
    return node.start_mark.line + 1


def is_null(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == _NULL


def _own_tag_is_standard(node: yaml.Node) -> bool:
    """True if ``node``'s tag is one of its kind's standard tags (or none was written)."""
    if isinstance(node, yaml.MappingNode):
        return node.tag == MAP
    if isinstance(node, yaml.SequenceNode):
        return node.tag == SEQ
    return node.tag in _SCALAR_TAGS or node.tag in _IMPLICIT_ONLY


def _number(node: yaml.Node) -> float | None:
    """The number a scalar node holds, as Drake converts it (inf if too large), else None."""
    if not isinstance(node, yaml.ScalarNode):
        return None
    try:
        if node.tag == _INT:
            return float(_CONSTRUCTOR.construct_yaml_int(node))
        if node.tag == _FLOAT:
            return _CONSTRUCTOR.construct_yaml_float(node)
        if node.tag == _STR:
            return float(node.value)
    except OverflowError:
        return math.inf
    except Exception:  # PyYAML's own errors on a malformed !!int or !!float
        # Python refuses to read an int of more than 4300 digits: it is not finite as a float.
        too_long = node.tag == _INT and re.fullmatch(r"[-+]?[0-9_]+", node.value)
        return math.inf if too_long else None
    return None


class Walk:
    """One check of one document against one schema; raises ConfigError at the first problem."""

    def __init__(self, text: str, source: str, allow_missing: bool = False,
                 whole_items: bool = False, missing_hint: str = ""):
        self.text = text
        self.source = source
        self.allow_missing = allow_missing
        #: Whether a field that keeps its default (:data:`KEEPS_DEFAULT`) was left out.
        self.kept_defaults = False
        #: with ``allow_missing``: a list's items are still given whole (every key)
        self.whole_items = whole_items
        self.missing_hint = missing_hint  #: added to a "missing" refusal
        self.passed: set[tuple] = set()  # check() arguments already passed (aliases)

    # --- messages

    def shown(self, node: yaml.Node) -> str:
        """The node's text as written in the file (tag included), on one line, cut; a block
        mapping or list (spread over lines) is only named."""
        if isinstance(node, yaml.CollectionNode) and not node.flow_style:
            return "(a mapping)" if isinstance(node, yaml.MappingNode) else "(a list)"
        raw = self.text[node.start_mark.index:node.end_mark.index][:4 * SHOWN_LENGTH]
        return cut(one_line(" ".join(raw.split()), escape=True)) or "(empty)"

    def fail(self, node: yaml.Node, path: str, detail: str, value: bool | str = True
             ) -> typing.NoReturn:
        """Raise the one-line ConfigError: ``value`` True shows the node's text, a string shows
        that string, False shows no value."""
        shown = self.shown(node) if value is True else value
        where = f"{path} = {shown}" if shown else path
        raise ConfigError(one_line(f"{self.source} line {line(node)}: {where}: {detail}",
                                   escape=True))

    # --- dispatch

    def check(self, node: yaml.Node, schema: object, path: str,
              sizes: frozenset[int] | None = None, also: str = "", tagged: bool = False) -> None:
        """Check ``node`` against ``schema``. ``sizes``: the sizes a vector may have; ``also``:
        what else the field would take (added to type mismatches); ``tagged``: the node's tag
        has already selected ``schema``."""
        memo = (id(node), schema, sizes, tagged)
        if memo in self.passed:
            return
        inner = optional_of(schema)
        if inner is not None:
            if not is_null(node):
                self.check(node, inner, path, sizes, ", or null" + also)
        elif is_union(schema):
            self.check_union(node, schema, path, sizes)
        else:
            if not tagged and not _own_tag_is_standard(node):
                self.fail(node, path, f"tag not allowed here (this field takes no tag; it must "
                          f"be {expected(schema, sizes)})", _tag_text(node.tag))
            self.check_untagged(node, schema, path, sizes, also)
        self.passed.add(memo)

    def check_untagged(self, node: yaml.Node, schema: object, path: str,
                       sizes: frozenset[int] | None, also: str) -> None:
        origin = typing.get_origin(schema)
        if schema is float:
            self.check_float(node, path, also)
        elif schema is int:
            self.check_int(node, path, also)
        elif schema is bool:
            self.check_bool(node, path, also)
        elif schema in (str, Path):
            self.check_str(node, path, also)
        elif schema is np.ndarray:
            self.check_vector(node, path, sizes, also)
        elif origin in (list, typing.List):  # noqa: UP006
            self.check_list(node, typing.get_args(schema)[0], path, also)
        elif origin in (dict, collections.abc.Mapping):
            self.check_dict(node, typing.get_args(schema)[1], path, also)
        elif isinstance(schema, type) and fields_of(schema) is not None:
            self.check_struct(node, schema, path, also)
        else:
            raise TypeError(f"{path}: the schema type {schema} is not supported")

    # --- scalars

    def check_float(self, node: yaml.Node, path: str, also: str = "") -> None:
        value = _number(node)
        if value is None:
            self.fail(node, path, f"must be a number{also}")
        if not math.isfinite(value):
            self.fail(node, path, "must be a finite number")

    def check_int(self, node: yaml.Node, path: str, also: str) -> None:
        number = _number(node)
        if number is not None and not math.isfinite(number):
            self.fail(node, path, "must be a finite number")
        if node.tag == _INT and number is not None:
            return
        if node.tag == _FLOAT and number is not None and number.is_integer():
            return
        if node.tag == _STR and re.fullmatch(r"\s*[+-]?\d+(_\d+)*\s*", node.value):
            return
        self.fail(node, path, f"must be an integer{also}")

    def check_bool(self, node: yaml.Node, path: str, also: str) -> None:
        if not (isinstance(node, yaml.ScalarNode) and node.tag in (_BOOL, _STR)
                and node.value in ("true", "false")):
            self.fail(node, path, f"must be true or false{also}")

    def check_str(self, node: yaml.Node, path: str, also: str) -> None:
        if not isinstance(node, yaml.ScalarNode) or node.tag != _STR:
            quote = (f" (to give the text {cut(node.value)} as a string, quote it)"
                     if isinstance(node, yaml.ScalarNode) and node.value else "")
            self.fail(node, path, f"must be a string{also}{quote}")
        if len(node.value) > MAX_STRING_LENGTH:
            self.fail(node, path, f"must be at most {MAX_STRING_LENGTH} characters (it has "
                      f"{len(node.value)})")
        control = next((c for c in node.value if unicodedata.category(c) == "Cc"), None)
        if control is not None:
            self.fail(node, path, f"must not contain control characters (it holds "
                      f"{one_line(control, escape=True)})")

    # --- sequences

    def check_length(self, node: yaml.Node, path: str) -> None:
        if len(node.value) > MAX_LIST_LENGTH:
            self.fail(node, path, f"must have at most {MAX_LIST_LENGTH} items (it has "
                      f"{len(node.value)})")

    def check_vector(self, node: yaml.Node, path: str, sizes: frozenset[int] | None,
                     also: str) -> None:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, path, f"must be {expected(np.ndarray, sizes)}{also}")
        self.check_length(node, path)
        for i, item in enumerate(node.value):
            self.check_float(item, f"{path}[{i}]")
        if sizes and len(node.value) not in sizes:
            self.fail(node, path, f"must be {_count(sizes)} numbers (it has {len(node.value)})")

    def check_list(self, node: yaml.Node, item_schema: object, path: str, also: str) -> None:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, path, f"must be a list (a YAML sequence){also}")
        self.check_length(node, path)
        allow_missing = self.allow_missing
        if self.whole_items:
            self.allow_missing = False
        try:
            for i, item in enumerate(node.value):
                self.check(item, item_schema, f"{path}[{i}]")
        finally:
            self.allow_missing = allow_missing

    # --- mappings

    def key(self, key_node: yaml.Node, path: str) -> str:
        """The string a mapping key holds; ConfigError if it is anything else."""
        if isinstance(key_node, yaml.ScalarNode):
            if key_node.tag == _MERGE:
                self.fail(key_node, _join(path, "<<"), "merge keys are not supported; write "
                          "the keys out, or alias a whole value (key: *anchor)", value=False)
            if key_node.tag in (_STR, _VALUE):
                return key_node.value
        self.fail(key_node, _join(path, self.shown(key_node)), "a key must be a string",
                  value=False)

    def items(self, node: yaml.MappingNode, path: str) -> list[tuple[str, yaml.Node, yaml.Node]]:
        """(key, key node, value node) of a mapping; ConfigError on a key given twice."""
        lines: dict[str, int] = {}
        items = []
        for key_node, value_node in node.value:
            key = self.key(key_node, path)
            if key in lines:
                self.fail(key_node, _join(path, cut(key)), f"given twice (lines {lines[key]} "
                          f"and {line(key_node)})", value=False)
            lines[key] = line(key_node)
            items.append((key, key_node, value_node))
        return items

    def check_struct(self, node: yaml.Node, schema: type, path: str, also: str = "") -> None:
        fields = fields_of(schema)
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, path, f"must be {expected(schema)}{also}")
        bound = not dc.is_dataclass(schema)
        given = set()
        for key, key_node, value_node in self.items(node, path):
            given.add(key)
            if key not in fields:
                if not path and key.startswith("_"):  # Drake ignores these root keys
                    self.check_plain(value_node, key)
                    continue
                self.fail(key_node, _join(path, cut(key)), f"unknown key; allowed keys: "
                          f"{', '.join(fields) or '(none)'}{also}", value=False)
            kind = fields[key]
            sizes = _vector_sizes(schema, key) if bound and _uses_vector(kind) else None
            self.check(value_node, kind, _join(path, key), sizes)
        missing = [name for name, kind in fields.items()
                   if name not in given and optional_of(kind) is None
                   and not keeps_default(schema, name)]
        self.kept_defaults |= any(name not in given and keeps_default(schema, name)
                                  for name in fields)
        if missing and not self.allow_missing:
            more = f" (also missing: {', '.join(missing[1:])})" if missing[1:] else ""
            self.fail(node, _join(path, missing[0]), f"missing{more}{self.missing_hint}",
                      value=False)

    def check_dict(self, node: yaml.Node, value_schema: object, path: str, also: str) -> None:
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, path, f"must be a mapping{also}")
        for key, _, value_node in self.items(node, path):
            self.check(value_node, value_schema, _join(path, key))

    # --- unions

    def check_union(self, node: yaml.Node, schema: object, path: str,
                    sizes: frozenset[int] | None) -> None:
        tags = _union_tags(schema)
        members = typing.get_args(schema)
        if not _own_tag_is_standard(node):
            self.check_union_tag(node, tags, path)
            self.check(node, tags[node.tag], path, tagged=True)
            return
        first = members[0]
        alternatives = f", or a mapping tagged one of {', '.join(tags)}" if tags else ""
        if isinstance(node, yaml.ScalarNode):
            own = _SCALAR_TAGS.get(node.tag)
            if own is type(None) and own in members:
                return
            if own in members and own is not type(None):
                self.check(node, own, path)
                return
            if first in _PRIMITIVES:
                self.check(node, first, path, sizes, alternatives)
                return
            self.fail(node, path, f"must be {expected(schema, sizes)}")
        if isinstance(node, yaml.MappingNode) and fields_of(first) is not None:
            note = (f" (an untagged mapping here is read as {_tag_name(first)}; the tags are "
                    f"{', '.join(tags)})")
            self.check_struct(node, first, path, note)
        elif isinstance(node, yaml.SequenceNode) and (
                first is np.ndarray or typing.get_origin(first) in (list, typing.List)):  # noqa: UP006
            self.check(node, first, path, sizes, alternatives)
        else:
            self.fail(node, path, f"must be {expected(schema, sizes)}")

    def check_union_tag(self, node: yaml.Node, tags: dict[str, object], path: str) -> None:
        tag = _tag_text(node.tag)
        if node.tag not in tags:
            allowed = f"allowed tags: {', '.join(tags)}" if tags else "this field takes no tag"
            self.fail(node, path, f"tag not allowed here; {allowed}", tag)
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, path, f"the tag must be followed by a mapping ({tag} {{...}}, or "
                      f"{tag} {{}} when it has no keys)")

    # --- private root keys

    def check_plain(self, node: yaml.Node, path: str, seen: set[int] | None = None) -> None:
        """A value Drake reads and drops (a root key starting with ``_``): only plain YAML data
        and tagged mappings (templates to alias), so that reading it cannot fail."""
        seen = set() if seen is None else seen
        if id(node) in seen:
            return
        seen.add(id(node))
        if isinstance(node, yaml.ScalarNode):
            construct = _CONSTRUCTOR.yaml_constructors.get(node.tag)
            if node.tag not in _PLAIN_SCALAR_TAGS or construct is None:
                self.fail(node, path, "tag not allowed here", _tag_text(node.tag))
            try:
                construct(_CONSTRUCTOR, node)
            except Exception:
                self.fail(node, path, f"not a valid {_tag_text(node.tag)}")
            return
        if isinstance(node, yaml.SequenceNode):
            if node.tag != SEQ:
                self.fail(node, path, "tag not allowed here", _tag_text(node.tag))
            for i, item in enumerate(node.value):
                self.check_plain(item, f"{path}[{i}]", seen)
            return
        if node.tag != MAP and not re.fullmatch(r"![A-Za-z_][\w.]*", node.tag):
            self.fail(node, path, "tag not allowed here", _tag_text(node.tag))
        for key, _, value_node in self.items(node, path):
            self.check_plain(value_node, _join(path, cut(key)), seen)


__all__ = [
    "MAP",
    "SEQ",
    "MAX_LIST_LENGTH",
    "MAX_STRING_LENGTH",
    "Walk",
    "expected",
    "is_null",
    "line",
]
