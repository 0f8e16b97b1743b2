"""Calibration keeps its promises: the evaluation budget, the weights, refusals before work."""

from __future__ import annotations

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._motor.motor import Device, Drive
from stickslip._studies.calibrate import SpeedData, calibrate, read_speeds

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
