"""`stickslip reproduce`: Sections II and III-B of the paper from its embedded model.

Writes ``metrics.json``, the figures as PNG and a self-contained ``report.html`` into a folder.
"""

from __future__ import annotations

import base64
import html
import json
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._actuator.simulate import prepare_simulate, simulate
from .._feedforward.core import DCGain, ExactInverse, Feedforward, PeriodicInverse, feedforward
from .._figure import fixed_layout
from .._io import staged_directory
from .._model.model import ActuatorModel
from .._model.paper import PAPER_MEASURED_MAX_ERROR_200HZ_UM, paper_lower_order_model, paper_model
from .._waveform.waveform import Sawtooth, Smoothing, Trajectory, finite_move, periodic_trajectory


@dataclass(frozen=True)
class ReproduceSettings:
    """The drive used to reproduce Sec. III-B, and why.

    A ramp fraction of 0.8 (a retrace over 20 % of the period) rather than the ideal instant
    retrace: an ideal retrace keeps enough content near the 454/508 Hz resonances to ring even
    at 50 Hz, unlike the paper's Fig. 6a (see shared PHYSICS.md). 50 um amplitude gives a
    DC-gain error at 200 Hz of the order of the paper's measured 17.4 um.
    """

    amplitude_um: float = 50.0
    duty: float = 0.8
    smoothing: Smoothing = field(default_factory=Smoothing)
    sample_rate_hz: float = 100_000.0
    frequencies_hz: tuple[float, ...] = (50.0, 200.0)
    scan_hz: tuple[float, ...] = tuple(float(f) for f in range(30, 310, 10))
    figure_cycles: int = 4
    # closed-loop positioning (issue 13): move lengths (rad) per method, tolerance (rad) and
    # sensor resolution (rad per count); the DC-gain moves stop at 1 rad to keep the demo fast
    move_lengths_rad: dict[str, tuple[float, ...]] = field(
        default_factory=lambda: {
            "inverse": (1e-3, 1e-2, 0.1, 1.0, 3.0),
            "dc-gain": (1e-3, 1e-2, 0.1, 1.0),
        }
    )
    move_tolerance_rad: float = 2e-6
    move_sensor_resolution_rad: float = 1e-7


@dataclass(frozen=True)
class TrackingCase:
    frequency_hz: float
    trajectory: Trajectory
    drives: dict[str, Feedforward]
    outputs: dict[str, NDArray[np.float64]]  # periodic steady state, one period per sample set
    move: Trajectory
    move_drives: dict[str, Feedforward]
    move_outputs: dict[str, NDArray[np.float64]]


def _errors(y: NDArray[np.float64], yd: NDArray[np.float64]) -> dict[str, float]:
    e = y - yd
    return {"max_error": float(np.max(np.abs(e))), "rms_error": float(np.sqrt(np.mean(e**2)))}


def steady_state_output(model: ActuatorModel, ff: Feedforward) -> NDArray[np.float64]:
    """Output over the trajectory on the periodic steady state of the drive.

    The model starts on the drive's ``initial_state`` (for periodic trajectories the periodic
    state under the input, or the exact inverse's reference state), so no start-up transient
    is present.
    """
    return np.asarray(
        simulate(model, ff.input, ff.desired.sample_rate_hz, x0=ff.initial_state, hold=ff.hold).y
    )


def tracking_case(model: ActuatorModel, s: ReproduceSettings, f: float) -> TrackingCase:
    wf = Sawtooth(s.duty)
    common = dict(
        frequency_hz=f,
        amplitude=s.amplitude_um,
        sample_rate_hz=s.sample_rate_hz,
        smoothing=s.smoothing,
        unit=model.output_unit,
    )
    traj = periodic_trajectory(wf, cycles=2, **common)  # type: ignore[arg-type]
    drives = {
        "dc_gain": feedforward(model, traj, DCGain()),
        "inverse": feedforward(model, traj, ExactInverse()),
    }
    outputs = {k: steady_state_output(model, d) for k, d in drives.items()}
    move = finite_move(wf, cycles=s.figure_cycles, **common)  # type: ignore[arg-type]
    move_drives = {
        "dc_gain": feedforward(model, move, DCGain()),
        "inverse": feedforward(model, move, ExactInverse()),
    }
    move_outputs = {
        k: np.asarray(simulate(model, d.input, s.sample_rate_hz).y) for k, d in move_drives.items()
    }
    return TrackingCase(f, traj, drives, outputs, move, move_drives, move_outputs)


def _png(fig: Any, path: Path) -> None:
    fig.savefig(path, dpi=110)
    import matplotlib.pyplot as plt

    plt.close(fig)


def _fig_bode(model: ActuatorModel, low: ActuatorModel, path: Path) -> None:
    import matplotlib.pyplot as plt

    f = np.logspace(1, np.log10(2000), 800)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    for m, style, label in (
        (model, "-", "phase-compensated (Table I)"),
        (low, "--", "lower order (no z3,4, p5,6)"),
    ):
        g = m.frequency_response(f)
        a1.loglog(f, np.abs(g), style, label=label)
        a2.semilogx(f, np.degrees(np.unwrap(np.angle(g))), style, label=label)
    a1.set_ylabel(f"|G| ({model.unit})")
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    a1.legend()
    a1.set_title("Fig. 3: actuator frequency response")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    fixed_layout(fig)
    _png(fig, path)


def _fig_drives(case: TrackingCase, path: Path, unit_in: str, unit_out: str) -> None:
    import matplotlib.pyplot as plt

    t = case.move.t_s * 1e3
    pre = case.move.settings["pre_roll_s"] * 1e3
    span = case.move.cycles / case.frequency_hz * 1e3
    window = (pre - 0.3 * span / case.move.cycles, pre + 1.6 * span)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    a1.set_xlim(*window)
    a1.plot(t, case.move_drives["dc_gain"].input, "--", label="DC-gain input")
    a1.plot(t, case.move_drives["inverse"].input, "-", label="inverse input")
    a1.set_ylabel(f"input ({unit_in})")
    a1.legend(loc="upper right")
    a2.plot(t, case.move.y, ":", color="k", label="desired", zorder=3)
    a2.plot(t, case.move_outputs["dc_gain"], "--", label="DC-gain output")
    a2.plot(t, case.move_outputs["inverse"], "-", label="inverse output")
    a2.set_ylabel(f"output ({unit_out})")
    a2.set_xlabel("time (ms)")
    a2.legend(loc="upper right")
    a1.set_title(f"Fig. 5: simulated inputs and outputs at {case.frequency_hz:g} Hz (from rest)")
    for a in (a1, a2):
        a.grid(True, alpha=0.3)
    fixed_layout(fig)
    _png(fig, path)


def _fig_errors(cases: list[TrackingCase], path: Path, unit_out: str) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(cases), 1, figsize=(7, 3 * len(cases)))
    for a, c in zip(np.atleast_1d(axes), cases, strict=True):
        t = c.trajectory.t_s * 1e3
        for key, style, label in (("dc_gain", "--", "DC-gain"), ("inverse", "-", "inverse")):
            a.plot(t, c.outputs[key] - c.trajectory.y, style, label=label)
        a.set_title(f"Fig. 7-style tracking error, {c.frequency_hz:g} Hz (periodic steady state)")
        a.set_ylabel(f"error ({unit_out})")
        a.grid(True, alpha=0.3)
        a.legend(loc="upper right")
    np.atleast_1d(axes)[-1].set_xlabel("time (ms)")
    fixed_layout(fig, gap_in=0.55)
    _png(fig, path)


def _fig_scan(scan: dict[str, Any], path: Path, unit_out: str) -> None:
    import matplotlib.pyplot as plt

    fig, a = plt.subplots(figsize=(7, 4))
    f = scan["frequency_hz"]
    a.semilogy(f, scan["dc_gain"], "d--", label="DC-gain")
    a.semilogy(f, np.maximum(scan["inverse"], 1e-12), "o-", label="inverse")
    a.set_xlabel("driving frequency (Hz)")
    a.set_ylabel(f"max tracking error ({unit_out})")
    a.set_title("Simulated maximum tracking error vs driving frequency")
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    fixed_layout(fig)
    _png(fig, path)


def tracking_cases(
    model: ActuatorModel, s: ReproduceSettings, progress: Callable[[str], None]
) -> list[TrackingCase]:
    """Sec. III-B's tracking at each of the settings' frequencies."""
    cases = []
    for f in s.frequencies_hz:
        progress(f"tracking at {f:g} Hz (DC-gain and exact inverse)")
        cases.append(tracking_case(model, s, f))
    return cases


@dataclass(frozen=True)
class Analysis:
    """The report's numbers besides the speed section (see :func:`analysis`)."""

    tracking: dict[str, Any]
    agreement: dict[str, float]
    scan: dict[str, list[float]]
    peak_inputs: dict[str, Any]
    ident: Any


def analysis(
    model: ActuatorModel,
    s: ReproduceSettings,
    cases: list[TrackingCase],
    progress: Callable[[str], None],
) -> Analysis:
    """Tracking errors, the exact and periodic inverses' agreement, the error scan and the
    identification workflow."""
    tracking = {
        f"{c.frequency_hz:g}": {k: _errors(c.outputs[k], c.trajectory.y) for k in c.outputs}
        for c in cases
    }
    agreement = {}
    for c in cases:
        per = feedforward(model, c.trajectory, PeriodicInverse())
        rng = float(np.ptp(per.input))
        agreement[f"{c.frequency_hz:g}"] = float(
            np.max(np.abs(per.input - c.drives["inverse"].input)) / rng
        )
    progress(f"scanning {len(s.scan_hz)} frequencies")
    scan: dict[str, list[float]] = {"frequency_hz": [], "dc_gain": [], "inverse": []}
    for f in s.scan_hz:
        traj = periodic_trajectory(
            Sawtooth(s.duty),
            frequency_hz=f,
            amplitude=s.amplitude_um,
            sample_rate_hz=s.sample_rate_hz,
            cycles=1,
            smoothing=s.smoothing,
            unit=model.output_unit,
        )
        scan["frequency_hz"].append(f)
        for key, meth in (("dc_gain", DCGain()), ("inverse", ExactInverse())):
            y = steady_state_output(model, feedforward(model, traj, meth))
            scan[key].append(float(np.max(np.abs(y - traj.y))))
    peak_inputs = {
        f"{c.frequency_hz:g}": {k: float(np.max(np.abs(d.input))) for k, d in c.drives.items()}
        for c in cases
    }
    progress("Fig. 3 workflow: fitting the paper's model to a synthetic measurement")
    ident = identification_section(model)
    return Analysis(tracking, agreement, scan, peak_inputs, ident)


def assemble_metrics(
    model: ActuatorModel,
    s: ReproduceSettings,
    a: Analysis,
    speed: tuple[dict[str, Any], dict[str, Any], dict[str, Any]],
    moves: dict[str, Any],
) -> dict[str, Any]:
    """metrics.json: the analysis, the speed section (:func:`speed_section`) and the
    positioning section (:func:`positioning_section`)."""
    metrics_speed, device_info, findings = speed
    return {
        "amplitude": s.amplitude_um,
        "output_unit": model.output_unit,
        "input_unit": model.input_unit,
        "dc_gain": model.dc_gain,
        "tracking": a.tracking,
        "waveform": {
            "shape": "sawtooth",
            "duty": s.duty,
            "smoothing": {
                "kind": s.smoothing.kind,
                "cutoff_hz": s.smoothing.cutoff_hz,
                "order": s.smoothing.order,
            },
            "sample_rate_hz": s.sample_rate_hz,
        },
        "model": {
            "name": model.name,
            "relative_degree": model.relative_degree,
            "minimum_phase": model.is_minimum_phase,
            "resonances_hz": [r[0] for r in model.resonances()],
            "damping_ratios": [r[1] for r in model.resonances()],
            "zoh_sampling_zero_at_sample_rate": float(
                np.min(model.discretize(s.sample_rate_hz).zeros.real)
            ),
        },
        "inverse_vs_periodic_relative_difference": a.agreement,
        "peak_input": a.peak_inputs,
        "error_scan": a.scan,
        "identification": a.ident.summary(),
        "speed": metrics_speed,
        "device": device_info,
        "fig8_findings": findings,
        "positioning": moves,
        "paper": {
            "fig8": {
                "inverse_max": 0.42,
                "inverse_max_hz": 180,
                "dc_gain_max": 0.18,
                "dc_gain_max_hz": 80,
                "measurement_threshold": 0.035,
            },
            "measured_max_error_200hz": dict(PAPER_MEASURED_MAX_ERROR_200HZ_UM),
            "simulated_inverse": "exact tracking",
            "dc_gain": 1.3999,
        },
    }


def compute_metrics(
    model: ActuatorModel, s: ReproduceSettings, progress: Callable[[str], None]
) -> tuple[dict[str, Any], list[TrackingCase], dict[str, Any], Any]:
    """The report's numbers, all in this process (:func:`reproduce` spreads them over two)."""
    cases = tracking_cases(model, s, progress)
    a = analysis(model, s, cases, progress)
    progress("Fig. 8: speed of the calibrated paper device, 18 frequencies x 2 methods")
    speed = speed_section(model, s)
    progress("closed-loop moves of 1 mrad to 3 rad on the paper device (inverse, DC-gain)")
    moves = positioning_section(model, s, speed[0])
    return assemble_metrics(model, s, a, speed, moves), cases, a.scan, a.ident


def identification_section(model: ActuatorModel) -> Any:
    """The paper's identification on a synthetic measurement of its own model: 10 Hz - 1 kHz
    (the paper's measured range), 1 % noise and an unmodeled mode at 4 kHz; a lower-order fit
    and a fit with z3,4 and p5,6 fixed at the paper's values."""
    from .._identify.workflow import identify, synthetic_measurement
    from .._model.paper import PHASE_COMPENSATING_POLES, PHASE_COMPENSATING_ZEROS

    f = np.logspace(1, 3, 400)
    data = synthetic_measurement(model, f, noise=0.01, extra_mode_hz=4000.0, seed=1)
    return identify(
        data,
        n_poles=6,
        n_zeros=4,
        fixed_zeros=PHASE_COMPENSATING_ZEROS,
        fixed_poles=PHASE_COMPENSATING_POLES,
        weight="none",
        name="fit of a synthetic measurement",
    )


def speed_curve(model: ActuatorModel, methods: tuple[str, ...] = ("dc-gain", "inverse")) -> Any:
    """The default Fig. 8 sweep on the shipped calibrated paper device, for ``methods``
    (a :class:`~stickslip._studies.speedsweep.SpeedCurve`; each point is independent of the
    others, so the methods can be swept apart and joined)."""
    from .._motor.devicefile import load_device, paper_device_path
    from .._studies.speedsweep import curve_of, speed_sweep
    from .._sweep.engine import EngineSettings

    device, drive = load_device(paper_device_path())
    assert drive is not None
    res = speed_sweep(
        device,
        model,
        drive,
        methods=methods,
        engine=EngineSettings(executor="serial", progress=False),
    )
    return curve_of(res, device.speed_unit)


def speed_section_of(curve: Any) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The speed section from a curve of both methods: the speeds, the device (with its
    calibration and drive) and the Fig. 8 findings."""
    import tomllib

    from .._motor.devicefile import device_to_dict, drive_to_dict, load_device, paper_device_path
    from .._studies.speedsweep import fig8_findings

    device, drive = load_device(paper_device_path())
    assert drive is not None
    info = device_to_dict(device)
    calib = tomllib.loads(paper_device_path().read_text()).get("calibration", {})
    info["calibration"] = calib
    info["drive"] = drive_to_dict(drive)
    return {**curve.as_dict(), "unit": curve.unit}, info, fig8_findings(curve)


def speed_section(
    model: ActuatorModel, s: ReproduceSettings
) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]]:
    """The default Fig. 8 sweep on the shipped calibrated paper device (both methods)."""
    return speed_section_of(speed_curve(model))


def joined_curve(parts: dict[str, Any]) -> Any:
    """One curve of the methods' curves (method -> a curve of that method alone)."""
    from .._studies.speedsweep import SpeedCurve

    first = next(iter(parts.values()))
    return SpeedCurve(
        first.frequency_hz,
        {m: parts[m].speed[m] for m in ("dc-gain", "inverse")},
        first.unit,
    )


def method_part(
    model: ActuatorModel, s: ReproduceSettings, method: str
) -> tuple[Any, tuple[dict[str, Any], float]]:
    """One method's share of the speed and positioning sections: its Fig. 8 curve and its
    closed-loop moves at the frequency where that curve is fastest (what :func:`reproduce`
    gives each of its two processes)."""
    curve = speed_curve(model, (method,))
    return curve, positioning_method(model, s, curve.as_dict(), method)


def positioning_section(
    model: ActuatorModel, s: ReproduceSettings, speed: dict[str, Any]
) -> dict[str, Any]:
    """Closed-loop moves on the calibrated paper device, from rest: time to target against
    move length, per method. Each method drives at the frequency where the Fig. 8 sweep above
    found it fastest (the pick ``design`` makes, without repeating the sweep; the pulses peak
    near 35 V, inside the default +-150 V range, which the plan checks)."""
    return positioning_of(
        s, {m: positioning_method(model, s, speed, m) for m in s.move_lengths_rad}
    )


def positioning_of(
    s: ReproduceSettings, parts: dict[str, tuple[dict[str, Any], float]]
) -> dict[str, Any]:
    """The positioning section from its methods' parts (:func:`positioning_method`, in the
    settings' order); ``elapsed_s`` is the time they took together."""
    return {
        "tolerance_rad": s.move_tolerance_rad,
        "sensor_resolution_rad": s.move_sensor_resolution_rad,
        "methods": {m: parts[m][0] for m in s.move_lengths_rad},
        "elapsed_s": sum(parts[m][1] for m in s.move_lengths_rad),
    }


def positioning_method(
    model: ActuatorModel, s: ReproduceSettings, speed: dict[str, Any], method: str
) -> tuple[dict[str, Any], float]:
    """The closed-loop moves of one method (see :func:`positioning_section`) and the time they
    took (s)."""
    from .._control.positioning import PositionSensor, plan_positioning, simulate_move
    from .._feedforward.core import InputLimits
    from .._motor.devicefile import load_device, paper_device_path

    start = time.perf_counter()
    device, drive = load_device(paper_device_path())
    sensor = PositionSensor(resolution=s.move_sensor_resolution_rad)
    v = speed[method.replace("-", "_")]  # the keys of SpeedCurve.as_dict
    best = max(range(len(v)), key=lambda i: v[i])
    plan = plan_positioning(
        device,
        model,
        method=method,
        drive=drive,
        frequency_hz=float(speed["frequency_hz"][best]),
        limits=InputLimits(),
    )
    rows = []
    for length in s.move_lengths_rad[method]:
        r = simulate_move(
            plan, length, tolerance=s.move_tolerance_rad, sensor=sensor, trace_rate_hz=1000.0
        )
        rows.append(
            {
                "length_rad": length,
                "time_to_target_s": r.time_to_target_s,
                "coarse_time_s": r.coarse_time_s,
                "coarse_steps": r.coarse_steps,
                "approach_steps": r.approach_steps,
                "fine_moves": r.fine_moves,
                "final_error_rad": r.final_error,
                "max_overshoot_rad": r.max_overshoot,
                "settled": r.settled,
            }
        )
    entry = {
        "frequency_hz": plan.frequency_hz,
        "steady_speed_rad_s": plan.steady_step * plan.frequency_hz,
        "fine_stroke_rad": plan.fine_stroke,
        "moves": rows,
    }
    return entry, time.perf_counter() - start


def _fig_positioning(moves: dict[str, Any], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, a = plt.subplots(figsize=(7, 4.2))
    styles = {"inverse": ("o-", "inversion"), "dc-gain": ("d--", "DC-gain")}
    for method, m in moves["methods"].items():
        style, label = styles.get(method, ("x-", method))
        rows = [r for r in m["moves"] if r["time_to_target_s"] is not None]
        a.loglog(
            [r["length_rad"] for r in rows],
            [r["time_to_target_s"] for r in rows],
            style,
            label=f"{label} at {m['frequency_hz']:.4g} Hz",
        )
    a.set_xlabel("move length (rad)")
    a.set_ylabel("time to target (s)")
    a.set_title(
        f"Closed loop, calibrated paper device: within {moves['tolerance_rad'] * 1e6:g} urad "
        f"({moves['sensor_resolution_rad'] * 1e6:g} urad sensor)",
        fontsize=10,
    )
    a.grid(True, which="both", alpha=0.3)
    a.legend()
    fixed_layout(fig)
    _png(fig, path)


def _positioning_html(metrics: dict[str, Any], figure: Path) -> str:
    mv = metrics["positioning"]
    methods = mv["methods"]
    lengths = sorted({r["length_rad"] for m in methods.values() for r in m["moves"]})
    head = "".join(
        f"<th>{html.escape(k)}: time to target (s)</th><th>steps (coarse/approach/fine)</th>"
        f"<th>final error (urad)</th>"
        for k in methods
    )
    body = []
    for length in lengths:
        cells = [f"<td>{length:g}</td>"]
        for m in methods.values():
            r = next((r for r in m["moves"] if r["length_rad"] == length), None)
            if r is None:
                cells.append("<td>not run</td><td>-</td><td>-</td>")
                continue
            t = r["time_to_target_s"]
            cells.append(
                f"<td>{'-' if t is None else f'{t:.4g}'}</td>"
                f"<td>{r['coarse_steps']}/{r['approach_steps']}/{r['fine_moves']}</td>"
                f"<td>{r['final_error_rad'] * 1e6:.3f}</td>"
            )
        body.append("<tr>" + "".join(cells) + "</tr>")
    info = "; ".join(
        f"{k}: {m['frequency_hz']:.4g} Hz, steady {m['steady_speed_rad_s']:.3f} rad/s"
        for k, m in methods.items()
    )
    png = base64.b64encode(figure.read_bytes()).decode("ascii")
    ratio = ""
    inv, dc = methods.get("inverse"), methods.get("dc-gain")
    if inv and dc:
        common = [
            (a, b)
            for a in inv["moves"]
            for b in dc["moves"]
            if a["length_rad"] == b["length_rad"] and a["length_rad"] >= 0.1
        ]
        if common:
            a, b = common[-1]
            ratio = (
                f" At {a['length_rad']:g} rad the DC-gain drive's coarse phase takes "
                f"{b['coarse_time_s'] / a['coarse_time_s']:.2f} times as long as the inversion's "
                f"({b['coarse_time_s']:.3g} s against {a['coarse_time_s']:.3g} s)."
            )
    return f"""<p>The job the speed is for: a closed-loop move from rest to a target
(<code>stickslip move</code>). Coarse stick-slip steps with the method's drive, an approach
with single steps of reduced amplitude, then the actuator's own stroke (a slow smooth move of
its offset, inverted exactly, while the disk sticks), measured with a sensor of
{mv["sensor_resolution_rad"] * 1e6:g} urad per count until the error is inside half a count,
then hold. The body's dynamics and Coulomb friction are simulated block by block. Drives
(the fastest of the Fig. 8 sweep above): {html.escape(info)}.{ratio} Short moves are taken up
by the fine stroke alone and cost the same with either drive; the final error is set by the
sensor's count, not by the drive.</p>
<img alt="positioning.png" src="data:image/png;base64,{png}">
<table><tr><th>length (rad)</th>{head}</tr>{"".join(body)}</table>
<p>This section took {mv["elapsed_s"]:.1f} s.</p>"""


def _html(metrics: dict[str, Any], figures: dict[str, Path], elapsed_s: float) -> str:
    def img(name: str) -> str:
        data = base64.b64encode(figures[name].read_bytes()).decode("ascii")
        return f'<img alt="{html.escape(name)}" src="data:image/png;base64,{data}">'

    tr = metrics["tracking"]
    u = metrics["output_unit"]
    paper = metrics["paper"]["measured_max_error_200hz"]
    rows = [
        ("DC gain (um/V)", f"{metrics['dc_gain']:.5f}", "1.3999 (Table I)"),
        (
            "50 Hz, DC-gain, max error",
            f"{tr['50']['dc_gain']['max_error']:.3g} {u}",
            "tracks reasonably well (Fig. 6a, 7a)",
        ),
        (
            "50 Hz, inverse, max error",
            f"{tr['50']['inverse']['max_error']:.3g} {u}",
            "tracks well (Fig. 6a, 7a)",
        ),
        (
            "200 Hz, DC-gain, max error",
            f"{tr['200']['dc_gain']['max_error']:.3g} {u}",
            f"{paper['dc_gain']} {u} (measured)",
        ),
        (
            "200 Hz, inverse, max error",
            f"{tr['200']['inverse']['max_error']:.3g} {u}",
            f"{paper['inverse']} {u} (measured); exact in simulation (Fig. 5d)",
        ),
        ("200 Hz, DC-gain, rms error", f"{tr['200']['dc_gain']['rms_error']:.3g} {u}", "-"),
        ("200 Hz, inverse, rms error", f"{tr['200']['inverse']['rms_error']:.3g} {u}", "-"),
    ]
    table = "\n".join(
        f"<tr><td>{html.escape(a)}</td><td>{html.escape(b)}</td><td>{html.escape(c)}</td></tr>"
        for a, b, c in rows
    )
    wf = metrics["waveform"]
    agree = metrics["inverse_vs_periodic_relative_difference"]
    return f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>stickslip reproduce</title>
<style>body{{font-family:sans-serif;max-width:60em;margin:2em auto;line-height:1.4}}
table{{border-collapse:collapse}}td,th{{border:1px solid #999;padding:.3em .6em}}
img{{max-width:100%}}</style></head><body>
<h1>Inversion-based drive of a stick-slip actuator: Sections II and III reproduced</h1>
<p>Model: the paper's Table I (K = 0.2173, s in rad/ms), relative degree
{metrics["model"]["relative_degree"]}, minimum phase: {metrics["model"]["minimum_phase"]},
resonances {", ".join(f"{x:.1f}" for x in metrics["model"]["resonances_hz"])} Hz.
Drive: {wf["shape"]} of amplitude {metrics["amplitude"]:g} {u}, ramp fraction {wf["duty"]},
smoothed by a zero-phase {wf["smoothing"]["kind"]} (order {wf["smoothing"]["order"]},
{wf["smoothing"]["cutoff_hz"]:g} Hz) as in Remark 2, sampled at {wf["sample_rate_hz"]:g} Hz.</p>
<p>Why these values: an ideal instant retrace (ramp fraction 1.0) keeps enough content near the
454/508 Hz resonances that the DC-gain drive rings even at 50 Hz, unlike the paper's Fig. 6a; a
ramp fraction of 0.8 gives the paper's picture (small error at 50 Hz, large at 200 Hz). With
50 {u} the DC-gain error at 200 Hz is of the order of the paper's measured 17.4 {u}.</p>
<h2>Our numbers next to the paper's</h2>
<table><tr><th>quantity</th><th>stickslip (simulation, periodic steady state)</th>
<th>paper</th></tr>
{table}</table>
<p>The paper's 1.6 {u} is a measurement on hardware (creep, hysteresis, model error); in
simulation with a perfect model the exact inverse tracks to the accuracy of the numerics. The
time-domain exact inverse (Eqs. 6-9) and the frequency-domain periodic inverse agree to
{max(agree.values()):.2g} (relative, periodic steady state). The zero-order-hold
discretization at {wf["sample_rate_hz"]:g} Hz has a sampling zero at
{metrics["model"]["zoh_sampling_zero_at_sample_rate"]:.3f}, outside the unit circle, which is
why the continuous-time model is inverted.</p>
<h2>Fig. 3: lower-order vs phase-compensated model</h2>{img("fig3_bode.png")}
<h3>The identification workflow on a synthetic measurement</h3>{img("fig3_fit.png")}
{_ident_html(metrics)}
<h2>Fig. 5: inputs and outputs at 50 Hz and 200 Hz</h2>{img("fig5_50hz.png")}
{img("fig5_200hz.png")}
<h2>Fig. 7: tracking errors</h2>{img("fig7_errors.png")}
<h2>Tracking error against driving frequency</h2>{img("error_scan.png")}
<h2>Fig. 8: motor speed against driving frequency</h2>{img("fig8_speed.png")}
{_speed_html(metrics)}
<h2>Closed-loop positioning: time to target against move length</h2>
{_positioning_html(metrics, figures["positioning.png"])}
<p>Generated by stickslip in {elapsed_s:.1f} s.</p>
</body></html>
"""


def _ident_html(metrics: dict[str, Any]) -> str:
    idf = metrics["identification"]
    e, lo, u = idf["errors"], idf["lower_order"]["errors"], idf["uncertainty"]
    res = ", ".join(
        f"{f:.1f} Hz (damping {z:.4f})"
        for f, z in zip(idf["model"]["resonances_hz"], idf["model"]["damping_ratios"], strict=True)
    )
    return f"""<p>A synthetic measurement of the Table I model from 10 Hz to 1 kHz (the paper's
measured range) with 1 % complex noise and an unmodeled mode at 4 kHz, fitted as the paper did:
a lower-order model (4 poles, 2 zeros; magnitude fit) and the phase-compensated model with
z3,4 and p5,6 fixed at the paper's values. Lower-order fit: magnitude error max
{lo["magnitude_db_max"]:.2f} dB, phase error max {lo["phase_deg_max"]:.1f} deg (the paper: over
20 deg). Phase-compensated fit: magnitude error max {e["magnitude_db_max"]:.2f} dB (rms
{e["magnitude_db_rms"]:.2f} dB), phase error max {e["phase_deg_max"]:.2f} deg (rms
{e["phase_deg_rms"]:.2f} deg); resonances {res}. Inversion is expected to beat not inverting
(|dG/G| &lt; 1, Devasia 2002) up to {u["inversion_band_hz"][1]:.0f} Hz; recommended smoothing
cutoff {u["recommended_cutoff_hz"]:.0f} Hz (the paper chose 500 Hz): {html.escape(u["reason"])}.
</p>"""


def _short(v: Any) -> str:
    """Numbers to 3 significant digits, also inside lists and dicts."""
    if isinstance(v, float):
        return f"{v:.3g}"
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_short(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k}: {_short(x)}" for k, x in v.items()) + "}"
    return str(v)


def _speed_html(metrics: dict[str, Any]) -> str:
    f = metrics["fig8_findings"]
    dev = metrics["device"]
    cal = dev.get("calibration", {})
    labels = {
        "inverse_rises": "with inversion the speed rises (no drop > 0.02 rad/s)",
        "inverse_at_180hz": "inversion speed at 180 Hz: 0.42 +- 0.08 rad/s",
        "dc_below_half_of_inverse_max": "DC-gain speed below half of the inversion's maximum",
        "dc_negative_at_130hz": "DC-gain speed negative at 130 Hz",
        "dc_negative_at_3_of_160_200hz": "DC-gain negative at 3 or more of 160-200 Hz",
        "agree_30_60hz_within_25pct": "30-60 Hz: both methods within 25 % (or 0.035 rad/s)",
        "stretch_dc_peak_70_100hz_near_0.18": "stretch: DC-gain peak at 70-100 Hz near 0.18",
        "stretch_dc_near_zero_110_120hz": "stretch: DC-gain speed near zero at 110-120 Hz",
    }
    rows = []
    for key, label in labels.items():
        item = f[key]
        detail = ", ".join(f"{k}: {_short(v)}" for k, v in item.items() if k != "pass")
        verdict = "yes" if item["pass"] else "no"
        rows.append(
            f"<tr><td>{html.escape(label)}</td><td>{verdict}</td>"
            f"<td>{html.escape(detail)}</td></tr>"
        )
    params = {
        **dev["device"],
        **{f"friction.{k}": v for k, v in dev["friction"].items()},
        **{f"vertical.{k}": v for k, v in dev.get("vertical", {}).items()},
    }
    prow = "".join(
        f"<tr><td>{html.escape(str(k))}</td><td>{html.escape(str(v))}</td></tr>"
        for k, v in params.items()
    )
    cal_rows = ""
    if cal:
        cal_rows = "".join(
            f"<tr><td>{fz:g}</td><td>{m}</td><td>{html.escape(rel)}</td><td>{meas:.3f}</td>"
            f"<td>{fit:.3f}</td>"
            f"<td>{res:.3f}</td></tr>"
            for fz, m, rel, meas, fit, res in zip(
                cal["frequency_hz"],
                cal["method"],
                cal["relation"],
                cal["measured"],
                cal["fitted"],
                cal["residual"],
                strict=True,
            )
        )
    return f"""<p>The device: the paper-like glass disk on three actuators with Coulomb
friction, calibrated by <code>stickslip calibrate</code> to what the paper's text reports of
Fig. 8 (<code>data/paper_speeds.csv</code>: 0.42 rad/s at 180 Hz with inversion, 0.18 rad/s at
80 Hz and almost zero at 120 Hz with the DC-gain drive, reversed rotation at 130 and 160-200 Hz,
and, those being the maxima, nothing faster at the other frequencies),
with speeds below 0.035 rad/s counted as zero as the paper did; the fit freed
{", ".join(cal.get("free", []))}. The drive is the device file's: {dev["drive"]["waveform"]}, ramp
fraction {dev["drive"]["duty"]:.3g}, {dev["drive"]["amplitude"]:g} um,
{dev["drive"]["cutoff_hz"]:g} Hz smoothing. Each speed is that of the settled motor (the disk on
its periodic steady state, averaged over at least {dev["drive"]["steady_cycles"]} cycles). The
friction reaction on the actuators is neglected, as in the paper. The benders' tips also move
vertically (the <code>vertical.participations</code> of the actuator model's modes, 454 Hz first),
so the ringing of the DC-gain drive loads and unloads the disk: each contact's normal force is
N0 + m z'' (at least 0) and the friction limit follows it; the participation was fitted with the
friction, the disk and the drive. The closed-loop moves below carry it too: their normal
force follows the vertical tip acceleration of the motion they play.</p>
<h3>The findings of Sec. III-C, checked on the simulated curve</h3>
<table><tr><th>finding</th><th>reproduced</th><th>our values</th></tr>{"".join(rows)}</table>
<h3>Fitted device parameters</h3><table>{prow}</table>
<h3>Calibration residuals (rms {cal.get("rms_residual", float("nan")):.3g} rad/s)</h3>
<table><tr><th>Hz</th><th>method</th><th>relation</th><th>paper</th><th>fitted</th>
<th>residual</th></tr>{cal_rows}</table>"""


def _matplotlib() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot


def _fig_fit(ident: Any, path: Path) -> None:
    from .._identify.fit import bode_figure

    bode_figure(
        path,
        ident.data.frequency_hz,
        ident.data.response,
        {
            "lower-order fit": ident.lower_order.model,
            "phase-compensated fit (z3,4, p5,6 fixed)": ident.model,
        },
        band_hz=ident.band_hz,
        force=True,
        title="Fig. 3 workflow: synthetic measurement of the paper model and fits",
    )


def _fig_speed(curve: Any, path: Path) -> None:
    from .._studies.speedsweep import plot_speed

    plot_speed(
        curve, path, paper=True, title="Fig. 8: simulated speed of the calibrated paper device"
    )


def _helper_part(
    model: ActuatorModel, s: ReproduceSettings, method: str
) -> tuple[Any, tuple[dict[str, Any], float]]:
    """:func:`method_part` in the second process: the device kernels first (on a cold
    numba cache this process compiles them while the other compiles the actuator's, and
    each loads the other's from the cache; bench_grid's cold run)."""
    from .._device.simulate import prepare_event_scheme

    prepare_event_scheme()
    return method_part(model, s, method)


class _Jobs:
    """Independent parts of the report for the helper, in order, handed to it one at a time
    (a pool queues a submitted call at once, after which it can no longer be taken back);
    the ones it has not started when this process runs out of its own work, this process
    takes back, last first. Without a second process each part runs when it is added."""

    def __init__(self, helper: _Helper) -> None:
        import threading

        self._helper = helper
        self._lock = threading.Lock()
        self._jobs: list[tuple[Callable[..., Any], tuple[Any, ...]]] = []
        self._sent: dict[int, Any] = {}  # job -> the helper's future
        self._taken: dict[int, Any] = {}  # job -> its result, computed here
        self._feeder: Any = None

    def add(self, fn: Callable[..., Any], *args: Any) -> int:
        if not self._helper.forks:
            self._jobs.append((fn, args))
            self._taken[len(self._jobs) - 1] = fn(*args)
            return len(self._jobs) - 1
        import threading

        with self._lock:
            self._jobs.append((fn, args))
            if self._feeder is None:  # none running (it clears this when it runs out)
                self._feeder = threading.Thread(target=self._feed, daemon=True)
                self._feeder.start()
            return len(self._jobs) - 1

    def _next(self, last: bool) -> int | None:
        free = [k for k in range(len(self._jobs)) if k not in self._sent and k not in self._taken]
        if not free:
            return None
        return free[-1] if last else free[0]

    def _feed(self) -> None:
        # the helper's jobs, one after the other, in order (a thread of this process that
        # only submits and waits)
        from concurrent.futures import wait

        while True:
            with self._lock:
                k = self._next(last=False)
                if k is None:
                    self._feeder = None
                    return
                fn, args = self._jobs[k]
                try:
                    self._sent[k] = future = self._helper.submit(fn, *args)
                except RuntimeError:  # the pool was shut down (an error or Ctrl-C here)
                    self._feeder = None
                    return
            wait([future])

    def steal(self) -> None:
        while True:
            with self._lock:
                k = self._next(last=True)
                if k is None:
                    return
                self._taken[k] = None  # claimed: the feeder skips it
            fn, args = self._jobs[k]
            self._taken[k] = fn(*args)

    def result(self, k: int) -> Any:
        self.steal()  # whatever the helper has not started is done here
        return self._taken[k] if k in self._taken else self._sent[k].result()

    def wait(self) -> None:
        for k in range(len(self._jobs)):
            self.result(k)  # raises what the helper raised


class _Done:
    """The result of a call made at once (a :class:`concurrent.futures.Future` look-alike)."""

    def __init__(self, fn: Callable[..., Any], args: tuple[Any, ...]) -> None:
        self._value = fn(*args)

    def result(self) -> Any:
        return self._value

    def cancel(self) -> bool:
        return False  # done already


def _helper_init() -> None:
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


class _Helper:
    """A second process for the independent parts of the report, on Linux with two or more
    cores: forked, so it starts at once with everything imported (and BLAS at one thread).
    Only from a process running one Python thread (the CLI): a fork while other threads run
    (a notebook's kernel, a server) could copy a lock one of them holds. Elsewhere each part
    runs here when it is submitted. Either way the results are the same.
    """

    def __init__(self) -> None:
        import multiprocessing
        import os
        import threading

        self._pool: Any = None
        if (
            sys.platform == "linux"
            and (os.cpu_count() or 1) >= 2
            and threading.active_count() == 1
            and "fork" in multiprocessing.get_all_start_methods()
        ):
            from concurrent.futures import ProcessPoolExecutor

            self._pool = ProcessPoolExecutor(
                1, mp_context=multiprocessing.get_context("fork"), initializer=_helper_init
            )
            # the fork now, from this thread while it is the only one: a pool forks at its
            # first submit, which may come from another thread (_Jobs' feeder), and a fork
            # while another thread holds a lock (numba's, an import's) hangs the helper
            self._pool.submit(int).result()

    @property
    def forks(self) -> bool:
        """Whether there is a second process (else each part runs here when submitted)."""
        return self._pool is not None

    def submit(self, fn: Callable[..., Any], *args: Any) -> Any:
        if self._pool is None:
            return _Done(fn, args)
        return self._pool.submit(fn, *args)

    def __enter__(self) -> _Helper:
        return self

    def __exit__(self, kind: Any, exc: Any, tb: Any) -> None:
        if self._pool is None:
            return
        if kind is None:
            self._pool.shutdown(wait=True)
            return
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for proc in processes:
            proc.terminate()
        for proc in processes:
            proc.join(timeout=5)


def reproduce(
    out: str | Path,
    *,
    force: bool = False,
    settings: ReproduceSettings | None = None,
    progress: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """Run the reproduction and write it to ``out``; returns the metrics.

    The report is its figures: without matplotlib (``pip install 'stickslip[plot]'``) this
    refuses before any work.
    """
    from .._optional import require_matplotlib

    require_matplotlib("stickslip reproduce (its report is made of figures)")
    s = ReproduceSettings() if settings is None else settings
    start = time.perf_counter()

    def say(msg: str) -> None:
        if progress is not None:
            progress(f"[{time.perf_counter() - start:5.1f} s] {msg}")

    from .._jit import start_compiler
    from .._sweep.engine import blas_limited

    start_compiler()  # before the fork: the helper inherits it

    # BLAS held to one thread (every solve here is small: a second thread only costs). With
    # a second process (the helper): it computes the motor (both Fig. 8 sweeps and the moves
    # on the device, never importing matplotlib); this process tracks, scans, identifies and
    # draws. bench_grid measures the balance: about 2.2 s each, warm.
    with (
        staged_directory(out, force=force) as tmp,
        blas_limited(1),
        _Helper() as helper,
    ):
        say("building the paper model (Table I) and its lower-order version")
        model = paper_model()
        say(
            "Fig. 8: speed of the calibrated paper device, 18 frequencies x 2 methods; "
            "closed-loop moves of 1 mrad to 3 rad on it (in a second process)"
        )
        # the DC-gain part first: on a cold numba cache it needs no kernel of this process's
        # (the helper compiles the device's while this one compiles the actuator's)
        jobs = _Jobs(helper)
        dc_part = jobs.add(_helper_part, model, s, "dc-gain")
        inverse_part = jobs.add(method_part, model, s, "inverse")
        prepare_simulate(model)  # on a cold cache: compiled here, the helper loads it
        low = paper_lower_order_model()
        figures = {
            name: tmp / name
            for name in (
                "fig3_bode.png",
                "fig5_50hz.png",
                "fig5_200hz.png",
                "fig7_errors.png",
                "error_scan.png",
                "fig8_speed.png",
                "fig3_fit.png",
                "positioning.png",
            )
        }
        cases = tracking_cases(model, s, say)
        a = analysis(model, s, cases, say)
        say("drawing figures")
        _matplotlib()
        _fig_bode(model, low, figures["fig3_bode.png"])
        by_f = {c.frequency_hz: c for c in cases}
        for f, name in ((200.0, "fig5_200hz.png"), (50.0, "fig5_50hz.png")):
            _fig_drives(by_f[f], figures[name], model.input_unit, model.output_unit)
        _fig_scan(a.scan, figures["error_scan.png"], model.output_unit)
        _fig_fit(a.ident, figures["fig3_fit.png"])
        _fig_errors(cases, figures["fig7_errors.png"], model.output_unit)
        jobs.steal()
        dc_curve, dc_moves = jobs.result(dc_part)
        inverse_curve, inverse_moves = jobs.result(inverse_part)
        curve = joined_curve({"dc-gain": dc_curve, "inverse": inverse_curve})
        _fig_speed(curve, figures["fig8_speed.png"])
        moves = positioning_of(s, {"dc-gain": dc_moves, "inverse": inverse_moves})
        _fig_positioning(moves, figures["positioning.png"])
        metrics = assemble_metrics(model, s, a, speed_section_of(curve), moves)
        jobs.wait()
        elapsed = time.perf_counter() - start
        metrics["elapsed_s"] = elapsed
        say("writing metrics.json and report.html")
        (tmp / "metrics.json").write_text(json.dumps(metrics, indent=2) + "\n")
        (tmp / "report.html").write_text(_html(metrics, figures, elapsed))
    say(f"done: {Path(out) / 'report.html'}")
    return metrics


def print_progress(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)


__all__ = [
    "Analysis",
    "ReproduceSettings",
    "TrackingCase",
    "analysis",
    "assemble_metrics",
    "compute_metrics",
    "identification_section",
    "joined_curve",
    "method_part",
    "positioning_method",
    "positioning_of",
    "positioning_section",
    "print_progress",
    "reproduce",
    "speed_curve",
    "speed_section",
    "speed_section_of",
    "steady_state_output",
    "tracking_case",
    "tracking_cases",
]
