"""Inversion-based iterative control: convergence condition, freezing, the true actuator, files."""

import itertools
import json

import numpy as np
import pytest

import stickslip as ss
from stickslip._actuator.true_actuator import TrueActuator, paper_true_actuator
from stickslip._control.iterative import (
    IterationSettings,
    IterationSetup,
    IterationState,
    iterate_step,
    load_state,
    read_measured,
    run_iterations,
    start_iteration,
)

FS = 100_000.0


def _traj(frequency_hz: float = 200.0) -> ss.Trajectory:
    # the drive of ReproduceSettings: sawtooth, duty 0.8, 50 um, 500 Hz smoothing
    s = ss.ReproduceSettings()
    return ss.periodic_trajectory(
        ss.Sawtooth(s.duty),
        frequency_hz=frequency_hz,
        amplitude=s.amplitude_um,
        sample_rate_hz=s.sample_rate_hz,
        cycles=1,
        smoothing=s.smoothing,
    )


def _true_error(actuator: TrueActuator, state: IterationState, traj: ss.Trajectory) -> float:
    y = actuator.respond(state.input_samples(), FS, 1, noise=False)
    return float(np.max(np.abs(y - traj.y)))


def test_model_based_converges_where_the_condition_holds(paper):
    traj = _traj()
    true = TrueActuator(paper, frequency_scale=1.02, damping_scale=1.1)  # 2 % shift, 10 % damping
    state, rep = start_iteration(paper, traj, estimate=true.linear)
    assert rep.condition_failed == ()
    assert np.all(state.condition < 0.7)
    reps = run_iterations(state, lambda u: true.respond(u, FS, 1), 6)
    errs = [r.max_error for r in reps]
    assert errs[0] > 0.5  # plain inversion of the wrong model
    assert all(b < a for a, b in itertools.pairwise(errs))
    assert state.errors[-1]["band_error"] < 1e-4 * state.errors[0]["band_error"]
    # what is left is outside the iterated band (above 2.5 x the 500 Hz smoothing cutoff)
    assert _true_error(true, state, traj) < 2e-3
    assert not state.frozen
    # linear actuator: each harmonic's error shrinks exactly by the predicted factor
    h = state.harmonic_errors()
    k = np.arange(1, 5)
    np.testing.assert_allclose(h[1, k] / h[0, k], state.condition[k], rtol=1e-6)


def test_model_based_fails_where_the_phase_is_off_by_more_than_90_degrees(paper):
    traj = _traj(50.0)  # harmonics every 50 Hz through the resonances
    wrong = paper.perturbed(frequency_scale=0.8)  # resonances 20 % low
    f = np.arange(26) * 50.0
    phase = np.degrees(np.abs(np.angle(paper.frequency_response(f) / wrong.frequency_response(f))))
    assert np.any(phase > 90)
    true = TrueActuator(paper, noise_rms=0.02, seed=3)

    # with an estimate the condition is checked up front: the failing harmonics are frozen
    st_a, rep = start_iteration(wrong, traj, estimate=paper)
    q = np.abs(1 - paper.frequency_response(f) / wrong.frequency_response(f))[: st_a.band + 1]
    assert set(rep.condition_failed) == set(np.nonzero(q >= 1)[0])
    assert set(rep.frozen) == set(rep.condition_failed)
    assert rep.frozen_bands_hz == ((450.0, 900.0),)
    u0 = st_a.inputs[0].copy()
    run_iterations(st_a, lambda u: true.respond(u, FS, 4), 8)
    failed = list(rep.condition_failed)
    np.testing.assert_array_equal(st_a.inputs[-1][failed], u0[failed])  # kept
    h = st_a.harmonic_errors()
    ok = [k for k in range(1, 8) if q[k] < 0.7]
    assert np.all(h[-1, ok] < 0.05 * h[0, ok] + 0.01)  # the others converge

    # without an estimate: monitoring finds the diverging harmonics and freezes them
    st_b, _ = start_iteration(wrong, traj)
    assert np.all(np.isnan(st_b.condition))
    peak0 = np.max(np.abs(st_b.input_samples(0)))
    reps = run_iterations(st_b, lambda u: true.respond(u, FS, 4), 10)
    strongly = {k for k in np.nonzero(q > 1.4)[0] if np.abs(st_b.desired[k]) > 1e-9}
    assert strongly <= set(st_b.frozen)  # every strongly diverging harmonic is caught
    # no false alarm: frozen only where the factor is > 1, or so near 1 (> 0.95) that sensor
    # noise accumulates from one iteration to the next
    assert all(q[k] > 0.95 for k in st_b.frozen), [(k, q[k]) for k in st_b.frozen]
    assert any("grew for 2 successive" in v["reason"] for v in st_b.frozen.values())
    peaks = [np.max(np.abs(st_b.input_samples(i))) for i in range(len(st_b.inputs))]
    assert max(peaks) < 1.05 * peak0  # the input never blew up
    assert reps[-1].max_error < 2 * reps[0].max_error


def test_plain_inversion_on_the_true_actuator_is_calibrated_to_the_paper(paper):
    traj = _traj()
    true = paper_true_actuator(noise_rms=0.0)
    ff = ss.feedforward(paper, traj, ss.ExactInverse())
    err = np.max(np.abs(true.respond(ff.input, FS, 1) - traj.y))
    assert err == pytest.approx(1.6, abs=0.1)  # measured 1.611 um; the paper measured 1.6 um
    dc = ss.feedforward(paper, traj, ss.DCGain())
    assert np.max(np.abs(true.respond(dc.input, FS, 1) - traj.y)) > 15  # paper: 17.4 um


def test_model_based_reaches_0p1_um_within_10_iterations_under_noise(paper):
    traj = _traj()
    true = paper_true_actuator(seed=0)  # 0.02 um rms sensor noise
    state, _ = start_iteration(paper, traj)
    errs = [_true_error(true, state, traj)]
    for _ in range(15):
        run_iterations(state, lambda u: true.respond(u, FS, 4), 1)
        errs.append(_true_error(true, state, traj))
    assert errs[0] == pytest.approx(1.6, abs=0.1)
    first = next(i for i, e in enumerate(errs) if e < 0.1)
    assert first <= 10  # measured: from iteration 2 on (0.11 um after one iteration)
    assert max(errs[first:]) < 0.1  # and it stays there: no divergence under noise
    assert errs[10] < 0.02  # measured: 0.003 um
    assert not state.frozen
    assert state.errors[-1]["max_error"] < 0.1  # the measured (noisy) error too


def test_model_free_update_converges_on_the_true_actuator(paper):
    traj = _traj()
    true = paper_true_actuator(seed=1)
    state, _ = start_iteration(paper, traj, IterationSettings(law="model-free"))
    errs = [_true_error(true, state, traj)]
    reps = []
    for _ in range(12):
        reps += run_iterations(state, lambda u: true.respond(u, FS, 4), 1)
        errs.append(_true_error(true, state, traj))
    first = next(i for i, e in enumerate(errs) if e < 0.1)
    assert first <= 10
    assert max(errs[first:]) < 0.1
    # the ratio law is used where the desired output has content (not at its zeros k = 5, 10)
    assert 5 in reps[-1].fallback_harmonics
    assert 1 not in reps[-1].fallback_harmonics


def test_condition_from_an_uncertainty_bound(paper):
    traj = _traj(50.0)
    f = np.array([10.0, 400.0, 450.0, 700.0, 750.0, 2000.0])
    bound = np.array([0.1, 0.1, 1.5, 1.5, 0.1, 0.1])  # |dG/G| above 1 from 450 to 700 Hz
    state, rep = start_iteration(paper, traj, IterationSettings(gain=0.5), uncertainty=(f, bound))
    band = np.arange(state.band + 1) * 50.0
    expect = 0.5 + 0.5 * np.interp(band, f, bound)
    np.testing.assert_allclose(state.condition, np.where(band >= 10.0, expect, np.nan))
    assert set(rep.condition_failed) == {int(k) for k in np.nonzero(expect >= 1)[0] if k > 0}
    assert rep.frozen_bands_hz == ((450.0, 700.0),)
    assert "uncertainty" in state.condition_source


def test_input_limits_scale_the_step_down(paper):
    traj = _traj()
    true = paper_true_actuator(noise_rms=0.0)
    st0, _ = start_iteration(paper, traj)
    u0 = st0.input_samples(0)
    lim = ss.InputLimits(float(np.min(u0)) - 0.01, float(np.max(u0)) + 0.01)
    settings = IterationSettings(limits=lim)
    assert IterationSettings.from_dict(settings.to_dict()) == settings
    state, _ = start_iteration(paper, traj, settings)
    reps = run_iterations(state, lambda u: true.respond(u, FS, 1), 3)
    assert reps[0].step_scale < 1
    assert "step scaled" in reps[0].summary()
    for i in range(len(state.inputs)):
        u = state.input_samples(i)
        assert lim.low <= np.min(u) and np.max(u) <= lim.high
    with pytest.raises(ss.InputLimitError, match="first input"):
        start_iteration(paper, traj, IterationSettings(limits=ss.InputLimits(-1, 1)))


def _write_measured(path, y, fs, t0=0.0):
    t = t0 + np.arange(y.size) / fs
    lines = ["time_s,output"] + [f"{a:.10g},{b:.12g}" for a, b in zip(t, y, strict=True)]
    path.write_text("\n".join(lines) + "\n")


def _read_input(path):
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert path.read_text().splitlines()[0] == "time_s,input"
    return data[:, 0], data[:, 1]


def test_file_workflow_init_iterate_resume_and_refusals(tmp_path, paper):
    traj = _traj()
    true = paper_true_actuator(seed=5)
    d = tmp_path / "run"
    with pytest.raises(ss.StickslipError, match="no iteration run"):
        iterate_step(d, tmp_path / "y.csv")
    rep = iterate_step(d, init=IterationSetup(paper, traj))
    assert rep.iteration == 0 and rep.input_file == d / "input_0.csv"
    with pytest.raises(ss.StickslipError, match="already holds"):
        iterate_step(d, init=IterationSetup(paper, traj))
    with pytest.raises(ss.StickslipError, match="--measured"):
        iterate_step(d)
    errors = []
    for k in range(4):
        t, u = _read_input(d / f"input_{k}.csv")
        assert u.size == 500 and t[1] == pytest.approx(1 / FS)
        y = true.respond(u, FS, periods=3)
        meas = tmp_path / f"y{k}.csv"
        _write_measured(meas, y, FS)
        rep = iterate_step(d, meas)  # every call reads the state back from disk
        assert rep.iteration == k + 1 and (d / f"input_{k + 1}.csv").exists()
        errors.append(rep.max_error)
    assert errors[0] == pytest.approx(1.6, abs=0.15)
    assert errors[-1] < 0.1
    state = load_state(d)
    assert state.iteration == 4 and len(state.errors) == 4
    assert state.to_json() == (d / "state.json").read_text()  # resumable as it is
    data = json.loads((d / "state.json").read_text())
    assert data["model_text"].startswith("# stickslip actuator model")
    assert [e["max_error"] for e in data["errors"]] == pytest.approx(errors)
    assert data["measured_files"][0]["periods"] == 3
    mem, _ = start_iteration(paper, traj)
    with pytest.raises(ss.StickslipError, match="does not describe"):
        start_iteration(
            paper, traj, model_text=ss.paper_model_path().read_text().replace("0.2173", "0.3")
        )
    np.testing.assert_array_equal(state.inputs[0], mem.inputs[0])  # the JSON keeps every digit

    # refusals: one line each, naming the fix; nothing is written
    t, u = _read_input(d / "input_4.csv")
    y = true.respond(u, FS, periods=2)
    bad = tmp_path / "bad.csv"
    _write_measured(bad, y[:-7], FS)
    with pytest.raises(ss.StickslipError, match="whole number of input periods") as e1:
        iterate_step(d, bad)
    _write_measured(bad, y, FS / 2)
    with pytest.raises(ss.StickslipError, match="record at the input's sample rate") as e2:
        iterate_step(d, bad)
    bad.write_text("time,y\n0,1\n")
    with pytest.raises(ss.StickslipError, match="time_s,output") as e3:
        iterate_step(d, bad)
    with pytest.raises(ss.StickslipError, match="already used") as e4:
        iterate_step(d, tmp_path / "y3.csv")
    for e in (e1, e2, e3, e4):
        assert "\n" not in str(e.value)
    assert load_state(d).iteration == 4 and not (d / "input_5.csv").exists()


def test_a_record_starting_mid_period_is_aligned(tmp_path):
    n, fs = 100, 1000.0
    y = np.sin(2 * np.pi * np.arange(3 * n) / n)
    aligned = tmp_path / "a.csv"
    _write_measured(aligned, y, fs)
    late = tmp_path / "b.csv"
    _write_measured(late, np.roll(y, -30), fs, t0=1.03)  # starts 30 samples into a period
    ya, ma = read_measured(aligned, n, fs)
    yb, mb = read_measured(late, n, fs)
    assert ma == mb == 3
    np.testing.assert_allclose(yb, ya, atol=1e-11)


# ---------------------------------------------------------------- damaged states, reused files
def _started(tmp_path, paper):
    d = tmp_path / "run"
    iterate_step(d, init=IterationSetup(paper, _traj()))
    return d, json.loads((d / "state.json").read_text())


def _nan_input(s):
    s["inputs"][0]["re"][3] = float("nan")


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        (lambda s: s.update(n_samples=0), "n_samples must be a whole number >= 8"),
        (lambda s: s.update(n_samples=-5), "n_samples must be a whole number >= 8"),
        (lambda s: s.update(sample_rate_hz=0), "sample_rate_hz must be positive"),
        (lambda s: s.update(sample_rate_hz=float("nan")), "sample_rate_hz is not a finite"),
        (lambda s: s.update(inputs=[]), "inputs is empty"),
        (lambda s: s["inputs"][0]["re"].pop(), "re and im of different lengths"),
        (lambda s: s["inputs"][0].update(re=[1.0], im=[0.0]), "inputs\\[0\\] has 1 harmonics"),
        (_nan_input, "inputs\\[0\\] holds a non-finite number"),
        (lambda s: s.update(model_text="gain = ]]"), "model_text is not a TOML model file"),
        (lambda s: s.update(band=10**6), "band must be a harmonic index"),
        (lambda s: s.pop("desired"), "key 'desired' is missing"),
        (lambda s: s.update(step_scales=[2.0]), "step_scales needs 1 numbers in \\[0, 1\\]"),
        (lambda s: s.update(measured=[s["inputs"][0]]), "1 measurements for 1 inputs"),
    ],
)
def test_damaged_state_is_refused_in_one_line(tmp_path, paper, damage, message):
    d, state = _started(tmp_path, paper)
    damage(state)
    (d / "state.json").write_text(json.dumps(state))
    with pytest.raises(ss.StickslipError, match=message) as info:
        load_state(d)
    assert "\n" not in str(info.value) and "start a new run" in str(info.value)


def test_state_that_is_not_json_is_refused(tmp_path, paper):
    d, _ = _started(tmp_path, paper)
    (d / "state.json").write_text('{"version": 1, "inputs": [')
    with pytest.raises(ss.StickslipError, match="it is not JSON"):
        load_state(d)


def test_a_measurement_saved_again_is_recognised(tmp_path, paper):
    d, _ = _started(tmp_path, paper)
    true = paper_true_actuator(seed=5)
    _, u = _read_input(d / "input_0.csv")
    meas = tmp_path / "y.csv"
    _write_measured(meas, true.respond(u, FS, periods=2), FS)
    iterate_step(d, meas)
    again = tmp_path / "y_resaved.csv"
    again.write_text(meas.read_text().replace("\n", "\r\n") + "\n")  # other line ends, a blank
    with pytest.raises(ss.StickslipError, match="already used"):
        iterate_step(d, again)
    assert load_state(d).iteration == 1


def test_init_keeps_an_existing_first_input_without_force(tmp_path, paper, capsys):
    from stickslip._cli.main import main

    d = tmp_path / "run"
    d.mkdir()
    (d / "input_0.csv").write_text("mine\n")
    argv = ["iterate", "--state", str(d), "--init"]
    assert main(argv) == 2
    assert "already exists; pass --force" in capsys.readouterr().err
    assert (d / "input_0.csv").read_text() == "mine\n"
    assert main([*argv, "--force"]) == 0
    state = json.loads((d / "state.json").read_text())
    assert state["settings"]["limits"]["low"] == -150.0  # the amplifier range is recorded


def test_init_refuses_an_input_beyond_the_amplifier_range(tmp_path, capsys):
    from stickslip._cli.main import main

    d = tmp_path / "run"
    assert main(["iterate", "--state", str(d), "--init", "--amplitude", "1e6"]) == 2
    err = capsys.readouterr().err
    assert "outside the amplifier range [-150, 150]" in err and err.count("\n") == 1
    assert not d.exists() or list(d.iterdir()) == []


# ---------------------------------------------------------------------------- on hardware terms
def _dlsim_steady(model, u_period, fs):
    """Steady-state output of the repeated period through scipy's zero-order hold (from rest,
    repeated until settled): independent of stickslip's simulator and held model."""
    import math

    import scipy.signal

    s = model.state_space()
    a, b, c, d, _ = scipy.signal.cont2discrete(
        (s.a, s.b, s.c, np.array([[s.d]])), 1 / fs, method="zoh"
    )
    reps = 1 + math.ceil(model.settling_time_s(1e-12) * fs / u_period.size)
    _, y, _ = scipy.signal.dlsim((a, b, c, d, 1 / fs), np.tile(u_period, reps)[:, None])
    return y[-u_period.size :, 0]


def test_zoh_hold_starts_from_the_exact_inverse_of_what_the_dac_plays(paper):
    traj = _traj()
    zoh, _ = start_iteration(paper, traj, IterationSettings(hold="zoh"))
    cubic, _ = start_iteration(paper, traj)
    y_zoh = _dlsim_steady(paper, zoh.input_samples(0), FS)
    y_cubic = _dlsim_steady(paper, cubic.input_samples(0), FS)
    assert np.max(np.abs(y_zoh - traj.y)) < 1e-6 * traj.range()
    assert np.max(np.abs(y_cubic - traj.y)) > 0.1  # the smooth input through a DAC: ~0.24 um


def test_zoh_update_uses_the_held_response(paper):
    """On a linear actuator played through a zero-order hold, each harmonic's error shrinks by
    exactly the predicted |1 - H_true / H_model| (held responses)."""
    traj = _traj()
    true = paper.perturbed(frequency_scale=1.02, damping_scale=1.1)
    state, rep = start_iteration(paper, traj, IterationSettings(hold="zoh"), estimate=true)
    assert rep.condition_failed == () and state.settings.hold == "zoh"
    reps = run_iterations(state, lambda u: _dlsim_steady(true, u, FS), 6)
    errs = [r.max_error for r in reps]
    assert all(b < a for a, b in itertools.pairwise(errs))
    # what is left is outside the iterated band (above 2.5 x the 500 Hz smoothing cutoff)
    assert state.errors[-1]["band_error"] < 1e-4 * state.errors[0]["band_error"]
    h = state.harmonic_errors()
    k = np.arange(1, 5)
    np.testing.assert_allclose(h[1, k] / h[0, k], state.condition[k], rtol=1e-6)
    # the state keeps the hold; a state of before (no hold recorded) reads as cubic
    again = IterationState.from_json(state.to_json())
    assert again.settings.hold == "zoh"
    old = json.loads(state.to_json())
    del old["settings"]["hold"]
    assert IterationState.from_json(json.dumps(old)).settings.hold == "cubic"


def test_inputs_written_as_dac_codes(tmp_path, paper, capsys):
    from stickslip._cli.main import main

    d = tmp_path / "run"
    argv = ["iterate", "--state", str(d), "--init", "--hold", "zoh", "--format", "npy"]
    assert main(argv) == 0
    meta = json.loads((d / "input_0_codes.npy.json").read_text())
    codes = np.load(d / "input_0_codes.npy")
    _, u = _read_input(d / "input_0.csv")
    assert codes.dtype == np.int16 and codes.size == u.size == meta["segments"]["loop"][1]
    step = meta["volts_per_count"] * meta["amplifier_gain"]
    assert np.max(np.abs(codes * step - u)) <= 0.5 * step * (1 + 1e-9)
    assert meta["hold"] == "zoh" and meta["sample_rate_hz"] == FS and meta["iteration"] == 0
    state = json.loads((d / "state.json").read_text())
    assert state["settings"]["hold"] == "zoh"
    assert state["code_file"]["format"] == "npy"
    assert state["settings"]["limits"]["high"] == pytest.approx(15 * (10 - 20 / 65536))
    # the next input gets its code file too
    true = paper_true_actuator(seed=5)
    meas = tmp_path / "y0.csv"
    _write_measured(meas, true.respond(u, FS, periods=2), FS)
    assert main(["iterate", "--state", str(d), "--measured", str(meas)]) == 0
    assert np.load(d / "input_1_codes.npy").size == u.size
    # the DAC and the hold are set once
    capsys.readouterr()
    code = main(["iterate", "--state", str(d), "--measured", str(meas), "--format", "wav"])
    err = capsys.readouterr().err
    assert code == 2 and "set once, with --init" in err and err.count("\n") == 1
    assert main(["iterate", "--state", str(tmp_path / "r2"), "--init", "--dac-bits", "12"]) == 2
    assert "give --format too" in capsys.readouterr().err
    assert not (tmp_path / "r2").exists()
