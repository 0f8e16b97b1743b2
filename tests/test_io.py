"""Tests of safe output (stickslip._io): atomic files and pairs, folders, permissions, errors,
temporary files after failures and kills."""

from __future__ import annotations

import errno
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

from stickslip._errors import StickslipError
from stickslip._io import (
    MANIFEST,
    TMP_PREFIX,
    atomic_write_text,
    check_output_folder,
    remove_stale_temporaries,
    staged_directory,
    write_files_atomically,
)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(TMP_PREFIX))


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


@pytest.fixture
def umask_022():
    old = os.umask(0o022)
    yield
    os.umask(old)


def test_files_get_the_users_umask(tmp_path, umask_022):
    atomic_write_text(tmp_path / "a.csv", "x\n")
    assert stat.S_IMODE((tmp_path / "a.csv").stat().st_mode) == 0o644
    os.umask(0o077)
    atomic_write_text(tmp_path / "b.csv", "x\n")
    assert stat.S_IMODE((tmp_path / "b.csv").stat().st_mode) == 0o600


def test_folders_get_the_users_umask(tmp_path, umask_022):
    with staged_directory(tmp_path / "out", force=False) as d:
        (d / "r.json").write_text("{}")
    assert stat.S_IMODE((tmp_path / "out").stat().st_mode) == 0o755
    assert stat.S_IMODE((tmp_path / "out" / "r.json").stat().st_mode) == 0o644


@pytest.mark.parametrize(
    ("name", "message"),
    [("", "the output path is empty"), ("sub", "is a folder"), ("nowhere/a.csv", "does not exist")],
)
def test_bad_targets_refused_in_one_line(tmp_path, name, message):
    (tmp_path / "sub").mkdir()
    target = Path(name) if name == "" else tmp_path / name
    with pytest.raises(StickslipError, match=message) as info:
        atomic_write_text(target, "x", force=True)
    assert "\n" not in str(info.value)
    assert leftovers(tmp_path) == []


def test_existing_output_needs_force(tmp_path):
    atomic_write_text(tmp_path / "a.csv", "old")
    with pytest.raises(StickslipError, match="already exists; pass --force"):
        atomic_write_text(tmp_path / "a.csv", "new")
    atomic_write_text(tmp_path / "a.csv", "new", force=True)
    assert (tmp_path / "a.csv").read_text() == "new"


@pytest.mark.parametrize(
    ("err", "reason"),
    [
        (errno.ENOSPC, "no space left on the device"),
        (errno.EROFS, "read-only file system"),
        (errno.EACCES, "permission denied"),
    ],
)
def test_write_errors_are_one_line_and_leave_the_old_file(tmp_path, monkeypatch, err, reason):
    atomic_write_text(tmp_path / "a.csv", "old")

    def failing_fsync(fd):
        raise OSError(err, os.strerror(err))

    monkeypatch.setattr(os, "fsync", failing_fsync)
    with pytest.raises(StickslipError, match=f"cannot write .*a.csv: {reason}"):
        atomic_write_text(tmp_path / "a.csv", "new", force=True)
    assert (tmp_path / "a.csv").read_text() == "old"
    assert leftovers(tmp_path) == []


def test_pair_lands_together_or_not_at_all(tmp_path, monkeypatch):
    a, b = tmp_path / "x.csv", tmp_path / "x.json"
    write_files_atomically({a: b"a0", b: b"b0"}, force=False)
    real_replace = os.replace
    calls = []

    def second_rename_fails(src, dst):
        calls.append(dst)
        if len(calls) == 2:
            raise OSError(errno.EIO, "I/O error")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", second_rename_fails)
    with pytest.raises(StickslipError, match="cannot write"):
        write_files_atomically({a: b"a1", b: b"b1"}, force=True)
    monkeypatch.setattr(os, "replace", real_replace)
    assert a.read_bytes() == b"a0" and b.read_bytes() == b"b0"
    assert leftovers(tmp_path) == []


def test_pair_with_a_folder_in_the_way_writes_nothing(tmp_path):
    (tmp_path / "x.csv").write_text("keep")
    (tmp_path / "x.json").mkdir()
    with pytest.raises(StickslipError, match=r"x\.json is a folder"):
        write_files_atomically({tmp_path / "x.csv": b"new", tmp_path / "x.json": b"{}"}, force=True)
    assert (tmp_path / "x.csv").read_text() == "keep"


def test_stale_temporaries_of_dead_runs_are_removed(tmp_path):
    pid = dead_pid()
    stale_file = tmp_path / f"{TMP_PREFIX}{pid}.big.csv.abc.tmp"
    stale_dir = tmp_path / f"{TMP_PREFIX}{pid}.r2.xyz"
    live = tmp_path / f"{TMP_PREFIX}{os.getpid()}.mine.csv.q.tmp"
    stale_file.write_text("half")
    stale_dir.mkdir()
    (stale_dir / "metrics.json").write_text("{}")
    live.write_text("in use")
    atomic_write_text(tmp_path / "out.csv", "x")
    assert not stale_file.exists() and not stale_dir.exists()
    assert live.exists()  # this process is alive
    assert remove_stale_temporaries(tmp_path) == []


def test_new_folder_appears_whole_and_failure_leaves_nothing(tmp_path):
    out = tmp_path / "r"
    with pytest.raises(RuntimeError), staged_directory(out, force=False) as d:
        (d / "metrics.json").write_text("{}")
        raise RuntimeError("boom")
    assert not out.exists() and leftovers(tmp_path) == []
    with staged_directory(out, force=False) as d:
        (d / "metrics.json").write_text("{}")
        assert not out.exists()
    assert sorted(p.name for p in out.iterdir()) == [MANIFEST, "metrics.json"]


def test_force_replaces_only_the_tools_files(tmp_path):
    out = tmp_path / "userdata"
    out.mkdir()
    (out / "thesis.txt").write_text("a year of work")
    with pytest.raises(StickslipError, match="already holds results; pass --force"):
        check_output_folder(out, force=False)
    with staged_directory(out, force=True) as d:
        (d / "compare.csv").write_text("1")
        (d / "compare.png").write_text("png")
    assert (out / "thesis.txt").read_text() == "a year of work"
    with staged_directory(out, force=True) as d:  # a second run writes fewer files
        (d / "compare.csv").write_text("2")
    names = sorted(p.name for p in out.iterdir())
    assert names == [MANIFEST, "compare.csv", "thesis.txt"]  # the stale png was ours
    assert (out / "compare.csv").read_text() == "2"
    assert (out / "thesis.txt").read_text() == "a year of work"


def test_failed_run_into_existing_folder_changes_nothing(tmp_path):
    out = tmp_path / "r"
    with staged_directory(out, force=False) as d:
        (d / "a.json").write_text("old")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(KeyboardInterrupt), staged_directory(out, force=True) as d:
        (d / "a.json").write_text("new")
        raise KeyboardInterrupt
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert leftovers(tmp_path) == []


def test_empty_existing_folder_needs_no_force(tmp_path):
    out = tmp_path / "empty"
    out.mkdir()
    with staged_directory(out, force=False) as d:
        (d / "x.json").write_text("{}")
    assert (out / "x.json").exists()


def test_sigterm_during_a_write_leaves_no_temporaries(tmp_path):
    script = textwrap.dedent(
        f"""
        import os, signal, sys
        from pathlib import Path
        from stickslip._cli.main import Terminated, sigterm_as_exception
        from stickslip._io import staged_directory
        out = Path({str(tmp_path / "r")!r})
        try:
            with sigterm_as_exception(), staged_directory(out, force=False) as d:
                (d / "half.json").write_text("{{")
                os.kill(os.getpid(), signal.SIGTERM)
                signal.pause()
        except Terminated:
            sys.exit(143)
        """
    )
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, timeout=120)
    assert proc.returncode == 143, proc.stderr
    assert list(tmp_path.iterdir()) == []


def test_cli_terminated_by_sigterm_exits_143_and_writes_nothing(tmp_path):
    """SIGTERM while the output is being written: the temporary file goes, nothing lands."""
    out = tmp_path / "big.csv"
    proc = subprocess.Popen(
        [sys.executable, "-m", "stickslip", "invert", "--waveform", "sawtooth",
         "--frequency-hz", "200", "--amplitude", "50", "--cycles", "5000", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while not leftovers(tmp_path) and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)  # signal once the temporary output file exists: mid-write
    assert leftovers(tmp_path), "the run never started writing"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 143, err
    assert b"Traceback" not in err
    assert list(tmp_path.iterdir()) == []
