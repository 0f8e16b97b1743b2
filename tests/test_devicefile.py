"""Device files and speed files."""

import tomllib

import numpy as np
import pytest

import stickslip as ss
from stickslip._device.bodies import LinearSlider, RotaryDisk
from stickslip._device.friction import Coulomb, LuGre
from stickslip._motor.devicefile import (
    load_device,
    paper_device_path,
    paper_speeds_path,
    save_device,
)
from stickslip._motor.motor import Device, Drive
from stickslip._studies.calibrate import read_speeds, speeds_csv


@pytest.mark.parametrize(
    "device",
    [
        Device(RotaryDisk.paper_like(), Coulomb(0.6, 0.4, 0.1), name="disk"),
        Device(
            RotaryDisk(2e-5, 0.015, 0.03, 0.2, 3),
            LuGre(2e5, 50.0, 0.0, 0.5, 0.3, 2e-3),
            actuator_gains=(1.0, 0.95, 1.05),
        ),
        Device(LinearSlider(0.01, 2, 0.05), Coulomb()),
    ],
)
def test_round_trip(tmp_path, device):
    p = tmp_path / "d.toml"
    drive = Drive(ss.Hybrid(0.85, 0.3), amplitude=30.0, cycles=10, steady_cycles=4, substeps=8)
    save_device(device, p, drive=drive, calibration={"rms_residual": 0.01})
    back, drv = load_device(p)
    assert back == device
    assert drv == drive


def test_no_overwrite(tmp_path):
    p = tmp_path / "d.toml"
    p.write_text("keep")
    with pytest.raises(ss.StickslipError, match="--force"):
        save_device(Device(RotaryDisk.paper_like()), p)
    assert p.read_text() == "keep"


@pytest.mark.parametrize(
    "text, message",
    [
        ("[device]\nkind='disk'\n", "missing"),
        ("[device]\nkind='cube'\nmass_kg=1.0\n[friction]\n", "kind"),
        ("[device]\nkind='slider'\nmass_kg=-1.0\n[friction]\n", "mass_kg"),
        (
            "[device]\nkind='slider'\nmass_kg=1.0\n[friction]\nmu_static=0.2\nmu_kinetic=0.5\n",
            "mu_kinetic",
        ),
        ("[device]\nkind='slider'\nmass_kg=1.0\n[friction]\nmodel='glue'\n", "friction model"),
        ("[device]\nkind='slider'\nmass_kg=1.0\n[friction]\nsigma0_n_per_m=1.0\n", "unknown key"),
        ("[device]\nkind='slider'\nmass_kg=1.0\n", r"no \[friction\]"),
        ("not = toml = at all", "not valid TOML"),
        ("[device]\nkind='slider'\nmass_kg=1.0\n[friction]\n[drive]\nduty=1.5\n", "duty"),
        ("[device]\nkind='slider'\nmass_kg=1.0\n[friction]\n[drive]\nsubsteps=0\n", "substeps"),
        ("[device]\nkind='slider'\nmass_kg=1.0\n[friction]\n[drive]\nsubsteps=2.5\n", "substeps"),
    ],
)
def test_bad_device_files(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ss.StickslipError, match=message):
        load_device(p)


def test_shipped_files_load():
    device, drive = load_device(paper_device_path())
    assert isinstance(device.body, RotaryDisk)
    assert drive is not None and drive.smoothing.cutoff_hz == 500.0
    assert drive.steady_state == "periodic"
    # the reproduction's drive except for the ramp fraction and amplitude, which the calibration
    # freed within the range of the paper's 17.4 um DC-gain error at 200 Hz (scripts/
    # calibrate_paper.sh), and the 454 Hz mode's vertical participation (issue 14)
    free = tomllib.loads(paper_device_path().read_text())["calibration"]["free"]
    assert "duty" in free and 0.8 <= getattr(drive.waveform, "duty", 0.0) <= 0.86
    assert "amplitude" in free and 42.0 <= drive.amplitude <= 48.0
    assert "participation_1" in free and device.vertical is not None
    assert device.vertical.participations[0] < 0
    data = read_speeds(paper_speeds_path())
    assert len(data) >= 3 and data.speed[list(data.method).index("inverse")] == 0.42


@pytest.mark.parametrize(
    "text, message",
    [
        ("frequency_hz,method,speed\n100,dc-gain,abc\n", "line 2"),
        ("frequency_hz,method,speed\n100,dc-gain,0.1\n-5,inverse,0.1\n", "line 3"),
        ("frequency_hz,method,speed\n100,dc-gain,0.1\n100,dc-gain,0.2\n", "repeats"),
        ("frequency_hz,method,speed\n100,magic,0.1\n", "unknown"),
        ("frequency_hz,speed\n100,0.1\n", "method"),
        ("frequency_hz,method,speed\n", "no data rows"),
        ("frequency_hz,method,speed\nnan,dc-gain,0.1\n", "positive"),
    ],
)
def test_bad_speed_files(tmp_path, text, message):
    p = tmp_path / "s.csv"
    p.write_text(text)
    with pytest.raises(ss.StickslipError, match=message):
        read_speeds(p)


def test_speed_csv_round_trip(tmp_path):
    rows = [
        {"frequency_hz": 30.0, "method": "dc-gain", "speed": 0.01},
        {"frequency_hz": 40.0, "method": "inverse", "speed": -0.25},
    ]
    p = tmp_path / "s.csv"
    p.write_text(speeds_csv(rows))
    d = read_speeds(p)
    np.testing.assert_allclose(d.speed, [0.01, -0.25])
    assert d.method == ("dc-gain", "inverse")
