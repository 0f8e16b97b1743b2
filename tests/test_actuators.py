"""Devices whose actuators differ: each actuator its own model, the same input for all."""

import json
from dataclasses import replace

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._device.simulate import simulate_device
from stickslip._errors import StickslipError
from stickslip._feedforward.core import METHODS
from stickslip._model.modelfile import save_model
from stickslip._motor.devicefile import device_to_toml, load_device, save_device
from stickslip._motor.motor import UM, Device, Drive, motor_speed, simulate_motor, tip_motion

RUN = Drive(cycles=12, steady_cycles=6, steady_state="from-rest")


def _three(paper):
    return (
        paper,
        paper.perturbed(frequency_scale=1.05),
        paper.perturbed(damping_scale=1.5, gain_scale=0.95),
    )


def test_identical_models_listed_are_the_default(paper):
    body = RotaryDisk.paper_like()
    plain = motor_speed(Device(body, Coulomb()), paper, 170.0, "dc-gain", Drive())
    listed = motor_speed(
        Device(body, Coulomb(), actuators=(paper,) * 3), paper, 170.0, "dc-gain", Drive()
    )
    # the same tips, simulated as three contacts (time stepping) instead of one (events)
    assert listed.speed == pytest.approx(plain.speed, rel=2e-3)
    assert listed.max_tracking_error == pytest.approx(plain.max_tracking_error, rel=1e-12)


def test_each_actuator_gets_its_own_response_to_the_same_input(paper):
    body = RotaryDisk.paper_like()
    models = _three(paper)
    dev = Device(body, Coulomb(), actuators=models)
    res, point = simulate_motor(dev, paper, 190.0, "dc-gain", RUN)
    # the reference: each model's tip motion under the drive, simulated together by hand
    tips = [tip_motion(paper, 190.0, METHODS["dc-gain"], RUN, actuator=m) for m in models]
    p = np.array([t[0] for t in tips]) * UM
    v = np.array([t[1] for t in tips]) * UM
    ref = simulate_device(body, p, v, RUN.sample_rate_hz, friction=Coulomb(), period_s=1 / 190)
    np.testing.assert_array_equal(res.position, ref.position)
    assert point.max_tracking_error == pytest.approx(max(t[3] for t in tips), rel=1e-12)
    # a 5 % resonance shift in one actuator changes the motor at this frequency
    same = motor_speed(Device(body, Coulomb()), paper, 190.0, "dc-gain", RUN)
    assert abs(point.speed - same.speed) > 0.01


@pytest.mark.parametrize("f", [160.0, 200.0])
def test_differing_actuators_settle_with_the_default_substeps(paper, f):
    # one actuator 5 % off resonance: differing tips are time-stepped (first order). With the
    # default 16 substeps the motor settles and its speed is within 0.5 % of a 128-substep run;
    # 4 substeps (the earlier default) left these two points unsettled and 0.4-0.9 % off.
    dev, drive = ss.load_device(ss.paper_device_path())
    dev = Device(
        dev.body, dev.friction, actuators=(paper, paper.perturbed(frequency_scale=1.05), paper)
    )
    point = motor_speed(dev, paper, f, "dc-gain", drive)
    fine = motor_speed(dev, paper, f, "dc-gain", replace(drive, substeps=128))
    assert point.settled and fine.settled
    assert abs(point.speed - fine.speed) <= 5e-3 * max(abs(fine.speed), 0.1)
    assert point.speed != fine.speed  # the drive's substeps reach the simulation


def test_substeps_reach_a_run_from_rest(paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb(), actuator_gains=(1.0, 1.05, 0.95))
    coarse = motor_speed(dev, paper, 170.0, "dc-gain", replace(RUN, substeps=2))
    fine = motor_speed(dev, paper, 170.0, "dc-gain", replace(RUN, substeps=64))
    assert coarse.speed != fine.speed
    assert abs(coarse.speed - fine.speed) < 0.05 * max(abs(fine.speed), 0.1)


@pytest.mark.parametrize("bad", [0, -2, 2.5, True, "8"])
def test_bad_substeps(bad):
    with pytest.raises(StickslipError, match="substeps must be a whole number"):
        Drive(substeps=bad)


def test_numpy_integer_substeps():
    d = Drive(substeps=np.int64(8))
    assert d.substeps == 8 and type(d.substeps) is int


def test_actuator_models_and_a_true_actuator_are_exclusive(paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb(), actuators=_three(paper))
    with pytest.raises(StickslipError, match="not both"):
        motor_speed(dev, paper, 100.0, "inverse", RUN, actuator=paper)
    with pytest.raises(StickslipError, match="3 actuator models"):
        Device(RotaryDisk.paper_like(), Coulomb(), actuators=(paper,))


def test_device_file_actuator_tables(tmp_path, paper):
    models = _three(paper)
    save_model(models[1], tmp_path / "a2.toml")
    dev = Device(RotaryDisk.paper_like(), Coulomb(), actuators=models)
    # written inline, read back
    save_device(dev, tmp_path / "inline.toml")
    back, _ = load_device(tmp_path / "inline.toml")
    for a, b in zip(back.actuators, models, strict=True):
        np.testing.assert_allclose(a.poles, b.poles, rtol=1e-15)
        np.testing.assert_allclose(a.zeros, b.zeros, rtol=1e-15)
        assert a.gain == b.gain
    # a model file, relative to the device file, mixed with inline tables
    text = device_to_toml(dev)
    i = text.index("[[actuator]]")
    j = text.index("[[actuator]]", i + 1)
    k = text.index("[[actuator]]", j + 1)
    (tmp_path / "mixed.toml").write_text(text[:j] + '[[actuator]]\nfile = "a2.toml"\n\n' + text[k:])
    mixed, _ = load_device(tmp_path / "mixed.toml")
    np.testing.assert_allclose(mixed.actuators[1].poles, models[1].poles, rtol=1e-15)
    # two tables for three actuators
    (tmp_path / "short.toml").write_text(text[:k])
    with pytest.raises(StickslipError, match="3 actuator models"):
        load_device(tmp_path / "short.toml")
    (tmp_path / "both.toml").write_text(text[:k] + '[[actuator]]\nfile = "a2.toml"\ngain = 1.0\n')
    with pytest.raises(StickslipError, match="not both"):
        load_device(tmp_path / "both.toml")
    (tmp_path / "missing.toml").write_text(text[:k] + '[[actuator]]\nfile = "nope.toml"\n')
    with pytest.raises(StickslipError, match=r"\[\[actuator\]\] 3: model file .*nope.toml"):
        load_device(tmp_path / "missing.toml")


def test_sweep_cli_with_differing_actuators(tmp_path, capsys, paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb(), actuators=_three(paper))
    save_device(dev, tmp_path / "dev.toml", drive=RUN)
    out = tmp_path / "sw"
    base = ["sweep", "--device", str(tmp_path / "dev.toml"), "--serial", "--no-progress"]
    code, _, err = run(
        [*base, "--out", str(out), "--frequencies-hz", "190", "--methods", "dc-gain"], capsys
    )
    assert code == 0, err
    speed = json.loads((out / "sweep.json").read_text())["speed"]["dc_gain"][0]
    assert speed == pytest.approx(motor_speed(dev, paper, 190.0, "dc-gain", RUN).speed, rel=1e-12)
    # a model perturbation axis perturbs every actuator's own model
    code, _, err = run(
        [
            *base,
            "--out",
            str(tmp_path / "sw2"),
            "--frequencies-hz",
            "190",
            "--methods",
            "dc-gain",
            "--frequency-scale",
            "0.98,1.0",
        ],
        capsys,
    )
    assert code == 0, err
    rows = (tmp_path / "sw2" / "speed.csv").read_text().splitlines()[1:]
    speeds = {float(r.split(",")[-1]): float(r.split(",")[2]) for r in rows}
    assert speeds[1.0] == pytest.approx(speed, rel=1e-9) and speeds[0.98] != speeds[1.0]
    # a bad actuator table: exit 2, one line
    (tmp_path / "bad.toml").write_text(
        (tmp_path / "dev.toml").read_text() + '\n[[actuator]]\nfile = "x.toml"\n'
    )
    code, _, err = run(
        ["sweep", "--device", str(tmp_path / "bad.toml"), "--out", str(tmp_path / "sw3")], capsys
    )
    assert code == 2 and "4" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "sw3").exists()
    assert ss.Device is Device


def test_calibrate_keeps_the_actuators(tmp_path, capsys, paper):
    # switching the friction law of the start device (--friction) keeps its actuator models
    dev = Device(RotaryDisk.paper_like(), Coulomb(), actuators=_three(paper))
    save_device(dev, tmp_path / "start.toml", drive=RUN)
    speeds = tmp_path / "s.csv"
    speeds.write_text("frequency_hz,method,speed\n180,inverse,0.3\n")
    out = tmp_path / "dev.toml"
    args = ["calibrate", str(speeds), "-o", str(out), "--device", str(tmp_path / "start.toml")]
    code, _, err = run(
        [*args, "--friction", "lugre", "--free", "contact_radius_m", "--max-evaluations", "6"],
        capsys,
    )
    assert code == 0, err
    fitted, _ = load_device(out)
    assert isinstance(fitted.friction, ss.LuGre) and fitted.actuators is not None
    np.testing.assert_allclose(fitted.actuators[1].poles, _three(paper)[1].poles, rtol=1e-15)
