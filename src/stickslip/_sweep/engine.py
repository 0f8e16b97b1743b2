"""Sweeps over parameter grids: serial, on local processes, or on a Dask cluster.

* :func:`grid` builds the tasks: the Cartesian product of named axes, each task a dict with a
  stable ``task_id`` (a short hash of its content).
* :func:`run_tasks` runs ``fn(task) -> dict`` over them and returns a :class:`SweepResult` whose
  results are in task order, so any executor gives exactly what a serial run gives.
  With ``out_dir``, every finished result is appended at once to the journal
  ``out_dir/results.jsonl`` (one JSON line ``{"task_id", "task", "result"}``, flushed and
  fsynced): Ctrl-C or a crash loses nothing finished, and ``resume=True`` carries on from it.
* :func:`speed_task` is a ready-made task function: the motor speed at one driving frequency and
  feedforward method (see :func:`stickslip._speed.motor_speed`).

Results are normalized through JSON (tuples become lists, ...), so a resumed result and a freshly
computed one are the same objects.
"""

from __future__ import annotations

import ast
import hashlib
import itertools
import json
import math
import multiprocessing
import os
import pickle
import signal
import sys
import time
import tokenize
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from types import FrameType
from typing import IO, Any, Literal, TypeAlias

from .._errors import StickslipError
from .._summary import summary_repr

__all__ = [
    "JOURNAL_NAME",
    "SweepInterrupted",
    "SweepResult",
    "grid",
    "run_tasks",
    "task_id",
]

Task: TypeAlias = dict[str, Any]
TaskFn: TypeAlias = Callable[[Task], Mapping[str, Any]]
Executor: TypeAlias = Literal["serial", "processes", "dask"]

JOURNAL_NAME = "results.jsonl"
ID_KEY = "task_id"

# ---------------------------------------------------------------------------------------------
# Tasks


def _canonical(value: Any) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), allow_nan=False)


def task_id(task: Mapping[str, Any]) -> str:
    """A stable 16-hex-digit id of a task's content (its ``task_id`` entry, if any, excluded)."""
    body = {k: v for k, v in task.items() if k != ID_KEY}
    try:
        text = _canonical(body)
    except (TypeError, ValueError) as exc:
        raise StickslipError(
            f"task {_describe(task)} is not JSON-serializable ({exc}); use numbers, strings, "
            "booleans, None, lists or small dicts"
        ) from None
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def grid(**axes: Sequence[Any]) -> list[Task]:
    """The Cartesian product of named axes, as task dicts with a ``task_id``.

    The order is deterministic: axes vary in the order given, the last one fastest
    (``grid(a=[1, 2], b=["x", "y"])`` gives a=1,b=x; a=1,b=y; a=2,b=x; a=2,b=y). Values must be
    JSON-serializable scalars or small dicts/lists; an axis must be a non-empty sequence without
    repeated values (a repeated value would repeat a task).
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
    tasks: list[Task] = []
    for combo in itertools.product(*values):
        task: Task = dict(zip(names, combo, strict=True))
        task[ID_KEY] = task_id(task)
        tasks.append(task)
    return tasks


def _describe(task: Mapping[str, Any]) -> str:
    """The task's axes on one line, e.g. ``frequency_hz=200.0, method='inverse'``."""
    skip = {ID_KEY, "context"}  # the fixed context is the same for every task
    return ", ".join(f"{k}={v!r}" for k, v in task.items() if k not in skip) or "{}"


def _one_line(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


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


# ---------------------------------------------------------------------------------------------
# Journal


@dataclass(frozen=True)
class _Entry:
    task_json: str  # canonical JSON of the task without its id
    result: dict[str, Any]


class _Journal:
    """The append-only ``results.jsonl`` of an output folder."""

    def __init__(self, out_dir: Path, *, resume: bool) -> None:
        self.dir = out_dir
        self.path = out_dir / JOURNAL_NAME
        try:
            out_dir.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise StickslipError(f"cannot create the output folder {out_dir}: {exc}") from None
        self.done: dict[str, _Entry] = {}
        exists = self.path.exists() and self.path.stat().st_size > 0
        if exists and not resume:
            raise StickslipError(
                f"{self.path} already holds results; pass --resume {out_dir} to carry on from "
                "them, or choose another folder"
            )
        if exists:
            self._load()
        try:
            self._fh: IO[str] = self.path.open("a", encoding="utf-8")
        except OSError as exc:
            raise StickslipError(f"cannot write {self.path}: {exc}") from None

    def _load(self) -> None:
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        last = max((i for i, raw in enumerate(lines) if raw.strip()), default=-1)
        offset = 0
        for i, raw in enumerate(lines):
            entry = self._parse(raw)
            if entry is None and raw.strip():
                if i != last:
                    raise StickslipError(
                        f"{self.path} line {i + 1} is corrupt; fix or delete that line, or "
                        "choose another folder"
                    )
                # A half-written last line (a crash while appending): drop it, so that the next
                # line starts clean.
                with self.path.open("r+b") as fh:
                    fh.truncate(offset)
                return
            if entry is not None:
                self.done.setdefault(entry[0], entry[1])
            offset += len(raw) + 1
        if not data.endswith(b"\n"):  # complete last line whose newline was not written
            with self.path.open("ab") as fh:
                fh.write(b"\n")

    @staticmethod
    def _parse(raw: bytes) -> tuple[str, _Entry] | None:
        try:
            entry = json.loads(raw)
            if (
                isinstance(entry, dict)
                and isinstance(entry.get(ID_KEY), str)
                and isinstance(entry.get("task"), dict)
                and isinstance(entry.get("result"), dict)
            ):
                return entry[ID_KEY], _Entry(_canonical(entry["task"]), entry["result"])
        except ValueError:
            pass
        return None

    def append(self, tid: str, task: Task, result_json: str) -> None:
        task_json = json.dumps({k: v for k, v in task.items() if k != ID_KEY})
        line = f'{{"task_id": {json.dumps(tid)}, "task": {task_json}, "result": {result_json}}}\n'
        self._fh.write(line)
        self._fh.flush()
        os.fsync(self._fh.fileno())

    def close(self) -> None:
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


def _progress_mode(progress: bool | Literal["tty", "log"]) -> Literal["tty", "log"] | None:
    if progress is False:
        return None
    if progress is True:
        try:
            return "tty" if sys.stderr.isatty() else "log"
        except (AttributeError, ValueError):
            return "log"
    if progress in ("tty", "log"):
        return progress
    raise StickslipError(f"progress must be True, False, 'tty' or 'log', got {progress!r}")


# ---------------------------------------------------------------------------------------------
# Running


# What a chunk of tasks sends back: per task, ("ok", result as JSON text) or ("error", message).
# The chunk stops at the first error.
_Outcome: TypeAlias = tuple[Literal["ok", "error"], str]


def _run_chunk(fn: TaskFn, chunk: list[Task]) -> list[_Outcome]:
    """Run tasks in a worker; errors come back as one-line messages (picklable, no traceback)."""
    out: list[_Outcome] = []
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
    try:
        return json.dumps(dict(result))
    except (TypeError, ValueError) as exc:
        raise TypeError(f"the task function returned a result that is not JSON ({exc})") from None


def _init_worker() -> None:
    """Process-pool worker: leave Ctrl-C to the parent, which cancels and shuts the pool down.

    The worker was started with SIGINT blocked (:func:`_sigint_held`), so a Ctrl-C that came while
    it was still starting up is pending; ignoring SIGINT before unblocking it drops that one too.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})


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


def _chunks(items: list[Task], size: int) -> Iterator[list[Task]]:
    for i in range(0, len(items), size):
        yield items[i : i + size]


class _TaskFailed(Exception):
    def __init__(self, task: Task, message: str) -> None:
        super().__init__(message)
        self.task = task
        self.message = message


def run_tasks(
    fn: TaskFn,
    tasks: Sequence[Mapping[str, Any]],
    *,
    executor: Executor = "processes",
    scheduler: Any = None,
    workers: int | None = None,
    out_dir: str | os.PathLike[str] | None = None,
    resume: bool = False,
    progress: bool | Literal["tty", "log"] = True,
    chunksize: int = 1,
) -> SweepResult:
    """Run ``fn(task) -> dict`` over ``tasks``; the results come back in task order.

    Parameters
    ----------
    fn
        a top-level (picklable) function of one task dict returning a dict of
        JSON-serializable values.
    tasks
        task dicts, e.g. from :func:`grid`; one without a ``task_id`` gets one from its
        content. Task ids must be unique.
    executor
        ``"serial"`` (in this process), ``"processes"`` (a local process pool,
        "spawn" start method, ``workers`` processes, default ``os.cpu_count()``) or
        ``"dask"`` (needs ``scheduler``).
    scheduler
        a Dask scheduler address (``"tcp://HOST:8786"``), a
        ``dask.distributed.Client`` (used, not closed), or a cluster such as ``LocalCluster``
        (a client is opened on it and closed at the end). Implies ``executor="dask"``;
        ``workers`` is then the cluster's business and ignored.
    workers
        number of local processes.
    out_dir
        folder for the journal ``results.jsonl`` (created if missing). Every finished
        result is appended at once, flushed and fsynced.
    resume
        take the results of tasks already in the journal instead of running them again
        (a half-written last line is dropped). Without it, a non-empty journal is refused.
    progress
        a progress bar on stderr: ``True`` redraws a line on a terminal and prints at
        most one line per 10 % otherwise; ``"tty"``/``"log"`` force either; ``False``.
    chunksize
        tasks sent to a worker at a time (more amortizes overhead on tiny tasks; a
        chunk's results are journaled when the whole chunk is done).

    With ``executor="processes"`` the workers are spawned: as with any ``multiprocessing``
    code, a script calling this must guard its entry point with ``if __name__ == "__main__":``
    (a call from the unguarded top level of the main script is refused with that fix).

    Raises
    ------
    StickslipError
        bad arguments, a refused journal, or a task that raised (the message
        names the task and the original error; the journal keeps what had finished).
    SweepInterrupted
        on Ctrl-C; carries the finished results as ``.result``.
    """
    t0 = time.perf_counter()
    all_tasks = _prepare(tasks)
    kind = _check_args(executor, scheduler, workers, chunksize, resume, out_dir)
    if kind == "processes":  # refused before the journal folder is created
        _check_importable(fn)
        _check_main_guard()
    mode = _progress_mode(progress)
    journal = None if out_dir is None else _Journal(Path(out_dir), resume=resume)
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

    try:
        if journal is not None:
            results.update(_resumed(journal, all_tasks))
        n_resumed = len(results)
        todo = [t for t in all_tasks if t[ID_KEY] not in results]
        bar = _Progress(len(all_tasks), n_resumed, mode)

        def record(task: Task, result_json: str) -> None:
            results[task[ID_KEY]] = json.loads(result_json)
            if journal is not None:
                journal.append(task[ID_KEY], task, result_json)
            bar.update()

        try:
            if not todo:
                pass
            elif kind == "serial":
                _run_serial(fn, todo, record)
            elif kind == "processes":
                n = workers if workers is not None else (os.cpu_count() or 1)
                _run_pool(fn, todo, record, max(1, min(n, len(todo))), chunksize)
            else:
                _run_dask(fn, todo, record, scheduler, chunksize)
        finally:
            bar.close()
    except KeyboardInterrupt:
        res = partial()
        where = (
            f"the finished results are in {journal.path}; run again with --resume {journal.dir} "
            "to carry on"
            if journal is not None
            else "nothing was saved: give an output folder (out_dir) to keep results"
        )
        raise SweepInterrupted(
            f"sweep interrupted after {len(res.tasks)} of {len(all_tasks)} tasks; {where}",
            result=res,
            n_total=len(all_tasks),
        ) from None
    except _TaskFailed as exc:
        saved = f"; finished results are in {journal.path}" if journal is not None else ""
        raise StickslipError(
            f"task {_describe(exc.task)} failed: {exc.message}{saved}"
        ) from exc.__cause__
    finally:
        if journal is not None:
            journal.close()
    return partial()


def _resumed(journal: _Journal, tasks: list[Task]) -> dict[str, dict[str, Any]]:
    """The journal's results for these tasks (checking that each id still means the same task)."""
    out: dict[str, dict[str, Any]] = {}
    for task in tasks:
        tid = task[ID_KEY]
        entry = journal.done.get(tid)
        if entry is None:
            continue
        body = {k: v for k, v in task.items() if k != ID_KEY}
        if entry.task_json != _canonical(body):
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


def _prepare(tasks: Sequence[Mapping[str, Any]]) -> list[Task]:
    out: list[Task] = []
    seen: set[str] = set()
    for task in tasks:
        if not isinstance(task, Mapping):
            raise StickslipError(f"a task must be a dict, got {task!r}")
        t = dict(task)
        tid = t.get(ID_KEY)
        if tid is None:
            tid = t[ID_KEY] = task_id(t)
        elif not isinstance(tid, str) or not tid:
            raise StickslipError(f"task_id must be a non-empty string, got {tid!r}")
        else:
            task_id(t)  # checks that the task is JSON
        if tid in seen:
            raise StickslipError(f"task {_describe(t)} appears twice (task_id {tid}); give it once")
        seen.add(tid)
        out.append(t)
    return out


def _check_args(
    executor: str,
    scheduler: Any,
    workers: int | None,
    chunksize: int,
    resume: bool,
    out_dir: object,
) -> str:
    if executor not in ("serial", "processes", "dask"):
        raise StickslipError(f"executor must be 'serial', 'processes' or 'dask', got {executor!r}")
    if scheduler is not None and executor == "serial":
        raise StickslipError("a Dask scheduler was given with executor='serial'; drop one")
    if scheduler is None and executor == "dask":
        raise StickslipError("the dask executor needs a scheduler address: --scheduler tcp://...")
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)):
        raise StickslipError(f"workers must be a positive integer, got {workers!r}")
    if workers is not None and workers < 1:
        raise StickslipError(f"workers must be a positive integer, got {workers!r}")
    if isinstance(chunksize, bool) or not isinstance(chunksize, int) or chunksize < 1:
        raise StickslipError(f"chunksize must be a positive integer, got {chunksize!r}")
    if resume and out_dir is None:
        raise StickslipError("resume needs the output folder of the earlier run (out_dir)")
    return "dask" if scheduler is not None else executor


def _run_serial(fn: TaskFn, todo: list[Task], record: Callable[[Task, str], None]) -> None:
    for task in todo:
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
    todo: list[Task],
    record: Callable[[Task, str], None],
    n_workers: int,
    chunksize: int,
) -> None:
    # "spawn": fresh interpreters, safe with numba, threads and any platform (fork after threads
    # are running can deadlock).
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_init_worker)
    pending: dict[Future[list[_Outcome]], list[Task]] = {}
    clean = False
    try:
        with _sigint_held():  # the workers are started by the submits
            for chunk in _chunks(todo, chunksize):
                pending[pool.submit(_run_chunk, fn, chunk)] = chunk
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
    scheduler: Any,
    chunksize: int,
) -> None:
    dd = _dask()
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
        for chunk in _chunks(todo, chunksize):
            futures[client.submit(_run_chunk, fn, chunk, pure=False)] = chunk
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
