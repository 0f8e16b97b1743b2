"""Safe output: atomic writes, no silent overwrites, nothing half-written on failure."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from ._errors import StickslipError


def check_new(paths: Iterable[str | os.PathLike[str]], *, force: bool) -> None:
    """Refuse to go on when any output already exists and ``force`` is not set."""
    for p in map(Path, paths):
        if p.exists() and not force:
            raise StickslipError(f"{p} already exists; pass --force (force=True) to overwrite it")
        if not p.parent.exists():
            raise StickslipError(f"folder {p.parent} does not exist; create it first")


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes, *, force: bool = False) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename."""
    p = Path(path)
    check_new([p], force=force)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def atomic_write_text(path: str | os.PathLike[str], text: str, *, force: bool = False) -> None:
    atomic_write_bytes(path, text.encode("utf-8"), force=force)


def write_files_atomically(files: dict[Path, bytes], *, force: bool) -> None:
    """Write several files so that either all land or none does (best effort on failure)."""
    check_new(files, force=force)
    staged: list[tuple[str, Path]] = []
    try:
        for p, data in files.items():
            fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
            staged.append((tmp, p))
            with os.fdopen(fd, "wb") as fh:
                fh.write(data)
        for tmp, p in staged:
            os.replace(tmp, p)
    except BaseException:
        for tmp, _ in staged:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise


@contextlib.contextmanager
def staged_directory(out: str | os.PathLike[str], *, force: bool) -> Iterator[Path]:
    """Yield a temporary folder next to ``out``; on success it replaces ``out``.

    On failure the temporary folder is removed and ``out`` is left as it was.
    """
    out = Path(out)
    if out.exists() and not force:
        raise StickslipError(f"{out} already exists; pass --force to replace it")
    if out.exists() and not out.is_dir():
        raise StickslipError(f"{out} exists and is not a folder; choose another --out")
    parent = out.absolute().parent
    if not parent.exists():
        raise StickslipError(f"folder {parent} does not exist; create it first")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        yield tmp
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old.", dir=parent))
        os.replace(out, old / "d")
    os.replace(tmp, out)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)
