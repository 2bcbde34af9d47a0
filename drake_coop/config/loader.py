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
``pydrake.common.yaml.yaml_load_typed`` reads; :class:`~drake_coop.config.schema.Walk`) and stops
at the first problem, in document order:

- YAML syntax (tabs included): the line, column and PyYAML's problem; one document, whose root is
  a mapping;
- tags: only a tag that selects a member of a ``Union`` at that place (``controller:
  !HeckCascade``, ``rotation: !Rpy``), and the standard tags of the node's own kind (``!!float 1``,
  ``!!str``, ``!!map``, ``!!seq``); anything else (``!!python/...``, ``!Foo``) is refused with the
  tags the field allows;
- keys: unknown, missing (every key must be given, as ``allow_schema_with_no_yaml=False``;
  ``Optional`` fields and those marked :data:`~drake_coop.config.schema.KEEPS_DEFAULT` may be
  left out; with ``allow_missing``, as for a plant file, any key may
  be left out and keeps its default), given twice, not a string; merge keys (``<<``) are refused,
  anchors and aliases of whole values are read as PyYAML reads them (a problem in an aliased
  value is reported at the anchor's line), and root keys starting with ``_`` are ignored, as
  Drake does (a place for anchors; their values must still be plain YAML);
- values, by the schema's type: numbers as Drake converts them (a YAML int or float, or a string
  ``float()`` accepts, never a bool) and always finite; ``true``/``false`` for a bool; strings of
  at most :data:`~drake_coop.config.schema.MAX_STRING_LENGTH` characters without control
  characters; lists of at most :data:`~drake_coop.config.schema.MAX_LIST_LENGTH` items; NumPy
  vectors as lists of numbers of the size Drake's bound struct takes; ``Optional`` (null), nested
  dataclasses and bound structs (mappings), ``Union`` (the tag selects; untagged is the first
  member, as Drake does).

Once the walk passes, Drake's own ``yaml_load_typed`` builds the object, so the result is exactly
what Drake builds (should Drake still refuse, its message is wrapped, one line, with the source).
:mod:`drake_coop.config.messages` words values for such messages (plain numbers, cut to length).
"""

import stat
from pathlib import Path

import yaml
from pydrake.common.yaml import yaml_load_typed

from drake_coop.config.messages import cut, one_line
from drake_coop.config.schema import MAP, Walk, expected, is_null, line
from drake_coop.errors import ConfigError

#: The largest configuration file read (bytes).
MAX_FILE_BYTES = 1 << 20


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
                raise ConfigError(f"{source} line {line(document)}: a second YAML document; "
                                  f"the file must hold exactly one (remove the ---)")
    except ConfigError:
        raise
    except yaml.YAMLError as error:
        raise ConfigError(one_line(_syntax_message(error, text, source), escape=True)) from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None
    except Exception as error:  # PyYAML failing on input it should have refused
        raise ConfigError(one_line(f"{source}: invalid YAML ({type(error).__name__}: "
                                   f"{cut(' '.join(str(error).split()), 200)})",
                                   escape=True)) from None
    if not documents or (is_null(documents[0]) and not documents[0].value):
        raise ConfigError(f"{source}: no YAML content (the text is empty or only comments)")
    return documents[0]


def compose(text: str, source: str = "scenario") -> yaml.Node:
    """The one YAML document of ``text`` as PyYAML's node tree; a one-line ConfigError naming
    ``source`` for a syntax error, a second document or no content."""
    return _compose(text, source)


def load_typed(text: str, schema: type, source: str = "scenario",
               allow_missing: bool = False, defaults: object = None,
               whole_items: bool = False, missing_hint: str = "") -> object:
    """Parse ``text`` strictly against ``schema`` and return the object Drake's
    ``yaml_load_typed`` builds from it (``allow_schema_with_no_yaml=allow_missing``: with
    ``allow_missing`` a key left out keeps its default, or its value in ``defaults``, an object
    of ``schema`` the text is read into: mappings merge into it, a list replaces its list, a
    tag other than its own starts from that type's defaults); every problem is a one-line
    :class:`ConfigError` naming ``source``, the line, the dotted path and what is allowed (see
    the module docstring). ``whole_items``: with ``allow_missing``, every item of a list still
    states every key (a list's items are not merged into anything). ``missing_hint`` is added
    to the refusal of a missing key."""
    source = one_line(str(source), escape=True)
    size = len(text.encode("utf-8", "surrogatepass"))
    if size > MAX_FILE_BYTES:
        raise ConfigError(f"{source}: {_size_text(size)}; at most {MAX_FILE_BYTES >> 20} MiB")
    root = _compose(text, source)
    walk = Walk(text, source, allow_missing, whole_items, missing_hint)
    if not isinstance(root, yaml.MappingNode) or root.tag != MAP:
        untagged = " (and no tag)" if isinstance(root, yaml.MappingNode) else ""
        walk.fail(root, "the root", f"must be {expected(schema)}{untagged}")
    walk.check(root, schema, "")
    try:
        return yaml_load_typed(schema=schema, data=text, defaults=defaults,
                               allow_schema_with_no_yaml=allow_missing or walk.kept_defaults)
    except Exception as error:
        detail = cut(" ".join(str(error).split()), 300)
        raise ConfigError(one_line(f"{source}: {type(error).__name__}: {detail}",
                                   escape=True)) from error


__all__ = [
    "MAX_FILE_BYTES",
    "compose",
    "load_typed",
    "read_config_text",
]
