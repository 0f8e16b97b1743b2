"""Safe output: atomic writes, no silent overwrites, nothing half-written or lost on failure.

Every file stickslip writes goes through a temporary file in the target's folder, is flushed
to disk and renamed over the target, so a reader sees the old file or the new one, never half
of one. The rules, shared by every command:

- An existing output is replaced only with ``force``; a target that is a folder, an empty path
  or a folder that does not exist is refused in one line.
- Files are created with the user's umask (0644 under the usual 022), as ``open`` would.
- An ``OSError`` while writing (read-only file system, full disk, no permission) becomes one
  :class:`~stickslip._errors.StickslipError` line naming the file; the temporary file is
  removed and an existing output is left as it was.
- Several outputs that belong together (a CSV and its JSON sidecar) land together or not at
  all (:func:`write_files_atomically`).
- An output folder (:func:`staged_directory`) is filled in a staging folder first. A new folder
  appears whole; into an existing one only the files of this run are moved, with ``force``;
  the folder's other files stay. The folder's manifest (:data:`MANIFEST`) lists what stickslip
  wrote there, so files of an earlier run that this run does not write again are removed and
  a user's own files are never touched.
- Temporary files and staging folders are named ``.stickslip-tmp.<pid>.<name>...``: removed on
  failure, on Ctrl-C and on SIGTERM (the CLI turns SIGTERM into an exception), and, if a run was
  killed outright, by the next write into the same folder (their process is gone).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator, Mapping
from pathlib import Path

from ._errors import StickslipError

__all__ = [
    "MANIFEST",
    "TMP_PREFIX",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_new",
    "check_output_folder",
    "remove_stale_temporaries",
    "staged_directory",
    "write_files_atomically",
]

#: Prefix of every temporary file or folder stickslip creates next to an output.
TMP_PREFIX = ".stickslip-tmp."
#: The file in an output folder that lists the files stickslip wrote there.
MANIFEST = ".stickslip-manifest.json"
_TMP_RE = re.compile(re.escape(TMP_PREFIX) + r"(\d+)\.")


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _file_mode() -> int:
    return 0o666 & ~_umask()


def _dir_mode() -> int:
    return 0o777 & ~_umask()


def _oserror(path: Path, exc: OSError) -> StickslipError:
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    elif exc.errno == errno.EROFS:
        reason = "read-only file system"
    elif exc.errno in (errno.EACCES, errno.EPERM):
        reason = "permission denied"
    return StickslipError(f"cannot write {path}: {reason.lower()}")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # someone else's live process
        return True
    return True


def remove_stale_temporaries(folder: str | os.PathLike[str]) -> list[Path]:
    """Remove stickslip's temporary files and staging folders in ``folder`` whose process is
    gone (a run killed with ``kill -9``); returns what was removed."""
    removed: list[Path] = []
    try:
        entries = list(Path(folder).iterdir())
    except OSError:
        return removed
    for p in entries:
        m = _TMP_RE.match(p.name)
        if m is None or _pid_alive(int(m.group(1))):
            continue
        with contextlib.suppress(OSError):
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    return removed


def _check_target(p: Path, *, force: bool) -> None:
    if str(p) in ("", "."):
        raise StickslipError("the output path is empty; give a file name")
    if p.is_dir():
        raise StickslipError(f"{p} is a folder; give a file name for the output")
    if p.exists() and not force:
        raise StickslipError(
            f"{p} already exists; pass --force to overwrite it (force=True from Python)"
        )
    parent = p.absolute().parent
    if not parent.is_dir():
        raise StickslipError(f"folder {parent} does not exist; create it first")


def check_new(paths: Iterable[str | os.PathLike[str]], *, force: bool) -> None:
    """Refuse to go on when an output is not a writable file name, or exists without ``force``."""
    for p in map(Path, paths):
        _check_target(p, force=force)


def _tmp_file(p: Path) -> tuple[int, str]:
    try:
        fd, tmp = tempfile.mkstemp(
            prefix=f"{TMP_PREFIX}{os.getpid()}.{p.name}.", suffix=".tmp", dir=p.absolute().parent
        )
    except OSError as exc:
        raise _oserror(p, exc) from None
    os.fchmod(fd, _file_mode())
    return fd, tmp


def _write_tmp(p: Path, data: bytes) -> str:
    fd, tmp = _tmp_file(p)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise _oserror(p, exc) from None
        raise
    return tmp


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, force: bool = False) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    write_files_atomically({Path(path): data}, force=force)


def atomic_write_text(path: str | os.PathLike[str], text: str, *, force: bool = False) -> None:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    atomic_write_bytes(path, text.encode("utf-8"), force=force)


def write_files_atomically(files: Mapping[Path, bytes], *, force: bool) -> None:
    """Write several files so that all land or none does.

    Every target is checked and every file written to a temporary file (flushed to disk) before
    any target is replaced; an existing target is kept as a hard link until all renames
    succeeded, so a failure part-way puts the old files back.
    """
    targets = [Path(p) for p in files]
    check_new(targets, force=force)
    for folder in {p.absolute().parent for p in targets}:
        remove_stale_temporaries(folder)
    staged: list[tuple[str, Path]] = []
    backups: list[tuple[str | None, Path]] = []
    try:
        for p, data in zip(targets, files.values(), strict=True):
            staged.append((_write_tmp(p, data), p))
        for tmp, p in staged:
            backup = None
            if p.exists():
                backup = f"{tmp}.old"
                try:
                    os.link(p, backup)
                except OSError:  # no hard links here: keep a copy instead
                    shutil.copy2(p, backup)
            backups.append((backup, p))
            try:
                os.replace(tmp, p)
            except OSError as exc:
                raise _oserror(p, exc) from None
    except BaseException:
        # put back what was already replaced, newest first
        done = {p for tmp, p in staged if not os.path.exists(tmp)}
        for backup, p in reversed(backups):
            if p in done:
                with contextlib.suppress(OSError):
                    if backup is not None:
                        os.replace(backup, p)
                    else:
                        os.unlink(p)
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        for backup, _ in backups:
            if backup is not None:
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(backup)
        raise
    for backup, _ in backups:
        if backup is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(backup)


def _manifest(out: Path) -> set[str]:
    try:
        data = json.loads((out / MANIFEST).read_text(encoding="utf-8"))
        files = data.get("files", [])
        return {f for f in files if isinstance(f, str) and "/" not in f and f not in ("", "..")}
    except (OSError, ValueError, AttributeError):
        return set()


def _entries(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name != MANIFEST and not _TMP_RE.match(p.name))


def check_output_folder(out: str | os.PathLike[str], *, force: bool, option: str = "--out") -> None:
    """Refuse an output folder that cannot be written, or holds results without ``force``.

    Call it before any work, so that a refusal costs nothing; :func:`staged_directory` checks
    again when it starts. ``option`` is the command-line option that names the folder (for
    the advice).
    """
    out = Path(out)
    if str(out) in ("", "."):
        raise StickslipError(
            f"the output folder is empty; give a folder name (e.g. {option} results)"
        )
    if out.exists() and not out.is_dir():
        raise StickslipError(f"{out} exists and is not a folder; choose another {option}")
    parent = out.absolute().parent
    if not parent.is_dir():
        raise StickslipError(f"folder {parent} does not exist; create it first")
    if out.is_dir() and not force:
        remove_stale_temporaries(out)
        names = _entries(out)
        if names:
            raise StickslipError(f"{out} already holds results; pass --force to replace them")


@contextlib.contextmanager
def staged_directory(out: str | os.PathLike[str], *, force: bool) -> Iterator[Path]:
    """Yield a staging folder; on success its files become the output folder ``out``.

    A new ``out`` appears whole (one rename). An existing ``out`` (with ``force``, unless it is
    empty) gets this run's files moved in one by one (each rename atomic); files an earlier
    stickslip run wrote there and this one does not are removed; anything else in the folder
    stays. On failure the staging folder is removed and ``out`` is left as it was.
    """
    out = Path(out)
    check_output_folder(out, force=force)
    parent = out.absolute().parent
    remove_stale_temporaries(parent)
    try:
        tmp = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{os.getpid()}.{out.name}.", dir=parent))
    except OSError as exc:
        raise _oserror(out, exc) from None
    os.chmod(tmp, _dir_mode())
    try:
        yield tmp
        written = sorted(p.name for p in tmp.iterdir())
        (tmp / MANIFEST).write_text(json.dumps({"files": written}, indent=1) + "\n")
        for p in tmp.iterdir():
            if p.is_file():
                os.chmod(p, _file_mode())
        if not out.exists():
            os.replace(tmp, out)
            return
        _merge_into(tmp, out, written)
    except OSError as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        raise _oserror(out, exc) from None
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    shutil.rmtree(tmp, ignore_errors=True)


def _merge_into(tmp: Path, out: Path, written: list[str]) -> None:
    """Move the staged files into an existing folder; drop stale files of earlier runs."""
    remove_stale_temporaries(out)
    earlier = _manifest(out)
    for name in written:
        target = out / name
        if target.is_dir() and not target.is_symlink():
            if name not in earlier:
                raise StickslipError(
                    f"{target} is a folder stickslip did not write; move it away or choose "
                    "another --out"
                )
            shutil.rmtree(target)
        os.replace(tmp / name, target)
    for name in sorted(earlier - set(written)):
        stale = out / name
        with contextlib.suppress(OSError):
            if stale.is_dir() and not stale.is_symlink():
                shutil.rmtree(stale)
            else:
                stale.unlink()
    os.replace(tmp / MANIFEST, out / MANIFEST)
