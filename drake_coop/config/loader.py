"""Reading a configuration file strictly: every bad input is one line that names the field.

The contract (the CLI prints the message and exits 2, no traceback): anything wrong with a
scenario or plant file raises :class:`~drake_coop.errors.ConfigError` whose message is ONE line
naming where the problem is and what is allowed::

    SOURCE line N: DOTTED.PATH = VALUE: what is allowed
    SOURCE line N: DOTTED.PATH: what is wrong           (where no value applies)
    PATH: what is wrong with the file itself

e.g. ``s.yaml line 42: controller.motion.kp[1] = fast: must be a number``. VALUE is the text as
written in the file (never ``np.float64(...)``), cut to about 40 characters.

:func:`read_config_text` checks the file itself (it exists, is a regular file of at most
:data:`MAX_FILE_BYTES`, is UTF-8, is not empty). :func:`load_typed` then walks PyYAML's composed
node tree against the schema (the dataclasses and Drake's bound structs that
``pydrake.common.yaml.yaml_load_typed`` reads) and stops at the first problem, in document order:

- YAML syntax (tabs included): the line, column and PyYAML's problem; one document, whose root is
  a mapping;
- tags: only a tag that selects a member of a ``Union`` at that place (``controller:
  !HeckCascade``, ``rotation: !Rpy``), and the standard tags of the node's own kind (``!!float 1``,
  ``!!str``, ``!!map``, ``!!seq``); anything else (``!!python/...``, ``!Foo``) is refused with the
  tags the field allows;
- keys: unknown, missing (every key must be given, as ``allow_schema_with_no_yaml=False``;
  ``Optional`` fields may be left out; with ``allow_missing``, as for a plant file, any key may
  be left out and keeps its default), given twice, not a string; merge keys (``<<``) are refused,
  anchors and aliases of whole values are read as PyYAML reads them (a problem in an aliased
  value is reported at the anchor's line), and root keys starting with ``_`` are ignored, as
  Drake does (a place for anchors; their values must still be plain YAML);
- values, by the schema's type: numbers as Drake converts them (a YAML int or float, or a string
  ``float()`` accepts, never a bool) and always finite; ``true``/``false`` for a bool; strings of
  at most :data:`MAX_STRING_LENGTH` characters without control characters; lists of at most
  :data:`MAX_LIST_LENGTH` items; NumPy vectors as lists of numbers of the size Drake's bound struct
  takes; ``Optional`` (null), nested dataclasses and bound structs (mappings), ``Union`` (the tag
  selects; untagged is the first member, as Drake does).

Once the walk passes, Drake's own ``yaml_load_typed`` builds the object, so the result is exactly
what Drake builds (should Drake still refuse, its message is wrapped, one line, with the source).
:func:`show` formats a Python value for such messages (plain numbers, cut to length).
"""

import collections.abc
import dataclasses as dc
import functools
import math
import re
import stat
import types
import typing
import unicodedata
from pathlib import Path

import numpy as np
import yaml
from pydrake.common import pretty_class_name
from pydrake.common.yaml import yaml_load_typed

from drake_coop.errors import ConfigError

#: The largest configuration file read (bytes).
MAX_FILE_BYTES = 1 << 20
#: The longest string value (characters); Drake's bound strings are not meant for more.
MAX_STRING_LENGTH = 200
#: The most items in a list or vector.
MAX_LIST_LENGTH = 1000
#: How many characters of a value a message shows.
SHOWN_LENGTH = 40

_YAML = "tag:yaml.org,2002:"
_NULL, _BOOL, _INT, _FLOAT, _STR = (_YAML + kind
                                    for kind in ("null", "bool", "int", "float", "str"))
_MAP, _SEQ, _MERGE, _VALUE = (_YAML + kind for kind in ("map", "seq", "merge", "value"))
#: The tags PyYAML gives plain scalars it reads as something else than data (``=``, ``<<``,
#: dates): not a tag the user wrote, so a value of the wrong type rather than a refused tag.
_IMPLICIT_ONLY = {_VALUE, _MERGE, _YAML + "timestamp"}
_PLAIN_SCALAR_TAGS = {_NULL, _BOOL, _INT, _FLOAT, _STR, _YAML + "timestamp"}
_SCALAR_TAGS = {_NULL: type(None), _BOOL: bool, _INT: int, _FLOAT: float, _STR: str}
_PRIMITIVES = (bool, int, float, str, Path)
_CONSTRUCTOR = yaml.constructor.SafeConstructor()


# ---------------------------------------------------------------------------------------------
# Formatting values for messages


def one_line(text: str | BaseException, escape: bool = False) -> str:
    """``text`` as one line of a message: its runs of whitespace (newlines, tabs, spaces) as one
    space, an exception as ``Type: message``; with ``escape``, every non-printable character
    (newlines, tabs, ...) escaped instead and the rest kept as it is (a value as written)."""
    if isinstance(text, BaseException):
        text = f"{type(text).__name__}: {text}"
    if escape:
        return "".join(c if c.isprintable() else c.encode("unicode_escape").decode("ascii")
                       for c in text)
    return " ".join(text.split())


def _cut(text: str, limit: int = SHOWN_LENGTH) -> str:
    return text if len(text) <= limit else text[:limit - 1] + "…"


def _plain(value: object) -> object:
    """``value`` with NumPy scalars and arrays (also inside lists, tuples, dicts) made Python."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    if isinstance(value, list | tuple):
        return type(value)(_plain(item) for item in value)
    if isinstance(value, dict):
        return {key: _plain(item) for key, item in value.items()}
    return value


def show(value: object) -> str:
    """``value`` for a one-line message: ``-700.0`` and ``[700.0, 700.0]`` for NumPy values,
    strings quoted, anything longer than about 40 characters cut with an ellipsis (a cut string
    says how long it is). Use it instead of ``{value!r}``."""
    text = one_line(repr(_plain(value)), escape=True)
    if len(text) <= SHOWN_LENGTH:
        return text
    if isinstance(value, str):
        return f"{_cut(text)} ({len(value)} characters)"
    return _cut(text)


# ---------------------------------------------------------------------------------------------
# The file itself


def _size_text(size: int) -> str:
    return f"{size / 1e6:.1f} MB" if size >= 2_000_000 else f"{size} bytes"


def _is_blank(text: str) -> bool:
    """True if ``text`` holds nothing but whitespace and comments."""
    return all(not line.strip() or line.lstrip().startswith("#") for line in text.splitlines())


def _empty_message(name: str, what: str) -> str:
    hint = " (drake-coop config prints a full one)" if what == "scenario" else ""
    return one_line(f"{name}: the {what} file is empty{hint}", escape=True)


def _decode(data: bytes, name: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        line = data.count(b"\n", 0, error.start) + 1
        raise ConfigError(one_line(
            f"{name} line {line}: not UTF-8 text (byte 0x{data[error.start]:02x} at offset "
            f"{error.start}); save the file as UTF-8", escape=True)) from None


def read_config_text(path: str | Path, what: str = "scenario") -> str:
    """The text of the configuration file at ``path``, refused with a one-line
    :class:`ConfigError` naming ``path`` if it is missing, a directory or other non-regular file,
    larger than :data:`MAX_FILE_BYTES`, not UTF-8 (the byte offset and line are named) or empty
    (only whitespace and comments). ``what`` names the kind of file in messages."""
    path = Path(path)
    name = one_line(str(path), escape=True)
    try:
        info = path.stat()
    except (FileNotFoundError, NotADirectoryError):
        raise ConfigError(f"{name}: no such file") from None
    except OSError as error:
        raise ConfigError(f"{name}: cannot be read ({error.strerror})") from None
    if stat.S_ISDIR(info.st_mode):
        raise ConfigError(f"{name}: is a directory, not a {what} file")
    if not stat.S_ISREG(info.st_mode):
        raise ConfigError(f"{name}: not a regular file (a {what} file must be one)")
    too_large = f"; a {what} file is at most {MAX_FILE_BYTES >> 20} MiB"
    if info.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"{name}: {_size_text(info.st_size)}{too_large}")
    try:
        with path.open("rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise ConfigError(f"{name}: cannot be read ({error.strerror})") from None
    if len(data) > MAX_FILE_BYTES:
        raise ConfigError(f"{name}: more than {MAX_FILE_BYTES} bytes{too_large}")
    text = _decode(data, name).removeprefix("\ufeff")
    if _is_blank(text):
        raise ConfigError(_empty_message(name, what))
    return text


# ---------------------------------------------------------------------------------------------
# The schema's types, as Drake's yaml reads them


def _is_union(schema: object) -> bool:
    return typing.get_origin(schema) in (typing.Union, types.UnionType)


def _optional_of(schema: object) -> object | None:
    """T if ``schema`` is ``Optional[T]`` (as Drake decides it), else None."""
    args = typing.get_args(schema)
    if _is_union(schema) and len(args) == 2 and args[1] is type(None):
        return args[0]
    return None


def _fields(schema: type) -> dict[str, object] | None:
    """Field name -> type of a dataclass or of a bound struct with ``__fields__``, else None."""
    if dc.is_dataclass(schema):
        return {field.name: field.type for field in dc.fields(schema)}
    fields = getattr(schema, "__fields__", None)
    if isinstance(schema, type) and isinstance(fields, tuple):
        return {field.name: field.type for field in fields}
    return None


def _tag_name(schema: object) -> str:
    """The YAML tag that selects ``schema`` in a Union (Drake: its pretty name, no template)."""
    return "!" + pretty_class_name(schema).split("[", 1)[0]


def _union_tags(schema: object) -> dict[str, object]:
    """Tag -> member, for the members of a Union that a tag may select (structs)."""
    tags = {}
    for member in typing.get_args(schema):
        if isinstance(member, type) and _fields(member) is not None:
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


def _expected(schema: object, sizes: frozenset[int] | None = None) -> str:
    """What a value of ``schema`` must be, for messages ("a number", "a list of 3 numbers")."""
    inner = _optional_of(schema)
    if inner is not None:
        return f"{_expected(inner, sizes)}, or null"
    if _is_union(schema):
        first = typing.get_args(schema)[0]
        tags = ", ".join(_union_tags(schema))
        tagged = f"a mapping tagged one of {tags}"
        return tagged if _fields(first) is not None else f"{_expected(first, sizes)}, or {tagged}"
    words = {float: "a number", int: "an integer", bool: "true or false", str: "a string",
             Path: "a string (a path)"}
    if schema in words:
        return words[schema]
    if schema is np.ndarray:
        return f"a list of {_count(sizes)} numbers" if sizes else "a list of numbers"
    if typing.get_origin(schema) in (list, typing.List):  # noqa: UP006
        return "a list"
    fields = _fields(schema) if isinstance(schema, type) else None
    if fields is not None:
        return f"a mapping with keys {', '.join(fields) or '(none)'}"
    return "a mapping"


# ---------------------------------------------------------------------------------------------
# The walk over the node tree


def _tag_text(tag: str) -> str:
    return "!!" + tag[len(_YAML):] if tag.startswith(_YAML) else tag


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _line(node: yaml.Node) -> int:
    return node.start_mark.line + 1


def _is_null(node: yaml.Node) -> bool:
    return isinstance(node, yaml.ScalarNode) and node.tag == _NULL


def _own_tag_is_standard(node: yaml.Node) -> bool:
    """True if ``node``'s tag is one of its kind's standard tags (or none was written)."""
    if isinstance(node, yaml.MappingNode):
        return node.tag == _MAP
    if isinstance(node, yaml.SequenceNode):
        return node.tag == _SEQ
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


class _Walk:
    """One check of one document against one schema; raises ConfigError at the first problem."""

    def __init__(self, text: str, source: str, allow_missing: bool = False):
        self.text = text
        self.source = source
        self.allow_missing = allow_missing
        self.passed: set[tuple] = set()  # check() arguments already passed (aliases)

    # --- messages

    def shown(self, node: yaml.Node) -> str:
        """The node's text as written in the file (tag included), on one line, cut; a block
        mapping or list (spread over lines) is only named."""
        if isinstance(node, yaml.CollectionNode) and not node.flow_style:
            return "(a mapping)" if isinstance(node, yaml.MappingNode) else "(a list)"
        raw = self.text[node.start_mark.index:node.end_mark.index][:4 * SHOWN_LENGTH]
        return _cut(one_line(" ".join(raw.split()), escape=True)) or "(empty)"

    def fail(self, node: yaml.Node, path: str, detail: str, value: bool | str = True
             ) -> typing.NoReturn:
        """Raise the one-line ConfigError: ``value`` True shows the node's text, a string shows
        that string, False shows no value."""
        shown = self.shown(node) if value is True else value
        where = f"{path} = {shown}" if shown else path
        raise ConfigError(one_line(f"{self.source} line {_line(node)}: {where}: {detail}",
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
        inner = _optional_of(schema)
        if inner is not None:
            if not _is_null(node):
                self.check(node, inner, path, sizes, ", or null" + also)
        elif _is_union(schema):
            self.check_union(node, schema, path, sizes)
        else:
            if not tagged and not _own_tag_is_standard(node):
                self.fail(node, path, f"tag not allowed here (this field takes no tag; it must "
                          f"be {_expected(schema, sizes)})", _tag_text(node.tag))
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
        elif isinstance(schema, type) and _fields(schema) is not None:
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
            quote = (f" (to give the text {_cut(node.value)} as a string, quote it)"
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
            self.fail(node, path, f"must be {_expected(np.ndarray, sizes)}{also}")
        self.check_length(node, path)
        for i, item in enumerate(node.value):
            self.check_float(item, f"{path}[{i}]")
        if sizes and len(node.value) not in sizes:
            self.fail(node, path, f"must be {_count(sizes)} numbers (it has {len(node.value)})")

    def check_list(self, node: yaml.Node, item_schema: object, path: str, also: str) -> None:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, path, f"must be a list (a YAML sequence){also}")
        self.check_length(node, path)
        for i, item in enumerate(node.value):
            self.check(item, item_schema, f"{path}[{i}]")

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
                self.fail(key_node, _join(path, _cut(key)), f"given twice (lines {lines[key]} "
                          f"and {_line(key_node)})", value=False)
            lines[key] = _line(key_node)
            items.append((key, key_node, value_node))
        return items

    def check_struct(self, node: yaml.Node, schema: type, path: str, also: str = "") -> None:
        fields = _fields(schema)
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, path, f"must be {_expected(schema)}{also}")
        bound = not dc.is_dataclass(schema)
        given = set()
        for key, key_node, value_node in self.items(node, path):
            given.add(key)
            if key not in fields:
                if not path and key.startswith("_"):  # Drake ignores these root keys
                    self.check_plain(value_node, key)
                    continue
                self.fail(key_node, _join(path, _cut(key)), f"unknown key; allowed keys: "
                          f"{', '.join(fields) or '(none)'}{also}", value=False)
            kind = fields[key]
            sizes = _vector_sizes(schema, key) if bound and _uses_vector(kind) else None
            self.check(value_node, kind, _join(path, key), sizes)
        missing = [name for name, kind in fields.items()
                   if name not in given and _optional_of(kind) is None]
        if missing and not self.allow_missing:
            more = f" (also missing: {', '.join(missing[1:])})" if missing[1:] else ""
            self.fail(node, _join(path, missing[0]), f"missing{more}", value=False)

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
            self.fail(node, path, f"must be {_expected(schema, sizes)}")
        if isinstance(node, yaml.MappingNode) and _fields(first) is not None:
            note = (f" (an untagged mapping here is read as {_tag_name(first)}; the tags are "
                    f"{', '.join(tags)})")
            self.check_struct(node, first, path, note)
        elif isinstance(node, yaml.SequenceNode) and (
                first is np.ndarray or typing.get_origin(first) in (list, typing.List)):  # noqa: UP006
            self.check(node, first, path, sizes, alternatives)
        else:
            self.fail(node, path, f"must be {_expected(schema, sizes)}")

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
            if node.tag != _SEQ:
                self.fail(node, path, "tag not allowed here", _tag_text(node.tag))
            for i, item in enumerate(node.value):
                self.check_plain(item, f"{path}[{i}]", seen)
            return
        if node.tag != _MAP and not re.fullmatch(r"![A-Za-z_][\w.]*", node.tag):
            self.fail(node, path, "tag not allowed here", _tag_text(node.tag))
        for key, _, value_node in self.items(node, path):
            self.check_plain(value_node, _join(path, _cut(key)), seen)


# ---------------------------------------------------------------------------------------------
# Loading


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader; only its scanner, parser and composer are used here."""


def _syntax_message(error: yaml.YAMLError, text: str, source: str) -> str:
    """One line for a PyYAML error: where, and PyYAML's problem (no context dump)."""
    if isinstance(error, yaml.reader.ReaderError):
        line = text.count("\n", 0, error.position) + 1
        character = (f"U+{error.character:04X}" if isinstance(error.character, int)
                     else repr(error.character))
        return f"{source} line {line}: character {character} is not allowed in a YAML file"
    if isinstance(error, yaml.MarkedYAMLError):
        mark = error.problem_mark or error.context_mark
        where = f" line {mark.line + 1} column {mark.column + 1}" if mark else ""
        problem = error.problem or error.context or "malformed"
        context = f" ({error.context})" if error.context and error.problem else ""
        if error.context_mark and error.problem_mark and not error.context.startswith("while"):
            # e.g. "found duplicate anchor 'a'; first occurrence" ... "second occurrence"
            problem = (f"{error.context} (line {error.context_mark.line + 1}), {error.problem} "
                       f"(line {error.problem_mark.line + 1})")
            context = ""
        hint = "; indent with spaces, not tabs" if "\\t" in problem else ""
        return f"{source}{where}: invalid YAML: {problem}{context}{hint}"
    return f"{source}: invalid YAML: {' '.join(str(error).split())}"


def _compose(text: str, source: str) -> yaml.Node:
    """The one document of ``text`` as PyYAML's node tree; ConfigError otherwise."""
    documents = []
    try:
        for document in yaml.compose_all(text, Loader=_Loader):
            documents.append(document)
            if len(documents) > 1:
                raise ConfigError(f"{source} line {_line(document)}: a second YAML document; "
                                  f"the file must hold exactly one (remove the ---)")
    except ConfigError:
        raise
    except yaml.YAMLError as error:
        raise ConfigError(one_line(_syntax_message(error, text, source), escape=True)) from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None
    except Exception as error:  # PyYAML failing on input it should have refused
        raise ConfigError(one_line(f"{source}: invalid YAML ({type(error).__name__}: "
                                   f"{_cut(' '.join(str(error).split()), 200)})",
                                   escape=True)) from None
    if not documents or (_is_null(documents[0]) and not documents[0].value):
        raise ConfigError(f"{source}: no YAML content (the text is empty or only comments)")
    return documents[0]


def load_typed(text: str, schema: type, source: str = "scenario",
               allow_missing: bool = False) -> object:
    """Parse ``text`` strictly against ``schema`` and return the object Drake's
    ``yaml_load_typed`` builds from it (``allow_schema_with_no_yaml=allow_missing``: with
    ``allow_missing`` a key left out keeps its default); every problem is a one-line
    :class:`ConfigError` naming ``source``, the line, the dotted path and what is allowed (see
    the module docstring)."""
    source = one_line(str(source), escape=True)
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {_size_text(size)}; at most {MAX_FILE_BYTES >> 20} MiB")
    root = _compose(text, source)
    walk = _Walk(text, source, allow_missing)
    if not isinstance(root, yaml.MappingNode) or root.tag != _MAP:
        untagged = " (and no tag)" if isinstance(root, yaml.MappingNode) else ""
        walk.fail(root, "the root", f"must be {_expected(schema)}{untagged}")
    walk.check(root, schema, "")
    try:
        return yaml_load_typed(schema=schema, data=text,
                               allow_schema_with_no_yaml=allow_missing)
    except Exception as error:
        detail = _cut(" ".join(str(error).split()), 300)
        raise ConfigError(one_line(f"{source}: {type(error).__name__}: {detail}",
                                   escape=True)) from error


__all__ = [
    "MAX_FILE_BYTES",
    "MAX_LIST_LENGTH",
    "MAX_STRING_LENGTH",
    "load_typed",
    "read_config_text",
    "show",
]
