"""`stickslip reproduce` spreads its parts over a forked helper process (Linux, 2+ cores): the
metrics are those of the same computation done serially in one process."""

import json
import os
import subprocess
import sys
import threading

import pytest

from stickslip._model.paper import paper_model
from stickslip._report.reproduce import ReproduceSettings, _Helper, compute_metrics

FORKS = sys.platform == "linux" and (os.cpu_count() or 1) >= 2


RUN = """
import json, sys
from stickslip._report.reproduce import _Helper, reproduce
with _Helper() as helper:  # in this fresh process the run below does use a second process
    print(json.dumps({"forks": helper._pool is not None}))
reproduce(sys.argv[1])
"""


def test_reproduce_metrics_equal_the_serial_computation(tmp_path):
    # a fresh process: one Python thread, so reproduce forks its helper where it can
    proc = subprocess.run(
        [sys.executable, "-c", RUN, str(tmp_path / "r")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["forks"] == FORKS
    serial, _, _, _ = compute_metrics(paper_model(), ReproduceSettings(), lambda msg: None)
    written = json.loads((tmp_path / "r" / "metrics.json").read_text())
    for m in (serial, written):  # times, not results
        m.pop("elapsed_s", None)
        m["positioning"].pop("elapsed_s")
    assert written == json.loads(json.dumps(serial))
    assert sorted(p.name for p in (tmp_path / "r").iterdir() if p.suffix == ".png") == [
        "error_scan.png",
        "fig3_bode.png",
        "fig3_fit.png",
        "fig5_200hz.png",
        "fig5_50hz.png",
        "fig7_errors.png",
        "fig8_speed.png",
        "positioning.png",
    ]


def _boom() -> None:
    raise ValueError("in the helper")


def test_a_failure_in_the_helper_reaches_the_caller_and_stops_it():
    with pytest.raises(ValueError, match="in the helper"), _Helper() as helper:
        helper.submit(_boom).result()


def test_no_fork_while_other_threads_run():
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        with _Helper() as helper:
            assert helper._pool is None
            assert helper.submit(sum, [1, 2]).result() == 3  # runs here, at once
    finally:
        stop.set()
        t.join()


JOBS = """
import json, os, time
from stickslip._report.reproduce import _Helper, _Jobs

def pid_after(seconds):
    time.sleep(seconds)
    return os.getpid()

with _Helper() as helper:
    jobs = _Jobs(helper)
    slow = jobs.add(pid_after, 1.0)   # the helper starts it at once
    quick = jobs.add(pid_after, 0.0)  # waits for the helper: this process takes it back
    time.sleep(0.3)
    jobs.steal()
    print(json.dumps({"forks": helper.forks, "here": os.getpid(),
                      "slow": jobs.result(slow), "quick": jobs.result(quick)}))
"""


def test_a_job_the_helper_has_not_started_is_taken_back():
    proc = subprocess.run([sys.executable, "-c", JOBS], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    assert r["forks"] == FORKS
    assert r["quick"] == r["here"]  # taken back, run here
    assert (r["slow"] != r["here"]) == FORKS  # in the helper where there is one
