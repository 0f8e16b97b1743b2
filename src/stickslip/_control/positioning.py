"""Closed-loop positioning: step to a target fast, then settle to the sensor's resolution.

The controller does the job a stick-slip motor's speed is for, as closed-loop "move to target"
modes of commercial stick-slip controllers do: a coarse phase of stick-slip steps, an approach
with smaller steps, a fine phase on the actuator's own stroke, then hold.

How the drive is built
    Every feedforward method (the registry's) maps the desired tip trajectory
    to the input linearly and shift-invariantly. The drive is therefore a sum of *pieces*, each
    computed once by the method itself (:func:`~stickslip.feedforward`): one smoothed sawtooth
    cycle (a *pulse*, the drive's waveform, amplitude and smoothing, from rest to rest), scaled
    by an amplitude fraction and signed for the direction (the reversed waveform), and smooth
    steps of the actuator's offset. A train of pulses one period apart is the periodic drive the
    speed sweeps and ``design`` evaluate (the sum of shifted pulses equals the method's input
    for the whole train to ~1e-8 of its peak, checked in the tests), so the coarse phase runs at
    the design speed. The input is rendered block by block from the pieces that overlap the
    block; a pulse must be decided ``lead`` samples before its nominal start (the smoothing is
    zero-phase, the tip starts moving before the cycle's start).

Phases (:class:`PositioningController`)
    ``coarse``: a continuous train at the drive amplitude. At every block the controller
    predicts where the train will leave the body and stops it when fewer than
    ``approach_steps`` steady steps would remain. The prediction starts from the latest
    reading at a pulse's nominal start (the same phase of every cycle): while the model's own
    train from rest is in its start-up, the rest comes from the model's trains of 1-32 pulses
    (:meth:`PositioningPlan.advance`); once it is steady, from the step the sensor shows plus the
    model's end effect. A train that the sensor sees not advancing as the model says is ended
    and not started again. ``approach``: isolated pulses of reduced amplitude, picked from the
    model's table of the step of one pulse from rest against its amplitude (scaled by what the
    sensor saw the last one do), forward or reversed, while the error is beyond what the fine
    stroke has left. ``fine``: the error taken up by a slow smooth move of the actuator's offset
    (a polynomial step with zero derivatives up to order r + 1 at both ends, inverted exactly,
    Eqs. 6-9, whatever the coarse method; peak acceleration ``stick_margin`` times the stick
    limit, so the body sticks), measured again and corrected (scaled by what the last move did)
    until the measured error is inside the sensor's deadband (half a count, or twice the noise
    of the averaged readings). ``recenter``: when the error is beyond what the stroke has left
    and no step helps, the offset moves to the end of the stroke and then snaps back to zero
    fast enough that the body slips. ``hold``: the input is held.
    Every measurement after motion waits until the model says the tip has settled (to a fifth
    of the deadband before a fine move, to 0.5 % of the stroke before choosing a step) and the
    readings over ``average_s`` are steady (an actuator that rings unlike the model is waited
    out, up to ``max_settle_s``), and averages them.

The controller reads a :class:`SensorReadings` and returns the next :class:`InputBlock`; it
does not know what plays the block. :func:`simulate_move` plays it into the device model
(:class:`~stickslip._control.plant.DevicePlant`: actuators and body with its friction, state
carried from block to block) and samples a :class:`PositionSensor`; hardware would play it
through a streaming output and read the real sensor.
"""

from __future__ import annotations

import bisect
import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.polynomial import Polynomial
from numpy.typing import ArrayLike, NDArray

from .._actuator.simulate import Hold, simulate
from .._budget import check_size
from .._control.plant import UM, DevicePlant
from .._device.device import Device
from .._device.friction import Coulomb
from .._errors import StickslipError
from .._feedforward.core import (
    InputLimits,
    InversePlan,
    Method,
    StickslipWarning,
    feedforward,
)
from .._figure import fixed_layout
from .._model.model import ActuatorModel
from .._motor.motor import Drive
from .._studies.speedsweep import PAPER_FREQUENCIES_HZ
from .._summary import summary_repr
from .._waveform.waveform import finite_move

__all__ = [
    "PHASES",
    "DriveEvent",
    "InputBlock",
    "MoveResult",
    "Plant",
    "PositionSensor",
    "PositioningController",
    "PositioningPlan",
    "PositioningSettings",
    "SensorReadings",
    "move_figure",
    "plan_positioning",
    "simulate_move",
    "trace_csv",
]

#: The controller's phases, in the order a move goes through them.
PHASES = ("wait", "coarse", "approach", "fine", "recenter", "hold")

_TRIM = 1e-9  # pieces: leading/trailing input below this fraction of the peak is dropped
_TABLE_FRACTIONS = (0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
_TRAIN_COUNTS = (1, 2, 3, 4, 6, 8, 12, 16, 24, 32)  # trains the model runs (the last: longest)
_MIN_MOVE_S = 2e-3  # shortest fine move


# ============================================================================ sensor
@dataclass(frozen=True)
class PositionSensor:
    """A position sensor as a model: quantization, noise, sample rate and latency.

    Parameters
    ----------
    resolution : float
        Position per count (rad for a disk, m for a slider); readings are whole counts.
        0 means not quantized.
    noise : float
        RMS of white Gaussian noise added before quantization (rad or m).
    sample_rate_hz : float
        Readings per second.
    latency_s : float
        Delay from sampling the position to the reading being available (s).
    """

    resolution: float = 1e-7
    noise: float = 0.0
    sample_rate_hz: float = 20_000.0
    latency_s: float = 1e-4

    def __post_init__(self) -> None:
        for name, v, pos in (
            ("resolution", self.resolution, False),
            ("noise", self.noise, False),
            ("sample_rate_hz", self.sample_rate_hz, True),
            ("latency_s", self.latency_s, False),
        ):
            ok = isinstance(v, int | float) and math.isfinite(v) and (v > 0 if pos else v >= 0)
            if not ok:
                bound = "> 0" if pos else ">= 0"
                raise StickslipError(f"sensor {name} must be a finite number {bound}, got {v!r}")

    @property
    def counts_per_unit(self) -> float:
        """Counts per rad (or per m); inf for an unquantized sensor."""
        return math.inf if self.resolution == 0 else 1.0 / self.resolution

    def read(self, position: ArrayLike, rng: np.random.Generator) -> NDArray[np.float64]:
        """Readings of the true ``position`` (rad or m): noise added, then quantized."""
        x = np.asarray(position, dtype=float)
        if self.noise > 0:
            x = x + self.noise * rng.standard_normal(x.shape)
        if self.resolution > 0:
            x = np.round(x / self.resolution) * self.resolution
        return np.asarray(x, dtype=float)

    def error_bound(self, n_readings: int) -> float:
        """What a mean of ``n_readings`` readings can be trusted to: half a count plus three
        standard deviations of the mean noise (rad or m)."""
        return 0.5 * self.resolution + 3.0 * self.noise / math.sqrt(max(1, n_readings))


@dataclass(frozen=True)
class SensorReadings:
    """Sensor readings delivered to the controller: sample times (s) and positions."""

    t_s: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))
    position: NDArray[np.float64] = field(default_factory=lambda: np.empty(0))

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float).ravel()
        x = np.asarray(self.position, dtype=float).ravel()
        if t.shape != x.shape:
            raise StickslipError(
                f"readings need one time per position, got {t.size} times and {x.size} positions"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
            raise StickslipError("sensor readings must be finite; drop NaN/inf readings")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "position", x)

    def __repr__(self) -> str:
        return summary_repr(self)


# ============================================================================ blocks
@dataclass(frozen=True)
class DriveEvent:
    """A piece of drive the controller started: ``kind`` is ``"pulse"`` (one waveform cycle;
    ``amount`` is the signed amplitude fraction, negative for the reversed waveform) or
    ``"offset"`` (a smooth move of the tip offset by ``amount`` um). ``sample`` is its nominal
    start, ``samples`` its nominal length."""

    kind: str
    phase: str
    sample: int
    samples: int
    amount: float


@dataclass(frozen=True)
class InputBlock:
    """The next input samples (model input unit, V) from ``start_sample`` on, the phase the
    controller is in, the pieces of drive started in it, and ``done`` on the last block."""

    start_sample: int
    input: NDArray[np.float64]
    sample_rate_hz: float
    phase: str
    events: tuple[DriveEvent, ...] = ()
    done: bool = False

    @property
    def t_s(self) -> NDArray[np.float64]:
        return (self.start_sample + np.arange(self.input.size)) / self.sample_rate_hz

    def __repr__(self) -> str:
        return summary_repr(self)


# ============================================================================ settings
@dataclass(frozen=True)
class PositioningSettings:
    """How the controller decides (all optional).

    Parameters
    ----------
    approach_steps : float
        The coarse train stops when fewer than this many steady steps would remain.
    average_s : float
        Readings averaged for each measurement after motion (s).
    decision_s : float
        Block length outside the coarse train (s).
    train_block_s : float
        Block length in the coarse train, rounded up to whole periods (s); the train's end is
        decided pulse by pulse whatever the block length (a block commits the pulses whose
        input starts in it).
    hold_s : float
        How long the input is held once settled (s).
    stick_margin : float
        Fine moves: peak tip acceleration as a fraction of the stick limit.
    recenter_factor : float
        Re-centering: peak tip acceleration as a multiple of the stick limit (the body slips).
    max_approach_steps, max_fine_moves, max_recenterings : int
        Give up (status says so) after this many; when the fine moves are used up and the
        measured error is inside the tolerance (less what the sensor cannot tell), the move
        counts as settled.
    max_settle_s : float
        After motion, readings that still spread by more than the model's settled tip motion
        allows (e.g. an actuator that rings unlike the model) are waited out for up to this
        long before measuring anyway (s).
    travel : (low, high) or None
        The body's travel (rad or m), e.g. a linear slider's ends: targets outside are refused
        and a reading outside stops the move.
    """

    approach_steps: float = 1.0
    average_s: float = 2e-3
    decision_s: float = 1e-3
    train_block_s: float = 0.05
    hold_s: float = 0.02
    stick_margin: float = 0.2
    recenter_factor: float = 10.0
    max_approach_steps: int = 20
    max_fine_moves: int = 8
    max_recenterings: int = 20
    max_settle_s: float = 0.2
    travel: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        for name, v in (
            ("average_s", self.average_s),
            ("decision_s", self.decision_s),
            ("train_block_s", self.train_block_s),
            ("hold_s", self.hold_s),
            ("stick_margin", self.stick_margin),
            ("recenter_factor", self.recenter_factor),
            ("max_settle_s", self.max_settle_s),
        ):
            if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
                raise StickslipError(f"{name} must be a positive number, got {v!r}")
        if not (math.isfinite(self.approach_steps) and self.approach_steps >= 0):
            raise StickslipError(f"approach_steps must be >= 0, got {self.approach_steps!r}")
        if self.stick_margin >= 1:
            raise StickslipError(
                f"stick_margin must be below 1 (a fraction of the stick limit), got "
                f"{self.stick_margin}"
            )
        if self.recenter_factor <= 1:
            raise StickslipError(
                f"recenter_factor must exceed 1 (the body must slip), got {self.recenter_factor}"
            )
        for name, n in (
            ("max_approach_steps", self.max_approach_steps),
            ("max_fine_moves", self.max_fine_moves),
            ("max_recenterings", self.max_recenterings),
        ):
            if not (isinstance(n, int) and n >= 0):
                raise StickslipError(f"{name} must be a whole number >= 0, got {n!r}")
        if self.travel is not None:
            lo, hi = (float(v) for v in self.travel)
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise StickslipError(
                    f"travel must be (low, high) with low < high, got {self.travel}"
                )
            object.__setattr__(self, "travel", (lo, hi))


# ============================================================================ pieces
@dataclass(frozen=True, eq=False)
class _Template:
    """One piece of drive at unit scale: the input (from its first sample) and what the
    controller's model says the tip does (``remaining_um[k]``: the largest tip displacement
    from its final value from sample k on; its length covers the ringing)."""

    input: NDArray[np.float64]
    final_input: float
    remaining_um: NDArray[np.float64]
    lead: int  # samples from the input's start to the piece's nominal start
    samples: int  # nominal length (a period for a pulse, the move for an offset step)

    def settled_after(self, scale: float, level_um: float) -> int:
        """Samples from the input's start until the tip stays within ``level_um`` of rest."""
        r = abs(scale) * self.remaining_um
        above = np.nonzero(r > level_um)[0]
        return int(above[-1] + 1) if above.size else 0


def _remaining(y: NDArray[np.float64]) -> NDArray[np.float64]:
    dev = np.abs(y - y[-1])
    return np.asarray(np.maximum.accumulate(dev[::-1])[::-1])


def _template(
    model: ActuatorModel,
    u: NDArray[np.float64],
    final: float,
    nominal: int,
    samples: int,
    sample_rate_hz: float,
    hold: Hold,
    ring_s: float,
) -> _Template:
    """Trim an input that starts at rest and ends at ``final`` (0 for a pulse: rest to
    rest) to where it differs from those by more than ``_TRIM`` of its peak, and simulate the
    model's tip on it (plus ``ring_s`` of the final input)."""
    dev = np.abs(u - np.where(np.arange(u.size) < nominal, 0.0, final))
    peak = float(np.max(np.abs(u))) or 1.0
    big = np.nonzero(dev > _TRIM * peak)[0]
    first = int(min(big[0], nominal)) if big.size else nominal
    last = int(max(big[-1] + 1, nominal + samples)) if big.size else nominal + samples
    last = min(last, u.size)
    uu = np.array(u[first:last], dtype=float)
    ring = np.full(math.ceil(ring_s * sample_rate_hz), final)
    y = simulate(model, np.concatenate([uu, ring]), sample_rate_hz, hold=hold).y
    uu.setflags(write=False)
    rem = _remaining(np.asarray(y))
    rem.setflags(write=False)
    return _Template(uu, final, rem, nominal - first, samples)


def _smooth_step(order: int) -> tuple[Polynomial, float]:
    """S(tau) on [0, 1], 0 -> 1, with derivatives 1..order zero at both ends; max |S''|."""
    n = order  # S' = tau^n (1 - tau)^n / B(n + 1, n + 1)
    ds = Polynomial([0, 1]) ** n * Polynomial([1, -1]) ** n
    s = ds.integ()
    s = s / s(1.0)
    tau = np.linspace(0.0, 1.0, 2001)
    return s, float(np.max(np.abs(s.deriv(2)(tau))))


# ============================================================================ plan
@dataclass(frozen=True, eq=False)
class PositioningPlan:
    """Everything the controller needs, computed once from the device model and the drive.

    Built by :func:`plan_positioning`. Positions in the body's unit (``unit``: rad or m), tip
    motion in um, input in the model's input unit.
    """

    device: Device
    model: ActuatorModel
    method: str
    hold: Hold
    drive: Drive
    frequency_hz: float
    period_samples: int
    sample_rate_hz: float
    unit: str
    lever_m: float
    tip_gain: float
    stick_limit_m_per_s2: float
    fine_stroke_um: float
    limits: InputLimits | None
    pulse: _Template
    steady_step: float
    train_end_extra: float
    train_counts: NDArray[np.int64]
    train_advance: NDArray[np.float64]
    train_positions: NDArray[np.float64]
    train_steady_from: int
    table_fractions: NDArray[np.float64]
    table_steps: NDArray[np.float64]
    frequency_choice: dict[str, Any]
    fine_method: str
    _inverse: InversePlan | None = field(repr=False, default=None)

    @property
    def body_per_um(self) -> float:
        """Body displacement per um of tip displacement while the body sticks."""
        return self.tip_gain * UM / self.lever_m

    @property
    def fine_stroke(self) -> float:
        """The fine stroke in body units (rad or m)."""
        return self.fine_stroke_um * self.body_per_um

    def offset_template(self, delta_um: float, duration_s: float) -> _Template:
        """A smooth move of the tip offset by ``delta_um`` um over ``duration_s``: the exact
        inverse of the smooth step (the DC-gain input for a non-minimum-phase model)."""
        fs = self.sample_rate_hz
        r = self.model.relative_degree
        shape, _ = _smooth_step(r + 1)
        n_move = max(2, round(duration_s * fs))
        t_move = n_move / fs
        tau = np.arange(n_move + 1) / n_move
        tail_s = 25.0 * max(self.model.internal_time_constant_s(), 1e-3)
        n_tail = math.ceil(tail_s * fs)
        rows = np.zeros((r + 2, n_move + 1 + n_tail))
        for m in range(r + 2):
            rows[m, : n_move + 1] = delta_um * shape.deriv(m)(tau) / t_move**m
        rows[0, n_move + 1 :] = delta_um
        if self._inverse is not None:
            u, _ = self._inverse.run(rows, np.zeros(self._inverse.form.n_internal))
        else:
            u = rows[0] / self.model.dc_gain
        final = delta_um / self.model.dc_gain  # where the inverse settles (~1e-11 after the tail)
        ring = self.model.settling_time_s(1e-9) if self._inverse is None else 0.0
        return _template(
            self.model, np.asarray(u, dtype=float), final, 0, n_move, fs, self.hold, ring
        )

    def advance(self, pulses: int) -> float:
        """The model's advance (rad or m) of a train of ``pulses`` forward pulses from rest
        (interpolated between the trains it ran, steady beyond the longest)."""
        if pulses <= 0:
            return 0.0
        m = int(self.train_counts[-1])
        if pulses <= m:
            return float(np.interp(pulses, self.train_counts, self.train_advance))
        return float(self.train_advance[-1]) + (pulses - m) * self.steady_step

    def position_at(self, pulse: int) -> float:
        """The model's position at the nominal start of pulse ``pulse`` (0-based) of a long
        forward train from rest at 0."""
        n = self.train_positions.size
        if pulse < n:
            return float(self.train_positions[pulse])
        return float(self.train_positions[-1]) + (pulse - n + 1) * self.steady_step

    def summary(self) -> dict[str, Any]:
        """The plan's settings and model figures (JSON-ready)."""
        return {
            "method": self.method,
            "fine_method": self.fine_method,
            "frequency_hz": self.frequency_hz,
            "frequency_choice": self.frequency_choice,
            "amplitude_um": self.drive.amplitude,
            "waveform": self.drive.waveform.name,
            "duty": getattr(self.drive.waveform, "duty", None),
            "cutoff_hz": self.drive.smoothing.cutoff_hz,
            "sample_rate_hz": self.sample_rate_hz,
            "hold": self.hold,
            "unit": self.unit,
            "steady_step": self.steady_step,
            "train_end_extra": self.train_end_extra,
            "train_advance": {
                "pulses": [int(m) for m in self.train_counts],
                "advance": [float(d) for d in self.train_advance],
            },
            "train_steady_from": self.train_steady_from,
            "fine_stroke_um": self.fine_stroke_um,
            "fine_stroke": self.fine_stroke,
            "stick_limit_m_per_s2": self.stick_limit_m_per_s2,
            "pulse_lead_s": self.pulse.lead / self.sample_rate_hz,
            "pulse_peak_input": float(np.max(np.abs(self.pulse.input))),
            "isolated_step_table": {
                "fraction": [float(a) for a in self.table_fractions],
                "step": [float(s) for s in self.table_steps],
            },
        }

    def __repr__(self) -> str:
        return summary_repr(self)


def _method_of(method: str | Method, model: ActuatorModel) -> Method:
    if isinstance(method, str):  # by its registry name, with its default settings
        from .._feedforward.registry import method_for

        return method_for(method, model)
    return method


def _open_loop(
    device: Device, model: ActuatorModel, u: NDArray[np.float64], fs: float, hold: Hold
) -> NDArray[np.float64]:
    plant = DevicePlant(device, model, fs, hold=hold)
    x1, _ = plant.play(u)
    x2, _ = plant.finish()
    return np.concatenate([x1, x2])


def plan_positioning(
    device: Device,
    model: ActuatorModel,
    *,
    method: str | Method = "inverse",
    drive: Drive | None = None,
    frequency_hz: float | None = None,
    frequencies_hz: tuple[float, ...] = PAPER_FREQUENCIES_HZ,
    limits: InputLimits | None = None,
    fine_stroke_um: float | None = None,
) -> PositioningPlan:
    """Prepare the drive pieces, the step figures and the fine stroke for a device and method.

    Parameters
    ----------
    device : Device
        The device model (Coulomb friction; its actuators' models if it lists them).
    model : ActuatorModel
        The actuator model the inputs are computed from (output in um).
    method : str or Method
        The coarse and approach drive: a method, or the name of one in the registry
        (``"inverse"``, ``"dc-gain"``, ...; built with its default settings).
    drive : Drive, optional
        Waveform, amplitude, smoothing and sample rate (default: ``Drive()``; the device file's
        drive for the paper device).
    frequency_hz : float, optional
        The driving frequency. Default: the one :func:`~stickslip.design` finds fastest for this
        method over ``frequencies_hz`` within ``limits`` (run serially here). Either way it is
        moved to the nearest frequency with a whole number of samples per period.
    frequencies_hz : tuple of float
        The grid for the design search (default: the paper's 30-200 Hz, where the shipped
        device is calibrated).
    limits : InputLimits, optional
        The amplifier range: the pulses plus the fine stroke must fit in it.
    fine_stroke_um : float, optional
        The tip offset range (+-, um) the fine phase may use. Default: the drive amplitude, cut
        to what the amplifier range leaves beside the pulses.

    Notes
    -----
    The plan runs the device model (its own actuators if it lists them, else ``model``) on one
    pulse from rest at 12 amplitudes (the approach's table) and on trains of 1-32 pulses (the
    coarse phase's prediction); those are the controller's beliefs about the device.

    Returns
    -------
    PositioningPlan
    """
    drive = Drive() if drive is None else drive
    meth = _method_of(method, model)
    if not isinstance(device.friction, Coulomb):
        raise StickslipError(
            f"positioning simulates the device block by block and needs Coulomb friction, got "
            f"{device.friction.name}: simulate_device cannot carry LuGre's bristle state from "
            "one block to the next"
        )
    if model.output_unit != "um":
        raise StickslipError(
            f"the device simulation needs the model's output in um, got {model.output_unit!r}"
        )
    fs = float(drive.sample_rate_hz)
    choice: dict[str, Any]
    if frequency_hz is None:
        from .._studies.design import design

        res = design(
            device,
            model,
            drive,
            frequencies_hz=list(frequencies_hz),
            methods=(meth.name,),
            limits=limits,
            executor="serial",
            progress=False,
        )
        best = res.best.get(meth.name)
        if best is None or not best["speed"] > 0:
            raise StickslipError(
                f"no driving frequency in {min(frequencies_hz):g}-{max(frequencies_hz):g} Hz "
                f"moves the body forward with method {meth.name} within the input limits; "
                "give --frequency-hz or other frequencies"
            )
        f_req = float(best["frequency_hz"])
        choice = {
            "how": "design (serial) over the grid: the fastest feasible forward speed",
            "grid_hz": [float(f) for f in frequencies_hz],
            "design_speed": float(best["speed"]),
        }
    else:
        if not (math.isfinite(frequency_hz) and frequency_hz > 0):
            raise StickslipError(f"frequency_hz must be positive, got {frequency_hz!r}")
        f_req = float(frequency_hz)
        choice = {"how": "given"}
    period = round(fs / f_req)
    if period < 4:
        raise StickslipError(
            f"{f_req:g} Hz leaves fewer than 4 samples per period at {fs:g} Hz; lower it"
        )
    f = fs / period
    choice["requested_hz"] = f_req
    r = model.relative_degree
    # one pulse: the drive's cycle from rest to rest, through the method
    settle = 25.0 * max(model.internal_time_constant_s(), 1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StickslipWarning)
        traj = finite_move(
            drive.waveform,
            frequency_hz=f,
            amplitude=drive.amplitude,
            sample_rate_hz=fs,
            cycles=1,
            smoothing=drive.smoothing,
            derivatives=r + 1,
            settle_s=settle,
            unit=model.output_unit,
        )
        ff = feedforward(model, traj, meth)
    nominal = round(traj.settings["pre_roll_s"] * fs)
    pulse = _template(
        model, np.asarray(ff.input), 0.0, nominal, period, fs, ff.hold, model.settling_time_s(1e-9)
    )
    hold = ff.hold
    # the fine stroke: the pulses ride on the offset, both within the amplifier range
    peak = float(np.max(np.abs(pulse.input)))
    if limits is not None and limits.slew_per_s is not None:
        slew = float(np.max(np.abs(np.diff(pulse.input)))) * fs
        if slew > limits.slew_per_s:
            raise StickslipError(
                f"the {meth.name} pulse at {f:.4g} Hz slews at {slew:.4g} {model.input_unit}/s, "
                f"above the limit {limits.slew_per_s:g}; lower the amplitude or the frequency"
            )
    room_v = math.inf
    if limits is not None:
        room_v = min(limits.high - peak, -limits.low - peak)
        if room_v <= 0:
            raise StickslipError(
                f"the {meth.name} pulse at {f:.4g} Hz peaks at {peak:.1f} {model.input_unit}, "
                f"beyond the amplifier range [{limits.low:g}, {limits.high:g}]; lower the "
                "amplitude or raise the range"
            )
    if fine_stroke_um is None:
        stroke = min(drive.amplitude, room_v * model.dc_gain)
    else:
        if not (math.isfinite(fine_stroke_um) and fine_stroke_um > 0):
            raise StickslipError(f"fine stroke must be positive (um), got {fine_stroke_um!r}")
        stroke = float(fine_stroke_um)
        if stroke / model.dc_gain > room_v:
            raise StickslipError(
                f"a fine stroke of {stroke:g} um needs {stroke / model.dc_gain:.1f} "
                f"{model.input_unit} beside the pulses' {peak:.1f}; the amplifier range allows "
                f"{room_v * model.dc_gain:.1f} um"
            )
    body = device.body
    gains = device.actuator_gains
    gain = 1.0 if gains is None else float(np.mean(gains))
    a_s = body.stick_acceleration_limit_m_per_s2(device.friction)
    # the model's steps: isolated pulses from rest, and a train
    # (each record runs until the input has ended and the tip is within 1e-3 of the amplitude
    # of rest, where the body's position is read)
    n_rec = max(pulse.input.size, pulse.settled_after(1.0, 1e-3 * drive.amplitude))
    u0 = np.concatenate([pulse.input, np.zeros(n_rec - pulse.input.size)])
    fr = np.asarray(_TABLE_FRACTIONS)
    steps = np.array([_open_loop(device, model, a * u0, fs, hold)[-1] for a in fr], dtype=float)
    # trains of m pulses one period apart: their advance, and (longest) the steady step
    advance = []
    for m in _TRAIN_COUNTS:
        u_train = np.zeros((m - 1) * period + n_rec)
        for i in range(m):
            u_train[i * period : i * period + n_rec] += u0
        x = _open_loop(device, model, u_train, fs, hold)
        advance.append(float(x[-1]))
    m = _TRAIN_COUNTS[-1]
    xk = x[pulse.lead + period * np.arange(m)]
    diffs = np.diff(xk)
    steady = float(np.mean(diffs[-10:]))
    if not abs(steady) > 0 or not np.all(np.sign(diffs[-10:]) == np.sign(steady)):
        raise StickslipError(
            f"the {meth.name} drive at {f:.4g} Hz does not move the body steadily (model "
            f"steps per cycle {', '.join(f'{d:.3g}' for d in diffs[-4:])} {body.position_unit}); "
            "choose another frequency"
        )
    off = np.nonzero(np.abs(diffs - steady) > 0.05 * abs(steady))[0]
    steady_from = int(off[-1] + 1) if off.size else 0
    end_extra = float(x[-1] - xk[-1] - steady)
    counts = np.asarray(_TRAIN_COUNTS, dtype=np.int64)
    adv = np.asarray(advance)
    for arr in (counts, adv, xk):
        arr.setflags(write=False)
    inverse = InversePlan.build(model, fs) if model.is_minimum_phase else None
    fr.setflags(write=False)
    steps.setflags(write=False)
    return PositioningPlan(
        device=device,
        model=model,
        method=meth.name,
        hold=hold,
        drive=drive,
        frequency_hz=f,
        period_samples=period,
        sample_rate_hz=fs,
        unit=body.position_unit,
        lever_m=body.lever_m,
        tip_gain=gain,
        stick_limit_m_per_s2=a_s,
        fine_stroke_um=float(stroke),
        limits=limits,
        pulse=pulse,
        steady_step=steady,
        train_end_extra=end_extra,
        train_counts=counts,
        train_advance=adv,
        train_positions=xk,
        train_steady_from=steady_from,
        table_fractions=fr,
        table_steps=steps,
        frequency_choice=choice,
        fine_method="inverse" if inverse is not None else "dc-gain",
        _inverse=inverse,
    )


# ============================================================================ the stream
@dataclass
class _Piece:
    start: int  # sample of the template's first input sample
    template: _Template
    scale: float
    end: int = 0

    def __post_init__(self) -> None:
        self.end = self.start + self.template.input.size


class _InputStream:
    """The input as a sum of scaled pieces, rendered block by block.

    Pieces that share a template and a scale and follow each other one ``period`` apart (a
    coarse train's pulses) are summed through the template folded at the period: with
    ``C[k, r]`` the sum of ``template[i * period + r]`` over ``i < k``, the train's input at
    ``q * period + r`` after its first pulse is a difference of two entries of ``C``.
    """

    def __init__(self, period: int) -> None:
        self.pieces: list[_Piece] = []
        self.const = 0.0  # inputs of pieces that have ended
        self.period = period
        self._folds: dict[int, NDArray[np.float64]] = {}

    def add(self, piece: _Piece) -> None:
        self.pieces.append(piece)

    def _fold(self, tpl: NDArray[np.float64]) -> NDArray[np.float64]:
        c = self._folds.get(id(tpl))
        if c is None:
            n = self.period
            k = -(-tpl.size // n)
            f = np.zeros(k * n)
            f[: tpl.size] = tpl
            c = np.vstack([np.zeros(n), np.cumsum(f.reshape(k, n), axis=0)])
            self._folds[id(tpl)] = c
        return c

    def render(self, start: int, stop: int) -> NDArray[np.float64]:
        out = np.full(stop - start, self.const)
        groups: dict[tuple[int, float], list[_Piece]] = {}
        keep = []
        for p in self.pieces:
            if p.start < stop:
                groups.setdefault((id(p.template), p.scale), []).append(p)
            if p.end <= stop:
                final = p.scale * p.template.final_input
                out[max(p.end, start) - start :] += final
                self.const += final
            else:
                keep.append(p)
        self.pieces = keep
        j = np.arange(start, stop)
        n = self.period
        for (_, scale), group in groups.items():
            tpl = group[0].template.input
            starts = np.array([p.start for p in group])
            if len(group) > 2 and np.all(np.diff(starts) == n):
                c = self._fold(tpl)
                d = j - starts[0]
                q, r = np.divmod(d, n)
                lo = np.clip(q - starts.size + 1, 0, c.shape[0] - 1)
                hi = np.clip(q + 1, 0, c.shape[0] - 1)
                out += scale * np.where(d >= 0, c[hi, r] - c[lo, r], 0.0)
                continue
            for p in group:
                lo_, hi_ = max(start, p.start), min(stop, p.end)
                if lo_ < hi_:
                    out[lo_ - start : hi_ - start] += scale * tpl[lo_ - p.start : hi_ - p.start]
        return out


# ============================================================================ controller
class PositioningController:
    """Moves the body to ``target``: reads the sensor, returns the next input block.

    Parameters
    ----------
    plan : PositioningPlan
        From :func:`plan_positioning`.
    target : float
        Target position (rad or m).
    tolerance : float
        Required final |error| (rad or m); must exceed what the sensor can tell
        (:meth:`PositionSensor.error_bound` over the averaging window).
    sensor : PositionSensor
        What the controller knows of its sensor (resolution, noise, rate).
    settings : PositioningSettings, optional

    Notes
    -----
    Call :meth:`step` with the readings that arrived since the last call (possibly none); it
    returns the block to play next, from sample :attr:`next_sample` on. After a block with
    ``done`` the move is over; :attr:`status` says how it ended.
    """

    def __init__(
        self,
        plan: PositioningPlan,
        target: float,
        *,
        tolerance: float,
        sensor: PositionSensor,
        settings: PositioningSettings | None = None,
    ) -> None:
        s = PositioningSettings() if settings is None else settings
        if not math.isfinite(float(target)):
            raise StickslipError(f"target must be a finite number, got {target!r}")
        if not (isinstance(tolerance, int | float) and math.isfinite(tolerance) and tolerance > 0):
            raise StickslipError(f"tolerance must be a positive number, got {tolerance!r}")
        unit = plan.unit
        n_avg = max(1, math.floor(s.average_s * sensor.sample_rate_hz))
        bound = sensor.error_bound(n_avg)
        if bound >= tolerance:
            raise StickslipError(
                f"tolerance {tolerance:.3g} {unit} is within what the sensor cannot tell "
                f"(+-{bound:.3g} {unit}: half a count of {sensor.resolution:.3g} plus 3 sigma "
                f"of its noise averaged over {n_avg} readings); loosen --tolerance or use a "
                "finer sensor"
            )
        if s.travel is not None and not (s.travel[0] <= target <= s.travel[1]):
            raise StickslipError(
                f"target {target:.6g} {unit} is beyond the travel [{s.travel[0]:.6g}, "
                f"{s.travel[1]:.6g}] {unit}; choose a target within it"
            )
        self.plan = plan
        self.target = float(target)
        self.tolerance = float(tolerance)
        self.sensor = sensor
        self.settings = s
        fs = plan.sample_rate_hz
        # a measured error inside this is what the sensor cannot tell from zero
        self._deadband = max(
            0.5 * sensor.resolution * (1 + 1e-9),
            2.0 * sensor.noise / math.sqrt(n_avg),
            1e-3 * tolerance,
        )
        self._n_avg = n_avg
        per_um = plan.body_per_um
        # tip motion that no longer matters: for the last measurements (a fifth of the
        # deadband), and for choosing the next step
        self._level_fine_um = 0.2 * self._deadband / per_um
        self._level_coarse_um = max(self._level_fine_um, 5e-3 * plan.fine_stroke_um)
        self._level = self._level_coarse_um
        self._stream = _InputStream(plan.period_samples)
        self._t = 0
        self._decision = max(1, round(s.decision_s * fs))
        n_per = plan.period_samples
        self._train_block = n_per * max(1, math.ceil(s.train_block_s * fs / n_per - 1e-9))
        self._ht = np.empty(1024)  # readings so far, in time order (first _hn entries)
        self._hx = np.empty(1024)
        self._hn = 0
        self._motion: list[_Piece] = []  # pieces whose tip may still move
        self._latest_t = -math.inf
        self._mode = "wait"
        self._labels: list[tuple[int, str]] = [(0, "wait")]
        self._quiet = 0  # measure from this sample on
        self._window_end_s = s.average_s
        self._steady = math.inf  # largest spread of the window's readings that counts as still
        self._wait_started_s = 0.0
        self._events: list[DriveEvent] = []
        self._offset_um = 0.0
        self._k_corr = 1.0
        self._last_pred: tuple[float, float] | None = None  # (x before, predicted step)
        self._k_fine = 1.0  # body motion per commanded offset, as seen, over the model's
        self._last_fine: tuple[float, float] | None = None  # (x before, expected motion)
        self._hold_end = 0
        self._last_u = 0.0
        self.status = "running"
        self.coarse_steps = 0
        self.approach_steps = 0
        self.fine_moves = 0
        self.recenterings = 0
        self.measurements: list[tuple[float, float, str]] = []  # (t_s, mean reading, decision)
        self.log: list[str] = []
        # the coarse train
        self._train: list[int] = []  # nominal starts
        self._train_sign = 1.0  # pulse sign that moves towards the target
        self._train_dir = 1.0  # direction of motion
        self._train_x0 = 0.0
        self._trains_allowed = True

    # ------------------------------------------------------------------ readings
    @property
    def next_sample(self) -> int:
        """The sample the next block starts at."""
        return self._t

    @property
    def done(self) -> bool:
        return self._mode == "done"

    @property
    def phase(self) -> str:
        """The phase at the next sample."""
        return self._label_at(self._t)

    def _label_at(self, sample: int) -> str:
        starts = [k for k, _ in self._labels]
        return self._labels[bisect.bisect_right(starts, sample) - 1][1]

    @property
    def labels(self) -> tuple[tuple[int, str], ...]:
        """(first sample, phase) for every phase change."""
        return tuple(self._labels)

    def _ingest(self, readings: SensorReadings) -> None:
        t, x = readings.t_s, readings.position
        if not t.size:
            return
        if np.any(np.diff(t) < 0) or (self._hn and t[0] < self._ht[self._hn - 1]):
            raise StickslipError("sensor readings must arrive in time order")
        n = self._hn + t.size
        if n > self._ht.size:
            cap = max(n, 2 * self._ht.size)
            self._ht = np.concatenate([self._ht[: self._hn], np.empty(cap - self._hn)])
            self._hx = np.concatenate([self._hx[: self._hn], np.empty(cap - self._hn)])
        self._ht[self._hn : n] = t
        self._hx[self._hn : n] = x
        self._hn = n
        self._latest_t = float(t[-1])
        travel = self.settings.travel
        if travel is not None:  # beyond the end by more than the sensor can be wrong
            margin = 0.5 * self.sensor.resolution + 4.0 * self.sensor.noise
            bad = (x < travel[0] - margin) | (x > travel[1] + margin)
            if np.any(bad):
                xb = float(x[np.argmax(bad)])
                self._stop(
                    f"stopped: reading {xb:.6g} {self.plan.unit} is beyond the travel "
                    f"[{travel[0]:.6g}, {travel[1]:.6g}] {self.plan.unit}"
                )

    def _history(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self._ht[: self._hn], self._hx[: self._hn]

    def _spread(self, t0: float, t1: float) -> float:
        t, x = self._history()
        i0, i1 = np.searchsorted(t, t0, "left"), np.searchsorted(t, t1, "right")
        return float(np.ptp(x[i0:i1])) if i1 > i0 + 1 else 0.0

    def _mean_reading(self, t0: float, t1: float) -> float | None:
        t, x = self._history()
        i0, i1 = np.searchsorted(t, t0, "left"), np.searchsorted(t, t1, "right")
        if i1 > i0:
            return float(np.mean(x[i0:i1]))
        return None

    # ------------------------------------------------------------------ decisions
    def _label(self, sample: int, phase: str) -> None:
        last, name = self._labels[-1]
        if sample <= last:
            self._labels[-1] = (last, phase)
        elif phase != name:
            self._labels.append((sample, phase))

    def _stop(self, status: str) -> None:
        if self._mode in ("done", "hold", "stopping"):
            return
        self.status = status
        self.log.append(status)
        self._mode = "stopping"
        self._hold_end = self._t + round(self.settings.hold_s * self.plan.sample_rate_hz)
        self._label(self._t, "hold")

    def _add_piece(self, piece: _Piece) -> None:
        self._stream.add(piece)
        self._motion.append(piece)

    def _add_pulse(self, nominal: int, fraction: float, phase: str) -> None:
        p = self.plan.pulse
        self._add_piece(_Piece(nominal - p.lead, p, fraction))
        self._events.append(DriveEvent("pulse", phase, nominal, p.samples, fraction))

    def _add_offset(self, start: int, delta_um: float, duration_s: float, phase: str) -> int:
        plan = self.plan
        lim = plan.limits
        tpl = plan.offset_template(delta_um, duration_s)
        if lim is not None and lim.slew_per_s is not None:  # slower until it fits the amplifier
            for _ in range(40):
                slew = float(np.max(np.abs(np.diff(tpl.input)), initial=0.0))
                if slew * plan.sample_rate_hz <= 0.5 * lim.slew_per_s:
                    break
                duration_s *= 1.25
                tpl = plan.offset_template(delta_um, duration_s)
            if phase == "recenter" and self._peak_acceleration(delta_um, duration_s) < (
                2.0 * plan.stick_limit_m_per_s2
            ):
                raise StickslipError(
                    f"a re-centering step of {abs(delta_um):.3g} um within the slew-rate limit "
                    f"{lim.slew_per_s:g} {plan.model.input_unit}/s is too slow for the body to "
                    "slip; raise the slew-rate limit or lower the fine stroke"
                )
        self._add_piece(_Piece(start, tpl, 1.0))
        self._events.append(DriveEvent("offset", phase, start, tpl.samples, delta_um))
        self._offset_um += delta_um
        return start + tpl.samples

    def _settled_sample(self, level_um: float) -> int:
        """When every piece's tip motion has fallen below ``level_um``."""
        self._motion = [p for p in self._motion if p.start + p.template.remaining_um.size > self._t]
        when = self._t
        for p in self._motion:
            when = max(when, p.start + p.template.settled_after(p.scale, level_um))
        return when

    def _wait(self, level_um: float) -> None:
        fs = self.plan.sample_rate_hz
        self._level = level_um
        self._quiet = self._settled_sample(level_um)
        self._window_end_s = self._quiet / fs + self.settings.average_s
        self._wait_started_s = self._quiet / fs
        sensor = self.sensor
        self._steady = 2.0 * level_um * self.plan.body_per_um + (
            2.0 * sensor.resolution + 6.0 * sensor.noise
        )
        self._mode = "wait"

    def _seen(self) -> tuple[int, float] | None:
        """The latest train pulse whose nominal start the readings cover, and the position
        there (interpolated), or None."""
        fs = self.plan.sample_rate_hz
        t, x = self._history()
        if not t.size or not self._train:
            return None
        n = self.plan.period_samples  # the train's starts: self._train[0] + i n
        k = min(len(self._train) - 1, math.floor((self._latest_t * fs - self._train[0]) / n))
        while k >= 0 and self._train[k] / fs > self._latest_t:  # rounding at the boundary
            k -= 1
        if k < 0:
            return None
        return k, float(np.interp(self._train[k] / fs, t, x))

    def _measured_step(self) -> float | None:
        """The step per pulse the sensor shows where the model's train is steady (positions
        at the pulses' nominal starts, up to 8 pulses back), or None before three such."""
        seen = self._seen()
        if seen is None:
            return None
        k, xk = seen
        span = min(k - self.plan.train_steady_from, 8)
        if span < 2:
            return None
        fs = self.plan.sample_rate_hz
        t, x = self._history()
        x0 = float(np.interp(self._train[k - span] / fs, t, x))
        return (xk - x0) / span

    def _predict_end(self, pulses: int) -> float:
        """Where a train of ``pulses`` pulses (its first ones as committed) leaves the body:
        from the latest reading at a pulse's nominal start, the model's own train from there
        on, or the step the sensor shows once the train is steady."""
        plan = self.plan
        sign = self._train_sign  # the model's figures are for forward pulses
        if pulses <= 0:
            return self._train_x0
        seen = self._seen()
        if seen is None:
            return self._train_x0 + sign * plan.advance(pulses)
        k, xk = seen
        measured = self._measured_step()
        if measured is None:
            return xk + sign * (plan.advance(pulses) - plan.position_at(k))
        return xk + measured * (pulses - k) + sign * plan.train_end_extra

    def _after_next_pulse(self) -> float:
        """The distance left (towards the target) once one more pulse is in the train."""
        return self._train_dir * (self.target - self._predict_end(len(self._train) + 1))

    def _commit_train(self) -> None:
        plan = self.plan
        n = plan.period_samples
        horizon = self._t + self._train_block  # pulses whose input starts in the next block
        stop_at = self.settings.approach_steps * abs(plan.steady_step)
        while self._mode == "train":
            nxt = self._train[-1] + n if self._train else self._t + plan.pulse.lead
            if nxt - plan.pulse.lead >= horizon:
                return
            measured = self._measured_step()
            if measured is not None and measured * self._train_dir < 0.25 * abs(plan.steady_step):
                # the body does not go as the model's train does: no more trains
                self._trains_allowed = False
                self.log.append(
                    f"coarse train ended at t = {self._t / plan.sample_rate_hz:.4g} s: the "
                    f"sensor shows {measured:.3g} {plan.unit} per step, the model "
                    f"{self._train_sign * plan.steady_step:.3g}; single steps from here"
                )
                self._end_train()
                return
            if self._after_next_pulse() < stop_at:
                self._end_train()
                return
            self._train.append(nxt)
            self._add_pulse(nxt, self._train_sign, "coarse")
            self.coarse_steps += 1

    def _end_train(self) -> None:
        self._train = []
        self._wait(self._level_coarse_um)

    def _measure(self) -> None:
        """Take the measurement once its window is in, then decide."""
        fs = self.plan.sample_rate_hz
        if self._latest_t < self._window_end_s:
            return
        t0 = self._quiet / fs
        spread = self._spread(t0, self._window_end_s)
        waited = self._window_end_s - self._wait_started_s
        if spread > self._steady and waited < self.settings.max_settle_s:
            # still moving (more than the model says: e.g. an actuator that is not the model
            # rings): slide the window on
            self._quiet = round(self._window_end_s * fs)
            self._window_end_s += self.settings.average_s
            return
        x = self._mean_reading(t0, self._window_end_s)
        if x is None:  # no reading in the window (a slow sensor): use the next one
            t, xs = self._history()
            after = np.nonzero(t >= self._quiet / fs)[0]
            if not after.size:
                return
            x = float(xs[after[0]])
        self._decide(x)

    def _decide(self, x: float) -> None:
        plan, s = self.plan, self.settings
        fs = plan.sample_rate_hz
        e = self.target - x
        now_s = self._t / fs
        if self._last_pred is not None:  # what the last approach pulse really did
            x_before, predicted = self._last_pred
            seen = x - x_before
            if abs(predicted) > 20 * (self.sensor.resolution + self.sensor.noise):
                self._k_corr = float(np.clip(self._k_corr * seen / predicted, 0.3, 3.0))
            self._last_pred = None
        if self._last_fine is not None:  # what the last fine move really did
            x_before, expected = self._last_fine
            if abs(expected) > 50 * (self.sensor.resolution + self.sensor.noise):
                self._k_fine = float(np.clip(self._k_fine * (x - x_before) / expected, 0.5, 2.0))
            self._last_fine = None
        stroke = plan.fine_stroke_um
        per_um = plan.body_per_um
        # 1) settled
        if abs(e) <= self._deadband:
            self.measurements.append((now_s, x, "hold"))
            self.status = "settled"
            self._mode = "hold"
            self._hold_end = self._t + round(s.hold_s * fs)
            self._label(self._t, "hold")
            return
        # 2) far: a coarse train
        step_ss = abs(plan.steady_step)
        far = abs(e) >= (s.approach_steps + 1.0) * step_ss
        if far and self._trains_allowed and self._offset_ok_for_pulses():
            self._train = []
            self._train_dir = math.copysign(1.0, e)
            self._train_sign = self._train_dir * math.copysign(1.0, plan.steady_step)
            self._train_x0 = x
            if self._after_next_pulse() >= s.approach_steps * step_ss:  # one pulse at least
                self.measurements.append((now_s, x, "coarse"))
                self._mode = "train"
                self._label(self._t, "coarse")
                self._commit_train()
                return
        delta_um = e / (per_um * self._k_fine)
        # 3) within what the fine stroke has left
        if abs(self._offset_um + delta_um) <= stroke * (1 + 1e-12):
            if self._level > self._level_fine_um:  # measure again once the tip is quite still
                self._wait(self._level_fine_um)
                return
            if self.fine_moves >= s.max_fine_moves:
                if abs(e) + self.sensor.error_bound(self._n_avg) <= self.tolerance:
                    self.measurements.append((now_s, x, "hold"))
                    self.log.append(
                        f"settled inside the tolerance after {self.fine_moves} fine moves "
                        f"(measured error {e:.3g} {plan.unit}, deadband {self._deadband:.3g})"
                    )
                    self.status = "settled"
                    self._mode = "hold"
                    self._hold_end = self._t + round(s.hold_s * fs)
                    self._label(self._t, "hold")
                    return
                self._stop(
                    f"stopped: not settled after {self.fine_moves} fine moves (measured error "
                    f"{e:.3g} {plan.unit})"
                )
                return
            self.measurements.append((now_s, x, "fine"))
            self.fine_moves += 1
            self._label(self._t, "fine")
            duration = self._move_duration_s(delta_um, s.stick_margin)
            self._add_offset(self._t, delta_um, duration, "fine")
            self._last_fine = (x, e)
            self._wait(self._level_fine_um)
            return
        # 4) an approach pulse that helps
        best = self._best_pulse(e)
        if best is not None and self.approach_steps < s.max_approach_steps:
            frac, predicted = best
            self.measurements.append((now_s, x, "approach"))
            self.approach_steps += 1
            self._label(self._t, "approach")
            self._add_pulse(self._t + plan.pulse.lead, frac, "approach")
            self._last_pred = (x, predicted)
            self._wait(self._level_coarse_um)
            return
        # 5) the stroke runs out: to its end, then re-center
        if self.recenterings >= s.max_recenterings:
            self._stop(
                f"stopped: {self.recenterings} re-centering steps did not bring the error "
                f"({e:.3g} {plan.unit}) within the fine stroke"
            )
            return
        self.measurements.append((now_s, x, "recenter"))
        self.recenterings += 1
        sign = math.copysign(1.0, delta_um)
        start = self._t
        to_end = sign * stroke - self._offset_um
        if abs(to_end) > 1e-9 * stroke:
            self._label(start, "fine")
            duration = self._move_duration_s(to_end, s.stick_margin)
            start = self._add_offset(start, to_end, duration, "fine")
        self._label(start, "recenter")
        back = -self._offset_um
        self._add_offset(start, back, self._recenter_duration_s(back), "recenter")
        self._wait(self._level_coarse_um)

    def _offset_ok_for_pulses(self) -> bool:
        return abs(self._offset_um) <= self.plan.fine_stroke_um * (1 + 1e-12)

    def _peak_acceleration(self, delta_um: float, duration_s: float) -> float:
        _, s2 = _smooth_step(self.plan.model.relative_degree + 1)
        return s2 * abs(delta_um) * UM * self.plan.tip_gain / duration_s**2

    def _move_duration_s(self, delta_um: float, margin: float) -> float:
        plan = self.plan
        _, s2 = _smooth_step(plan.model.relative_degree + 1)
        a = margin * plan.stick_limit_m_per_s2
        dist_m = abs(delta_um) * UM * plan.tip_gain
        return max(_MIN_MOVE_S, math.sqrt(s2 * dist_m / a))

    def _recenter_duration_s(self, delta_um: float) -> float:
        plan = self.plan
        _, s2 = _smooth_step(plan.model.relative_degree + 1)
        a = self.settings.recenter_factor * plan.stick_limit_m_per_s2
        dist_m = abs(delta_um) * UM * plan.tip_gain
        return max(4.0 / plan.sample_rate_hz, math.sqrt(s2 * dist_m / a))

    def _best_pulse(self, e: float) -> tuple[float, float] | None:
        """The signed amplitude fraction whose predicted step leaves the smallest error."""
        plan = self.plan
        fr = np.linspace(float(plan.table_fractions[0]), 1.0, 400)
        st = np.interp(fr, plan.table_fractions, plan.table_steps) * self._k_corr
        cand_f = np.concatenate([fr, -fr])
        cand_s = np.concatenate([st, -st])
        after = np.abs(e - cand_s)
        i = int(np.argmin(after))
        if after[i] >= 0.7 * abs(e):
            return None
        return float(cand_f[i]), float(cand_s[i])

    # ------------------------------------------------------------------ the block
    def step(self, readings: SensorReadings | None = None) -> InputBlock:
        """Take the readings that arrived since the last call; return the next input block.

        Parameters
        ----------
        readings : SensorReadings, optional
            Readings in time order, later than any given before (none: nothing arrived).

        Returns
        -------
        InputBlock
            The input from :attr:`next_sample` on; ``done`` on the last one.
        """
        if self._mode == "done":
            raise StickslipError("the move is over; start a new controller for another move")
        self._events = []
        self._ingest(readings if readings is not None else SensorReadings())
        if self._mode == "train":
            self._commit_train()
        if self._mode == "wait":
            self._measure()
        plan = self.plan
        n = self._train_block if self._mode == "train" else self._decision
        done = False
        if self._mode in ("hold", "stopping"):
            n = max(1, min(n, self._hold_end - self._t))
            done = self._t + n >= self._hold_end
        u = self._stream.render(self._t, self._t + n)
        lim = plan.limits
        if lim is not None and (np.max(u) > lim.high or np.min(u) < lim.low):
            raise StickslipError(
                f"the controller's input reaches {float(u[np.argmax(np.abs(u))]):.4g} "
                f"{plan.model.input_unit} at t = {self._t / plan.sample_rate_hz:.4g} s, "
                f"outside the amplifier range [{lim.low:g}, {lim.high:g}]; lower the fine "
                "stroke or the amplitude"
            )
        if lim is not None and lim.slew_per_s is not None:
            prev = np.concatenate([[self._last_u], u]) if self._t else u
            slew = float(np.max(np.abs(np.diff(prev)), initial=0.0)) * plan.sample_rate_hz
            if slew > lim.slew_per_s * (1 + 1e-9):
                raise StickslipError(
                    f"the controller's input slews at {slew:.4g} {plan.model.input_unit}/s near "
                    f"t = {self._t / plan.sample_rate_hz:.4g} s, above the limit "
                    f"{lim.slew_per_s:g}; raise the slew-rate limit or lower the amplitude"
                )
        if u.size:
            self._last_u = float(u[-1])
        u.setflags(write=False)
        label = self._label_at(self._t)
        block = InputBlock(self._t, u, plan.sample_rate_hz, label, tuple(self._events), done)
        self._t += n
        if done:
            self._mode = "done"
            if self.status == "running":
                self.status = "settled"
        return block

    def abort(self, status: str) -> None:
        """Stop where the body is and hold (e.g. out of time); ``status`` says why."""
        self._stop(status)


# ============================================================================ simulation
@runtime_checkable
class Plant(Protocol):
    """What :func:`simulate_move` plays the blocks into: ``play`` returns the body positions
    (rad or m) of the samples it knows once the block is in, in order from sample 0 on;
    ``finish`` the rest (one position per input sample in all)."""

    def play(self, block: InputBlock) -> NDArray[np.float64]: ...

    def finish(self) -> NDArray[np.float64]: ...


class _DeviceRun:
    def __init__(self, plant: DevicePlant) -> None:
        self.plant = plant

    def play(self, block: InputBlock) -> NDArray[np.float64]:
        return self.plant.play(block.input)[0]

    def finish(self) -> NDArray[np.float64]:
        return self.plant.finish()[0]


@dataclass(frozen=True, eq=False)
class MoveResult:
    """A simulated move: the trace (decimated to ``trace_rate_hz``) and what it achieved.

    Positions in ``unit`` (rad or m). ``time_to_target_s``: when the true position entered the
    tolerance band for good (None if it did not end there). ``final_error``: true position less
    target at the end. ``max_overshoot``: the furthest the body went past the target in the
    direction of the move (>= 0). ``coarse_time_s``: the length of the coarse phase (its pulses
    and the settling after them). ``settled``: the controller reached hold and the final error
    is within the tolerance. ``phases``: (phase, start_s, end_s). ``phase`` holds the phase of
    each trace sample as an index into :data:`PHASES`; ``readings`` are what the controller
    was given (at ``readings_t_s``, the sampling times).
    """

    target: float
    initial_position: float
    tolerance: float
    unit: str
    method: str
    frequency_hz: float
    t_s: NDArray[np.float64]
    position: NDArray[np.float64]
    input: NDArray[np.float64]
    phase: NDArray[np.int8]
    readings_t_s: NDArray[np.float64]
    readings: NDArray[np.float64]
    time_to_target_s: float | None
    final_error: float
    settled: bool
    status: str
    coarse_steps: int
    approach_steps: int
    fine_moves: int
    recenterings: int
    coarse_time_s: float
    max_overshoot: float
    duration_s: float
    phases: tuple[tuple[str, float, float], ...]
    settings: dict[str, Any]

    def summary(self) -> dict[str, Any]:
        """The figures of the move and its settings (JSON-ready)."""
        return {
            "target": self.target,
            "initial_position": self.initial_position,
            "unit": self.unit,
            "tolerance": self.tolerance,
            "method": self.method,
            "frequency_hz": self.frequency_hz,
            "time_to_target_s": self.time_to_target_s,
            "final_error": self.final_error,
            "settled": self.settled,
            "status": self.status,
            "coarse_steps": self.coarse_steps,
            "approach_steps": self.approach_steps,
            "fine_moves": self.fine_moves,
            "recenterings": self.recenterings,
            "coarse_time_s": self.coarse_time_s,
            "max_overshoot": self.max_overshoot,
            "duration_s": self.duration_s,
            "phases": [list(p) for p in self.phases],
            "settings": self.settings,
        }

    def __repr__(self) -> str:
        return summary_repr(self)


def simulate_move(
    plan: PositioningPlan,
    target: float,
    *,
    tolerance: float,
    sensor: PositionSensor | None = None,
    settings: PositioningSettings | None = None,
    initial_position: float = 0.0,
    seed: int = 0,
    max_time_s: float | None = None,
    trace_rate_hz: float | None = None,
    actuator: ActuatorModel | None = None,
    plant: Plant | None = None,
) -> MoveResult:
    """Run the controller against the device model from rest, block by block.

    Parameters
    ----------
    plan : PositioningPlan
        From :func:`plan_positioning`; its device and model are simulated.
    target, tolerance : float
        Target position and required final |error| (rad or m).
    sensor : PositionSensor, optional
        The simulated sensor (default ``PositionSensor()``: 1e-7 per count, 0.1 urad on a disk;
        no noise; 20 kHz; 0.1 ms latency); the controller is told the same.
    settings : PositioningSettings, optional
    initial_position : float
        Where the body starts, at rest (rad or m).
    seed : int
        Seed of the sensor noise.
    max_time_s : float, optional
        Stop (status says so) after this long; default: three times the coarse estimate
        plus 2 s.
    trace_rate_hz : float, optional
        Rate of the recorded trace (default: 20 kHz, or the drive rate if lower).
    actuator : ActuatorModel, optional
        The true actuator, when it differs from the plan's model (the controller's).
    plant : Plant, optional
        What the blocks play into, instead of the plan's device model (``initial_position``
        and ``actuator`` are then the plant's business).

    Returns
    -------
    MoveResult

    Examples
    --------
    A 10 mrad move of the calibrated paper disk, the inverse drive at 200 Hz:

    >>> import stickslip as ss
    >>> device, drive = ss.load_device(ss.paper_device_path())
    >>> plan = ss.plan_positioning(device, ss.paper_model(), drive=drive, frequency_hz=200.0)
    >>> res = ss.simulate_move(plan, 0.01, tolerance=1e-5)
    >>> res.settled, bool(abs(res.final_error) < 1e-5), res.unit
    (True, True, 'rad')
    """
    sensor = PositionSensor() if sensor is None else sensor
    s = PositioningSettings() if settings is None else settings
    x0 = float(initial_position)
    if not math.isfinite(x0):
        raise StickslipError(f"initial_position must be finite, got {initial_position!r}")
    if s.travel is not None and not (s.travel[0] <= x0 <= s.travel[1]):
        raise StickslipError(
            f"the body starts at {x0:.6g} {plan.unit}, outside the travel {list(s.travel)}"
        )
    ctrl = PositioningController(plan, target, tolerance=tolerance, sensor=sensor, settings=s)
    fs = plan.sample_rate_hz
    speed = abs(plan.steady_step) * plan.frequency_hz
    if max_time_s is None:
        max_time_s = 3.0 * abs(target - x0) / speed + 2.0
    if not (math.isfinite(max_time_s) and max_time_s > 0):
        raise StickslipError(f"max_time_s must be positive, got {max_time_s!r}")
    rate = min(fs, 20_000.0) if trace_rate_hz is None else float(trace_rate_hz)
    if not (math.isfinite(rate) and 0 < rate <= fs):
        raise StickslipError(f"trace_rate_hz must be in (0, {fs:g}], got {trace_rate_hz!r}")
    if sensor.sample_rate_hz > fs:
        raise StickslipError(
            f"the sensor reads at {sensor.sample_rate_hz:g} Hz, faster than the drive's "
            f"{fs:g} Hz samples; lower the sensor rate (--sensor-rate-hz) to at most {fs:g} Hz"
        )
    # the trace (time, position, input, phase) and the sensor's readings over the whole run
    check_size(
        max_time_s * (rate + sensor.sample_rate_hz),
        8.0 * 6,
        what="this move's trace needs",
        fix="lower --max-time-s (or --trace-rate-hz), or move a shorter distance",
    )
    every = max(1, round(fs / rate))
    if plant is None:
        plant = _DeviceRun(
            DevicePlant(
                plan.device, plan.model, fs, hold=plan.hold, initial_position=x0, actuator=actuator
            )
        )
    rng = np.random.default_rng(seed)
    direction = math.copysign(1.0, target - x0) if target != x0 else 1.0
    # the trace: every ``every``-th sample; the metrics at every sample
    tr_t: list[NDArray[np.float64]] = []
    tr_x: list[NDArray[np.float64]] = []
    tr_u: list[NDArray[np.float64]] = []
    tr_p: list[NDArray[np.int8]] = []
    rd_t: list[NDArray[np.float64]] = []
    rd_x: list[NDArray[np.float64]] = []
    pend_t, pend_x = np.empty(0), np.empty(0)  # readings not yet delivered
    codes = {p: i for i, p in enumerate(PHASES)}
    state = {"k": 0, "next_j": 0, "last_bad": -1, "over": 0.0, "x": x0}

    def absorb(x: NDArray[np.float64]) -> None:
        nonlocal pend_t, pend_x
        if x.size == 0:
            return
        k0 = int(state["k"])
        idx = k0 + np.arange(x.size)
        err = x - target
        bad = np.nonzero(np.abs(err) > tolerance)[0]
        if bad.size:
            state["last_bad"] = int(k0 + bad[-1])
        state["over"] = max(float(state["over"]), float(np.max(direction * err)))
        # the sensor's samples within the span known now (the position between samples:
        # linear interpolation)
        j0 = int(state["next_j"])
        j1 = math.floor((k0 + x.size - 1) / fs * sensor.sample_rate_hz + 1e-9)
        if j1 >= j0:
            tj = np.arange(j0, j1 + 1) / sensor.sample_rate_hz
            known_t = np.concatenate([[(k0 - 1) / fs], idx / fs]) if k0 else idx / fs
            known_x = np.concatenate([[state["x"]], x]) if k0 else x
            pend_t = np.concatenate([pend_t, tj])
            pend_x = np.concatenate([pend_x, sensor.read(np.interp(tj, known_t, known_x), rng)])
            state["next_j"] = j1 + 1
        sel = idx % every == 0
        tr_t.append(idx[sel] / fs)
        tr_x.append(x[sel])
        state["k"] = k0 + x.size
        state["x"] = float(x[-1])

    while True:
        now_s = ctrl.next_sample / fs
        ready = pend_t + sensor.latency_s <= now_s + 1e-12
        rd_t.append(pend_t[ready])
        rd_x.append(pend_x[ready])
        block = ctrl.step(SensorReadings(pend_t[ready], pend_x[ready]))
        pend_t, pend_x = pend_t[~ready], pend_x[~ready]
        sel = (block.start_sample + np.arange(block.input.size)) % every == 0
        tr_u.append(block.input[sel])
        tr_p.append(np.full(int(np.count_nonzero(sel)), codes[block.phase], dtype=np.int8))
        absorb(plant.play(block))
        if block.done:
            break
        if ctrl.next_sample / fs > max_time_s:
            ctrl.abort(f"stopped: out of time after {max_time_s:.3g} s")
    absorb(plant.finish())
    n_total = int(state["k"])
    x_end = float(state["x"])
    final_error = x_end - target
    within_end = abs(final_error) <= tolerance
    t_target = (int(state["last_bad"]) + 1) / fs if within_end else None
    # phases
    phases: list[tuple[str, float, float]] = []
    labels = ctrl.labels
    for i, (k, name) in enumerate(labels):
        k_next = labels[i + 1][0] if i + 1 < len(labels) else n_total
        if k_next > k:
            phases.append((name, k / fs, k_next / fs))
    coarse = sum(b - a for name, a, b in phases if name == "coarse")
    settings_out = {
        "plan": plan.summary(),
        "sensor": {
            "resolution": sensor.resolution,
            "counts_per_unit": sensor.counts_per_unit,
            "noise": sensor.noise,
            "sample_rate_hz": sensor.sample_rate_hz,
            "latency_s": sensor.latency_s,
            "seed": seed,
        },
        "controller": {
            "approach_steps": s.approach_steps,
            "average_s": s.average_s,
            "decision_s": s.decision_s,
            "hold_s": s.hold_s,
            "stick_margin": s.stick_margin,
            "recenter_factor": s.recenter_factor,
            "travel": list(s.travel) if s.travel is not None else None,
            "deadband": ctrl._deadband,
        },
        "device": plan.device.name,
        "max_time_s": max_time_s,
    }
    return MoveResult(
        target=float(target),
        initial_position=x0,
        tolerance=float(tolerance),
        unit=plan.unit,
        method=plan.method,
        frequency_hz=plan.frequency_hz,
        t_s=_ro(np.concatenate(tr_t)),
        position=_ro(np.concatenate(tr_x)),
        input=_ro(np.concatenate(tr_u)),
        phase=_ro(np.concatenate(tr_p)),
        readings_t_s=_ro(np.concatenate(rd_t)),
        readings=_ro(np.concatenate(rd_x)),
        time_to_target_s=t_target,
        final_error=float(final_error),
        settled=ctrl.status == "settled" and within_end,
        status=ctrl.status,
        coarse_steps=ctrl.coarse_steps,
        approach_steps=ctrl.approach_steps,
        fine_moves=ctrl.fine_moves,
        recenterings=ctrl.recenterings,
        coarse_time_s=float(coarse),
        max_overshoot=float(max(0.0, float(state["over"]))),
        duration_s=n_total / fs,
        phases=tuple(phases),
        settings=settings_out,
    )


def _ro(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


# ============================================================================ outputs
_PHASE_COLORS = {
    "wait": "0.85",
    "coarse": "tab:blue",
    "approach": "tab:orange",
    "fine": "tab:green",
    "recenter": "tab:red",
    "hold": "tab:purple",
}


def trace_csv(result: MoveResult) -> str:
    """The trace as CSV: ``time_s,position,target,input,phase`` (position in rad or m)."""
    lines = ["time_s,position,target,input,phase"]
    names = np.asarray(PHASES)[result.phase]
    for t, x, u, p in zip(result.t_s, result.position, result.input, names, strict=True):
        lines.append(f"{t:.6f},{x:.12g},{result.target:.12g},{u:.9g},{p}")
    return "\n".join(lines) + "\n"


def move_figure(result: MoveResult, path: str | Any, *, title: str = "") -> None:
    """Position, input and |error| against time, the phases shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2, a3) = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    t = result.t_s
    a1.plot(t, result.position, "k-", lw=1, label="position (true)")
    a1.axhline(result.target, color="tab:red", ls="--", lw=0.8, label="target")
    a1.set_ylabel(f"position ({result.unit})")
    a2.plot(t, result.input, "-", lw=0.6, color="tab:blue")
    a2.set_ylabel("input (V)")
    err = np.abs(result.position - result.target)
    a3.semilogy(t, np.maximum(err, 1e-12), "k-", lw=0.8, label="|position - target|")
    a3.axhline(result.tolerance, color="tab:red", ls="--", lw=0.8, label="tolerance")
    a3.set_ylabel(f"|error| ({result.unit})")
    a3.set_xlabel("time (s)")
    seen = set()
    for name, t0, t1 in result.phases:
        for ax in (a1, a2, a3):
            ax.axvspan(t0, t1, color=_PHASE_COLORS.get(name, "0.9"), alpha=0.15, lw=0)
        if name not in seen:
            a1.axvspan(0, 0, color=_PHASE_COLORS.get(name, "0.9"), alpha=0.3, label=name)
            seen.add(name)
    a1.legend(loc="best", fontsize=7, ncol=2)
    a3.legend(loc="lower left", fontsize=7)
    for ax in (a1, a2, a3):
        ax.grid(True, alpha=0.3)
    ttt = result.time_to_target_s
    a1.set_title(
        title
        or (
            f"move to {result.target:g} {result.unit}, {result.method} drive at "
            f"{result.frequency_hz:.4g} Hz: "
            + (f"within tolerance at {ttt:.4g} s" if ttt is not None else result.status)
        )
    )
    fixed_layout(fig)
    fig.savefig(path, dpi=110)
    plt.close(fig)
