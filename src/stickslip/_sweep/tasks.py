"""Tasks of the sweep engine: their ids, grids, canonical JSON, and the results of a run.

A task is a dict of JSON values; its ``task_id`` is a short hash of its content (or given).
:func:`grid` builds the Cartesian product of named axes. Results are normalized through JSON.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeAlias

from .._budget import TASK_BYTES, check_size
from .._errors import StickslipError
from .._summary import summary_repr

__all__ = [
    "ID_KEY",
    "SweepInterrupted",
    "SweepResult",
    "Task",
    "TaskFn",
    "grid",
    "task_id",
]

Task: TypeAlias = dict[str, Any]
TaskFn: TypeAlias = Callable[[Task], Mapping[str, Any]]

ID_KEY = "task_id"

# ---------------------------------------------------------------------------------------------
# Tasks


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


class _Canon:
    """Canonical JSON of task bodies (the task without its id), as :func:`_canonical` gives it,
    with every dict or list that many tasks share (such as a sweep's fixed context) encoded once
    (memoized by identity; the memo holds the object, so its id is not reused meanwhile)."""

    def __init__(self) -> None:
        self._memo: dict[int, tuple[Any, str]] = {}

    def body(self, task: Mapping[str, Any]) -> str:
        keys = [k for k in task if k != ID_KEY]
        if not all(isinstance(k, str) for k in keys):
            return _canonical({k: task[k] for k in keys})
        parts = [json.dumps(k) + ":" + self._value(task[k]) for k in sorted(keys)]
        return "{" + ",".join(parts) + "}"

    def _value(self, v: Any) -> str:
        if isinstance(v, dict | list):
            hit = self._memo.get(id(v))
            if hit is not None and hit[0] is v:
                return hit[1]
            text = _canonical(v)
            self._memo[id(v)] = (v, text)
            return text
        return _canonical(v)

    def task_id(self, task: Mapping[str, Any]) -> str:
        try:
            text = self.body(task)
        except (TypeError, ValueError) as exc:
            raise StickslipError(
                f"task {_describe(task)} is not JSON-serializable ({exc}); use numbers, strings, "
                "booleans, None, lists or small dicts"
            ) from None
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def task_id(task: Mapping[str, Any]) -> str:
    """A stable 16-hex-digit id of a task's content (its ``task_id`` entry, if any, excluded)."""
    return _Canon().task_id(task)


def grid(**axes: Sequence[Any]) -> list[Task]:
    """The Cartesian product of named axes, as task dicts with a ``task_id``.

    The order is deterministic: axes vary in the order given, the last one fastest
    (``grid(a=[1, 2], b=["x", "y"])`` gives a=1,b=x; a=1,b=y; a=2,b=x; a=2,b=y). Values must be
    JSON-serializable scalars or small dicts/lists; an axis must be a non-empty sequence without
    repeated values (a repeated value would repeat a task).

    Parameters
    ----------
    **axes
        Axis name -> its values.

    Returns
    -------
    list of dict
        One task per combination, each with its ``task_id``.
    """
    if not axes:
        raise StickslipError("grid needs at least one axis, e.g. grid(frequency_hz=[100, 200])")
    if ID_KEY in axes:
        raise StickslipError(f"{ID_KEY!r} is reserved; name the axis differently")
    values: list[list[Any]] = []
    for name, axis in axes.items():
        if isinstance(axis, str | bytes | Mapping) or not isinstance(axis, Iterable):
            raise StickslipError(f"axis {name!r} must be a list of values, got {axis!r}")
        vals = list(axis)
        if not vals:
            raise StickslipError(f"axis {name!r} is empty; give it at least one value")
        try:
            keys = [_canonical(v) for v in vals]
        except (TypeError, ValueError) as exc:
            raise StickslipError(f"axis {name!r} has a value that is not JSON ({exc})") from None
        if len(set(keys)) != len(keys):
            raise StickslipError(f"axis {name!r} has repeated values {vals!r}; give each once")
        values.append(vals)
    names = list(axes)
    check_size(
        math.prod(float(len(v)) for v in values),
        TASK_BYTES,
        what="this grid needs",
        unit="tasks",
        fix="give fewer values on its axes",
    )
    canon = _Canon()
    tasks: list[Task] = []
    for combo in itertools.product(*values):
        task: Task = dict(zip(names, combo, strict=True))
        task[ID_KEY] = canon.task_id(task)
        tasks.append(task)
    return tasks


def _describe(task: Mapping[str, Any]) -> str:
    """The task's axes on one line, e.g. ``frequency_hz=200.0, method='inverse'`` (large dicts
    and lists, such as a fixed context shared by every task, are left out)."""
    shown = []
    for k, v in task.items():
        if k == ID_KEY:
            continue
        text = repr(v)
        if isinstance(v, Mapping | list) and len(text) > 60:
            continue
        shown.append(f"{k}={text}")
    return ", ".join(shown) or "{}"


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _first_non_finite(value: Any, where: str) -> str | None:
    """The dotted place of the first NaN or infinite number in a JSON value, if any."""
    if isinstance(value, float) and not math.isfinite(value):
        return where or "the value"
    if isinstance(value, dict):
        for k, v in value.items():
            bad = _first_non_finite(v, f"{where}.{k}" if where else str(k))
            if bad is not None:
                return bad
    elif isinstance(value, list):
        for i, v in enumerate(value):
            bad = _first_non_finite(v, f"{where}[{i}]")
            if bad is not None:
                return bad
    return None


def _differences(old: Any, new: Any, prefix: str = "", depth: int = 2) -> list[str]:
    """The keys (dotted, at most ``depth`` levels deep) in which two JSON objects differ."""
    if not (isinstance(old, dict) and isinstance(new, dict)) or depth == 0:
        return [prefix] if prefix and _canonical(old) != _canonical(new) else []
    out: list[str] = []
    for k in sorted(set(old) | set(new), key=str):
        name = f"{prefix}.{k}" if prefix else str(k)
        if k not in old or k not in new:
            out.append(name)
        elif _canonical(old[k]) != _canonical(new[k]):
            out.extend(_differences(old[k], new[k], name, depth - 1) or [name])
    return out


# ---------------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class SweepResult:
    """Tasks and their results, aligned and in task order.

    Attributes
    ----------
    tasks
        the tasks that have a result (all of them, unless the sweep was interrupted).
    results
        ``results[i]`` is what the task function returned for ``tasks[i]``
        (normalized through JSON).
    n_resumed
        how many results were taken from the journal instead of being computed.
    elapsed_s
        wall-clock time of the run, in s.
    """

    tasks: tuple[Task, ...]
    results: tuple[dict[str, Any], ...]
    n_resumed: int = 0
    elapsed_s: float = 0.0

    def rows(self) -> list[dict[str, Any]]:
        """One flat dict per task for CSV writing: ``task_id``, the axes, then the results.

        Nested dicts become dotted keys (``friction.mu_static``), lists become JSON text, and a
        result key that repeats an axis name is written as ``result.KEY``.
        """
        rows = []
        for task, result in zip(self.tasks, self.results, strict=True):
            row: dict[str, Any] = {ID_KEY: task.get(ID_KEY, "")}
            for k, v in task.items():
                if k != ID_KEY:
                    _flatten(row, k, v)
            for k, v in result.items():
                _flatten(row, f"result.{k}" if k in row else k, v)
            rows.append(row)
        return rows

    def __repr__(self) -> str:
        return summary_repr(self)


def _flatten(row: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, Mapping):
        for k, v in value.items():
            _flatten(row, f"{key}.{k}", v)
    elif isinstance(value, list | tuple):
        row[key] = json.dumps(value)
    else:
        row[key] = value


class SweepInterrupted(StickslipError):
    """Ctrl-C during a sweep. ``result`` holds what had finished (in task order).

    The finished results are also in the journal, if there was one; run again with
    ``resume=True`` (``--resume DIR``) to carry on.
    """

    def __init__(self, message: str, *, result: SweepResult, n_total: int) -> None:
        super().__init__(message)
        self.result = result
        self.n_total = n_total
