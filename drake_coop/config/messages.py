"""How a value is worded in a one-line error message: :func:`one_line` (whitespace collapsed, or
non-printable characters escaped; an exception as ``Type: message``), :func:`show` (a Python value:
plain numbers, strings quoted, cut to about :data:`SHOWN_LENGTH` characters) and :func:`cut`
(a text cut to length with an ellipsis)."""

import numpy as np

#: How many characters of a value a message shows.
SHOWN_LENGTH = 40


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


def cut(text: str, limit: int = SHOWN_LENGTH) -> str:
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
        return f"{cut(text)} ({len(value)} characters)"
    return cut(text)


__all__ = [
    "SHOWN_LENGTH",
    "cut",
    "one_line",
    "show",
]
