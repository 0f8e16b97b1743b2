"""The sweep engine: a task function over many tasks, serially, on local processes or on a Dask
cluster, journaled and resumable. It knows tasks, processes, Dask, journals and output folders,
and nothing of what the tasks compute.

* :func:`grid` builds tasks: the Cartesian product of named axes, each task a dict with a stable
  ``task_id`` (a short hash of its content; :mod:`stickslip._sweep.tasks`).
* :class:`EngineSettings` says how to run them: executor, workers, Dask scheduler, progress,
  chunk size, BLAS threads.
* :func:`run_tasks` runs ``fn(task) -> dict`` over them and returns a :class:`SweepResult` whose
  results are in task order, so any executor gives exactly what a serial run gives. Tasks that
  share work (``group_by``) run together; chunks of tasks go to the workers, at most two per
  worker in flight.
* With an output folder (:mod:`stickslip._sweep.folder`): the journal ``results.jsonl`` (every
  finished result at once; a crash or Ctrl-C loses nothing finished, ``resume=True`` carries
  on; every line checked when read), the request record ``request.json`` (a resume must ask
  the same question) and a lock (one run at a time). A refused run creates and deletes nothing.

Results are normalized through JSON (tuples become lists, ...), so a resumed result and a freshly
computed one are the same objects.
"""

from __future__ import annotations

import ast
import contextlib
import json
import math
import multiprocessing
import os
import pickle
import signal
import sys
import time
import tokenize
from collections.abc import Callable, Hashable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass
from types import FrameType
from typing import Any, Literal, TypeAlias

from .._errors import StickslipError
from .folder import (
    JOURNAL_NAME,
    LOCK_NAME,
    REQUEST_NAME,
    RequestMismatch,
    ResultCheck,
    _check_request,
    _Journal,
    _resumed,
    check_request,
    read_request,
    sweep_folder,
)
from .tasks import (
    ID_KEY,
    SweepInterrupted,
    SweepResult,
    Task,
    TaskFn,
    _Canon,
    _canonical,
    _describe,
    _first_non_finite,
    _one_line,
    grid,
    task_id,
)

__all__ = [
    "ID_KEY",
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

Executor: TypeAlias = Literal["serial", "processes", "dask"]
Progress: TypeAlias = bool | Literal["tty", "log"]

_MAX_AUTO_CHUNK = 64  # tasks per chunk at most, when the chunk size is chosen automatically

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
