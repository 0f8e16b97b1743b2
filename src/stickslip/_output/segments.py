"""A drive a generator can loop: a loop segment that closes seamlessly, with a ramp-in from rest
and a ramp-out back to rest.

The loop (:func:`loop_grid`): a whole number of samples ``N`` holding a whole number of periods
``p``, so a generator that repeats it plays ``p * sample_rate_hz / N`` exactly; the smallest
``p`` whose frequency lies within a relative tolerance of the one asked is taken (180 Hz at
100 kHz: one period of 556 samples plays 179.856 Hz, 8e-4 off; 9 periods in 5000 samples play
180 Hz exactly). The loop's input is the method's periodic input at the frequency played.

The ramps (:func:`looped_drive`): the desired output of the whole file is the periodic one
times an envelope that rises from 0 to 1 over the ramp-in and falls back over the ramp-out
(:func:`ramp_step`, infinitely differentiable and flat at both ends, so the desired output has
no jump in any derivative), with rest before, after, and periods of plain periodic output
between the ramps and the loop. This record is inverted as one finite move by the method, so
its input follows the ramps exactly and settles (the inverse's internal transient decays with
the model's zeros, 8.4 ms for the paper's) into the periodic input before the loop begins; the
loop segment is then the exact periodic input, which the record's input reaches to the
settling tolerance (the join mismatch, reported). The ramp-out is the record's input after the
loop: it continues the loop's last sample, which is also what the loop's first sample follows,
so leaving after any number of repetitions is the same continuation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._budget import check_size
from .._errors import StickslipError
from .._feedforward.base import FeedforwardMethod, period_spectrum
from .._feedforward.core import Feedforward, feedforward
from .._feedforward.held import HeldInverse
from .._feedforward.limits import InputLimits
from .._model.model import ActuatorModel
from .._summary import summary_repr
from .._waveform.spectral import sample_series
from .._waveform.waveform import Smoothing, Trajectory, Waveform, periodic_trajectory

__all__ = ["LoopGrid", "LoopedDrive", "loop_grid", "looped_drive", "ramp_step"]

#: At most this many samples in one loop (16 Mi).
MAX_LOOP_SAMPLES = 1 << 24


@dataclass(frozen=True)
class LoopGrid:
    """A loop of ``samples`` samples holding ``periods`` periods: it plays ``frequency_hz``
    (``periods * sample_rate_hz / samples``) when asked for ``asked_hz``."""

    samples: int
    periods: int
    sample_rate_hz: float
    asked_hz: float

    @property
    def frequency_hz(self) -> float:
        """The frequency a generator looping the segment plays."""
        return self.periods * self.sample_rate_hz / self.samples

    @property
    def relative_error(self) -> float:
        """(played - asked) / asked."""
        return self.frequency_hz / self.asked_hz - 1.0


def loop_grid(
    frequency_hz: float,
    sample_rate_hz: float,
    *,
    tolerance: float = 1e-3,
    max_samples: int = MAX_LOOP_SAMPLES,
) -> LoopGrid:
    """The shortest loop that plays ``frequency_hz`` within ``tolerance`` (relative).

    Parameters
    ----------
    frequency_hz
        The frequency asked.
    sample_rate_hz
        The DAC rate.
    tolerance
        Largest relative error of the frequency played, >= 0 (0: exactly, when the rate and
        the frequency allow it).
    max_samples
        Longest loop considered.

    Returns
    -------
    LoopGrid
        The loop with the fewest periods that fits.
    """
    f, fs = float(frequency_hz), float(sample_rate_hz)
    if not (math.isfinite(f) and f > 0 and math.isfinite(fs) and fs > 0):
        raise StickslipError("the frequency and the sample rate must be positive numbers")
    if not (math.isfinite(tolerance) and tolerance >= 0):
        raise StickslipError(f"--frequency-tolerance must be >= 0, got {tolerance!r}")
    if fs < 2 * f:
        raise StickslipError(
            f"{f:g} Hz is above the Nyquist frequency of {fs:g} Hz; raise the sample rate"
        )
    per_period = fs / f
    max_periods = max(1, int(max_samples / per_period))
    for p in range(1, max_periods + 1):
        n = round(p * per_period)
        if n < 2:
            continue
        if abs(p * fs / n - f) <= tolerance * f + 1e-12 * f:
            return LoopGrid(samples=n, periods=p, sample_rate_hz=fs, asked_hz=f)
    one = round(per_period)
    raise StickslipError(
        f"no loop of at most {max_samples} samples plays {f:g} Hz at {fs:g} Hz within a relative "
        f"{tolerance:g} (one period of {one} samples plays {fs / one:.6g} Hz); raise "
        "--frequency-tolerance or choose a sample rate that is a multiple of the frequency"
    )


def ramp_step(x: ArrayLike) -> NDArray[np.float64]:
    """0 for x <= 0, 1 for x >= 1, ``psi(x) / (psi(x) + psi(1 - x))`` between, with
    ``psi(x) = exp(-1/x)``: a step with every derivative zero at both ends."""
    v = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    out = np.zeros(v.shape)
    inside = (v > 0) & (v < 1)
    xi = v[inside]
    a = np.exp(-1.0 / xi)
    b = np.exp(-1.0 / (1.0 - xi))
    out[inside] = a / (a + b)
    out[v >= 1] = 1.0
    return out


@dataclass(frozen=True, eq=False)
class LoopedDrive:
    """A drive for a looping generator: ``input`` (model input unit) and ``desired`` (output
    unit) at ``sample_rate_hz`` from the first sample, in three segments.

    Attributes
    ----------
    input, desired
        The whole file: ramp-in, one loop, ramp-out.
    segments
        ``{"ramp_in": (start, stop), "loop": ..., "ramp_out": ...}``, index ranges
        ``[start, stop)`` into the data.
    grid
        The loop's samples, periods and frequency played.
    loop
        The method's result on the loop (its periodic steady state: ``initial_state``, hold).
    join_mismatch
        max |input of the record - periodic input| over the loop (model input unit): how
        closely the ramp-in's end and the ramp-out's start continue the loop.
    ramp_periods
        Periods of the loop frequency each ramp rises or falls over.
    latency_samples
        The DAC's latency compensated: sample k of the data is what the actuator must get
        ``latency_samples`` samples later, and ``desired[k]`` is the output then.
    """

    input: NDArray[np.float64]
    desired: NDArray[np.float64]
    segments: dict[str, tuple[int, int]]
    grid: LoopGrid
    loop: Feedforward
    join_mismatch: float
    ramp_periods: float
    latency_samples: int = 0

    @property
    def sample_rate_hz(self) -> float:
        return self.grid.sample_rate_hz

    @property
    def hold(self) -> str:
        return self.loop.hold

    def segment(self, name: str) -> slice:
        """The ``[start, stop)`` of a segment as a slice."""
        a, b = self.segments[name]
        return slice(a, b)

    def __repr__(self) -> str:
        return summary_repr(self)


def _guard_samples(model: ActuatorModel, method: FeedforwardMethod, fs: float) -> int:
    """Samples of plain periodic output (or rest) ahead of a change that the method's
    pre-actuation (the held model's zeros outside the unit circle, right-half-plane zeros)
    reaches back over."""
    g = 64 + math.ceil(method.finite_move_rest(model).before_s * fs)
    if method.hold in ("zoh", "foh"):
        inv = HeldInverse.of(model, fs, method.hold)
        g += inv.preview_needed(1e-13) + inv.shift
    return g


def looped_drive(
    model: ActuatorModel,
    waveform: Waveform,
    method: FeedforwardMethod,
    *,
    frequency_hz: float,
    amplitude: float,
    sample_rate_hz: float,
    direction: str = "forward",
    smoothing: Smoothing | None = None,
    frequency_tolerance: float = 1e-3,
    ramp_periods: float = 20.0,
    settle_tolerance: float = 1e-9,
    limits: InputLimits | None = None,
    latency_samples: int = 0,
) -> LoopedDrive:
    """The ramp-in, loop and ramp-out of a periodic drive (see the module docstring).

    Parameters
    ----------
    model
        The actuator model.
    waveform
        The driving waveform.
    method
        The feedforward method (its ``hold`` is the DAC's: ``"zoh"`` for most hardware).
    frequency_hz, amplitude, sample_rate_hz, direction, smoothing
        The drive, as for :func:`~stickslip.periodic_trajectory`.
    frequency_tolerance
        Largest relative error of the frequency the loop plays (:func:`loop_grid`).
    ramp_periods
        Periods each ramp takes to rise (fall), > 0.
    settle_tolerance
        The ramp-in's input reaches the periodic input to this share of the input's scale
        before the loop begins (sets the plain periodic stretch after the ramp), in (0, 1).
    limits
        Amplifier limits, checked on the whole file.
    latency_samples
        A DAC latency of this many samples (the output lags the written sample) is compensated:
        the data are advanced by it (the loop's content is unchanged, the ramp-in starts that
        much later into its rest, the ramp-out ends with that much more rest).

    Returns
    -------
    LoopedDrive
        The file's input and desired output, its segments and the loop.
    """
    if not (math.isfinite(ramp_periods) and ramp_periods > 0):
        raise StickslipError(f"--ramp-periods must be positive, got {ramp_periods!r}")
    if not (0 < settle_tolerance < 1):
        raise StickslipError(f"settle_tolerance must lie in (0, 1), got {settle_tolerance!r}")
    if (
        isinstance(latency_samples, bool)
        or not isinstance(latency_samples, int)
        or latency_samples < 0
    ):
        raise StickslipError(
            f"--latency-samples must be a whole number >= 0, got {latency_samples!r}"
        )
    fs = float(sample_rate_hz)
    grid = loop_grid(frequency_hz, fs, tolerance=frequency_tolerance)
    f = grid.frequency_hz
    derivatives = method.derivatives_needed(model)
    loop_traj = periodic_trajectory(
        waveform,
        frequency_hz=f,
        amplitude=amplitude,
        sample_rate_hz=fs,
        cycles=grid.periods,
        direction=direction,  # type: ignore[arg-type]
        smoothing=smoothing,
        derivatives=derivatives,
        unit=model.output_unit,
    )
    if loop_traj.n_samples != grid.samples:  # pragma: no cover - the grid is exact
        raise StickslipError("the loop's samples do not match its grid")
    loop = feedforward(model, loop_traj, method, limits=limits)
    u_p = np.asarray(loop.input)

    # the record's layout, in samples
    rest = method.finite_move_rest(model)
    settle_s = max(
        rest.after_s, math.log(1.0 / settle_tolerance) * model.internal_time_constant_s()
    )
    guard = _guard_samples(model, method, fs)
    settle = math.ceil(settle_s * fs) + guard
    check_size(
        2 * ramp_periods * fs / f,
        8.0 * (derivatives + 10),
        what="the looped drive's ramps need",
        fix="lower --ramp-periods",
    )
    ramp = max(2, round(ramp_periods * fs / f))
    n = grid.samples
    lengths = {"rest_before": guard + latency_samples, "ramp_up": ramp, "settle_in": settle,
               "loop": n, "guard": guard, "ramp_down": ramp, "rest_after": settle}  # fmt: skip
    total = sum(lengths.values())
    check_size(
        total,
        8.0 * (derivatives + 10),
        what="the looped drive needs",
        fix="lower --ramp-periods, the sample rate or --frequency-tolerance's loop length",
    )
    start_up = lengths["rest_before"]
    loop0 = start_up + ramp + settle
    exit0 = loop0 + n + guard
    k = np.arange(total)
    envelope = ramp_step((k - start_up) / ramp) - ramp_step((k - exit0) / ramp)
    # the periodic output with the loop's first sample at index loop0
    spec = loop_traj.spectrum
    shifted = spec.scaled(np.exp(-2j * np.pi * spec.frequencies_hz * loop0 / fs))
    y_p = sample_series(shifted, fs, total)[0]
    record_spec = period_spectrum(envelope * y_p, total / fs)
    samples = sample_series(record_spec, fs, total, tuple(range(derivatives + 1)))
    samples.setflags(write=False)
    t = np.arange(total) / fs
    t.setflags(write=False)
    settings: dict[str, Any] = dict(loop_traj.settings)
    settings.update(
        periodic=False, cycles=None, ramp_periods=ramp_periods, loop_periods=grid.periods
    )
    record = Trajectory(
        t_s=t,
        derivatives=samples,
        sample_rate_hz=fs,
        spectrum=record_spec,
        periodic=False,
        unit=model.output_unit,
        frequency_hz=f,
        amplitude=amplitude,
        cycles=grid.periods,
        waveform=loop_traj.waveform,
        settings=settings,
    )
    ff = feedforward(model, record, method, limits=limits)
    u = np.array(ff.input)
    mismatch = float(np.max(np.abs(u[loop0 : loop0 + n] - u_p)))
    scale = max(float(np.max(np.abs(u_p))), 1e-300)
    if mismatch > 1e-6 * scale:
        raise StickslipError(
            f"the ramp-in's input does not settle into the periodic input before the loop (off "
            f"by {mismatch:.3g} {model.input_unit}); raise --ramp-periods or use --method "
            "inverse"
        )
    u[loop0 : loop0 + n] = u_p
    y = np.array(samples[0])
    y[loop0 : loop0 + n] = loop_traj.y
    lat = latency_samples
    if lat:  # advance the data: written at k, what the actuator gets at k + lat
        u = np.concatenate([u[lat:], np.full(lat, u[-1])])
        y = np.concatenate([y[lat:], np.full(lat, y[-1])])
        loop0 -= lat
    for a in (u, y):
        a.setflags(write=False)
    segments = {
        "ramp_in": (0, loop0),
        "loop": (loop0, loop0 + n),
        "ramp_out": (loop0 + n, total),
    }
    return LoopedDrive(
        input=u,
        desired=y,
        segments=segments,
        grid=grid,
        loop=loop,
        join_mismatch=mismatch,
        ramp_periods=float(ramp_periods),
        latency_samples=lat,
    )
