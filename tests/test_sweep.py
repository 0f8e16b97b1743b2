"""The sweep engine: grids, executors (serial, processes, Dask), journal, resume, interrupts."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from _sweep_tasks import fail_at_task, motor_speed_task, sleep_task
from stickslip._errors import StickslipError
from stickslip._motor.tasks import speed_task
from stickslip._sweep.engine import (
    JOURNAL_NAME,
    SweepInterrupted,
    SweepResult,
    grid,
    run_tasks,
    task_id,
)

TESTS_DIR = Path(__file__).resolve().parent
SPEED_GRID = {"frequency_hz": [100.0, 200.0, 400.0], "method": ["inverse", "dc-gain"]}


def journal_lines(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / JOURNAL_NAME).read_text().splitlines()]


class Counting:
    """A serial-only task function that records which tasks it ran."""

    def __init__(self, fn=motor_speed_task, interrupt_at=None):
        self.fn, self.interrupt_at, self.calls = fn, interrupt_at, []

    def __call__(self, task):
        if len(self.calls) == self.interrupt_at:
            raise KeyboardInterrupt
        self.calls.append(task["task_id"])
        return self.fn(task)


@pytest.fixture(scope="module")
def serial_speeds():
    tasks = grid(**SPEED_GRID)
    return tasks, run_tasks(motor_speed_task, tasks, executor="serial", progress=False)


# --- grid ---------------------------------------------------------------------------------------


def test_grid_order_and_stable_ids():
    tasks = grid(a=[1, 2], b=["x", "y"], c=[{"mu": 0.3}])
    assert [(t["a"], t["b"]) for t in tasks] == [(1, "x"), (1, "y"), (2, "x"), (2, "y")]
    body = json.dumps({"a": 1, "b": "x", "c": {"mu": 0.3}}, sort_keys=True, separators=(",", ":"))
    assert tasks[0]["task_id"] == hashlib.sha256(body.encode()).hexdigest()[:16]
    assert [t["task_id"] for t in tasks] == [
        t["task_id"] for t in grid(**{"a": [1, 2], "b": ["x", "y"], "c": [{"mu": 0.3}]})
    ]
    assert len({t["task_id"] for t in tasks}) == 4
    # the id depends on the content, not on the key order or on an existing task_id
    assert task_id({"b": "x", "a": 1, "c": {"mu": 0.3}, "task_id": "zz"}) == tasks[0]["task_id"]


@pytest.mark.parametrize(
    "axes",
    [{}, {"a": []}, {"a": "abc"}, {"a": [1, 1]}, {"a": [object()]}, {"task_id": [1]}],
)
def test_grid_rejects_bad_axes(axes):
    with pytest.raises(StickslipError):
        grid(**axes)


def test_rows_flatten_for_csv():
    res = SweepResult(
        tasks=({"task_id": "t1", "f": 1.0, "friction": {"mu": 0.3}},),
        results=({"speed": 2.0, "f": 3.0, "trace": [1, 2]},),
    )
    assert res.rows() == [
        {
            "task_id": "t1",
            "f": 1.0,
            "friction.mu": 0.3,
            "speed": 2.0,
            "result.f": 3.0,
            "trace": "[1, 2]",
        }
    ]


# --- executors give identical results, in task order ------------------------------------------


def test_serial_matches_direct_calls(serial_speeds):
    tasks, res = serial_speeds
    assert res.tasks == tuple(tasks)
    assert res.results == tuple(motor_speed_task(t) for t in tasks)
    assert len({r["speed"] for r in res.results}) == len(tasks)  # the points really differ
    assert res.n_resumed == 0 and res.elapsed_s > 0


def test_processes_match_serial(serial_speeds):
    tasks, serial = serial_speeds
    res = run_tasks(motor_speed_task, tasks, workers=2, chunksize=2, progress=False)
    assert res.tasks == serial.tasks
    assert res.results == serial.results


def test_processes_return_task_order_not_completion_order(tmp_path):
    # Task 0 is slow: it finishes last, the journal shows the completion order.
    tasks = grid(index=[0, 1, 2, 3], delay=[0.0])
    tasks[0]["delay"] = 1.5
    res = run_tasks(sleep_task, tasks, workers=2, out_dir=tmp_path, progress=False)
    assert [r["index"] for r in res.results] == [0, 1, 2, 3]
    assert [e["result"]["index"] for e in journal_lines(tmp_path)][-1] == 0
    assert len({r["pid"] for r in res.results}) == 2  # it really ran on two processes
    assert os.getpid() not in {r["pid"] for r in res.results}


def test_processes_refuse_a_function_workers_cannot_import():
    with pytest.raises(StickslipError, match="top level of a module"):
        run_tasks(lambda task: {}, grid(x=[1]), workers=1, progress=False)


def test_dask_local_cluster_matches_serial(serial_speeds):
    distributed = pytest.importorskip("dask.distributed")
    tasks, serial = serial_speeds
    with distributed.LocalCluster(
        processes=False, n_workers=1, threads_per_worker=1, dashboard_address=None
    ) as cluster:
        by_cluster = run_tasks(motor_speed_task, tasks, scheduler=cluster, progress=False)
        by_address = run_tasks(
            motor_speed_task,
            tasks,
            scheduler=cluster.scheduler_address,
            chunksize=4,
            progress=False,
        )
        with distributed.Client(cluster, set_as_default=False) as client:
            by_client = run_tasks(motor_speed_task, tasks, scheduler=client, progress=False)
            assert client.status == "running"  # the caller's client is left open
    for res in (by_cluster, by_address, by_client):
        assert res.tasks == serial.tasks
        assert res.results == serial.results


def test_dask_missing_says_how_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(StickslipError, match=r"pip install stickslip\[distributed\]") as info:
        run_tasks(motor_speed_task, grid(**SPEED_GRID), scheduler="tcp://localhost:8786")
    assert "\n" not in str(info.value)


def test_speed_task_is_the_motor_speed_call(serial_speeds):
    tasks, serial = serial_speeds
    for task, expected in zip(tasks, serial.results, strict=True):
        got = speed_task({**task, "cycles": 6, "steady_cycles": 3})
        assert got["speed"] == expected["speed"]
        assert got["unit"] == "rad/s"
    lugre = speed_task(
        {
            "frequency_hz": 200.0,
            "method": "inverse",
            "friction": "lugre",
            "cycles": 6,
            "steady_cycles": 3,
        }
    )
    assert lugre["speed"] != serial.results[2]["speed"]
    with pytest.raises(StickslipError, match="freq"):
        speed_task({"freq": 200.0, "method": "inverse"})
    with pytest.raises(StickslipError, match="friction"):
        speed_task({"frequency_hz": 200.0, "method": "inverse", "friction": "viscous"})


# --- journal and resume -------------------------------------------------------------------------


def test_journal_and_resume_skip_done_tasks(tmp_path, serial_speeds):
    tasks, serial = serial_speeds
    first = run_tasks(
        motor_speed_task, tasks[:3], executor="serial", out_dir=tmp_path / "run", progress=False
    )
    lines = journal_lines(tmp_path / "run")
    assert [e["task_id"] for e in lines] == [t["task_id"] for t in tasks[:3]]
    assert lines[0]["task"] == {k: v for k, v in tasks[0].items() if k != "task_id"}
    assert first.results == serial.results[:3]

    fn = Counting()
    res = run_tasks(
        fn, tasks, executor="serial", out_dir=tmp_path / "run", resume=True, progress=False
    )
    assert fn.calls == [t["task_id"] for t in tasks[3:]]
    assert res.n_resumed == 3
    assert res.results == serial.results and res.tasks == serial.tasks
    assert len(journal_lines(tmp_path / "run")) == 6

    again = Counting()
    res = run_tasks(
        again, tasks, executor="serial", out_dir=tmp_path / "run", resume=True, progress=False
    )
    assert again.calls == [] and res.n_resumed == 6 and res.results == serial.results


def test_existing_journal_without_resume_is_refused(tmp_path):
    tasks = grid(x=[1, 2])
    run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, progress=False)
    before = (tmp_path / JOURNAL_NAME).read_bytes()
    with pytest.raises(StickslipError, match=r"--resume .*another folder") as info:
        run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, progress=False)
    assert "\n" not in str(info.value)
    assert (tmp_path / JOURNAL_NAME).read_bytes() == before
    with pytest.raises(StickslipError, match="out_dir"):
        run_tasks(fail_at_task, tasks, executor="serial", resume=True)


@pytest.mark.parametrize("cut", ["garbage", "half"])
def test_half_written_last_line_is_tolerated(tmp_path, cut):
    tasks = grid(x=[1, 2, 3])
    run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, progress=False)
    path = tmp_path / JOURNAL_NAME
    text = path.read_text()
    if cut == "garbage":  # a crash while appending a 4th line
        path.write_text(text + '{"task_id": "0123", "task": {"x": 4}, "res')
        rerun = []
    else:  # the 3rd line itself was half written
        lines = text.splitlines(keepends=True)
        path.write_text("".join(lines[:2]) + lines[2][: len(lines[2]) // 2])
        rerun = [tasks[2]["task_id"]]
    fn = Counting(fail_at_task)
    res = run_tasks(fn, tasks, executor="serial", out_dir=tmp_path, resume=True, progress=False)
    assert fn.calls == rerun
    assert res.results == ({"x2": 2}, {"x2": 4}, {"x2": 6})
    assert [e["task"]["x"] for e in journal_lines(tmp_path)] == [1, 2, 3]  # every line parses


def test_corrupt_line_inside_the_journal_is_an_error(tmp_path):
    tasks = grid(x=[1, 2, 3])
    run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, progress=False)
    path = tmp_path / JOURNAL_NAME
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "{oops\n" + "".join(lines[1:]))
    with pytest.raises(StickslipError, match="line 2 is corrupt"):
        run_tasks(fail_at_task, tasks, executor="serial", out_dir=tmp_path, resume=True)


# --- failures and interrupts --------------------------------------------------------------------


@pytest.mark.parametrize("executor", ["serial", "processes"])
def test_failing_task_is_named_and_earlier_results_kept(tmp_path, executor):
    tasks = grid(x=[1, 2, 3, 4], fail=[False])
    tasks[2]["fail"] = True
    with pytest.raises(StickslipError) as info:
        run_tasks(
            fail_at_task, tasks, executor=executor, workers=2, out_dir=tmp_path, progress=False
        )
    msg = str(info.value)
    assert "x=3, fail=True" in msg and "ValueError: bad x = 3 second line" in msg
    assert "\n" not in msg
    done = {e["task"]["x"] for e in journal_lines(tmp_path)}
    assert {1, 2} <= done and 3 not in done
    if executor == "serial":
        assert done == {1, 2}
        assert isinstance(info.value.__cause__, ValueError)


def test_interrupt_keeps_finished_results_and_resumes(tmp_path, serial_speeds):
    tasks, serial = serial_speeds
    fn = Counting(interrupt_at=2)
    with pytest.raises(SweepInterrupted, match=f"--resume {tmp_path}") as info:
        run_tasks(fn, tasks, executor="serial", out_dir=tmp_path, progress=False)
    part = info.value.result
    assert part.tasks == serial.tasks[:2] and part.results == serial.results[:2]
    assert info.value.n_total == 6
    assert [e["task_id"] for e in journal_lines(tmp_path)] == [t["task_id"] for t in tasks[:2]]

    res = run_tasks(
        motor_speed_task, tasks, executor="serial", out_dir=tmp_path, resume=True, progress=False
    )
    assert res.n_resumed == 2 and res.results == serial.results


SIGINT_SCRIPT = """
import json, sys
sys.path.insert(0, {tests!r})
from _sweep_tasks import sleep_task
from stickslip._sweep.engine import SweepInterrupted, grid, run_tasks

if __name__ == "__main__":
    tasks = grid(index=list(range(12)), delay=[0.05])
    for t in tasks[4:]:
        t["delay"] = 60.0  # these are running or queued when Ctrl-C comes
    try:
        run_tasks(sleep_task, tasks, workers=2, out_dir={out!r}, progress=False)
    except SweepInterrupted as exc:
        print(json.dumps({{"done": len(exc.result.tasks), "message": str(exc)}}))
        sys.exit(3)
"""


def _ctrl_c(
    script: Path, ready: Callable[[], bool], what: str, settle_s: float
) -> tuple[int, str, str, float]:
    """Run ``script``, wait until ``ready()``, then ``settle_s`` more, and press Ctrl-C.

    The script runs in its own process group, so that the SIGINT reaches the workers too, as a
    terminal's Ctrl-C does. Returns the exit code, stdout, stderr and the seconds from the
    SIGINT to the exit.
    """
    proc = subprocess.Popen(
        [sys.executable, str(script)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 30
        while not ready():
            if time.monotonic() > deadline:
                pytest.fail(f"{what} did not come within 30 s")
            time.sleep(0.02)
        time.sleep(settle_s)
        t_sig = time.monotonic()
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=20)
        stopped_s = time.monotonic() - t_sig
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
    return proc.returncode, stdout, stderr, stopped_s


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_on_process_pool_stops_promptly_and_keeps_journal(tmp_path):
    script = tmp_path / "sweep.py"
    out = tmp_path / "out"
    script.write_text(textwrap.dedent(SIGINT_SCRIPT.format(tests=str(TESTS_DIR), out=str(out))))

    def four_done() -> bool:
        path = out / JOURNAL_NAME
        return path.exists() and path.read_text().count("\n") >= 4

    # after the first four tasks, the 60-s tasks are running 0.3 s later
    code, stdout, stderr, stopped_s = _ctrl_c(script, four_done, "the first four tasks", 0.3)
    assert code == 3, stderr
    assert stopped_s < 10, stopped_s  # did not wait for the 60-s tasks
    print(f"stopped {stopped_s:.2f} s after SIGINT")
    report = json.loads(stdout)
    assert report["done"] == 4
    assert f"--resume {out}" in report["message"]
    assert sorted(e["result"]["index"] for e in journal_lines(out)) == [0, 1, 2, 3]
    assert "Traceback" not in stderr  # the workers ignored the SIGINT quietly


UNGUARDED_SCRIPT = """
import sys
sys.path.insert(0, {tests!r})
from _sweep_tasks import sleep_task
from stickslip._errors import StickslipError
from stickslip._sweep.engine import grid, run_tasks

def main():
    return run_tasks(sleep_task, grid(index=[0, 1], delay=[0.0]), workers=2, progress=False)

try:
    main()
except StickslipError as exc:
    print(exc)
    sys.exit(2)
"""


def test_process_pool_from_an_unguarded_script_is_refused_with_the_fix(tmp_path):
    # A spawned worker re-runs the main script's top level as it starts: unguarded, that starts
    # the sweep again inside the worker and the pool breaks ("a worker process died").
    script = tmp_path / "unguarded.py"
    script.write_text(textwrap.dedent(UNGUARDED_SCRIPT.format(tests=str(TESTS_DIR))))
    proc = subprocess.run(
        [sys.executable, str(script)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 2, proc.stderr
    msg = proc.stdout.strip()
    assert msg.count("\n") == 0
    assert f"{script}, line 12, starts a sweep on worker processes" in msg
    assert 'if __name__ == "__main__":' in msg and "executor='serial'" in msg
    assert "Traceback" not in proc.stderr  # refused before any worker started


GUARDED_BODY = """
import sys
sys.path.insert(0, {tests!r})
from _sweep_tasks import sleep_task
from stickslip._sweep.engine import grid, run_tasks
"""


@pytest.mark.parametrize("layout", ["compound-guard", "python-m-package"])
def test_guarded_entry_points_are_not_refused(tmp_path, layout):
    body = textwrap.dedent(GUARDED_BODY.format(tests=str(TESTS_DIR)))
    call = "print(len(run_tasks(sleep_task, grid(index=[0, 1], delay=[0.0]), workers=2, "
    call += "progress=False).results))\n"
    if layout == "compound-guard":  # a guard the check must see through
        script = tmp_path / "s.py"
        script.write_text(body + 'if __name__ == "__main__" and len(sys.argv) > 0:\n    ' + call)
        cmd = [sys.executable, str(script)]
    else:  # workers do not run a package's __main__.py again: no guard needed there
        pkg = tmp_path / "pkg"
        pkg.mkdir()
        (pkg / "__init__.py").write_text("")
        (pkg / "__main__.py").write_text(body + call)
        cmd = [sys.executable, "-m", "pkg"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "2"


def test_sigint_held_blocks_in_any_thread_and_always_restores():
    import threading

    from stickslip._sweep.engine import _sigint_held

    if not hasattr(signal, "pthread_sigmask"):
        pytest.skip("no signal masks on this platform")
    seen: list[bool] = []

    def check() -> None:
        def blocked() -> bool:
            return signal.SIGINT in signal.pthread_sigmask(signal.SIG_BLOCK, ())

        with _sigint_held():
            seen.append(blocked())
        seen.append(blocked())
        try:
            with _sigint_held():
                raise RuntimeError("inside")
        except RuntimeError:
            pass
        seen.append(blocked())

    check()  # the main thread
    t = threading.Thread(target=check)
    t.start()
    t.join()
    assert seen == [True, False, False] * 2


def test_resume_refuses_results_of_an_older_simulator(tmp_path, monkeypatch):
    import stickslip as ss
    import stickslip._motor.tasks as sweep_mod
    from stickslip._device.bodies import RotaryDisk
    from stickslip._motor.motor import Device, Drive
    from stickslip._studies.speedsweep import speed_sweep

    kw = dict(frequencies_hz=[60.0], methods=("inverse",), executor="serial", progress=False)
    dev, drive = Device(RotaryDisk.paper_like()), Drive(cycles=6, steady_cycles=2)
    monkeypatch.setattr(sweep_mod, "SIMULATOR_VERSION", sweep_mod.SIMULATOR_VERSION - 1)
    speed_sweep(dev, ss.paper_model(), drive, out_dir=tmp_path, **kw)
    monkeypatch.undo()
    # refused, naming what differs, rather than mixed into the sweep
    with pytest.raises(StickslipError, match=r"differs in context\.simulator\); resume with the"):
        speed_sweep(dev, ss.paper_model(), drive, out_dir=tmp_path, resume=True, **kw)


STARTUP_SCRIPT = """
import json, pathlib, sys, time
sys.path.insert(0, {tests!r})
if __name__ == "__mp_main__":
    # A spawned worker re-imports this script: it is still starting up. A SIGINT delivered now
    # is recorded (then raised as usual). The parent's shutdown terminates its workers, and a
    # SIGTERM pending with the SIGINT would end the worker before any Python code ran: ignored
    # here, so that a delivered SIGINT always shows.
    import os, signal
    fd = os.open({hit!r}, os.O_WRONLY | os.O_CREAT | os.O_APPEND)

    def record(signum, frame):
        os.write(fd, b"x")
        raise KeyboardInterrupt

    signal.signal(signal.SIGINT, record)
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    time.sleep(4.0)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
from _sweep_tasks import sleep_task
from stickslip._sweep.engine import SweepInterrupted, grid, run_tasks

if __name__ == "__main__":
    pathlib.Path({marker!r}).write_text("pool starting")
    try:
        run_tasks(sleep_task, grid(index=[0, 1, 2], delay=[0.05]), workers=2, out_dir={out!r},
                  progress=False)
    except SweepInterrupted as exc:
        print(json.dumps({{"done": len(exc.result.tasks), "message": str(exc)}}))
        sys.exit(3)
"""


@pytest.mark.skipif(sys.platform == "win32", reason="POSIX signals")
def test_ctrl_c_while_workers_start_up_is_quiet(tmp_path):
    # Ctrl-C reaches the whole process group, workers included, and a spawned worker only ignores
    # it once its initializer has run: before that (importing numpy, scipy, the task's module) the
    # SIGINT used to end it with a KeyboardInterrupt traceback on stderr.
    script, out, marker = tmp_path / "sweep.py", tmp_path / "out", tmp_path / "marker"
    hit = tmp_path / "hit"
    text = STARTUP_SCRIPT.format(
        tests=str(TESTS_DIR), out=str(out), marker=str(marker), hit=str(hit)
    )
    script.write_text(textwrap.dedent(text))
    # 1.5 s after the script starts the pool, the workers are sleeping inside their start-up import
    code, stdout, stderr, _ = _ctrl_c(script, marker.exists, "the sweep script's start", 1.5)
    assert code == 3, stderr
    assert json.loads(stdout)["done"] == 0
    assert hit.exists() and hit.read_bytes() == b""  # the workers started; none saw the SIGINT
    assert "Traceback" not in stderr, stderr
    assert "KeyboardInterrupt" not in stderr, stderr


# --- progress -----------------------------------------------------------------------------------


def test_progress_is_bounded_on_a_log(capsys):
    run_tasks(fail_at_task, grid(x=list(range(200))), executor="serial")  # stderr is not a tty
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert 2 <= len(lines) <= 11
    assert "\r" not in captured.err
    assert "200/200" in lines[-1]


def test_progress_redraws_one_line_on_a_tty(capsys):
    run_tasks(fail_at_task, grid(x=list(range(200))), executor="serial", progress="tty")
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.count("\n") == 1 and captured.err.endswith("\n")
    assert 2 <= captured.err.count("\r") <= 10  # rate-limited redraws, not one per task
    assert "200/200 100%" in captured.err.rsplit("\r", 1)[-1]


def test_no_progress(capsys):
    run_tasks(fail_at_task, grid(x=[1, 2]), executor="serial", progress=False)
    assert capsys.readouterr().err == ""


# --- engine settings, grouping, canonical JSON, BLAS threads ---------------------------------


def test_engine_settings_are_checked_and_given_once():
    from stickslip._sweep.engine import EngineSettings, engine_settings

    assert EngineSettings().kind == "processes"
    assert EngineSettings(scheduler="tcp://h:1").kind == "dask"
    for bad in (
        {"executor": "threads"},
        {"executor": "serial", "scheduler": "tcp://h:1"},
        {"executor": "dask"},
        {"workers": 0},
        {"workers": True},
        {"chunksize": 1.5},
        {"blas_threads": 0},
        {"progress": 1},
    ):
        with pytest.raises(StickslipError):
            EngineSettings(**bad)
    assert engine_settings(None, executor="serial", progress=False) == EngineSettings(
        executor="serial", progress=False
    )
    with pytest.raises(StickslipError, match=r"engine=EngineSettings\(...\) or workers=, not both"):
        run_tasks(fail_at_task, grid(x=[1]), engine=EngineSettings(), workers=2)


def test_canonical_json_of_shared_parts_is_the_plain_one():
    from hypothesis import given
    from hypothesis import strategies as st

    from stickslip._sweep.engine import _Canon, _canonical

    leaves = (
        st.none()
        | st.booleans()
        | st.integers()
        | st.floats(allow_nan=False, allow_infinity=False)
        | st.text(max_size=5)
    )
    values = st.recursive(
        leaves,
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=4), c, max_size=3),
        max_leaves=12,
    )

    @given(st.dictionaries(st.text(max_size=6), values, max_size=5), values)
    def check(task, shared):
        canon = _Canon()
        for _ in range(2):  # the second time from the memo
            t = {**task, "ctx": shared}
            assert canon.body(t) == _canonical({k: v for k, v in t.items() if k != "task_id"})

    check()


def test_groups_run_together_and_results_stay_in_task_order():
    from stickslip._sweep.engine import _chunks

    tasks = grid(a=[1, 2, 3], g=["x", "y"], b=[0, 1])  # g varies slower than b
    by_g = lambda t: t["g"]  # noqa: E731
    chunks = _chunks(tasks, 4, by_g)  # groups of 6 do not fit: split, never mixed
    assert [(len(c), {t["g"] for t in c}) for c in chunks] == [
        (4, {"x"}),
        (2, {"x"}),
        (4, {"y"}),
        (2, {"y"}),
    ]
    assert sorted(t["task_id"] for c in chunks for t in c) == sorted(t["task_id"] for t in tasks)
    small = _chunks(tasks, 12, by_g)  # whole groups fit: one chunk of both groups, x first
    assert [t["g"] for t in small[0]] == ["x"] * 6 + ["y"] * 6
    fn = Counting(fail_at_task)
    plain = run_tasks(fail_at_task, grid(x=[1, 2, 3, 4]), executor="serial", progress=False)
    res = run_tasks(
        fn, grid(x=[1, 2, 3, 4]), executor="serial", progress=False, group_by=lambda t: t["x"] % 2
    )
    assert res.results == plain.results and res.tasks == plain.tasks
    order = {t["task_id"]: t["x"] for t in plain.tasks}
    assert [order[tid] for tid in fn.calls] == [1, 3, 2, 4]


def test_blas_threads_are_held_while_tasks_run_and_restored():
    import numpy  # noqa: F401  (loads its BLAS)
    from threadpoolctl import threadpool_info

    from stickslip._sweep.engine import EngineSettings, blas_limited

    before = [i["num_threads"] for i in threadpool_info()]
    with blas_limited(1):
        assert all(i["num_threads"] == 1 for i in threadpool_info())
    assert [i["num_threads"] for i in threadpool_info()] == before
    seen = []

    def record(task):
        seen.append(max(i["num_threads"] for i in threadpool_info()))
        return {}

    run_tasks(record, grid(x=[1, 2]), engine=EngineSettings(executor="serial", progress=False))
    assert seen == [1, 1]
    seen.clear()
    run_tasks(
        record,
        grid(x=[1]),
        engine=EngineSettings(executor="serial", progress=False, blas_threads=None),
    )
    assert seen == [max(before)]
