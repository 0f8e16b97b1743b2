"""Closed-loop positioning: the block-by-block plant, the controller, moves on the paper device."""

import dataclasses
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import stickslip as ss
from _helpers import run
from stickslip._cli.move import _compare_names
from stickslip._control.plant import ActuatorStream, DevicePlant
from stickslip._control.positioning import (
    PHASES,
    InputBlock,
    PositioningController,
    PositioningSettings,
    PositionSensor,
    SensorReadings,
    plan_positioning,
    simulate_move,
)
from stickslip._feedforward.core import METHODS

FS = 100_000.0
TOL = 2e-6  # rad
SENSOR = PositionSensor(resolution=1e-7)  # 0.1 urad counts


@pytest.fixture(scope="module")
def paper_device():
    return ss.load_device(ss.paper_device_path())


@pytest.fixture(scope="module")
def plan_inverse(paper_device):
    device, drive = paper_device
    return plan_positioning(
        device, ss.paper_model(), method="inverse", drive=drive, frequency_hz=200.0,
        limits=ss.InputLimits(),
    )  # fmt: skip


@pytest.fixture(scope="module")
def plan_dc(paper_device):
    device, drive = paper_device
    return plan_positioning(
        device, ss.paper_model(), method="dc-gain", drive=drive, frequency_hz=120.0,
        limits=ss.InputLimits(),
    )  # fmt: skip


# ------------------------------------------------------------------ the plant, block by block
@settings(max_examples=25, deadline=None)
@given(
    cuts=st.lists(st.integers(1, 700), min_size=1, max_size=12),
    hold=st.sampled_from(["cubic", "foh", "zoh"]),
)
def test_actuator_stream_equals_one_simulation(paper, cuts, hold):
    # any split of the input into blocks gives the outputs of one simulate() call, bit for bit
    rng = np.random.default_rng(len(cuts))
    u = np.cumsum(rng.standard_normal(sum(cuts) + 3)) * 0.3
    ref = ss.simulate(paper, u, FS, hold=hold)
    stream = ActuatorStream(paper, FS, hold=hold)
    ys, dys, i = [], [], 0
    for c in [*cuts, 3]:
        y, dy = stream.push(u[i : i + c])
        ys.append(y)
        dys.append(dy)
        i += c
    y, dy = stream.finish()
    assert np.array_equal(np.concatenate([*ys, y]), ref.y)
    assert np.array_equal(np.concatenate([*dys, dy]), ref.dy)


@pytest.mark.parametrize("method", ["inverse", "dc-gain"])
def test_device_chained_blocks_equal_one_simulation(paper, paper_device, method):
    # body state carried through initial_position/initial_velocity: the chain is the one
    # long simulation to rounding (Coulomb, identical tips: the exact event scheme); the static
    # load (the vertical coupling's chain: test_device_chain_with_vertical_coupling)
    device, drive = paper_device
    device = dataclasses.replace(device, vertical=None)
    traj = ss.finite_move(
        drive.waveform, frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=12,
        smoothing=drive.smoothing, settle_s=0.03,
    )  # fmt: skip
    u = ss.feedforward(paper, traj, METHODS[method]).input
    r = ss.simulate(paper, u, FS)
    ref = ss.simulate_device(device.body, r.y * 1e-6, r.dy * 1e-6, FS, friction=device.friction)
    assert abs(ref.position[-1]) > 1e-3  # it moved (several steps)
    x = _chain(DevicePlant(device, paper, FS), u, 3)
    assert x.size == u.size
    np.testing.assert_allclose(x, ref.position, rtol=0, atol=1e-14)


def test_device_chain_with_differing_actuators(paper):
    # one actuator 5 % stiffer in gain: the time-stepped scheme, chained, against one run
    body = ss.RotaryDisk.paper_like()
    device = ss.Device(body, ss.Coulomb(0.5, 0.3), actuator_gains=(1.0, 1.05, 1.0))
    traj = ss.finite_move(
        ss.Sawtooth(0.8), frequency_hz=150, amplitude=50, sample_rate_hz=FS, cycles=4
    )
    u = ss.feedforward(paper, traj, ss.ExactInverse()).input
    r = ss.simulate(paper, u, FS)
    g = np.array([1.0, 1.05, 1.0])[:, None]
    ref = ss.simulate_device(body, g * r.y * 1e-6, g * r.dy * 1e-6, FS, friction=device.friction)
    plant = DevicePlant(device, paper, FS)
    x = np.concatenate([plant.play(u[:4000])[0], plant.play(u[4000:])[0], plant.finish()[0]])
    assert ref.scheme == "timestep" and abs(ref.position[-1]) > 1e-4
    np.testing.assert_allclose(x, ref.position, rtol=0, atol=1e-12)


def _chain(plant, u, seed):
    rng = np.random.default_rng(seed)
    xs, i = [], 0
    while i < u.size:
        k = int(rng.integers(1, 900))
        xs.append(plant.play(u[i : i + k])[0])
        i += k
    xs.append(plant.finish()[0])
    return np.concatenate(xs)


def test_device_chain_with_vertical_coupling(paper, paper_device):
    # the normal force from the simulated motion (modal streams, backward difference carried
    # across blocks): any split into blocks is the one-block run to rounding, and the coupling
    # is in effect (the static load moves the disk otherwise)
    device, drive = paper_device
    assert device.vertical is not None and not device.vertical.is_zero
    traj = ss.finite_move(
        drive.waveform, frequency_hz=150, amplitude=drive.amplitude, sample_rate_hz=FS,
        cycles=12, smoothing=drive.smoothing, settle_s=0.01,
    )  # fmt: skip
    u = ss.feedforward(paper, traj, METHODS["dc-gain"]).input
    whole = DevicePlant(device, paper, FS)
    ref = np.concatenate([whole.play(u)[0], whole.finish()[0]])
    x = _chain(DevicePlant(device, paper, FS), u, 5)
    assert x.size == u.size
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-14)
    static = _chain(DevicePlant(dataclasses.replace(device, vertical=None), paper, FS), u, 5)
    assert abs(static[-1] - x[-1]) > 1e-3


def test_device_plant_with_vertical_coupling_settles_at_the_periodic_speed(paper, paper_device):
    # at 150 Hz with the DC-gain drive the shipped device's coupling reverses the disk (the
    # periodic sweep: -0.48 rad/s, +0.10 with the static load); the plant, its normal force
    # from the motion it simulates, settles at the sweep's speed
    device, drive = paper_device
    f = 150.0
    periodic = ss.motor_speed(device, paper, f, "dc-gain", drive).speed
    static = ss.motor_speed(dataclasses.replace(device, vertical=None), paper, f, "dc-gain", drive)
    traj = ss.periodic_trajectory(
        drive.waveform, frequency_hz=f, amplitude=drive.amplitude, sample_rate_hz=FS,
        cycles=150, smoothing=drive.smoothing,
    )  # fmt: skip
    u = ss.feedforward(paper, traj, METHODS["dc-gain"]).input
    plant = DevicePlant(device, paper, FS)
    x = np.concatenate([plant.play(u[:70_000])[0], plant.play(u[70_000:])[0], plant.finish()[0]])
    t = np.arange(x.size) / FS
    t_a = t[-1] - 12 / f
    speed = (x[-1] - np.interp(t_a, t, x)) / (t[-1] - t_a)
    assert periodic < -0.3 and static.speed > 0.05
    assert speed == pytest.approx(periodic, abs=0.005)


def test_vertical_tracking_term_refused_in_one_line(paper, paper_device):
    device, _ = paper_device
    assert device.vertical is not None
    coupled = dataclasses.replace(
        device, vertical=dataclasses.replace(device.vertical, tracking=0.01)
    )
    with pytest.raises(ss.StickslipError, match="tracking term") as exc:
        DevicePlant(coupled, paper, FS)
    assert "\n" not in str(exc.value)


def test_lugre_refused_in_one_line(paper):
    device = ss.Device(ss.RotaryDisk.paper_like(), ss.LuGre())
    with pytest.raises(ss.StickslipError, match="bristle state") as exc:
        DevicePlant(device, paper, FS)
    assert "\n" not in str(exc.value)


def test_pulses_add_up_to_the_methods_train_input(paper, paper_device):
    # the drive is a sum of shifted single-cycle pulses: for each method the sum equals the
    # method's own input for the whole train (to the truncation of the pulse's tails)
    _device, drive = paper_device
    common = dict(
        frequency_hz=200.0, amplitude=50.0, sample_rate_hz=FS, smoothing=drive.smoothing,
        settle_s=0.2,
    )  # fmt: skip
    one = ss.finite_move(drive.waveform, cycles=1, **common)
    many = ss.finite_move(drive.waveform, cycles=12, **common)
    for name in ("dc-gain", "inverse", "zpetc"):
        u1 = ss.feedforward(paper, one, METHODS[name]).input
        um = ss.feedforward(paper, many, METHODS[name]).input
        total = np.zeros_like(um)
        for i in range(12):
            seg = u1[: um.size - 500 * i]
            total[500 * i : 500 * i + seg.size] += seg
        assert np.max(np.abs(total - um)) < 1e-7 * np.max(np.abs(um)), name


def test_plan_steady_step_is_the_settled_motors(paper_device, plan_inverse, plan_dc):
    # the plan's train of pulses from rest reaches the periodic orbit motor_speed finds by its
    # fixed-point search (another computation: whole cycles of the periodic input)
    device, drive = paper_device
    # positioning's plant carries the vertical coupling (its normal force from the simulated
    # motion), the orbit takes it from the periodic spectrum
    for plan in (plan_inverse, plan_dc):
        point = ss.motor_speed(device, ss.paper_model(), plan.frequency_hz, plan.method, drive)
        if plan is plan_inverse:  # 3e-6 measured
            assert plan.steady_step == pytest.approx(point.step_per_cycle, rel=1e-4)
        else:
            # the DC-gain train at 120.05 Hz (0.03 rad/s, near the coupling's reversal) is still
            # settling after 32 pulses: its steps fall towards the orbit's, the last 2.4 % above
            # it (measured), the mean of the last ten (the plan's steady step) 6 % above
            steps = np.diff(plan.train_positions)
            assert np.all(np.diff(steps[-10:]) < 0)
            assert steps[-1] == pytest.approx(point.step_per_cycle, rel=0.03)
            assert plan.steady_step == pytest.approx(point.step_per_cycle, rel=0.08)
        assert plan.advance(1) == pytest.approx(plan.table_steps[-1], rel=1e-9)  # one pulse


# ------------------------------------------------------------------ the controller's logic
class KinematicPlant:
    """The kinematic limit: no ringing and ideal steps. Each pulse moves the body by its
    amplitude fraction times ``step`` at its nominal end; a fine move carries the stuck body
    along (linearly in time), a re-centering move leaves it where it is."""

    def __init__(self, plan, step, x0=0.0):
        self.plan, self.step, self.x0 = plan, step, x0
        self.events = []
        self.n = 0

    def _positions(self, k):
        x = np.full(k.size, self.x0)
        for ev in self.events:
            if ev.kind == "pulse":
                x += np.where(k >= ev.sample + ev.samples, ev.amount * self.step, 0.0)
            elif ev.phase == "fine":
                progress = np.clip((k - ev.sample) / ev.samples, 0.0, 1.0)
                x += progress * ev.amount * self.plan.body_per_um
        return x

    def play(self, block):
        self.events.extend(block.events)
        k = np.arange(self.n, self.n + block.input.size)
        self.n += block.input.size
        return self._positions(k)

    def finish(self):
        return np.empty(0)


def _ideal(plan, s):
    """The plan with the figures of ideal steps s: every train advances s per pulse."""
    counts = np.asarray(plan.train_counts)
    return dataclasses.replace(
        plan,
        steady_step=s,
        train_end_extra=0.0,
        train_advance=counts * s,
        train_positions=np.arange(counts[-1]) * s,
        train_steady_from=0,
        table_steps=np.asarray(plan.table_fractions) * s,
    )


@pytest.mark.parametrize("length", [0.0107, 0.0513, -0.0333, 0.2013])
def test_kinematic_limit_step_count_in_closed_form(plan_inverse, length):
    # ideal steps s and a model that says so: the train stops when fewer than
    # approach_steps (D = 1 step) would remain, so it takes n = floor((L - D) / s) steps;
    # the remainder r in [s, 2 s) takes one full approach step, and a second (partial) one
    # when r - s is still beyond the fine stroke; one fine move then lands within a count
    s = 2.0e-3
    ideal = _ideal(plan_inverse, s)
    res = simulate_move(ideal, length, tolerance=TOL, sensor=SENSOR, plant=KinematicPlant(ideal, s))
    big = abs(length)
    n = math.floor((big - s) / s)
    r = big - n * s
    assert res.coarse_steps == n
    assert res.approach_steps == 1 + (r - s > ideal.fine_stroke)
    assert res.fine_moves == 1 and res.recenterings == 0
    assert res.settled and abs(res.final_error) <= 0.5 * SENSOR.resolution * (1 + 1e-9)


@settings(max_examples=12, deadline=None)
@given(length=st.floats(5e-3, 0.12), sign=st.sampled_from([1.0, -1.0]))
def test_kinematic_step_count_property(plan_inverse, length, sign):
    s = 2.0e-3
    q = (length - s) / s
    assume(abs(q - round(q)) > 1e-6)  # not on a step boundary (rounding decides there)
    ideal = _ideal(plan_inverse, s)
    res = simulate_move(
        ideal, sign * length, tolerance=TOL, sensor=SENSOR, plant=KinematicPlant(ideal, s)
    )
    assert res.coarse_steps == (math.floor(q) if length >= 2 * s else 0)
    assert res.settled and abs(res.final_error) <= 0.5 * SENSOR.resolution * (1 + 1e-9)
    assert res.max_overshoot <= ideal.fine_stroke


def test_recentering_when_the_stroke_runs_out(plan_inverse):
    # a fine stroke of a tenth of a step, approach steps that land no closer than a few
    # strokes: the fine phase goes to the end of the stroke and re-centers until it fits
    s = 2.0e-3
    ideal = dataclasses.replace(_ideal(plan_inverse, s), fine_stroke_um=5.0)
    cfg = PositioningSettings(max_approach_steps=0)
    res = simulate_move(
        ideal, 3.0e-3, tolerance=TOL, sensor=SENSOR, settings=cfg, plant=KinematicPlant(ideal, s)
    )
    stroke = ideal.fine_stroke
    assert res.coarse_steps == 0 and res.approach_steps == 0
    assert res.recenterings == math.floor(3.0e-3 / stroke)
    assert res.settled and abs(res.final_error) <= 0.5 * SENSOR.resolution * (1 + 1e-9)
    assert "recenter" in {p[0] for p in res.phases}


def test_controller_interface(plan_inverse):
    ctrl = PositioningController(plan_inverse, 1e-3, tolerance=TOL, sensor=SENSOR)
    block = ctrl.step(SensorReadings())
    assert isinstance(block, InputBlock) and block.start_sample == 0 and not block.done
    assert ctrl.next_sample == block.input.size and block.phase in PHASES
    with pytest.raises(ss.StickslipError, match="time order"):
        ctrl.step(SensorReadings(np.array([2e-4, 1e-4]), np.zeros(2)))
    with pytest.raises(ss.StickslipError, match="cannot tell"):
        PositioningController(plan_inverse, 1e-3, tolerance=4e-8, sensor=SENSOR)
    with pytest.raises(ss.StickslipError, match="one time per position"):
        SensorReadings(np.zeros(2), np.zeros(3))
    with pytest.raises(ss.StickslipError, match="unknown method"):
        plan_positioning(plan_inverse.device, plan_inverse.model, method="nope", frequency_hz=200)


# ------------------------------------------------------------------ on the paper device
def test_fine_phase_on_a_stuck_body_is_the_actuator_model(paper, plan_inverse):
    # a move within the fine stroke: the body sticks and follows the tip, so its trace is
    # the actuator model's output alone (the input the controller played, through simulate)
    res = simulate_move(
        plan_inverse, 0.251, tolerance=TOL, sensor=SENSOR, initial_position=0.25,
        trace_rate_hz=FS,
    )  # fmt: skip
    assert (res.coarse_steps, res.approach_steps) == (0, 0) and res.fine_moves >= 1
    y = ss.simulate(paper, res.input, FS, hold=plan_inverse.hold).y
    tip_rad = y * 1e-6 / plan_inverse.lever_m
    np.testing.assert_allclose(res.position - 0.25, tip_rad, rtol=0, atol=1e-12)
    assert res.settled and abs(res.final_error) <= 0.5 * SENSOR.resolution * (1 + 1e-9)


@pytest.mark.parametrize(("start", "target"), [(0.0, 0.0213), (0.05, 0.0213)])
def test_converges_from_both_sides(plan_inverse, start, target):
    for sensor in (SENSOR, PositionSensor(resolution=1e-7, noise=1e-7)):
        res = simulate_move(
            plan_inverse, target, tolerance=TOL, sensor=sensor, initial_position=start, seed=4
        )
        assert res.settled, res.status
        n = math.floor(PositioningSettings().average_s * sensor.sample_rate_hz)
        assert abs(res.final_error) <= sensor.error_bound(n)
        assert res.max_overshoot <= plan_inverse.fine_stroke


def test_paper_moves_settle_and_inversion_is_faster(plan_inverse, plan_dc):
    # the targets on the calibrated paper device: 1 rad and -0.3 rad settle within
    # 2 urad with a 0.1 urad sensor; the inversion's coarse phase is >= 2x shorter
    res = {}
    for target in (1.0, -0.3):
        r = simulate_move(plan_inverse, target, tolerance=TOL, sensor=SENSOR)
        assert r.settled and abs(r.final_error) <= TOL, (target, r.status)
        assert r.time_to_target_s is not None and r.max_overshoot <= plan_inverse.fine_stroke
        res[target] = r
    # the DC-gain drive at 120 Hz: with the vertical coupling 0.03 rad/s forward but -0.31
    # backward (the device is not mirror-symmetric); both directions settle, the forward move
    # (where the paper's Fig. 8 speeds are) takes >= 2x the inversion's time
    back = simulate_move(plan_dc, -0.3, tolerance=TOL, sensor=SENSOR)
    assert back.settled and abs(back.final_error) <= TOL
    fwd = {p: simulate_move(p, 0.05, tolerance=TOL, sensor=SENSOR) for p in (plan_dc, plan_inverse)}
    assert all(r.settled and abs(r.final_error) <= TOL for r in fwd.values())
    assert fwd[plan_dc].coarse_time_s >= 2.0 * fwd[plan_inverse].coarse_time_s
    assert fwd[plan_dc].time_to_target_s >= 2.0 * fwd[plan_inverse].time_to_target_s
    # the coarse phase runs at the design speed (the steady step of the model's train)
    speed = abs(res[1.0].coarse_steps * plan_inverse.steady_step) / res[1.0].coarse_time_s
    assert speed == pytest.approx(abs(plan_inverse.steady_step) * 200.0, rel=0.03)


@pytest.mark.parametrize("true", [{"frequency_scale": 1.03}, {"gain_scale": 0.9}])
def test_closed_loop_copes_with_a_model_that_is_off(paper, plan_inverse, true):
    # the actuator is not the controller's model: the inversion rings a little and the steps
    # and fine moves come out 10 % short; the sensor in the loop still brings the body in
    actuator = paper.perturbed(**true)
    for target in (0.0567, -0.0123):
        res = simulate_move(plan_inverse, target, tolerance=TOL, sensor=SENSOR, actuator=actuator)
        assert res.settled, res.status
        assert abs(res.final_error) <= TOL and res.max_overshoot <= plan_inverse.fine_stroke


@pytest.mark.parametrize("resolution", [1e-6, 1e-7, 1e-8])
def test_final_error_is_set_by_the_sensor(plan_inverse, plan_dc, resolution):
    # same move, both drives: the final error stays within half a count, whatever the count;
    # with an unquantized sensor the drive alone leaves far less than the finest count
    sensor = PositionSensor(resolution=resolution)
    for plan in (plan_inverse, plan_dc):
        res = simulate_move(plan, 0.0371, tolerance=10 * resolution, sensor=sensor)
        assert res.settled
        assert abs(res.final_error) <= 0.5 * resolution * (1 + 1e-9)
    ideal = simulate_move(plan_inverse, 0.0371, tolerance=1e-9, sensor=PositionSensor(0.0))
    assert ideal.settled and abs(ideal.final_error) < 1e-10


def test_target_beyond_the_travel(paper):
    # a linear slider with 10 mm of travel: a target (or a start) beyond it is refused; a
    # move to 2 um short of the end on an actuator 30 % stronger than the model overshoots
    # the end and stops there, saying where
    device = ss.Device(ss.LinearSlider(0.02), ss.Coulomb(0.5, 0.3), name="slider")
    plan = plan_positioning(
        device, paper, method="inverse", frequency_hz=150.0, drive=ss.Drive(ss.Sawtooth(0.8))
    )
    sensor = PositionSensor(1e-9)
    travel = PositioningSettings(travel=(0.0, 0.01))
    with pytest.raises(ss.StickslipError, match="beyond the travel") as exc:
        simulate_move(plan, 0.012, tolerance=1e-7, sensor=sensor, settings=travel)
    assert "\n" not in str(exc.value)
    with pytest.raises(ss.StickslipError, match="outside the travel"):
        simulate_move(
            plan, 0.005, tolerance=1e-7, sensor=sensor, settings=travel, initial_position=0.02
        )
    end = PositioningSettings(travel=(-1e-3, 2.002e-3))
    ok = simulate_move(plan, 2e-3, tolerance=1e-7, sensor=sensor, settings=end)
    assert ok.settled and abs(ok.final_error) <= 1e-7
    strong = paper.perturbed(gain_scale=1.3)
    res = simulate_move(plan, 2e-3, tolerance=1e-7, sensor=sensor, settings=end, actuator=strong)
    assert res.status.startswith("stopped: reading") and "beyond the travel" in res.status
    assert not res.settled and res.time_to_target_s is None
    assert res.phases[-1][0] == "hold"


# ------------------------------------------------------------------ the command
def test_cli_move_writes_trace_sidecar_and_figure(tmp_path, capsys):
    out = tmp_path / "mv"
    args = ["move", "--to", "0.0123", "--tolerance", "2e-6", "--frequency-hz", "200"]
    code, stdout, err = run([*args, "--out", str(out)], capsys)
    assert code == 0, err
    assert "within 2e-06 rad" in stdout
    lines = (out / "trace.csv").read_text().splitlines()
    assert lines[0] == "time_s,position,target,input,phase"
    rows = [r.split(",") for r in lines[1:]]
    assert len(rows) > 100
    assert {r[4] for r in rows} <= set(PHASES) and rows[-1][4] == "hold"
    t = np.array([float(r[0]) for r in rows])
    assert np.all(np.diff(t) > 0)
    assert abs(float(rows[-1][1]) - 0.0123) <= 2e-6 and float(rows[-1][2]) == 0.0123
    meta = json.loads((out / "move.json").read_text())
    for key in ("time_to_target_s", "final_error", "settled", "coarse_steps", "max_overshoot"):
        assert key in meta
    assert meta["settled"] is True and abs(meta["final_error"]) <= 0.5e-7 * (1 + 1e-9)
    assert meta["settings"]["sensor"]["resolution"] == 1e-7
    assert meta["settings"]["plan"]["frequency_hz"] == 200.0
    assert (out / "move.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # again: refused without --force (one line, nothing touched); --force replaces only
    # this command's files
    before = (out / "trace.csv").read_bytes()
    (out / "notes.txt").write_text("mine")
    code, _, err = run([*args, "--out", str(out)], capsys)
    assert code == 2 and err.count("\n") == 1 and "--force" in err
    assert (out / "trace.csv").read_bytes() == before
    code, _, err = run([*args, "--to", "-0.004", "--out", str(out), "--force"], capsys)
    assert code == 0, err
    assert (out / "notes.txt").read_text() == "mine"
    assert json.loads((out / "move.json").read_text())["target"] == -0.004


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--tolerance", "-1"], "tolerance must be positive"),
        (["--method", "nope"], "invalid choice"),
        (["--method", "band-limited"], "needs --band-hz"),
        (["--tolerance", "1e-8"], "cannot tell"),
        (["--travel", "1:0"], "LOW < HIGH"),
        (["--travel", "0:0.01"], "beyond the travel"),
        (["--sensor-noise", "-1"], "must be >= 0"),
        (["--to", "nan"], "must be finite"),
        (["--device", "missing.toml"], "missing.toml"),
    ],
)
def test_cli_move_bad_input_exit_2_one_line_nothing_written(tmp_path, capsys, extra, message):
    out = tmp_path / "mv"
    base = {"--to": "0.02", "--tolerance": "2e-6", "--frequency-hz": "200"}
    for flag, value in zip(extra[::2], extra[1::2], strict=True):
        base[flag] = value
    argv = ["move", *[a for kv in base.items() for a in kv], "--out", str(out)]
    code, _, err = run(argv, capsys)
    assert code == 2
    assert err.count("\n") == 1 and message in err and "Traceback" not in err
    assert not out.exists()


def test_cli_move_not_settled_exit_1(tmp_path, capsys):
    out = tmp_path / "mv"
    argv = ["move", "--to", "0.3", "--tolerance", "2e-6", "--frequency-hz", "200"]
    code, _, err = run([*argv, "--max-time-s", "0.05", "--out", str(out)], capsys)
    assert code == 1 and "did not settle" in err and "out of time" in err
    meta = json.loads((out / "move.json").read_text())
    assert meta["settled"] is False and meta["time_to_target_s"] is None


@pytest.mark.slow
def test_cli_move_compare_every_method(tmp_path, capsys):
    out = tmp_path / "cmp"
    argv = ["move", "--to", "0.0041", "--tolerance", "2e-6", "--frequency-hz", "180"]
    code, stdout, err = run([*argv, "--compare", "--out", str(out)], capsys)
    assert code == 0, err
    rows = (out / "compare.csv").read_text().splitlines()
    assert rows[0].startswith("method,frequency_hz,time_to_target_s,coarse_time_s")
    names = _compare_names()
    assert set(names) >= set(METHODS) and "preview" in names  # all but band-limited
    assert sorted(r.split(",")[0] for r in rows[1:]) == sorted(names)
    meta = json.loads((out / "move.json").read_text())
    assert meta["compare"][0]["method"] == "inverse"
    for name in names:
        assert name in stdout


def test_reproduce_positioning_section(paper, tmp_path):
    # the report's section on short moves: the drive each method is fastest at in the given
    # speed curve, every move settled within the tolerance, the table and figure rendered
    from stickslip._report.reproduce import (
        ReproduceSettings,
        _fig_positioning,
        _positioning_html,
        positioning_section,
    )

    speed = {"frequency_hz": [120.0, 200.0], "inverse": [0.25, 0.42], "dc_gain": [0.097, -0.13]}
    s = ReproduceSettings(move_lengths_rad={"inverse": (1e-3, 2e-2), "dc-gain": (2e-2,)})
    moves = positioning_section(paper, s, speed)
    assert moves["methods"]["inverse"]["frequency_hz"] == 200.0
    assert moves["methods"]["dc-gain"]["frequency_hz"] == pytest.approx(120.0, rel=1e-3)
    for m in moves["methods"].values():
        for r in m["moves"]:
            assert r["settled"] and abs(r["final_error_rad"]) <= 0.5e-7 * (1 + 1e-9)
    fig = tmp_path / "positioning.png"
    _fig_positioning(moves, fig)
    text = _positioning_html({"positioning": moves}, fig)
    assert "data:image/png;base64," in text and "not run" in text and "0.001" in text
