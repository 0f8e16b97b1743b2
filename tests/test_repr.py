"""Results print as one summary line, not their data (issue 16 item 1)."""

from __future__ import annotations

import numpy as np
import pytest

import stickslip as ss
from stickslip._feedforward.normalform import InversePlan, NormalForm
from stickslip._identify.measure import read_time_records
from stickslip._studies.calibrate import SpeedData
from stickslip._studies.speedsweep import curve_of
from stickslip._summary import short


def _trajectory(cycles: int = 4) -> ss.Trajectory:
    return ss.periodic_trajectory(
        ss.Sawtooth(duty=0.8),
        frequency_hz=200.0,
        amplitude=50.0,
        sample_rate_hz=100_000.0,
        cycles=cycles,
    )


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """One small real instance of every result class."""
    tmp = tmp_path_factory.mktemp("repr")
    out = {}
    model = ss.paper_model()
    device, drive = ss.load_device(ss.paper_device_path())
    traj = _trajectory()
    out["StateSpace"] = model.state_space()
    out["DiscreteModel"] = model.discretize(100_000.0)
    out["Trajectory"] = traj
    out["Spectrum"] = traj.spectrum
    out["Samples"] = ss.Samples(np.linspace(0.0, 1.0, 200))
    ff = ss.feedforward(model, traj, ss.ExactInverse())
    out["Feedforward"] = ff
    out["MethodOutput"] = ss.ExactInverse().compute(model, traj)
    out["NormalForm"] = NormalForm.of(model)
    out["InversePlan"] = InversePlan.build(model, 100_000.0)
    out["ActuatorResponse"] = ss.simulate(model, ff.input, 100_000.0, x0=ff.initial_state)
    out["Device"] = device
    tips = ss.motor_tips(device, model, 180.0, "inverse", drive)
    out["MotorTips"] = tips
    record, point = ss.simulate_motor(device, model, 180.0, "inverse", drive, tips=tips)
    out["DeviceResult"] = record
    out["SpeedPoint"] = point
    out["PeriodicOrbit"] = ss.periodic_orbit(
        device.body,
        tips.pos_m,
        tips.vel_m_per_s,
        drive.sample_rate_hz,
        period_s=1 / 180.0,
        block_samples=tips.block_samples,
        friction=device.friction,
    )
    exc = ss.multisine(10.0, 2000.0, 0.25, 20_000.0, periods=3)
    out["Excitation"] = exc
    y = ss.simulate(model, exc.u, exc.sample_rate_hz, hold="cubic").y
    csv = tmp / "records.csv"
    rows = "\n".join(
        f"{t:.17g},{u:.17g},{v:.17g}" for t, u, v in zip(exc.t_s, exc.u, y, strict=True)
    )
    csv.write_text("time_s,input,output\n" + rows + "\n")
    out["TimeRecords"] = read_time_records(csv)
    f = np.geomspace(10.0, 1000.0, 200)
    frd = ss.FrequencyResponseData(f, model.frequency_response(f))
    out["FrequencyResponseData"] = frd
    out["FitResult"] = ss.fit_model(frd, n_poles=4, n_zeros=2, band_hz=(10.0, 1000.0))
    out["OrderScan"] = ss.order_scan(f, frd.response, poles=range(2, 5))
    out["ModelUncertainty"] = ss.model_uncertainty(out["FitResult"].model, f, frd.response)
    out["Identification"] = ss.identify(frd, n_poles=4, n_zeros=2)
    sweep = ss.speed_sweep(
        device,
        model,
        drive,
        frequencies_hz=[180.0],
        methods=["inverse"],
        executor="serial",
        progress=False,
    )
    out["SweepResult"] = sweep
    out["SpeedCurve"] = curve_of(sweep, device.speed_unit)
    out["SpeedData"] = ss.read_speeds(ss.paper_speeds_path())
    two = SpeedData(
        np.array([180.0, 80.0]), ("inverse", "dc-gain"), np.array([0.42, 0.18]), np.ones(2)
    )
    out["CalibrationResult"] = ss.calibrate(
        two, model, device, drive, free=("mu_static",), max_evaluations=4, n_global=2
    )
    out["DesignResult"] = ss.design(
        device,
        model,
        drive,
        frequencies_hz=[150.0, 180.0],
        methods=["inverse"],
        executor="serial",
        progress=False,
    )
    out["MonteCarloResult"] = ss.monte_carlo(
        device,
        model,
        drive,
        samples=2,
        frequencies_hz=[200.0],
        methods=["inverse"],
        executor="serial",
        progress=False,
    )
    out["CompareRow"] = ss.compare(
        model, device, drive, frequencies_hz=[200.0], methods=["inverse"], speed=False
    )[0]
    plan = ss.plan_positioning(device, model, frequency_hz=200.0)
    out["PositioningPlan"] = plan
    out["MoveResult"] = ss.simulate_move(plan, 0.01, tolerance=1e-5)
    state, report = ss.start_iteration(model, traj)
    out["IterationState"] = state
    out["IterationReport"] = report
    return out


NAMES = [
    "StateSpace", "DiscreteModel", "Trajectory", "Spectrum", "Samples", "Feedforward",
    "MethodOutput", "NormalForm", "InversePlan", "ActuatorResponse", "Device", "MotorTips",
    "DeviceResult", "SpeedPoint", "PeriodicOrbit", "Excitation", "TimeRecords",
    "FrequencyResponseData", "FitResult", "OrderScan", "ModelUncertainty", "Identification",
    "SweepResult", "SpeedCurve", "SpeedData", "CalibrationResult", "DesignResult",
    "MonteCarloResult", "CompareRow", "PositioningPlan", "MoveResult", "IterationState",
    "IterationReport",
]  # fmt: skip


@pytest.mark.parametrize("name", NAMES)
def test_repr_is_one_short_line(results, name):
    obj = results[name]
    text = repr(obj)
    assert type(obj).__name__ == name
    assert text.startswith(name + "(") and text.endswith(")")
    assert len(text) < 300, text
    assert "\n" not in text and "array(" not in text, text


def test_repr_does_not_grow_with_the_data():
    short_run, long_run = repr(_trajectory(4)), repr(_trajectory(400))
    assert short_run.startswith("Trajectory(waveform='sawtooth', frequency_hz=200, amplitude=50,")
    assert "t_s=float64[2000]" in short_run and "t_s=float64[200000]" in long_run
    assert abs(len(long_run) - len(short_run)) <= 6


def test_short_values():
    assert short(np.zeros((3, 2000))) == "float64[3x2000]"
    assert short(np.array([1.0, 2.5])) == "[1, 2.5]"
    assert short(100_000.0) == "100000" and short(0.123456789) == "0.12346"
    assert short(float("nan")) == "nan"
    assert short({"a": 1}) == "{1 key}" and short(list(range(10))) == "[10 items]"
    assert short((1,)) == "(1,)"
    assert short(1 - 2j) == "(1-2j)"
    assert len(short("x" * 500)) < 40


def test_output_results_are_one_line():
    m = ss.paper_model()
    d = ss.looped_drive(
        m, ss.Sawtooth(0.8), ss.ExactInverse(hold="zoh"), frequency_hz=180, amplitude=50,
        sample_rate_hz=100_000,
    )  # fmt: skip
    q = ss.quantize(d.input, ss.DAC(amplifier_gain=15.0))
    for x in (d, q):
        text = repr(x)
        assert "\n" not in text and len(text) < 300 and "array(" not in text
