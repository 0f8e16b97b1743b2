"""Motor speed, Fig. 8 sweep, calibration, design: the device driven by the feedforward."""

import json
import tomllib

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._motor.devicefile import load_device, paper_device_path, paper_speeds_path
from stickslip._motor.motor import Device, Drive, motor_speed, motor_tips, simulate_motor
from stickslip._studies.calibrate import SpeedData, calibrate, read_speeds
from stickslip._studies.speedsweep import curve_of, fig8_findings, parse_range, speed_sweep

FAST = Drive(ss.Sawtooth(0.8), cycles=8, steady_cycles=4)


@pytest.fixture(scope="module")
def paper_sweep():
    device, drive = load_device(paper_device_path())
    res = speed_sweep(device, ss.paper_model(), drive, executor="serial", progress=False)
    return curve_of(res, device.speed_unit)


def test_inverse_drive_step_bounded_by_ramp_and_coasting(paper):
    # the disk advances with the ramp while it sticks, then coasts against kinetic friction
    # while the tip retraces: step <= ramp travel + v_max^2 / (2 a_k), all in contact metres
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    res, p = simulate_motor(dev, paper, 100.0, "inverse", FAST)
    r = dev.body.contact_radius_m
    a_k = dev.body.stick_acceleration_limit_m_per_s2(dev.friction) * 0.3 / 0.5
    v_max = np.max(np.abs(res.velocity)) * r
    step_m = p.step_per_cycle * r
    assert 0 < step_m <= 50e-6 + v_max**2 / (2 * a_k)
    assert p.speed == pytest.approx(p.step_per_cycle * 100.0, rel=1e-9)
    assert p.max_tracking_error < 1e-5  # um: the inverse tracks exactly


def test_perturbed_actuator_costs_tracking(paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    exact = motor_speed(dev, paper, 200.0, "inverse", FAST)
    off = motor_speed(
        dev, paper, 200.0, "inverse", FAST, actuator=paper.perturbed(frequency_scale=1.03)
    )
    assert exact.max_tracking_error < 1e-5 < off.max_tracking_error
    assert paper.perturbed(gain_scale=0.9).dc_gain == pytest.approx(0.9 * paper.dc_gain)
    f1 = [r[0] for r in paper.perturbed(frequency_scale=1.03).resonances()]
    np.testing.assert_allclose(f1, [1.03 * r[0] for r in paper.resonances()])


def test_fig8_findings_reproduced(paper_sweep):
    # the findings of Fig. 8 / Sec. III-C. With normal-force modulation (issue 14) the shipped
    # device reaches the DC-gain shape (peak near 0.18 rad/s at 80 Hz, ~0 at 110-120 Hz) and
    # gives up the 30-60 Hz agreement of the two drives (DC-gain 0.053 against 0.108 rad/s at
    # 50 Hz): that finding is reported, not required
    f = fig8_findings(paper_sweep)
    for name in (
        "inverse_rises",
        "inverse_at_180hz",
        "dc_below_half_of_inverse_max",
        "dc_negative_at_130hz",
        "dc_negative_at_3_of_160_200hz",
        "stretch_dc_peak_70_100hz_near_0.18",
        "stretch_dc_near_zero_110_120hz",
    ):
        assert f[name]["pass"], (name, f[name])
    inv = np.array(paper_sweep.speed["inverse"])
    dc = np.array(paper_sweep.speed["dc-gain"])
    assert np.max(inv) > 2.0 * np.max(dc)  # "more than doubled"
    assert np.sum(dc[-5:] < 0) >= 3  # the DC-gain drive reverses at high frequency


def test_processes_and_serial_sweeps_identical(tmp_path):
    device, drive = Device(RotaryDisk.paper_like(), Coulomb()), FAST
    kw = dict(frequencies_hz=[60.0, 170.0], methods=("dc-gain", "inverse"), progress=False)
    a = speed_sweep(device, ss.paper_model(), drive, executor="serial", **kw)
    b = speed_sweep(device, ss.paper_model(), drive, executor="processes", workers=2, **kw)
    assert a.results == b.results


def test_shipped_device_is_the_tools_output():
    # the [calibration] table written by `stickslip calibrate` matches a re-simulation of the
    # shipped device, and the fit moved the parameters away from the start
    cal = tomllib.loads(paper_device_path().read_text())["calibration"]
    device, drive = load_device(paper_device_path())
    for f, m, fitted in zip(cal["frequency_hz"], cal["method"], cal["fitted"], strict=True):
        assert motor_speed(device, ss.paper_model(), f, m, drive).speed == pytest.approx(
            fitted, abs=1e-9
        )
    start = RotaryDisk.paper_like()
    assert device.body.inertia_kg_m2 != start.inertia_kg_m2
    data = read_speeds(paper_speeds_path())
    assert list(data.frequency_hz) == cal["frequency_hz"]


def test_calibration_recovers_a_known_device():
    truth = Device(RotaryDisk(3.0e-5, 0.025, 0.034), Coulomb(0.5, 0.3))
    model = ss.paper_model()
    freqs = [60.0, 120.0, 180.0]
    meas = [motor_speed(truth, model, f, "inverse", FAST).speed for f in freqs]
    data = SpeedData(np.array(freqs), ("inverse",) * 3, np.array(meas), np.ones(3))
    start = Device(RotaryDisk(3.0e-5, 0.018, 0.034), Coulomb(0.5, 0.3))
    res = calibrate(
        data,
        model,
        start,
        FAST,
        free=("contact_radius_m",),
        max_evaluations=60,
        n_global=8,
        n_local=1,
    )
    assert res.fitted["contact_radius_m"] == pytest.approx(0.025, rel=0.02)
    assert res.rms_residual < 0.05 * max(meas)


@pytest.mark.parametrize("steady_state", ["periodic", "from-rest"])
def test_motor_tips_given_gives_the_same_point(paper, steady_state):
    """A motor point on tips computed beforehand (what a fit of the body reuses) is the point
    simulate_motor computes itself; tips of another frequency, method or drive are refused."""
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    drive = Drive(ss.Sawtooth(0.8), cycles=8, steady_cycles=4, steady_state=steady_state)
    tips = motor_tips(dev, paper, 140.0, "dc-gain", drive)
    heavier = Device(RotaryDisk(2 * dev.body.inertia_kg_m2, 0.02, 0.034), Coulomb(0.4, 0.2))
    for d in (dev, heavier):  # the tips do not depend on the body or the friction
        assert motor_speed(d, paper, 140.0, "dc-gain", drive, tips=tips) == motor_speed(
            d, paper, 140.0, "dc-gain", drive
        )
    other = Drive(steady_state="from-rest" if steady_state == "periodic" else "periodic")
    for args, what in (
        ((150.0, "dc-gain", drive), "computed for 140 Hz;"),
        ((140.0, "inverse", drive), "computed for method dc-gain;"),
        ((140.0, "dc-gain", other), "computed for another drive;"),
    ):
        with pytest.raises(ss.StickslipError, match=what):
            motor_speed(dev, paper, *args, tips=tips)


@pytest.mark.parametrize(
    ("free", "once"), [(("contact_radius_m", "mu_static"), True), (("duty",), False)]
)
def test_calibration_computes_each_tip_motion_once(monkeypatch, free, once):
    """A fit of device parameters computes the tip motion of each point once; a freed drive
    parameter gets a new one for every drive it tries."""
    import stickslip._studies.calibrate as cal

    calls = []

    def counting(*args, **kwargs):
        calls.append(args[2:4])
        return motor_tips(*args, **kwargs)

    monkeypatch.setattr(cal, "motor_tips", counting)
    freqs = [60.0, 180.0]
    data = SpeedData(np.array(freqs), ("inverse",) * 2, np.array([0.1, 0.3]), np.ones(2))
    res = calibrate(
        data,
        ss.paper_model(),
        Device(RotaryDisk.paper_like(), Coulomb()),
        FAST,
        free=free,
        max_evaluations=6,
        n_global=4,
        n_local=1,
    )
    assert res.evaluations >= 6
    if once:
        assert sorted(calls) == [(60.0, "inverse"), (180.0, "inverse")]
    else:
        assert len(calls) >= 2 * 5


def test_grid_over_friction_reuses_the_tip_motions(monkeypatch):
    """A sweep over friction values computes each frequency's tip motion once per process, and
    its speeds are those of a sweep that computes every tip motion anew."""
    import stickslip._motor.motor as speed_mod
    import stickslip._motor.tasks as sweep_mod

    calls = []

    def counting(*args, **kwargs):
        calls.append(args[2:4])
        return motor_tips(*args, **kwargs)

    monkeypatch.setattr(speed_mod, "motor_tips", counting)
    kw = dict(
        frequencies_hz=[60.0, 150.0],
        methods=("inverse",),
        axes={"mu_static": [0.5, 0.6, 0.7]},
        executor="serial",
        progress=False,
    )
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    monkeypatch.setattr(sweep_mod, "_TIPS_MEMO", {})
    reused = speed_sweep(dev, ss.paper_model(), FAST, **kw)
    assert sorted(calls) == [(60.0, "inverse"), (150.0, "inverse")]
    monkeypatch.setattr(sweep_mod, "_TIPS_MEMO", {})
    monkeypatch.setattr(sweep_mod, "_TIPS_MEMO_SIZE", 0)
    calls.clear()
    anew = speed_sweep(dev, ss.paper_model(), FAST, **kw)
    assert len(calls) == 6
    assert reused.results == anew.results
    assert len({r["speed"] for r in reused.results}) == 6  # the friction does change the speed


def test_parse_range():
    assert parse_range("30:60:10") == [30.0, 40.0, 50.0, 60.0]
    assert parse_range("1,2.5") == [1.0, 2.5]
    with pytest.raises(ss.StickslipError, match="START:STOP:STEP"):
        parse_range("30:20:10")


def test_sweep_cli_default_and_resume(tmp_path, capsys):
    out = tmp_path / "sw"
    code, stdout, err = run(["sweep", "--out", str(out), "--serial", "--paper-threshold"], capsys)
    assert code == 0, err
    lines = (out / "speed.csv").read_text().splitlines()
    assert lines[0] == "frequency_hz,method,speed" and len(lines) == 37
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["speed"]["frequency_hz"][0] == 30 and "fig8_findings" in summary
    assert summary["unsettled"] == [] and "warning" not in err  # every point settled
    assert (out / "speed.png").stat().st_size > 10_000
    # an existing folder is not overwritten; --resume reuses every point
    code, _, err = run(["sweep", "--out", str(out), "--serial"], capsys)
    assert code == 2 and "--resume" in err
    code, stdout, _ = run(["sweep", "--resume", str(out), "--serial", "--paper-threshold"], capsys)
    assert code == 0 and "(36 resumed)" in stdout
    assert (out / "speed.csv").read_text().splitlines() == lines


def test_sweep_cli_axes_and_dask(tmp_path, capsys):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        out = tmp_path / "sw"
        code, _, err = run(
            [
                "sweep",
                "--out",
                str(out),
                "--frequencies-hz",
                "80,160",
                "--methods",
                "inverse",
                "--frequency-scale",
                "1.0,1.02",
                "--scheduler",
                cluster.scheduler_address,
                "--no-progress",
            ],
            capsys,
        )
        assert code == 0, err
    rows = (out / "speed.csv").read_text().splitlines()
    assert rows[0] == "frequency_hz,method,speed,frequency_scale" and len(rows) == 5
    out2 = tmp_path / "sw2"
    code, _, err = run(
        [
            "sweep",
            "--out",
            str(out2),
            "--frequencies-hz",
            "80,160",
            "--methods",
            "inverse",
            "--frequency-scale",
            "1.0,1.02",
            "--serial",
            "--no-progress",
        ],
        capsys,
    )
    assert (out2 / "speed.csv").read_text().splitlines() == rows  # identical to serial


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--frequencies-hz", "30:20:10"], "START:STOP:STEP"),
        (["--frequencies-hz", "60000"], "sample rate"),
        (["--methods", "magic"], "unknown method"),
        (["--device", "nope.toml"], "not found"),
        (["--mu-static", "x"], "--mu-static"),
    ],
)
def test_sweep_cli_bad_input(tmp_path, capsys, extra, message):
    out = tmp_path / "sw"
    code, _, err = run(["sweep", "--out", str(out), "--serial", *extra], capsys)
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1
    assert not (out / "speed.csv").exists()


def test_bad_device_parameters_exit_2(tmp_path, capsys):
    p = tmp_path / "d.toml"
    p.write_text(
        "[device]\nkind='disk'\ninertia_kg_m2=-1.0\ncontact_radius_m=0.02\n"
        "mass_kg=0.03\n[friction]\n"
    )
    code, _, err = run(["sweep", "--out", str(tmp_path / "o"), "--device", str(p)], capsys)
    assert code == 2 and "inertia_kg_m2" in err


def test_calibrate_cli(tmp_path, capsys):
    speeds = tmp_path / "s.csv"
    speeds.write_text("frequency_hz,method,speed\n180,inverse,0.42\n100,inverse,0.25\n")
    out = tmp_path / "dev.toml"
    code, stdout, err = run(
        [
            "calibrate",
            str(speeds),
            "-o",
            str(out),
            "--free",
            "contact_radius_m",
            "--max-evaluations",
            "25",
        ],
        capsys,
    )
    assert code == 0, err
    assert "residual" in stdout and "contact_radius_m" in stdout
    device, drive = load_device(out)
    assert drive is not None and isinstance(device.body, RotaryDisk)
    code, _, err = run(["calibrate", str(speeds), "-o", str(out)], capsys)
    assert code == 2 and "--force" in err
    code, _, err = run(
        ["calibrate", str(speeds), "-o", str(tmp_path / "x.toml"), "--free", "colour"], capsys
    )
    assert code == 2 and "unknown parameter" in err and not (tmp_path / "x.toml").exists()


def test_design_cli(tmp_path, capsys):
    out = tmp_path / "des"
    code, stdout, err = run(
        ["design", "--frequencies-hz", "100,180", "--serial", "--out", str(out), "--no-progress"],
        capsys,
    )
    assert code == 0, err
    d = json.loads((out / "design.json").read_text())
    assert d["best"]["inverse"]["frequency_hz"] == 180.0
    assert "times as fast" in stdout
    # an amplifier range too small for the drive: every setting infeasible, said so
    code, stdout, err = run(
        ["design", "--frequencies-hz", "100", "--serial", "--input-range=-5:5", "--no-progress"],
        capsys,
    )
    assert code == 0 and "no feasible setting" in stdout
