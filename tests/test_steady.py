"""The body's periodic steady state: block map fixed point against long runs from rest."""

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._device.bodies import RotaryDisk
from stickslip._device.friction import Coulomb, LuGre
from stickslip._device.simulate import simulate_device
from stickslip._errors import StickslipError
from stickslip._feedforward.core import METHODS
from stickslip._motor.devicefile import drive_from_dict, drive_to_dict
from stickslip._motor.motor import UM, Device, Drive, motor_speed, simulate_motor, tip_motion
from stickslip._motor.steady import block_cycles, periodic_orbit

FS = 100_000.0


def _tips(model, f, method, cycles):
    y, dy, _, _ = tip_motion(model, f, METHODS[method], Drive(cycles=cycles, steady_cycles=1))
    return y * UM, dy * UM


def _long_run(body, friction, model, f, method, seconds, tail_s):
    """From rest for about ``seconds``; mean speed and velocity change over about the last
    ``tail_s``, both in whole blocks (so that both ends fall on samples at the same phase)."""
    c, n = block_cycles(f, FS)
    blocks, tail = math.ceil(seconds * f / c), max(1, round(tail_s * f / c))
    p, v = _tips(model, f, method, blocks * c + 1)
    res = simulate_device(body, p, v, FS, friction=friction, period_s=1.0 / f)
    i_a, i_b = (blocks - tail) * n, blocks * n
    speed = float(res.position[i_b] - res.position[i_a]) / ((i_b - i_a) / FS)
    return speed, float(res.velocity[i_b] - res.velocity[i_a])


def test_block_cycles():
    assert block_cycles(180.0, FS) == (9, 5000)  # 555.5... samples per cycle
    assert block_cycles(200.0, FS) == (4, 2000)  # whole per cycle; at least 4 cycles
    assert block_cycles(130.0, FS) == (13, 10000)
    assert block_cycles(150.0, FS) == (6, 4000)
    c, n = block_cycles(123.4567, FS)  # no whole block: the closest of 4..64 cycles
    per = FS / 123.4567
    assert 4 <= c <= 64 and n == round(c * per)
    assert abs(n - c * per) == pytest.approx(
        min(abs(k * per - round(k * per)) for k in range(4, 65))
    )
    with pytest.raises(StickslipError, match="sample rate"):
        block_cycles(60_000.0, FS)
    with pytest.raises(StickslipError, match="frequency"):
        block_cycles(-1.0, FS)


@pytest.mark.parametrize(
    "f, method, friction, seconds",
    [
        (180.0, "dc-gain", Coulomb(), 4.0),  # turns backwards; slow spin-up
        (200.0, "inverse", Coulomb(), 4.0),
        (70.0, "dc-gain", Coulomb(0.4, 0.2), 4.0),
        (123.4567, "inverse", Coulomb(), 2.0),  # no whole-sample block
        (130.0, "dc-gain", LuGre(), 1.0),
    ],
)
def test_orbit_matches_a_long_run_from_rest(paper, f, method, friction, seconds):
    body = RotaryDisk.paper_like()
    c, n = block_cycles(f, FS)
    p, v = _tips(paper, f, method, 3 * c + 1)
    orb = periodic_orbit(
        body, p, v, FS, period_s=1 / f, block_samples=n, measured_blocks=2, friction=friction
    )
    assert orb.converged and orb.evaluations <= 30
    lever = body.contact_radius_m
    v_tip = float(np.max(np.abs(v)))
    assert abs(orb.drift) * lever <= 1e-5 * v_tip  # the record is periodic
    assert orb.measured_cycles == 2 * c
    # the same speed as a run from rest that has had time to settle (checked by its drift)
    speed, drift = _long_run(body, friction, paper, f, method, seconds, seconds / 8)
    assert abs(drift) < 2e-3 * max(abs(speed), 0.01)
    assert orb.speed == pytest.approx(speed, rel=2e-3, abs=2e-4)


def test_a_short_run_from_rest_has_not_settled(paper):
    # the reason for the periodic steady state: 24 cycles from rest under-read the reversal
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    rest = motor_speed(dev, paper, 180.0, "dc-gain", Drive(steady_state="from-rest"))
    orbit = motor_speed(dev, paper, 180.0, "dc-gain", Drive())
    assert orbit.settled and not rest.settled
    assert abs(orbit.velocity_drift) < 1e-6
    assert abs(rest.velocity_drift) > 100 * abs(orbit.velocity_drift)
    assert orbit.speed < 1.2 * rest.speed < 0  # backwards, and faster once settled


def test_from_rest_is_the_plain_run(paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    drive = Drive(cycles=10, steady_cycles=4, steady_state="from-rest")
    res, point = simulate_motor(dev, paper, 100.0, "inverse", drive)
    p, v = _tips(paper, 100.0, "inverse", 10)
    ref = simulate_device(dev.body, p, v, FS, friction=dev.friction, period_s=0.01)
    assert point.speed == ref.mean_speed(4)
    np.testing.assert_array_equal(res.position, ref.position)


def test_motor_record_starts_on_the_orbit(paper):
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    drive = Drive(steady_cycles=6)
    res, point = simulate_motor(dev, paper, 200.0, "inverse", drive)
    assert res.n_cycles == 12  # one warm-up block of 4 cycles and two measured blocks
    steps = res.cycle_step
    np.testing.assert_allclose(steps, steps[0], rtol=1e-6)  # every cycle alike
    assert point.speed == pytest.approx(np.mean(steps[-8:]) * 200.0, rel=1e-9)


@settings(
    max_examples=8, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    mu_s=st.floats(0.2, 0.8),
    ratio=st.floats(0.3, 0.95),
    radius_mm=st.floats(5.0, 40.0),
    f=st.sampled_from([60.0, 110.0, 170.0]),
    method=st.sampled_from(["dc-gain", "inverse"]),
)
def test_orbit_is_a_fixed_point(paper, mu_s, ratio, radius_mm, f, method):
    # for any plausible device: the block map's fixed point is found to tolerance, and the body
    # velocity there lies between the slowest and the fastest tip velocity
    body = RotaryDisk(2.5e-5, radius_mm * 1e-3, 0.034)
    fr = Coulomb(mu_s, mu_s * ratio)
    c, n = block_cycles(f, FS)
    p, v = _tips(paper, f, method, 2 * c + 1)
    orb = periodic_orbit(body, p, v, FS, period_s=1 / f, block_samples=n, friction=fr)
    assert orb.converged
    lever = body.contact_radius_m
    assert orb.residual * lever <= 1e-6 * float(np.max(np.abs(v)))
    x = orb.initial_velocity * lever
    assert float(np.min(v[: n + 1])) <= x <= float(np.max(v[: n + 1]))


def test_bad_steady_state_and_short_records(paper):
    with pytest.raises(StickslipError, match="steady_state must be one of periodic, from-rest"):
        Drive(steady_state="forever")
    body = RotaryDisk.paper_like()
    p, v = _tips(paper, 200.0, "inverse", 4)
    with pytest.raises(StickslipError, match="needs 4001 samples"):
        periodic_orbit(body, p, v, FS, period_s=0.005, block_samples=2000)
    with pytest.raises(StickslipError, match="block_samples"):
        periodic_orbit(body, p, v, FS, period_s=0.005, block_samples=1)


def test_drive_file_round_trip():
    d = Drive(steady_state="from-rest", cycles=30)
    back = drive_from_dict({"drive": drive_to_dict(d)})
    assert back == d
    assert drive_from_dict({"drive": {"duty": 0.8}}).steady_state == "periodic"
    with pytest.raises(StickslipError, match="steady_state"):
        drive_from_dict({"drive": {"steady_state": "never"}})


def test_lugre_bristles_can_carry_the_body_beyond_the_tip_velocities():
    # a tiny sinusoid that never breaks the stick: with LuGre the block map is negative even at
    # the slowest tip velocity (the bristles), so the bracket has to be widened
    body = RotaryDisk.paper_like()
    f = 100.0
    _, n = block_cycles(f, FS)
    t = np.arange(3 * n + 1) / FS
    w = 2 * np.pi * f
    p, v = -1e-6 * np.sin(w * t), -1e-6 * w * np.cos(w * t)  # slowest tip velocity at t = 0
    for fr in (Coulomb(), LuGre()):
        orb = periodic_orbit(
            body, p, v, FS, period_s=1 / f, block_samples=n, measured_blocks=2, friction=fr
        )
        assert orb.converged and orb.settled
        assert abs(orb.speed) < 1e-12  # stuck: it goes nowhere


def test_a_neutral_orbit_is_not_called_settled(paper):
    # differing tips, first-order stick decisions at a coarse 4 substeps (the artefact that the
    # default of 16 avoids): the block map is exactly flat over a stretch of velocities, so the
    # speed depends on the history; flagged
    body = RotaryDisk(3.4633719015325915e-05, 0.010699916439241328, 0.034)
    gains = (1.0091351608313794, 1.1097461514417801, 0.9747610603939545)
    dev = Device(body, Coulomb(0.7307137201449148, 0.14805073001456356), gains)
    point = motor_speed(dev, paper, 250.0, "dc-gain", Drive(substeps=4))
    assert not point.settled


def test_several_orbits_the_one_reached_from_rest(paper):
    # LuGre with a strong Stribeck drop: this slider has two attracting orbits (0.0137 and
    # 0.0229 m/s) and an unstable one between them; the motor started from rest reaches the first
    body = ss.LinearSlider(0.07876498478619842, 3)
    fr = LuGre(
        sigma1_n_s_per_m=10.0,
        mu_static=0.7554407765982669,
        mu_kinetic=0.10479707395747484,
        stribeck_velocity_m_per_s=0.003,
    )
    f = 300.0
    c, n = block_cycles(f, FS)
    p, v = _tips(paper, f, "inverse", 3 * c + 1)
    orb = periodic_orbit(
        body, p, v, FS, period_s=1 / f, block_samples=n, measured_blocks=2, friction=fr
    )
    assert orb.settled and 0.6 < orb.map_slope < 0.8  # dP/dv = 1 + g' with g' = -0.30
    speed, drift = _long_run(body, fr, paper, f, "inverse", 1.0, 0.1)
    assert abs(drift) < 1e-6
    assert orb.speed == pytest.approx(speed, rel=1e-6)


@pytest.mark.parametrize("method", ["zpetc", "input-shaping"])
def test_sampled_drives_settle_before_the_block_map(paper, method):
    # a drive played through a DAC at 180 Hz (no whole number of samples per period) starts the
    # actuator off its steady state; the leading blocks are dropped until the tip motion repeats
    dev = Device(RotaryDisk.paper_like(), Coulomb())
    point = motor_speed(dev, paper, 180.0, method, Drive())
    assert point.settled
    rest = motor_speed(
        dev, paper, 180.0, method, Drive(cycles=720, steady_cycles=180, steady_state="from-rest")
    )
    assert abs(rest.velocity_drift) < 1e-3 * abs(rest.speed)
    assert point.speed == pytest.approx(rest.speed, rel=5e-4)


def test_sweep_cli_lists_unsettled_points(tmp_path, capsys):
    # the neutral case above, through `stickslip sweep` (its drive from the device file):
    # listed in sweep.json and warned about
    from _helpers import run

    dev = tmp_path / "dev.toml"
    dev.write_text(
        "[device]\nkind = 'disk'\ninertia_kg_m2 = 3.4633719015325915e-05\n"
        "contact_radius_m = 0.010699916439241328\nmass_kg = 0.034\n"
        "actuator_gains = [1.0091351608313794, 1.1097461514417801, 0.9747610603939545]\n"
        "[friction]\nmodel = 'coulomb'\nmu_static = 0.7307137201449148\n"
        "mu_kinetic = 0.14805073001456356\n"
        "[drive]\nsubsteps = 4\n"  # the coarse time stepping that leaves the map flat
    )
    out = tmp_path / "sw"
    args = ["sweep", "--out", str(out), "--device", str(dev), "--serial", "--no-progress"]
    code, _, err = run([*args, "--frequencies-hz", "250", "--methods", "dc-gain"], capsys)
    assert code == 0, err
    summary = json.loads((out / "sweep.json").read_text())
    assert summary["unsettled"] == [{"frequency_hz": 250.0, "method": "dc-gain"}]
    assert "1 point(s) did not settle" in err
