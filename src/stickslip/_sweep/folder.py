"""Output folders of the sweep engine: the lock, the request record and the journal.

* ``results.jsonl``, the journal: one JSON line ``{"task_id", "task", "result"}`` per finished
  task, written (and flushed to the operating system) as it arrives, synced to disk at least
  once a second and at the end. Every line is checked when read (a JSON object with exactly
  those keys, finite numbers, and whatever the caller's result check asks); a bad one is refused
  naming the file and line.
* ``request.json``, the request record: the whole question the folder's tasks answer; a resume
  must ask the same (:func:`check_request`), :func:`read_request` gives it back.
* ``.stickslip-lock``: one run at a time per folder (an advisory ``flock``, released when the
  run ends or its process dies); a second run is refused naming the process holding it.

:func:`sweep_folder` prepares and holds a folder for one run.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import threading
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, TypeAlias

from .._errors import StickslipError
from .tasks import (
    ID_KEY,
    SweepInterrupted,
    Task,
    _Canon,
    _canonical,
    _describe,
    _differences,
    _first_non_finite,
    _one_line,
)

try:
    import fcntl
except ImportError:  # Windows: no advisory locks here; folders are not locked
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "JOURNAL_NAME",
    "LOCK_NAME",
    "REQUEST_NAME",
    "RequestMismatch",
    "check_request",
    "read_request",
    "sweep_folder",
]

ResultCheck: TypeAlias = Callable[[Mapping[str, Any]], None]

JOURNAL_NAME = "results.jsonl"
REQUEST_NAME = "request.json"
LOCK_NAME = ".stickslip-lock"
_REQUEST_FORMAT = 1
_FSYNC_INTERVAL_S = 1.0  # the journal is synced to disk at least this often (and at the end)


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


def _holds_results(path: Path, folder: Path, resume_hint: str | None = None) -> str:
    hint = resume_hint or f"--resume {folder}"
    return (
        f"{path} already holds results; carry on from them with {hint}, start afresh with "
        "--force, or choose another folder"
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
    resume_hint: str | None = None,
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
    resume_hint
        How a user resumes (for the refusal of a folder holding results; default
        ``--resume DIR``).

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
    with _folder_lock(folder):  # (refused: a folder created here is another run's by now)
        try:
            if not resume:
                held = [JOURNAL_NAME] if _journal_has_results(folder) else []
                held += [name for name in outputs if (folder / name).exists()]
                if held and not force:
                    raise StickslipError(_holds_results(folder / held[0], folder, resume_hint))
                if force:
                    for name in (JOURNAL_NAME, REQUEST_NAME, *outputs):
                        with contextlib.suppress(FileNotFoundError):
                            (folder / name).unlink()
            yield folder
        except BaseException as exc:
            interrupted = isinstance(exc, KeyboardInterrupt | SweepInterrupted)
            if created and not interrupted and not _journal_has_results(folder):
                _remove_own(folder, outputs)  # still holding the lock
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
