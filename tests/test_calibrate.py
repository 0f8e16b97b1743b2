"""Calibration keeps its promises: the evaluation budget, the weights, refusals before work."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._motor.motor import Device, Drive, motor_speed
from stickslip._motor.parameters import apply_threshold, disagreement
from stickslip._studies.calibrate import (
    AGREEMENT_TOLERANCE,
    SpeedData,
    agreed_method,
    calibrate,
    read_speeds,
)

FAST = Drive(ss.Sawtooth(0.8), cycles=8, steady_cycles=4)


@pytest.mark.parametrize("budget", [1, 2, 7])
def test_max_evaluations_is_a_hard_cap(budget):
    data = SpeedData(np.array([60.0, 180.0]), ("inverse",) * 2, np.array([0.1, 0.3]), np.ones(2))
    res = calibrate(
        data,
        ss.paper_model(),
        Device(RotaryDisk.paper_like(), Coulomb()),
        FAST,
        free=("contact_radius_m", "mu_static"),
        max_evaluations=budget,
    )
    assert 1 <= res.evaluations <= budget


def test_all_zero_weights_are_refused(tmp_path):
    path = tmp_path / "s.csv"
    path.write_text("frequency_hz,method,speed,weight\n60,inverse,0.1,0\n120,dc-gain,0.2,0\n")
    with pytest.raises(ss.StickslipError, match="every point has weight 0"):
        read_speeds(path)
    data = SpeedData(np.array([60.0]), ("inverse",), np.array([0.1]), np.zeros(1))
    with pytest.raises(ss.StickslipError, match="every point has weight 0"):
        calibrate(data, ss.paper_model(), Device(RotaryDisk.paper_like(), Coulomb()), FAST)


def test_a_point_too_long_to_simulate_is_refused_before_the_fit(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("STICKSLIP_MEMORY_BUDGET", "1G")
    speeds = tmp_path / "s.csv"
    speeds.write_text("frequency_hz,method,speed\n0.01,inverse,0.1\n")
    out = tmp_path / "dev.toml"
    code, _, err = run(["calibrate", str(speeds), "-o", str(out)], capsys)
    assert code == 2
    assert err.count("\n") == 1 and "more than the memory budget" in err
    assert "fitting" not in err  # no progress line before the refusal
    assert not out.exists()


def test_binary_speed_file_is_one_line(tmp_path):
    path = tmp_path / "s.csv"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\x00\xff")
    with pytest.raises(ss.StickslipError, match="is not UTF-8 text"):
        read_speeds(path)


def test_bounds_replace_the_registry_bounds(tmp_path, capsys):
    data = SpeedData(np.array([180.0]), ("inverse",), np.array([0.3]), np.ones(1))
    start = Device(RotaryDisk.paper_like(), Coulomb())
    res = calibrate(
        data,
        ss.paper_model(),
        start,
        FAST,
        free=("contact_radius_m",),
        max_evaluations=6,
        bounds={"contact_radius_m": (0.010, 0.012)},
    )
    assert 0.010 <= res.fitted["contact_radius_m"] <= 0.012  # the start, 0.02, moved inside
    for bad, msg in (
        ({"mu_static": (0.1, 0.9)}, "not free"),
        ({"contact_radius_m": (0.02, 0.01)}, "lower < upper"),
        ({"contact_radius_m": (-1.0, 0.01)}, "must be positive"),
    ):
        with pytest.raises(ss.StickslipError, match=msg):
            calibrate(data, ss.paper_model(), start, FAST, free=("contact_radius_m",), bounds=bad)
    speeds = tmp_path / "s.csv"
    speeds.write_text("frequency_hz,method,speed\n180,inverse,0.3\n")
    out = tmp_path / "dev.toml"
    code, _, err = run(["calibrate", str(speeds), "-o", str(out), "--bound", "tilt=1"], capsys)
    assert code == 2 and err.count("\n") == 1 and "NAME=LO,HI" in err
    assert not out.exists()


def test_agreement_rows_are_read_with_their_tolerance(tmp_path):
    """``~METHOD`` rows: no speed, the default 25 % or a tolerance column; beside a value row."""
    path = tmp_path / "s.csv"
    path.write_text(
        "frequency_hz,method,speed,relation,tolerance\n"
        "50,dc-gain,0,>,\n50,dc-gain,,~inverse,\n60,dc-gain,,~inverse,0.1\n180,inverse,0.42,=,\n"
    )
    d = read_speeds(path)
    assert d.relation == (">", "~inverse", "~inverse", "=")
    assert np.isnan(d.speed[1]) and np.isnan(d.speed[2]) and d.speed[3] == 0.42
    assert d.tolerance[1] == AGREEMENT_TOLERANCE == 0.25 and d.tolerance[2] == 0.1
    assert agreed_method("~inverse") == "inverse" and agreed_method("<") is None


@pytest.mark.parametrize(
    "rows, message",
    [
        ("50,dc-gain,0.1,~inverse,", "leave its speed empty"),
        ("50,dc-gain,,~magic,", "'magic' is unknown"),
        ("50,dc-gain,,~dc-gain,", "cannot agree with itself"),
        ("50,dc-gain,,~,", "names the method it agrees with"),
        ("50,dc-gain,0.1,=,0.2", "belongs to an agreement row"),
        ("50,dc-gain,,~inverse,1.5", "fraction in 0..1"),
        ("50,dc-gain,,~inverse,\n50,dc-gain,,~inverse,", "repeats (a second agreement)"),
        ("50,dc-gain,,=,", "line 2"),
        ("50,dc-gain,0.1,~inverse", "leave its speed empty"),
    ],
)
def test_bad_agreement_rows_are_refused_in_one_line(tmp_path, rows, message):
    path = tmp_path / "s.csv"
    header = "frequency_hz,method,speed,relation" + (",tolerance" if rows.count(",") > 3 else "")
    path.write_text(f"{header}\n{rows}\n180,inverse,0.42,=" + (",\n" if "tol" in header else "\n"))
    with pytest.raises(ss.StickslipError, match=re.escape(message)):
        read_speeds(path)


def test_disagreement_is_the_gap_beyond_the_tolerance():
    assert disagreement(0.108, 0.053, 0.25, 0.035) == pytest.approx(0.108 - 0.053 - 0.035)
    assert disagreement(0.053, 0.108, 0.25, 0.035) == disagreement(0.108, 0.053, 0.25, 0.035)
    assert disagreement(0.40, 0.31, 0.25, 0.035) == 0.0  # 25 % of the larger: 0.1
    assert disagreement(0.40, 0.29, 0.25, 0.035) == pytest.approx(0.01)
    assert disagreement(0.03, 0.0, 0.25, 0.035) == 0.0  # both near zero: the absolute part
    assert disagreement(0.05, 0.0, 0.25, 0.0) == pytest.approx(0.05 - 0.0125)


def test_an_agreement_row_scores_the_gap_to_the_other_method():
    """The residual of ``dc-gain ~inverse`` is the signed gap beyond the tolerance between the two
    simulated speeds (the threshold applied to both), its "measured" the inverse's speed; the
    inverse is simulated although it has no row. A tolerance of 1 (100 %) always agrees; at 10 %
    these speeds (about 0.27 and 0.34 rad/s) do not."""
    model, dev = ss.paper_model(), Device(RotaryDisk.paper_like(), Coulomb())
    rows = [(120.0, "dc-gain", "~inverse", 0.1), (120.0, "dc-gain", "~inverse", 1.0)]
    inv = motor_speed(dev, model, 120.0, "inverse", FAST).speed
    dc = motor_speed(dev, model, 120.0, "dc-gain", FAST).speed
    for thr in (None, 0.035):
        for f, m, rel, tol in rows:
            data = SpeedData(
                np.array([f, 180.0]),
                (m, "dc-gain"),
                np.array([np.nan, 0.0]),
                np.ones(2),
                (rel, "<"),
                tolerance=np.array([tol, 0.25]),
            )
            res = calibrate(
                data, model, dev, FAST, free=("mu_static",), threshold=thr, max_evaluations=1
            )
            p = res.points[0]
            a, b = apply_threshold(dc, thr), apply_threshold(inv, thr)
            gap = disagreement(a, b, tol, thr or 0.0)
            assert p["measured"] == pytest.approx(b, abs=1e-12)
            assert p["fitted_raw"] == pytest.approx(dc, abs=1e-12)
            assert p["residual"] == pytest.approx(math.copysign(gap, a - b), abs=1e-12)
            assert (gap > 0.01) if tol < 1 else (gap == 0.0)  # 0.27 against 0.34 rad/s


def test_calibrate_cli_writes_agreement_rows(tmp_path, capsys):
    speeds = tmp_path / "s.csv"
    speeds.write_text(
        "frequency_hz,method,speed,relation\n180,inverse,0.42,=\n60,dc-gain,,~inverse\n"
    )
    out = tmp_path / "dev.toml"
    code, stdout, err = run(
        ["calibrate", str(speeds), "-o", str(out), "--free", "mu_static", "--max-evaluations", "2"],
        capsys,
    )
    assert code == 0, err
    assert "~inverse" in stdout  # the table of points names the agreement
    cal = tomllib.loads(out.read_text())["calibration"]
    assert cal["relation"] == ["=", "~inverse"] and cal["method"] == ["inverse", "dc-gain"]
    assert cal["measured"][1] > 0  # the inverse's fitted speed at 60 Hz, what it is compared with


def test_the_agreement_speed_file_is_the_shipped_one_plus_agreements():
    """scripts/paper_speeds_agreement.csv (issue 14) keeps every row of the shipped speed file
    and adds the paper's 30-60 Hz "similar performance" as DC-gain ~inverse agreements."""
    shipped = read_speeds(ss.paper_speeds_path())
    path = Path(__file__).parent.parent / "scripts" / "paper_speeds_agreement.csv"
    both = read_speeds(path)

    def rows(d: SpeedData) -> list[tuple]:
        return [
            (f, m, "" if math.isnan(s) else s, r)
            for f, m, s, r in zip(d.frequency_hz, d.method, d.speed, d.relation, strict=True)
        ]

    extra = [r for r in rows(both) if r not in rows(shipped)]
    assert [r for r in rows(both) if r in rows(shipped)] == rows(shipped)
    assert extra == [(f, "dc-gain", "", "~inverse") for f in (30.0, 40.0, 50.0, 60.0)]


def test_fig8_agreement_finding_takes_the_threshold_as_its_absolute_part():
    """Issue 14's "within 25 % (or 0.035 rad/s) of each other", on the speeds as reported."""
    from stickslip._studies.speedsweep import SpeedCurve, fig8_findings

    freqs = tuple(float(f) for f in range(30, 201, 10))
    inv = [0.02, 0.03, 0.05, 0.06] + [0.01 * i for i in range(7, 21)]

    def finding(dc_low: list[float], threshold: float | None = 0.035) -> bool:
        dc = dc_low + [0.0] * (len(freqs) - len(dc_low))
        curve = SpeedCurve(freqs, {"inverse": tuple(inv), "dc-gain": tuple(dc)}, "rad/s")
        return fig8_findings(curve, threshold)["agree_30_60hz_within_25pct"]["pass"]

    # reported (0.035): inversion 0, 0, 0.05, 0.06 against DC-gain 0, 0, 0.04, 0.036
    assert finding([0.01, 0.03, 0.04, 0.036])
    assert not finding([0.01, 0.03, 0.04, 0.036], threshold=None)  # 25 % alone: 0.01 vs 0.02
    assert not finding([0.01, 0.03, 0.04, 0.036], threshold=0.035 / 4)
    assert not finding([0.01, 0.03, 0.04, 0.02])  # 0.06 against 0
