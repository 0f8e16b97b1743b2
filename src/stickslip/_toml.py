"""TOML output: every key and string escaped by tomli-w, arrays kept compact.

stickslip's files (models, devices) are meant to be read and edited by people, so arrays of
numbers and strings stay on one line (``poles = [[-0.12, 2.85], [-0.12, -2.85], -11.938]``)
where tomli-w would put each number on a line of its own. Everything that needs escaping (keys,
strings: a name with a newline, quotes, backslashes, control characters or any unicode) is
written by tomli-w, and the text is parsed back before it is returned, so a file stickslip
writes is a file it can read.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping, Sequence
from typing import Any

import tomli_w

__all__ = ["dumps", "format_key", "format_value"]


def _is_number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def _inline(v: Any) -> bool:
    """A scalar or a (nested) array of scalars: an array is written on one line."""
    if isinstance(v, list | tuple):
        return all(_inline(x) for x in v)
    return not isinstance(v, Mapping)


def format_key(key: str) -> str:
    """``key`` as a TOML key: bare when it may be, quoted and escaped by tomli-w otherwise."""
    text = tomli_w.dumps({key: 0})
    return text[: -len(" = 0\n")]


def format_value(v: Any) -> str:
    """A TOML value: arrays of scalars on one line, strings and the rest by tomli-w."""
    if _is_number(v):
        if isinstance(v, float) and not math.isfinite(v):
            return "nan" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return repr(float(v)) if isinstance(v, float) else str(int(v))
    if isinstance(v, list | tuple) and _inline(v):
        return "[" + ", ".join(format_value(x) for x in v) + "]"
    text = tomli_w.dumps({"v": v})
    return text[len("v = ") : -1]


def _comment(text: str) -> str:
    """``text`` on one comment line (TOML comments take no control characters but tab)."""
    return "".join(" " if (ord(c) < 32 and c != "\t") or ord(c) == 127 else c for c in text)


def _table_lines(name: str, table: Mapping[str, Any], *, array: bool = False) -> list[str]:
    out = [f"[[{name}]]" if array else f"[{name}]"]
    for k, v in table.items():
        if v is None or isinstance(v, Mapping):
            continue  # TOML has no null; nested tables are not written (as before)
        if isinstance(v, list | tuple) and v and all(isinstance(x, Mapping) for x in v):
            continue
        out.append(f"{format_key(k)} = {format_value(v)}")
    return [*out, ""]


def dumps(
    tables: Sequence[tuple[str, Mapping[str, Any] | Sequence[Mapping[str, Any]], str | None]],
    *,
    header: Sequence[str] = (),
) -> str:
    """A TOML document of top-level tables.

    Parameters
    ----------
    tables
        ``(name, table, comment)`` in the order they are written: ``table`` is a mapping
        (``[name]``) or a sequence of mappings (``[[name]]``, an array of tables); ``comment``
        (or ``None``) is a line written as ``# comment`` before the table. ``None`` values and
        nested mappings inside a table are left out.
    header
        Comment lines (without the ``#``) at the top of the file; an empty one is a blank
        line.

    Returns
    -------
    str
        The document; it has been parsed back with :mod:`tomllib` to check that it reads.

    Examples
    --------
    >>> print(dumps([("model", {"name": 'a "quoted"\\nname', "poles": [[-1.0, 2.0], -3.0]}, None)]))
    [model]
    name = "a \\"quoted\\"\\nname"
    poles = [[-1.0, 2.0], -3.0]
    <BLANKLINE>
    """
    lines = [f"# {_comment(h)}" if h else "" for h in header]
    for name, table, comment in tables:
        if comment:
            lines.append(f"# {_comment(comment)}")
        key = format_key(name)
        if isinstance(table, Mapping):
            lines += _table_lines(key, table)
        else:
            for t in table:
                lines += _table_lines(key, t, array=True)
    text = "\n".join(lines)
    tomllib.loads(text)  # a file stickslip writes is a file it reads
    return text
