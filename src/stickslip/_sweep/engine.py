"""The sweep engine: a task function over many tasks, serially, on local processes or on a Dask
cluster, journaled and resumable. It knows tasks, processes, Dask, journals and output folders,
and nothing of what the tasks compute.

* :func:`grid` builds tasks: the Cartesian product of named axes, each task a dict with a stable
  ``task_id`` (a short hash of its content).
* :class:`EngineSettings` says how to run them: executor, workers, Dask scheduler, progress,
  chunk size, BLAS threads.
* :func:`run_tasks` runs ``fn(task) -> dict`` over them and returns a :class:`SweepResult` whose
  results are in task order, so any executor gives exactly what a serial run gives.

An output folder (``out_dir``) holds, besides what the caller writes there:

* the journal ``results.jsonl``: one JSON line ``{"task_id", "task", "result"}`` per finished
  task, written (and flushed to the operating system) as it arrives, synced to disk at least
  once a second and at the end. A crash or Ctrl-C loses nothing finished; ``resume=True`` carries
  on from it. Every line is checked when read (a JSON object with exactly those keys, finite
  numbers, and whatever the caller's ``check_result`` asks), and a bad one is refused naming
  the file and line.
* the request record ``request.json``: the whole question the folder's tasks answer (the
  caller's ``request``: grid, settings, inputs). A resume must ask the same, or it is refused
  naming the difference; :func:`read_request` gives it back, so that a caller can restore it.
* the lock ``.stickslip-lock``: one run at a time per folder (an advisory ``flock``, released
  when the run ends or its process dies); a second run is refused naming the process holding
  it.

:func:`sweep_folder` prepares and holds such a folder (after every argument has been checked:
a refused run creates nothing and deletes nothing).

Results are normalized through JSON (tuples become lists, ...), so a resumed result and a freshly
computed one are the same objects.
"""

from __future__ import annotations

import ast
import contextlib
import errno
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import tokenize
from collections.abc import Callable, Hashable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any, Literal, TypeAlias

from .._errors import StickslipError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks here; folders are not locked
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "JOURNAL_NAME",
    "LOCK_NAME",
    "REQUEST_NAME",
    "EngineSettings",
    "RequestMismatch",
    "SweepInterrupted",
    "SweepResult",
    "blas_limited",
    "check_request",
    "engine_settings",
    "grid",
    "read_request",
    "run_tasks",
    "sweep_folder",
    "task_id",
]

Task: TypeAlias = dict[str, Any]
TaskFn: TypeAlias = Callable[[Task], Mapping[str, Any]]
ResultCheck: TypeAlias = Callable[[Mapping[str, Any]], None]
Executor: TypeAlias = Literal["serial", "processes", "dask"]
Progress: TypeAlias = bool | Literal["tty", "log"]

JOURNAL_NAME = "results.jsonl"
REQUEST_NAME = "request.json"
LOCK_NAME = ".stickslip-lock"
ID_KEY = "task_id"
_REQUEST_FORMAT = 1
_FSYNC_INTERVAL_S = 1.0  # the journal is synced to disk at least this often (and at the end)
_MAX_AUTO_CHUNK = 64  # tasks per chunk at most, when the chunk size is chosen automatically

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


# ---------------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class EngineSettings:
    """How :func:`run_tasks` runs its tasks (none of it changes a result).

    Attributes
    ----------
    executor
        ``"serial"`` (in this process), ``"processes"`` (a local process pool, "spawn" start
        method) or ``"dask"`` (needs ``scheduler``).
    scheduler
        A Dask scheduler address (``"tcp://HOST:8786"``), a ``dask.distributed.Client`` (used,
        not closed), or a cluster such as ``LocalCluster`` (a client is opened on it and closed
        at the end). Implies the Dask executor; ``workers`` is then the cluster's business.
    workers
        Number of local processes (default ``os.cpu_count()``).
    progress
        A progress bar on stderr: ``True`` redraws a line on a terminal and prints at most one
        line per 10 % otherwise; ``"tty"``/``"log"`` force either; ``False`` prints nothing.
    chunksize
        Tasks sent to a worker at a time; a chunk's results are journaled when the whole chunk
        is done. None (default): from the number of tasks and workers, 1 for a few tasks, up
        to 64 for many (so that the per-task cost of sending and journaling is amortized).
    blas_threads
        Threads each BLAS/OpenMP library (OpenBLAS, MKL) may use while the tasks run, in this
        process (serial) and in each worker. 1 (default): the tasks' linear algebra is small
        (a second thread only costs), and the workers are the parallelism. None leaves the
        libraries' own setting.
    """

    executor: Executor = "processes"
    scheduler: Any = None
    workers: int | None = None
    progress: Progress = True
    chunksize: int | None = None
    blas_threads: int | None = 1

    def __post_init__(self) -> None:
        if self.executor not in ("serial", "processes", "dask"):
            raise StickslipError(
                f"executor must be 'serial', 'processes' or 'dask', got {self.executor!r}"
            )
        if self.scheduler is not None and self.executor == "serial":
            raise StickslipError("a Dask scheduler was given with executor='serial'; drop one")
        if self.scheduler is None and self.executor == "dask":
            raise StickslipError(
                "the dask executor needs a scheduler address: --scheduler tcp://..."
            )
        for name in ("workers", "chunksize", "blas_threads"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise StickslipError(f"{name} must be a positive integer or None, got {v!r}")
        if not (isinstance(self.progress, bool) or self.progress in ("tty", "log")):
            raise StickslipError(
                f"progress must be True, False, 'tty' or 'log', got {self.progress!r}"
            )

    @property
    def kind(self) -> Executor:
        """The executor that runs: ``"dask"`` whenever a scheduler is given."""
        return "dask" if self.scheduler is not None else self.executor


def engine_settings(
    engine: EngineSettings | None,
    *,
    executor: Executor | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    progress: Progress | None = None,
    chunksize: int | None = None,
) -> EngineSettings:
    """One :class:`EngineSettings` from ``engine`` or from the separate keyword arguments that
    the public functions still accept (``executor=...`` etc.); giving both is refused.

    Parameters
    ----------
    engine
        The settings, or None.
    executor, scheduler, workers, progress, chunksize
        The fields of :class:`EngineSettings` given separately (None = not given).

    Returns
    -------
    EngineSettings
    """
    given: dict[str, Any] = {
        k: v
        for k, v in (
            ("executor", executor),
            ("scheduler", scheduler),
            ("workers", workers),
            ("progress", progress),
            ("chunksize", chunksize),
        )
        if v is not None
    }
    if engine is None:
        return EngineSettings(**given)
    if not isinstance(engine, EngineSettings):
        raise StickslipError(f"engine must be an EngineSettings, got {type(engine).__name__}")
    if given:
        raise StickslipError(
            f"give the engine settings once: engine=EngineSettings(...) or "
            f"{', '.join(k + '=' for k in given)}, not both"
        )
    return engine


# ---------------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class SweepResult:
    """Tasks and their results, aligned and in task order.

    Attributes:
        tasks: the tasks that have a result (all of them, unless the sweep was interrupted).
        results: ``results[i]`` is what the task function returned for ``tasks[i]``
            (normalized through JSON).
        n_resumed: how many results were taken from the journal instead of being computed.
        elapsed_s: wall-clock time of the run, in s.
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


class RequestMismatch(StickslipError):
    """A resume that asks another question than the folder's request record.

    ``differences`` names what differs (dotted keys of the request, e.g. ``frequencies_hz``
    or ``device.friction.mu_static``), each with the recorded and the new value in brief.
    """

    def __init__(self, message: str, *, folder: Path, differences: tuple[str, ...]) -> None:
        super().__init__(message)
        self.folder = folder
        self.differences = differences


# ---------------------------------------------------------------------------------------------
# Output folders: lock, request record


_HELD: dict[str, int] = {}  # real path of a folder this process has locked -> the owning thread
_HELD_GUARD = threading.Lock()


def _read_pid(fd: int) -> int | None:
    try:
        text = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        return int(text) if text.isdigit() else None
    except OSError:
        return None


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """Hold the folder's lock file (``flock``, exclusive, not waiting) while the block runs.

    Re-entrant in the thread that holds it (a run inside a caller that already holds the
    folder); refused, naming the holder's pid, anywhere else.
    """
    key = os.path.realpath(folder)
    me = threading.get_ident()
    with _HELD_GUARD:
        owner = _HELD.get(key)
    if owner == me:
        yield
        return
    if owner is not None:
        raise StickslipError(
            f"{folder} is in use by another sweep of this process (pid {os.getpid()}); wait for "
            "it to finish, or choose another folder"
        )
    path = folder / LOCK_NAME
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    except OSError as exc:
        raise StickslipError(f"cannot lock {folder}: {exc.strerror or exc}") from None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError as exc:
                if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                    raise StickslipError(f"cannot lock {folder}: {exc.strerror or exc}") from None
                pid = _read_pid(fd)
                who = f"pid {pid}" if pid is not None else "another process"
                raise StickslipError(
                    f"{folder} is in use by another run ({who}); wait for it to finish, or "
                    "choose another folder"
                ) from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode("ascii"), 0)
    except BaseException:
        os.close(fd)
        raise
    with _HELD_GUARD:
        _HELD[key] = me
    try:
        yield
    finally:
        with _HELD_GUARD:
            _HELD.pop(key, None)
        os.close(fd)  # releases the lock


def _holds_results(path: Path, folder: Path) -> str:
    return (
        f"{path} already holds results; carry on from them with --resume {folder} "
        "(resume=True), start afresh with --force (force=True), or choose another folder"
    )


def _journal_has_results(folder: Path) -> bool:
    try:
        return (folder / JOURNAL_NAME).stat().st_size > 0
    except OSError:
        return False


def _remove_own(folder: Path, outputs: Sequence[str]) -> None:
    """Remove this run's bookkeeping files and the folder it created (nothing else)."""
    from .._io import MANIFEST

    for name in (JOURNAL_NAME, REQUEST_NAME, MANIFEST, *outputs, LOCK_NAME):
        with contextlib.suppress(OSError):
            (folder / name).unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()  # only if nothing else is in it


@contextmanager
def sweep_folder(
    out_dir: str | os.PathLike[str],
    *,
    resume: bool = False,
    force: bool = False,
    outputs: Sequence[str] = (),
) -> Iterator[Path]:
    """Prepare an output folder for one run and hold its lock while the block runs.

    Call it once every argument of the run has been checked. The folder is created if missing
    (its parent must exist) and locked (a folder another run holds is refused naming that
    run's pid). Without ``resume``, a folder whose journal holds results, or that holds one of
    ``outputs`` (the caller's own output files), is refused unless ``force``, which removes
    the journal, the request record and those outputs (other files stay). With ``resume``, the
    folder must hold a journal. If the block fails (other than by Ctrl-C) before any result
    was journaled, a folder created here is removed again, so a refused run leaves nothing.
    Nested in a block that already holds the same folder (this thread), it only yields it.

    Parameters
    ----------
    out_dir
        The folder.
    resume
        Carry on from the folder's journal.
    force
        Start afresh in a folder that holds results.
    outputs
        Names of the files the caller writes into the folder.

    Yields
    ------
    Path
        The folder.
    """
    folder = Path(out_dir)
    with _HELD_GUARD:
        nested = _HELD.get(os.path.realpath(folder)) == threading.get_ident()
    if nested:
        yield folder
        return
    if folder.exists() and not folder.is_dir():
        raise StickslipError(f"{folder} exists and is not a folder; choose another folder")
    if resume and not (folder / JOURNAL_NAME).is_file():
        raise StickslipError(
            f"{folder} holds no sweep to resume ({JOURNAL_NAME} is missing); start one there "
            "instead"
        )
    if force and resume:
        raise StickslipError("force and resume exclude each other: start afresh or carry on")
    created = False
    if not folder.exists():
        parent = folder.absolute().parent
        if not parent.is_dir():
            raise StickslipError(f"folder {parent} does not exist; create it first")
        try:
            folder.mkdir()
            created = True
        except FileExistsError:
            pass
        except OSError as exc:
            raise StickslipError(
                f"cannot create the output folder {folder}: {exc.strerror or exc}"
            ) from None
    try:
        with _folder_lock(folder):
            if not resume:
                held = [JOURNAL_NAME] if _journal_has_results(folder) else []
                held += [name for name in outputs if (folder / name).exists()]
                if held and not force:
                    raise StickslipError(_holds_results(folder / held[0], folder))
                if force:
                    for name in (JOURNAL_NAME, REQUEST_NAME, *outputs):
                        with contextlib.suppress(FileNotFoundError):
                            (folder / name).unlink()
            yield folder
    except BaseException as exc:
        interrupted = isinstance(exc, KeyboardInterrupt | SweepInterrupted)
        if created and not interrupted and not _journal_has_results(folder):
            _remove_own(folder, outputs)
        raise


def read_request(out_dir: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The request record of an output folder (None if it has none: a folder of an older
    version, or no folder).

    Parameters
    ----------
    out_dir
        The folder.

    Returns
    -------
    dict or None
        The request the folder's sweep was started with.
    """
    path = Path(out_dir) / REQUEST_NAME
    if not path.is_file():
        return None
    fix = "restore it, or delete it and resume with the settings the sweep was started with"
    try:
        data = json.loads(path.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except _BadRecord as exc:
        raise StickslipError(f"{path} {exc}; {fix}") from None
    except (OSError, ValueError) as exc:
        raise StickslipError(f"{path} is unreadable or corrupt ({_one_line(exc)}); {fix}") from None
    if not (
        isinstance(data, dict)
        and data.get("format") == _REQUEST_FORMAT
        and isinstance(data.get("request"), dict)
        and set(data) == {"format", "request"}
    ):
        raise StickslipError(f"{path} is not a request record of this version; {fix}")
    bad = _first_non_finite(data["request"], "")
    if bad is not None:
        raise StickslipError(f"{path}: {bad} is not a finite number; {fix}")
    return data["request"]


def _write_request(folder: Path, request: Mapping[str, Any]) -> None:
    from .._io import atomic_write_text

    text = json.dumps({"format": _REQUEST_FORMAT, "request": request}, indent=1, allow_nan=False)
    atomic_write_text(folder / REQUEST_NAME, text + "\n", force=True)


def _brief(value: Any) -> str:
    """A value in a few characters, for naming a difference."""
    if (
        isinstance(value, list)
        and len(value) > 4
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
    ):
        return f"{len(value)} values {value[0]:g}..{value[-1]:g}"
    text = json.dumps(value)
    return text if len(text) <= 40 else text[:37] + "..."


def _mismatch(folder: Path, old: Mapping[str, Any], new: Mapping[str, Any]) -> RequestMismatch:
    keys = _differences(dict(old), dict(new), depth=3) or ["its content"]

    def at(obj: Any, key: str) -> str:
        for part in key.split("."):
            if not isinstance(obj, dict) or part not in obj:
                return "none"
            obj = obj[part]
        return _brief(obj)

    diffs = tuple(f"{k} ({at(old, k)} recorded, {at(new, k)} now)" for k in keys)
    shown = "; ".join(diffs[:3]) + (f"; and {len(diffs) - 3} more" if len(diffs) > 3 else "")
    return RequestMismatch(
        f"{folder} holds a sweep of another request: it differs in {shown}; resume with the "
        "request it was started with, or choose another folder",
        folder=folder,
        differences=diffs,
    )


def check_request(out_dir: str | os.PathLike[str], request: Mapping[str, Any]) -> bool:
    """Compare a request with an output folder's record, before anything runs.

    Parameters
    ----------
    out_dir
        The folder.
    request
        The request of the run about to resume there.

    Returns
    -------
    bool
        True if the folder has a record (and it is this request); False if it has none (a
        folder of an older version: :func:`run_tasks` then checks its journal's tasks).

    Raises
    ------
    RequestMismatch
        The record holds another request (the message and ``differences`` name what differs).
    """
    stored = read_request(out_dir)
    if stored is None:
        return False
    if _canonical(stored) != _canonical(request):
        raise _mismatch(Path(out_dir), stored, request)
    return True


def _check_request(
    folder: Path,
    request: Mapping[str, Any] | None,
    journal: _Journal,
    tasks: list[Task],
    resume: bool,
) -> None:
    """Check the request against the folder's record (resume) or write it (fresh start)."""
    if request is None:
        if not resume:  # a record of an earlier request must not outlive its journal
            with contextlib.suppress(FileNotFoundError):
                (folder / REQUEST_NAME).unlink()
        return
    stored = read_request(folder) if resume else None
    if stored is not None and _canonical(stored) != _canonical(request):
        raise _mismatch(folder, stored, request)
    if resume:  # also for a journal older than request records: it must be of these tasks
        ids = {t[ID_KEY] for t in tasks}
        stray = [e for tid, e in journal.done.items() if tid not in ids]
        if stray:
            raise StickslipError(
                f"{journal.path} holds {len(stray)} result(s) of tasks outside this request "
                f"(e.g. {_describe(json.loads(stray[0].task_json))}); resume with the settings "
                "the sweep was started with, or choose another folder"
            )
    if stored is None:
        _write_request(folder, request)


# ---------------------------------------------------------------------------------------------
# Journal


@dataclass(frozen=True)
class _Entry:
    task_json: str  # canonical JSON of the task without its id
    result: dict[str, Any]


class _BadRecord(Exception):
    """A journal line or record that parses but breaks the rules (the message says how)."""


def _no_constant(name: str) -> Any:
    raise _BadRecord(f"holds {name}, which is not a number (results must be finite numbers)")


_ENTRY_KEYS = frozenset({ID_KEY, "task", "result"})


def _parse_entry(raw: bytes, check: ResultCheck | None) -> tuple[str, _Entry] | None:
    """A journal line as (task id, entry); None if it is not JSON at all (corrupt or half
    written); :class:`_BadRecord` if it is JSON but not a valid record."""
    try:
        entry = json.loads(raw, parse_constant=_no_constant)
    except _BadRecord:
        raise
    except ValueError:
        return None
    if not isinstance(entry, dict):
        raise _BadRecord("is not a journal record (a JSON object with task_id, task, result)")
    unknown = sorted(set(entry) - _ENTRY_KEYS)
    if unknown:
        raise _BadRecord(f"has unknown keys {unknown} (a record has task_id, task, result)")
    missing = sorted(_ENTRY_KEYS - set(entry))
    if missing:
        raise _BadRecord(f"lacks {', '.join(missing)}")
    tid, task, result = entry[ID_KEY], entry["task"], entry["result"]
    if not isinstance(tid, str) or not tid:
        raise _BadRecord(f"task_id must be a non-empty string, got {tid!r}")
    if not isinstance(task, dict):
        raise _BadRecord(f"task must be a JSON object, got {_brief(task)}")
    if not isinstance(result, dict):
        raise _BadRecord(f"result must be a JSON object, got {_brief(result)}")
    bad = _first_non_finite(entry, "")
    if bad is not None:
        raise _BadRecord(f"{bad} is not a finite number")
    if check is not None:
        try:
            check(result)
        except (StickslipError, ValueError, TypeError) as exc:
            raise _BadRecord(f"its result is not valid: {' '.join(str(exc).split())}") from None
    return tid, _Entry(_canonical(task), result)


class _Journal:
    """The append-only ``results.jsonl`` of an output folder."""

    def __init__(self, out_dir: Path, *, resume: bool, check: ResultCheck | None) -> None:
        self.dir = out_dir
        self.path = out_dir / JOURNAL_NAME
        self.done: dict[str, _Entry] = {}
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists and not resume:
            raise StickslipError(_holds_results(self.path, out_dir))
        if exists:
            self._load(check)
        try:
            self._fh: IO[str] = self.path.open("a", encoding="utf-8")
        except OSError as exc:
            raise StickslipError(f"cannot write {self.path}: {exc.strerror or exc}") from None
        self.n_written = 0
        self._synced = time.monotonic()

    def _load(self, check: ResultCheck | None) -> None:
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        last = max((i for i, raw in enumerate(lines) if raw.strip()), default=-1)
        offset = 0
        for i, raw in enumerate(lines):
            if raw.strip():
                try:
                    parsed = _parse_entry(raw, check)
                except _BadRecord as exc:
                    raise StickslipError(
                        f"{self.path} line {i + 1} {exc}; fix or delete that line (its task is "
                        "run again), or choose another folder"
                    ) from None
                if parsed is None:
                    if i != last:
                        raise StickslipError(
                            f"{self.path} line {i + 1} is corrupt; fix or delete that line, or "
                            "choose another folder"
                        )
                    # A half-written last line (a crash while appending): drop it, so that the
                    # next line starts clean.
                    with self.path.open("r+b") as fh:
                        fh.truncate(offset)
                    return
                self.done.setdefault(parsed[0], parsed[1])
            offset += len(raw) + 1
        if not data.endswith(b"\n"):  # complete last line whose newline was not written
            with self.path.open("ab") as fh:
                fh.write(b"\n")

    def append(self, tid: str, task_json: str, result_json: str) -> None:
        line = f'{{"task_id": {json.dumps(tid)}, "task": {task_json}, "result": {result_json}}}\n'
        self._fh.write(line)
        self._fh.flush()  # in the operating system's hands: a crash of this process loses nothing
        self.n_written += 1
        now = time.monotonic()
        if now - self._synced >= _FSYNC_INTERVAL_S:  # on disk: a crash of the machine loses < 1 s
            os.fsync(self._fh.fileno())
            self._synced = now

    def close(self) -> None:
        try:
            self._fh.flush()
            os.fsync(self._fh.fileno())
        finally:
            self._fh.close()


# ---------------------------------------------------------------------------------------------
# Progress


class _Progress:
    """A dependency-free progress bar on stderr.

    ``mode="tty"`` redraws one line (at most ~10 times a second); ``mode="log"`` prints at most
    one line per 10 % (for logs that are not a terminal); ``mode=None`` prints nothing.
    """

    def __init__(self, total: int, initial: int, mode: Literal["tty", "log"] | None) -> None:
        self.total, self.initial, self.done, self.mode = total, initial, initial, mode
        self.t0 = time.perf_counter()
        self.last_draw = -math.inf
        self.decile = (10 * initial) // total if total else 10
        if mode == "tty":
            self._draw(force=True)
        elif mode == "log":
            extra = f" ({initial} resumed)" if initial else ""
            self._write(f"sweep: {initial}/{total} tasks done{extra}\n")

    def update(self, n: int = 1) -> None:
        self.done += n
        if self.mode == "tty":
            self._draw(force=self.done >= self.total)
        elif self.mode == "log" and self.total:
            decile = (10 * self.done) // self.total
            if decile > self.decile:
                self.decile = decile
                self._write(self._text() + "\n")

    def close(self) -> None:
        if self.mode == "tty":
            self._draw(force=True)
            self._write("\n")

    def _text(self) -> str:
        elapsed = time.perf_counter() - self.t0
        new = self.done - self.initial
        rate = new / elapsed if elapsed > 0 else 0.0
        left = self.total - self.done
        eta = _hms(left / rate) if rate > 0 else "?"
        pct = 100.0 * self.done / self.total if self.total else 100.0
        return (
            f"sweep {self.done}/{self.total} {pct:3.0f}% | {rate:.3g} tasks/s | "
            f"elapsed {_hms(elapsed)} | ETA {eta if left else '0:00'}"
        )

    def _draw(self, *, force: bool) -> None:
        now = time.perf_counter()
        if not force and now - self.last_draw < 0.1:
            return
        self.last_draw = now
        width = 24
        fill = width * self.done // self.total if self.total else width
        bar = "#" * fill + "." * (width - fill)
        self._write(f"\r[{bar}] {self._text()}\x1b[K")

    @staticmethod
    def _write(text: str) -> None:
        try:
            sys.stderr.write(text)
            sys.stderr.flush()
        except (OSError, ValueError):  # a closed or broken stderr must not stop the sweep
            pass


def _hms(seconds: float) -> str:
    s = round(seconds)
    h, rem = divmod(s, 3600)
    m, s = divmod(rem, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


def _progress_mode(progress: Progress) -> Literal["tty", "log"] | None:
    if progress is False:
        return None
    if progress is True:
        try:
            return "tty" if sys.stderr.isatty() else "log"
        except (AttributeError, ValueError):
            return "log"
    return progress


# ---------------------------------------------------------------------------------------------
# Running


# What a chunk of tasks sends back: per task, ("ok", result as JSON text) or ("error", message).
# The chunk stops at the first error.
_Outcome: TypeAlias = tuple[Literal["ok", "error"], str]

_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "OMP_NUM_THREADS", "BLIS_NUM_THREADS")


def blas_limited(threads: int | None) -> contextlib.AbstractContextManager[Any]:
    """Hold the BLAS/OpenMP thread pools loaded in this process at ``threads`` while the block
    runs (None: leave them), with ``threadpoolctl``.

    Parameters
    ----------
    threads
        Threads per library, or None.

    Returns
    -------
    context manager
    """
    if threads is None:
        return contextlib.nullcontext()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - a dependency; without it nothing is limited
        return contextlib.nullcontext()
    return threadpool_limits(limits=threads)


def _run_chunk(fn: TaskFn, chunk: list[Task], blas_threads: int | None = None) -> list[_Outcome]:
    """Run tasks in a worker; errors come back as one-line messages (picklable, no traceback)."""
    out: list[_Outcome] = []
    with blas_limited(blas_threads):
        for task in chunk:
            try:
                out.append(("ok", _result_json(fn, task)))
            except Exception as exc:
                out.append(("error", _one_line(exc)))
                break
    return out


def _result_json(fn: TaskFn, task: Task) -> str:
    result = fn(dict(task))
    if not isinstance(result, Mapping):
        raise TypeError(f"the task function returned {type(result).__name__}, expected a dict")
    result = dict(result)
    try:
        return json.dumps(result, allow_nan=False)
    except ValueError:
        bad = _first_non_finite(json.loads(json.dumps(result)), "")
        raise TypeError(
            f"the task function returned a non-finite number ({bad}); return None for a value "
            "that does not exist"
        ) from None
    except TypeError as exc:
        raise TypeError(f"the task function returned a result that is not JSON ({exc})") from None


def _init_worker(blas_threads: int | None = None) -> None:
    """Process-pool worker: leave Ctrl-C to the parent, which cancels and shuts the pool down;
    BLAS libraries this worker loads later start with ``blas_threads`` threads.

    The worker was started with SIGINT blocked (:func:`_sigint_held`), so a Ctrl-C that came while
    it was still starting up is pending; ignoring SIGINT before unblocking it drops that one too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if blas_threads is not None:
        for var in _BLAS_VARS:
            os.environ[var] = str(blas_threads)


@contextmanager
def _sigint_held() -> Iterator[None]:
    """Block SIGINT in the calling thread while it starts worker processes.

    Ctrl-C reaches the whole process group. A spawned worker only ignores it once its initializer
    has run; before that (while it imports numpy, scipy and the task's module) a SIGINT would end it
    with a KeyboardInterrupt traceback. Workers inherit the signal mask of the thread that starts
    them (any thread: the mask is per thread). The parent still gets a Ctrl-C of that moment:
    through another of its threads, or pending until the mask is restored. The mask is read
    before it is changed, so that a KeyboardInterrupt raised by the blocking call itself (a signal
    handled just as it returns) cannot leave SIGINT blocked.
    """
    if not hasattr(signal, "pthread_sigmask"):  # Windows: no signal masks (and no process group)
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, ())
    try:
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _auto_chunksize(n_tasks: int, n_workers: int) -> int:
    """About 8 chunks per worker (so the last ones balance the load), at most 64 tasks each."""
    return max(1, min(_MAX_AUTO_CHUNK, n_tasks // (8 * max(1, n_workers))))


def _chunks(
    todo: list[Task], size: int, group_by: Callable[[Task], Hashable] | None
) -> list[list[Task]]:
    """The tasks in chunks of at most ``size``. With ``group_by``, tasks of one group run one
    after another and whole groups stay in one chunk where they fit."""
    if group_by is None:
        return [todo[i : i + size] for i in range(0, len(todo), size)]
    groups: dict[Hashable, list[Task]] = {}
    for task in todo:
        try:
            key = group_by(task)
            groups.setdefault(key, []).append(task)
        except Exception as exc:
            raise StickslipError(
                f"cannot group task {_describe(task)} ({_one_line(exc)}); check its keys"
            ) from None
    chunks: list[list[Task]] = []
    current: list[Task] = []
    for members in groups.values():
        if len(current) + len(members) > size and current:
            chunks.append(current)
            current = []
        if len(members) >= size:
            chunks.extend(members[i : i + size] for i in range(0, len(members), size))
        else:
            current.extend(members)
    if current:
        chunks.append(current)
    return chunks


class _TaskFailed(Exception):
    def __init__(self, task: Task, message: str) -> None:
        super().__init__(message)
        self.task = task
        self.message = message


def run_tasks(
    fn: TaskFn,
    tasks: Sequence[Mapping[str, Any]],
    *,
    engine: EngineSettings | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    force: bool = False,
    request: Mapping[str, Any] | None = None,
    group_by: Callable[[Task], Hashable] | None = None,
    check_result: ResultCheck | None = None,
    executor: Executor | None = None,
    scheduler: Any = None,
    workers: int | None = None,
    progress: Progress | None = None,
    chunksize: int | None = None,
) -> SweepResult:
    """Run ``fn(task) -> dict`` over ``tasks``; the results come back in task order.

    Parameters
    ----------
    fn
        A top-level (picklable) function of one task dict returning a dict of JSON values
        (finite numbers, strings, booleans, None, lists, dicts).
    tasks
        Task dicts, e.g. from :func:`grid`; one without a ``task_id`` gets one from its
        content. Task ids must be unique.
    engine
        How to run them (:class:`EngineSettings`; default: local processes, one per core).
    out_dir
        Output folder for the journal ``results.jsonl`` and the request record (created if
        missing, locked while the run lasts; see the module notes and :func:`sweep_folder`).
    resume
        Take the results of tasks already in the journal instead of running them again (a
        half-written last line is dropped; a bad line is refused). Without it, a journal
        holding results is refused.
    force
        Start afresh in an ``out_dir`` that holds results: its journal and request record are
        removed once every argument has been checked.
    request
        The whole question these tasks answer, as JSON (e.g. the grid and every setting), kept
        in ``out_dir``: a resume with another request is refused (:class:`RequestMismatch`)
        naming the difference, and a resume of a journal without a record must only hold
        results of these tasks.
    group_by
        Tasks with equal ``group_by(task)`` run one after another in one worker (when they fit
        in a chunk): for a task function that keeps work they share (a memo), so it is done
        once per group. It changes no result, only the order tasks run in.
    check_result
        Raises ``ValueError`` (or ``StickslipError``) for a result that is not valid; applied to
        every result, computed or read from the journal (a bad journal line is refused naming
        the file and line).
    executor, scheduler, workers, progress, chunksize
        The fields of :class:`EngineSettings`, given separately (instead of ``engine``).

    Returns
    -------
    SweepResult
        The tasks and their results, in task order.

    Raises
    ------
    StickslipError
        Bad arguments, a refused folder or journal, or a task that raised (the message names the
        task and the original error; the journal keeps what had finished).
    SweepInterrupted
        On Ctrl-C; carries the finished results as ``.result``.

    Notes
    -----
    With the ``"processes"`` executor the workers are spawned: as with any ``multiprocessing``
    code, a script calling this must guard its entry point with ``if __name__ == "__main__":``
    (a call from the unguarded top level of the main script is refused with that fix).
    """
    t0 = time.perf_counter()
    settings = engine_settings(
        engine,
        executor=executor,
        scheduler=scheduler,
        workers=workers,
        progress=progress,
        chunksize=chunksize,
    )
    canon = _Canon()
    all_tasks = _prepare(tasks, canon)
    if resume and out_dir is None:
        raise StickslipError("resume needs the output folder of the earlier run (out_dir)")
    if force and resume:
        raise StickslipError("force and resume exclude each other: start afresh or carry on")
    if request is not None:
        try:
            _canonical(request)
        except (TypeError, ValueError) as exc:
            raise StickslipError(f"the request is not JSON ({exc})") from None
    kind = settings.kind
    if kind == "processes":  # refused before the journal folder is created
        _check_importable(fn)
        _check_main_guard()
    mode = _progress_mode(settings.progress)
    results: dict[str, dict[str, Any]] = {}
    n_resumed = 0

    def partial() -> SweepResult:
        done = [t for t in all_tasks if t[ID_KEY] in results]
        return SweepResult(
            tasks=tuple(done),
            results=tuple(results[t[ID_KEY]] for t in done),
            n_resumed=n_resumed,
            elapsed_s=time.perf_counter() - t0,
        )

    with contextlib.ExitStack() as stack:
        journal = None
        if out_dir is not None:
            folder = stack.enter_context(sweep_folder(out_dir, resume=resume, force=force))
            journal = _Journal(folder, resume=resume, check=check_result)
            stack.callback(journal.close)
            results.update(_resumed(journal, all_tasks, canon))
            _check_request(folder, request, journal, all_tasks, resume)
        n_resumed = len(results)
        todo = [t for t in all_tasks if t[ID_KEY] not in results]
        try:
            bar = _Progress(len(all_tasks), n_resumed, mode)

            def record(task: Task, result_json: str) -> None:
                result = json.loads(result_json)
                if check_result is not None:
                    try:
                        check_result(result)
                    except (StickslipError, ValueError, TypeError) as exc:
                        msg = f"its result is not valid ({_one_line(exc)})"
                        raise _TaskFailed(task, msg) from exc
                results[task[ID_KEY]] = result
                if journal is not None:
                    journal.append(task[ID_KEY], canon.body(task), result_json)
                bar.update()

            try:
                if not todo:
                    pass
                elif kind == "serial":
                    size = settings.chunksize or _MAX_AUTO_CHUNK
                    chunks = _chunks(todo, size, group_by)
                    _run_serial(fn, chunks, record, settings.blas_threads)
                elif kind == "processes":
                    n = settings.workers if settings.workers is not None else os.cpu_count() or 1
                    n = max(1, min(n, len(todo)))
                    size = settings.chunksize or _auto_chunksize(len(todo), n)
                    chunks = _chunks(todo, size, group_by)
                    _run_pool(fn, chunks, record, n, settings.blas_threads)
                else:
                    _run_dask(fn, todo, record, settings, group_by)
            finally:
                bar.close()
        except KeyboardInterrupt:
            res = partial()
            where = (
                f"the finished results are in {journal.path}; run again with --resume "
                f"{journal.dir} to carry on"
                if journal is not None
                else "nothing was saved: give an output folder (out_dir) to keep results"
            )
            raise SweepInterrupted(
                f"sweep interrupted after {len(res.tasks)} of {len(all_tasks)} tasks; {where}",
                result=res,
                n_total=len(all_tasks),
            ) from None
        except _TaskFailed as exc:
            saved = ""
            if journal is not None and (n_resumed or journal.n_written):
                saved = f"; finished results are in {journal.path}"
            raise StickslipError(
                f"task {_describe(exc.task)} failed: {exc.message}{saved}"
            ) from exc.__cause__
    return partial()


def _resumed(journal: _Journal, tasks: list[Task], canon: _Canon) -> dict[str, dict[str, Any]]:
    """The journal's results for these tasks (checking that each id still means the same task)."""
    out: dict[str, dict[str, Any]] = {}
    for task in tasks:
        tid = task[ID_KEY]
        entry = journal.done.get(tid)
        if entry is None:
            continue
        if entry.task_json != canon.body(task):
            body = {k: v for k, v in task.items() if k != ID_KEY}
            where = ", ".join(_differences(json.loads(entry.task_json), body)) or "its content"
            raise StickslipError(
                f"{journal.path} holds a different task under task_id {tid} than "
                f"{_describe(task)} (it differs in {where}); resume with the settings the journal "
                "was written with, or choose another folder"
            )
        out[tid] = entry.result
    return out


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


def _prepare(tasks: Sequence[Mapping[str, Any]], canon: _Canon) -> list[Task]:
    out: list[Task] = []
    seen: set[str] = set()
    for task in tasks:
        if not isinstance(task, Mapping):
            raise StickslipError(f"a task must be a dict, got {task!r}")
        t = dict(task)
        tid = t.get(ID_KEY)
        if tid is None:
            tid = t[ID_KEY] = canon.task_id(t)
        elif not isinstance(tid, str) or not tid:
            raise StickslipError(f"task_id must be a non-empty string, got {tid!r}")
        else:
            canon.task_id(t)  # checks that the task is JSON
        if tid in seen:
            raise StickslipError(f"task {_describe(t)} appears twice (task_id {tid}); give it once")
        seen.add(tid)
        out.append(t)
    return out


def _run_serial(
    fn: TaskFn,
    chunks: list[list[Task]],
    record: Callable[[Task, str], None],
    blas_threads: int | None,
) -> None:
    for chunk in chunks:
        with blas_limited(blas_threads):  # again per chunk: libraries a task loaded count too
            for task in chunk:
                try:
                    result_json = _result_json(fn, task)
                except Exception as exc:
                    raise _TaskFailed(task, _one_line(exc)) from exc
                record(task, result_json)


def _handle(
    chunk: list[Task], outcomes: list[_Outcome], record: Callable[[Task, str], None]
) -> _TaskFailed | None:
    """Record a finished chunk; returns the failure of its first failed task, if any."""
    for task, (status, payload) in zip(chunk, outcomes, strict=False):
        if status == "error":
            return _TaskFailed(task, payload)
        record(task, payload)
    return None


def _run_pool(
    fn: TaskFn,
    chunks: list[list[Task]],
    record: Callable[[Task, str], None],
    n_workers: int,
    blas_threads: int | None,
) -> None:
    # "spawn": fresh interpreters, safe with numba, threads and any platform (fork after threads
    # are running can deadlock).
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(
        max_workers=n_workers,
        mp_context=ctx,
        initializer=_init_worker,
        initargs=(blas_threads,),
    )
    # At most two chunks per worker are submitted at a time: waiting on few futures is cheap
    # (wait() looks at every pending future), and Ctrl-C has little to cancel.
    window = 2 * n_workers
    queue = iter(chunks)
    pending: dict[Future[list[_Outcome]], list[Task]] = {}

    def submit() -> bool:
        chunk = next(queue, None)
        if chunk is None:
            return False
        with _sigint_held():  # a submit may start a worker
            pending[pool.submit(_run_chunk, fn, chunk, blas_threads)] = chunk
        return True

    clean = False
    try:
        while len(pending) < window and submit():
            pass
        failure: _TaskFailed | None = None
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                chunk = pending.pop(fut)
                if fut.cancelled():
                    continue
                outcomes = _future_result(fut, chunk)
                failure = _handle(chunk, outcomes, record) or failure
            if failure is not None:
                # Stop: cancel what has not started, keep what is running (it is journaled).
                for fut in list(pending):
                    if fut.cancel():
                        del pending[fut]
            else:
                while len(pending) < window and submit():
                    pass
        if failure is not None:
            raise failure
        clean = True
    finally:
        if clean:
            pool.shutdown(wait=True)
        else:
            _shutdown_now(pool)


def _is_main_test(test: ast.expr) -> bool:
    """Any test that looks at ``__name__`` counts as a guard (``__name__ == "__main__"``, also
    inside ``and``/``or``): refusing a guarded script would block real work, while a missed
    unguarded one only breaks the pool as it would without this check."""
    return any(isinstance(x, ast.Name) and x.id == "__name__" for x in ast.walk(test))


def _check_main_guard() -> None:
    """Refuse a process pool started from the unguarded top level of the ``__main__`` script.

    Spawned workers import the main script again as they start; its top level would then start
    the sweep once more inside each worker, which ``multiprocessing`` refuses, and the pool
    breaks with no useful message. Looked up from the call stack and the script's source; when
    either is unavailable nothing is checked.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path:
        return
    spec_name = getattr(getattr(main, "__spec__", None), "name", None) or ""
    if spec_name == "__main__" or spec_name.endswith(".__main__"):
        return  # `python -m pkg`: workers do not run pkg/__main__.py again (multiprocessing.spawn)
    frame: FrameType | None = sys._getframe(1)
    while frame is not None:
        g = frame.f_globals
        if frame.f_code.co_name == "<module>" and g.get("__name__") == "__main__":
            break
        frame = frame.f_back
    if frame is None or frame.f_code.co_filename != path:
        return
    line = frame.f_lineno
    try:
        with tokenize.open(path) as fh:  # the script's own coding declaration
            tree = ast.parse(fh.read())
    except (OSError, SyntaxError, ValueError, UnicodeDecodeError):
        return
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and _is_main_test(node.test):
            if node.lineno <= line <= (node.end_lineno or node.lineno):
                return
    raise StickslipError(
        f"{path}, line {line}, starts a sweep on worker processes from the top level of the "
        "script, which every spawned worker runs again as it starts; put that code under "
        "`if __name__ == \"__main__\":` (or use executor='serial')"
    )


def _check_importable(fn: TaskFn) -> None:
    """Spawned workers import the task function by name: refuse one they could not find."""
    name = getattr(fn, "__qualname__", repr(fn))
    fix = "define it at the top level of a module, or use executor='serial'"
    main = sys.modules.get("__main__")
    if getattr(fn, "__module__", None) == "__main__" and not getattr(main, "__file__", None):
        raise StickslipError(
            f"worker processes cannot import {name} from an interactive session; {fix}"
        )
    try:
        pickle.dumps(fn)
    except Exception as exc:
        raise StickslipError(
            f"the task function {name} cannot be sent to worker processes ({_one_line(exc)}); {fix}"
        ) from None


def _future_result(fut: Future[list[_Outcome]], chunk: list[Task]) -> list[_Outcome]:
    try:
        return fut.result()
    except BrokenProcessPool as exc:
        raise StickslipError(
            f"a worker process died while running task {_describe(chunk[0])} ({_one_line(exc)}); "
            "it may have run out of memory or crashed"
        ) from None
    except Exception as exc:  # e.g. the function or a task could not be pickled
        raise StickslipError(
            f"could not run task {_describe(chunk[0])} in a worker process ({_one_line(exc)}); "
            "the task function must be a top-level function of an importable module"
        ) from None


def _shutdown_now(pool: ProcessPoolExecutor) -> None:
    """Cancel queued work and stop the workers without waiting for running tasks."""
    processes = dict(getattr(pool, "_processes", None) or {})
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in processes.values():
        try:
            proc.terminate()
        except (OSError, AttributeError):
            pass
    for proc in processes.values():
        try:
            proc.join(timeout=5)
        except (OSError, AttributeError, AssertionError):
            pass


def _dask() -> Any:
    try:
        import dask.distributed as dd
    except ImportError:
        raise StickslipError(
            "running on a Dask cluster needs dask.distributed: pip install stickslip[distributed]"
        ) from None
    return dd


def _run_dask(
    fn: TaskFn,
    todo: list[Task],
    record: Callable[[Task, str], None],
    settings: EngineSettings,
    group_by: Callable[[Task], Hashable] | None,
) -> None:
    dd = _dask()
    scheduler = settings.scheduler
    own = not isinstance(scheduler, dd.Client)
    if own:
        try:
            client = dd.Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError, ValueError, TypeError) as exc:
            raise StickslipError(
                f"cannot connect to the Dask scheduler {scheduler!r} ({_one_line(exc)}); "
                "check --scheduler (e.g. tcp://HOST:8786)"
            ) from None
    else:
        client = scheduler
    futures: dict[Any, list[Task]] = {}
    try:
        size = settings.chunksize
        if size is None:
            try:
                n_threads = sum(client.nthreads().values())
            except Exception:
                n_threads = 1
            size = _auto_chunksize(len(todo), max(1, n_threads))
        for chunk in _chunks(todo, size, group_by):
            fut = client.submit(_run_chunk, fn, chunk, settings.blas_threads, pure=False)
            futures[fut] = chunk
        for fut in dd.as_completed(list(futures), loop=client.loop):
            chunk = futures.pop(fut)
            try:
                outcomes = fut.result()
            except Exception as exc:
                raise StickslipError(
                    f"could not run task {_describe(chunk[0])} on the Dask cluster "
                    f"({_one_line(exc)})"
                ) from None
            failure = _handle(chunk, outcomes, record)
            if failure is not None:
                raise failure
    finally:
        if futures:
            try:
                client.cancel(list(futures))
            except Exception:
                pass
        if own:
            client.close()
