"""Sweep and Monte Carlo folders a user can trust with a day's data (issue 18, items 2-4).

The folder records the whole request, a bare ``--resume`` restores it and another request is
refused naming the difference; one run at a time (a lock naming the running pid); journal lines
checked when read; nothing deleted or created by a refused run; journals written before these
records (by main at 9c5962a, in tests/data) still resume.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from _helpers import run
from _sweep_tasks import fail_at_task, sleep_task
from stickslip._errors import StickslipError
from stickslip._sweep.engine import (
    JOURNAL_NAME,
    LOCK_NAME,
    REQUEST_NAME,
    RequestMismatch,
    grid,
    read_request,
    run_tasks,
    sweep_folder,
)

DATA = Path(__file__).resolve().parent / "data" / "main_9c5962a"
SMALL = ["--frequencies-hz", "100,200", "--methods", "inverse", "--mu-static", "0.5,0.6"]
QUIET = ["--serial", "--no-progress"]


def one_line(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir()) if p.name != LOCK_NAME}


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    """A finished 4-point sweep folder (copied by each test that changes it)."""
    out = tmp_path_factory.mktemp("small") / "sw"
    code = run_cli(["sweep", "--out", str(out), *SMALL, "--paper-threshold", *QUIET])
    assert code == 0
    return out


def run_cli(args: list[str]) -> int:
    from stickslip._cli.main import main

    return main(args)


def copy_of(folder: Path, tmp_path: Path) -> Path:
    dst = tmp_path / folder.name
    shutil.copytree(folder, dst)
    return dst


# --- the request record and resume --------------------------------------------------------------


def test_the_folder_records_the_whole_request(small_sweep):
    req = read_request(small_sweep)
    assert req is not None
    assert req["study"] == "sweep"
    assert req["frequencies_hz"] == [100.0, 200.0] and req["methods"] == ["inverse"]
    assert req["axes"] == {"mu_static": [0.5, 0.6]}
    assert req["threshold"] == 0.035
    assert req["limits"] == {"low": -150.0, "high": 150.0, "slew_per_s": None}
    assert req["device"]["friction"]["model"] == "coulomb" and "cutoff_hz" in req["drive"]
    assert "[model]" in req["model"] or "zeros" in req["model"]


def test_a_bare_resume_restores_the_request(small_sweep, tmp_path, capsys):
    out = copy_of(small_sweep, tmp_path)
    before = (out / "speed.csv").read_text()
    journal = (out / JOURNAL_NAME).read_text().splitlines(keepends=True)
    (out / JOURNAL_NAME).write_text("".join(journal[:2]))  # as if interrupted after 2 points
    (out / "speed.csv").unlink()
    code, stdout, err = run(["sweep", "--resume", str(out), *QUIET], capsys)
    assert code == 0, err
    assert "4 points (2 resumed)" in stdout
    assert (out / "speed.csv").read_text() == before  # same grid, axes, threshold, speeds
    assert json.loads((out / "sweep.json").read_text())["threshold"] == 0.035
    # options given again, when they are the recorded ones, are accepted
    code, stdout, err = run(["sweep", "--resume", str(out), *SMALL, *QUIET], capsys)
    assert code == 0 and "(4 resumed)" in stdout, err


@pytest.mark.parametrize(
    "extra, names",
    [
        (["--frequencies-hz", "100,300"], "frequencies_hz"),
        (["--methods", "inverse,dc-gain"], "methods"),
        (["--mu-static", "0.5"], "axes.mu_static"),
        (["--amplitudes", "40"], "axes.amplitude"),
        (["--threshold", "0.01"], "threshold"),
        (["--input-range", "none"], "limits"),
        (["--slew-rate", "1e6"], "limits.slew_per_s"),
    ],
)
def test_a_resume_that_changes_the_request_is_refused(small_sweep, tmp_path, capsys, extra, names):
    out = copy_of(small_sweep, tmp_path)
    before = snapshot(out)
    code, _, err = run(["sweep", "--resume", str(out), *extra, *QUIET], capsys)
    line = one_line(err)
    assert code == 2
    assert f"{out} was started with another request, it differs in {names}" in line
    assert f"`stickslip sweep --resume {out}` without those options" in line
    assert snapshot(out) == before  # nothing written, nothing mixed in


def test_a_resume_with_another_device_names_the_parameter(small_sweep, tmp_path, capsys):
    from stickslip._motor.devicefile import load_device, paper_device_path, save_device

    out = copy_of(small_sweep, tmp_path)
    device, drive = load_device(paper_device_path())
    from dataclasses import replace

    other = replace(device, friction=replace(device.friction, mu_kinetic=0.12))
    path = tmp_path / "other.toml"
    save_device(other, path, drive=drive)
    code, _, err = run(["sweep", "--resume", str(out), "--device", str(path), *QUIET], capsys)
    assert code == 2 and "device.friction.mu_kinetic" in one_line(err)


def test_the_engine_refuses_another_request_itself(tmp_path):
    tasks = grid(x=[1, 2])
    run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, request={"x": [1, 2]})
    with pytest.raises(RequestMismatch, match=r"differs in x \(\[1, 2\] recorded, \[1, 3\] now\)"):
        run_tasks(
            fail_at_task, tasks, executor="serial", out_dir=tmp_path, resume=True,
            request={"x": [1, 3]},
        )  # fmt: skip
    res = run_tasks(
        fail_at_task, tasks, executor="serial", out_dir=tmp_path, resume=True,
        request={"x": [1, 2]}, progress=False,
    )  # fmt: skip
    assert res.n_resumed == 2


def test_montecarlo_bare_resume_and_changed_request(tmp_path, capsys):
    out = tmp_path / "mc"
    args = ["montecarlo", "--out", str(out), "--samples", "3", "--seed", "4", *QUIET]
    code, _, err = run(args, capsys)
    assert code == 0, err
    first = json.loads((out / "montecarlo.json").read_text())
    assert read_request(out)["seed"] == 4 and read_request(out)["samples"] == 3
    code, _, err = run(["montecarlo", "--out", str(out), "--resume", *QUIET], capsys)
    assert code == 0, err
    assert json.loads((out / "montecarlo.json").read_text()) == first
    before = snapshot(out)
    for extra, name in (
        (["--seed", "5"], "seed"),
        (["--frequency-spread", "0.03"], "frequency_spread"),
        (["--samples", "4"], "samples"),
        (["--frequencies-hz", "150"], "frequencies_hz"),
    ):
        code, _, err = run(["montecarlo", "--out", str(out), "--resume", *extra, *QUIET], capsys)
        assert code == 2 and f"it differs in {name} " in one_line(err), err
        assert "montecarlo --out" in err
    assert snapshot(out) == before


# --- journals written before request records (main at 9c5962a) --------------------------------


# the journals were written with the paper device shipped then (before issue 14's recalibration)
OLD_DEVICE = ["--device", str(DATA / "paper_device.toml")]


def test_a_journal_of_main_resumes(tmp_path, capsys):
    out = copy_of(DATA / "sweep", tmp_path)
    old_csv = (out / "speed.csv").read_text()
    args = ["--frequencies-hz", "80,160", "--methods", "inverse,dc-gain", "--mu-static", "0.5,0.6"]
    args += OLD_DEVICE
    code, stdout, err = run(["sweep", "--resume", str(out), *args, *QUIET], capsys)
    assert code == 0, err
    assert "8 points (8 resumed)" in stdout
    assert (out / "speed.csv").read_text() == old_csv
    assert read_request(out)["frequencies_hz"] == [80.0, 160.0]  # recorded from now on
    code, stdout, err = run(["sweep", "--resume", str(out), *QUIET], capsys)  # bare, now
    assert code == 0 and "(8 resumed)" in stdout, err


def test_a_journal_of_main_resumed_with_other_options_is_refused(tmp_path, capsys):
    out = copy_of(DATA / "sweep", tmp_path)
    before = snapshot(out)
    # bare: the defaults (30:200:10, no axes) are not the grid the journal was written for
    code, _, err = run(["sweep", "--resume", str(out), *QUIET], capsys)
    line = one_line(err)
    assert code == 2 and "results.jsonl holds 8 result(s) of tasks outside this request" in line
    assert snapshot(out) == before and not (out / REQUEST_NAME).exists()


def test_a_montecarlo_journal_of_main_resumes(tmp_path, capsys):
    out = copy_of(DATA / "montecarlo", tmp_path)
    old = json.loads((out / "montecarlo.json").read_text())
    args = ["--samples", "2", "--frequencies-hz", "200", *OLD_DEVICE]
    code, _, err = run(["montecarlo", "--out", str(out), "--resume", *args, *QUIET], capsys)
    assert code == 0, err
    assert json.loads((out / "montecarlo.json").read_text()) == old
    code, _, err = run(["montecarlo", "--out", str(out), "--resume", "--seed", "1", *QUIET], capsys)
    assert code == 2 and "it differs in seed" in one_line(err)


# --- journal lines checked on reading -------------------------------------------------------------


@pytest.mark.parametrize(
    "edit, problem",
    [
        (lambda r: r | {"speed": float("nan")}, "holds NaN, which is not a number"),
        (lambda r: r | {"speed": "fast"}, "speed must be a finite number, got 'fast'"),
        (lambda r: r | {"raw_speed": 1e400}, "raw_speed is not a finite number"),
        (lambda r: r | {"colour": 1}, "unknown keys ['colour']"),
        (lambda r: {k: v for k, v in r.items() if k != "unit"}, "unit must be a text"),
        (lambda r: r | {"feasible": "yes"}, "feasible must be true or false"),
    ],
)
def test_a_bad_journal_line_is_refused_naming_file_and_line(
    small_sweep, tmp_path, capsys, edit, problem
):
    out = copy_of(small_sweep, tmp_path)
    lines = (out / JOURNAL_NAME).read_text().splitlines()
    entry = json.loads(lines[1])
    entry["result"] = edit(entry["result"])
    text = json.dumps(entry)  # NaN and 1e400 (inf) are written as JSON's NaN / Infinity
    lines[1] = text.replace("Infinity", "1e400")
    (out / JOURNAL_NAME).write_text("\n".join(lines) + "\n")
    (out / "speed.csv").unlink()
    code, _, err = run(["sweep", "--resume", str(out), *QUIET], capsys)
    line = one_line(err)
    assert code == 2
    assert f"{out / JOURNAL_NAME} line 2" in line and problem in line, line
    assert not (out / "speed.csv").exists()  # never written into speed.csv


def test_a_bad_journal_record_is_refused_by_the_engine(tmp_path):
    tasks = grid(x=[1, 2, 3])
    run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, progress=False)
    path = tmp_path / JOURNAL_NAME
    lines = path.read_text().splitlines()
    for bad, problem in (
        ('{"task_id": "a", "task": {}, "result": {}, "extra": 1}', "unknown keys ['extra']"),
        ('{"task_id": "a", "task": {}}', "lacks result"),
        ('{"task_id": 7, "task": {}, "result": {}}', "task_id must be a non-empty string"),
        ("[1, 2]", "is not a journal record"),
        ('{"task_id": "a", "task": {"x": -Infinity}, "result": {}}', "holds -Infinity"),
    ):
        path.write_text("\n".join([lines[0], bad, *lines[1:]]) + "\n")
        with pytest.raises(StickslipError, match="line 2") as info:
            run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, resume=True)
        assert problem in str(info.value) and "\n" not in str(info.value)
        # as the last line too: it parses, so it is not a half-written line to drop
        path.write_text("\n".join([*lines, bad]) + "\n")
        with pytest.raises(StickslipError, match=f"line {len(lines) + 1}") as info:
            run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, resume=True)
        assert problem in str(info.value)


def test_a_task_returning_nan_fails_and_nothing_is_journaled(tmp_path):
    from _sweep_tasks import nan_task

    with pytest.raises(StickslipError, match=r"non-finite number \(value\)") as info:
        run_tasks(nan_task, grid(x=[1]), executor="serial", out_dir=tmp_path / "o")
    assert "\n" not in str(info.value)
    assert not (tmp_path / "o").exists()  # a fresh folder whose first task failed is removed


# --- a refused run deletes nothing and leaves nothing -------------------------------------------


def test_a_refused_run_leaves_no_folder_and_does_not_block_the_fixed_run(tmp_path, capsys):
    out = tmp_path / "sw"
    code, _, err = run(["sweep", "--out", str(out), *SMALL, "--methods", "bogus", *QUIET], capsys)
    assert code == 2 and "unknown method" in one_line(err)
    assert not out.exists()
    code, _, err = run(["sweep", "--out", str(out), *SMALL, *QUIET], capsys)
    assert code == 0, err
    mc = tmp_path / "mc"
    code, _, err = run(["montecarlo", "--out", str(mc), "--frequency-spread", "7", *QUIET], capsys)
    assert code == 2 and "frequency_spread" in one_line(err) and not mc.exists()


def test_force_deletes_nothing_before_the_new_request_is_checked(small_sweep, tmp_path, capsys):
    out = copy_of(small_sweep, tmp_path)
    before = snapshot(out)
    for extra in (["--methods", "bogus"], ["--frequencies-hz", "60000"], ["--mu-static", "x"]):
        code, _, err = run(["sweep", "--out", str(out), "--force", *extra, *QUIET], capsys)
        assert code == 2, err
        one_line(err)
        assert snapshot(out) == before
    mc = tmp_path / "mc"
    assert run_cli(["montecarlo", "--out", str(mc), "--samples", "2", *QUIET]) == 0
    capsys.readouterr()
    mc_before = snapshot(mc)
    code, _, err = run(
        ["montecarlo", "--out", str(mc), "--force", "--frequency-spread", "7"], capsys
    )
    assert code == 2 and snapshot(mc) == mc_before


def test_force_replaces_only_what_stickslip_wrote(small_sweep, tmp_path, capsys):
    out = copy_of(small_sweep, tmp_path)
    (out / "notes.txt").write_text("mine")
    code, _, err = run(["sweep", "--out", str(out), *SMALL, *QUIET], capsys)
    assert code == 2 and "holds files stickslip did not write (notes.txt)" in one_line(err)
    code, stdout, err = run(
        ["sweep", "--out", str(out), "--force", "--frequencies-hz", "150", "--methods", "inverse",
         *QUIET],
        capsys,
    )  # fmt: skip
    assert code == 0 and "1 points (0 resumed)" in stdout, err
    assert (out / "notes.txt").read_text() == "mine"
    assert len((out / JOURNAL_NAME).read_text().splitlines()) == 1
    assert read_request(out)["frequencies_hz"] == [150.0]


# --- one run at a time ------------------------------------------------------------------------


HOLD_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from _sweep_tasks import sleep_task
from stickslip._sweep.engine import grid, run_tasks

if __name__ == "__main__":
    run_tasks(sleep_task, grid(index=list(range(400)), delay=[0.1]), executor="serial",
              out_dir={out!r}, progress=False)
"""


def _start_holder(tmp_path: Path, out: Path) -> subprocess.Popen:
    script = tmp_path / "hold.py"
    script.write_text(HOLD_SCRIPT.format(tests=str(Path(__file__).parent), out=str(out)))
    proc = subprocess.Popen([sys.executable, str(script)], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not ((out / JOURNAL_NAME).exists() and (out / JOURNAL_NAME).stat().st_size > 0):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the holding run did not start: {proc.communicate()[1]}")
        time.sleep(0.05)
    return proc


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX advisory locks")
def test_a_second_run_in_a_running_folder_is_refused_naming_the_pid(tmp_path, capsys):
    out = tmp_path / "busy"
    proc = _start_holder(tmp_path, out)
    try:
        for args in (
            ["sweep", "--out", str(out), "--force", *SMALL, *QUIET],
            ["sweep", "--resume", str(out), *QUIET],
            ["sweep", "--out", str(out), *SMALL, *QUIET],
            ["montecarlo", "--out", str(out), "--force", "--samples", "2", *QUIET],
        ):
            code, _, err = run(args, capsys)
            line = one_line(err)
            assert code == 2 and f"is in use by another run (pid {proc.pid})" in line, line
        with pytest.raises(StickslipError, match=f"pid {proc.pid}"):
            run_tasks(sleep_task, grid(index=[0], delay=[0.0]), out_dir=out, resume=True)
        assert proc.poll() is None  # the running sweep was not disturbed
        lines = (out / JOURNAL_NAME).read_text().splitlines()
        assert all(json.loads(x)["task"]["delay"] == 0.1 for x in lines)  # only its own lines
    finally:
        proc.kill()  # a crash: the kernel releases the lock
        proc.communicate()
    # released on the crash: the folder can be resumed at once
    res = run_tasks(
        sleep_task, grid(index=list(range(400)), delay=[0.1])[:1], executor="serial", out_dir=out,
        resume=True, progress=False,
    )  # fmt: skip
    assert res.n_resumed == 1


def test_the_lock_is_released_on_exit_and_reentrant_in_its_thread(tmp_path):
    import threading

    with sweep_folder(tmp_path / "f") as folder:
        with sweep_folder(folder):  # the same thread: allowed
            pass
        errors = []

        def other() -> None:
            try:
                with sweep_folder(folder):
                    pass
            except StickslipError as exc:
                errors.append(str(exc))

        t = threading.Thread(target=other)
        t.start()
        t.join()
        assert errors and "in use by another sweep of this process" in errors[0]
        (folder / JOURNAL_NAME).write_text('{"task_id": "a", "task": {}, "result": {}}\n')
    with sweep_folder(tmp_path / "f", resume=True):  # released
        pass
    assert (tmp_path / "f" / LOCK_NAME).exists()


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_sigterm_during_a_cli_sweep_keeps_the_journal_and_releases_the_lock(tmp_path):
    out = tmp_path / "sw"
    cmd = [sys.executable, "-m", "stickslip", "sweep", "--out", str(out),
           "--frequencies-hz", "30:200:1", "--no-progress", "--serial"]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while not ((out / JOURNAL_NAME).exists() and (out / JOURNAL_NAME).stat().st_size > 0):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"the sweep did not start: {proc.communicate()[1]}")
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (130, 143), err
    assert "--resume" in err
    done = len((out / JOURNAL_NAME).read_text().splitlines())
    assert 1 <= done < 342
    with sweep_folder(out, resume=True):  # the lock is free again
        pass
