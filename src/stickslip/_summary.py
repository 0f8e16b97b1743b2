"""Concise ``repr`` for results: one summary line, not the data.

A result's arrays are shown by shape and type (``float64[2000]``), numbers to four significant
figures, nested results by their class (and name), long strings and collections by their size.
The line stays under :data:`MAX_REPR` characters; the data are in the fields.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from typing import Any

__all__ = ["MAX_REPR", "short", "summary_repr"]

#: The longest line :func:`summary_repr` returns.
MAX_REPR = 240


def _number(v: float) -> str:
    if not math.isfinite(v):
        return repr(v)
    if v == int(v) and abs(v) < 1e9:
        return str(int(v))
    return f"{v:.5g}"


def short(value: Any, *, nested: bool = False) -> str:
    """``value`` in a few characters (see the module docstring).

    Examples
    --------
    >>> import numpy as np
    >>> short(np.zeros((3, 2000)))
    'float64[3x2000]'
    >>> short(0.123456789), short("a" * 50), short(list(range(10)))
    ('0.12346', "'aaaaaaaaaaaaaaaaaaaaaaaaaaaaa...'", '[10 items]')
    """
    shape = getattr(value, "shape", None)
    if shape is not None and hasattr(value, "dtype"):  # numpy, without importing it here
        if shape == ():
            return short(value.item())
        if len(shape) == 1 and shape[0] <= 3 and value.dtype.kind in "biufc":
            return "[" + ", ".join(short(x) for x in value.tolist()) + "]"
        return f"{value.dtype}[{'x'.join(str(n) for n in shape)}]"
    if value is None or isinstance(value, bool):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return _number(value)
    if isinstance(value, complex):
        sign = "+" if value.imag >= 0 else "-"
        return f"({_number(value.real)}{sign}{_number(abs(value.imag))}j)"
    if isinstance(value, str):
        return repr(value) if len(value) <= 32 else repr(value[:29] + "...")
    if isinstance(value, Mapping):
        n = len(value)
        return "{}" if not n else f"{{{n} {'key' if n == 1 else 'keys'}}}"
    if isinstance(value, Sequence):
        brackets = "()" if isinstance(value, tuple) else "[]"
        if len(value) <= 3 and not nested:
            inner = ", ".join(short(x, nested=True) for x in value)
            if len(value) == 1 and isinstance(value, tuple):
                inner += ","
            if len(inner) <= 60:
                return brackets[0] + inner + brackets[1]
        n = len(value)
        return f"{brackets[0]}{n} {'item' if n == 1 else 'items'}{brackets[1]}"
    text = repr(value)
    if len(text) <= 64 and "\n" not in text:
        return text
    name = getattr(value, "name", None)
    cls = type(value).__name__
    return f"{cls}({name!r})" if isinstance(name, str) and name else f"{cls}(...)"


def summary_repr(obj: Any, fields: Sequence[str] | None = None) -> str:
    """``Class(field=value, ...)`` on one line, values by :func:`short`.

    Parameters
    ----------
    obj
        A dataclass instance.
    fields
        The fields to show, in order (default: every field shown by the dataclass repr).

    Returns
    -------
    str
        At most :data:`MAX_REPR` characters; fields that do not fit are left out (``...``).
    """
    if fields is None:
        fields = [f.name for f in dataclasses.fields(obj) if f.repr]
    parts = [f"{name}={short(getattr(obj, name))}" for name in fields]
    head = type(obj).__name__ + "("
    out = head + ", ".join(parts) + ")"
    while len(out) > MAX_REPR and parts:
        parts.pop()
        out = head + ", ".join([*parts, "..."]) + ")"
    return out
