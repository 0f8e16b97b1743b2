"""A drive streamed block by block at the DAC rate, for continuous operation (a DAQ callback).

:class:`DriveStream` yields input blocks of a chosen size. Its desired output is planned as
pieces in sample time: a steady drive ``y[k] = a W_f(theta[k])`` (``W_f`` the smoothed cycle of
the waveform at frequency f, ``a`` the signed amplitude: negative for ``direction="backward"``,
``theta`` the phase in cycles) or a transition between two of them over ``transition_s``, in
which the frequency, the amplitude and the cycle's shape move along the step ``s(x)`` of
:func:`smoothstep` (polynomial, flat to the 7th derivative at both ends):

    f = f0 + (f1 - f0) s(x),  a = a0 + (a1 - a0) s(x),  W = (1 - s(x)) W_f0 + s(x) W_f1,
    theta = theta_c + (f0 (k - k_c) + (f1 - f0) T S(x)) / fs,  S(x) = int_0^x s,

so the phase (and so the output) moves on without a jump in any of its first seven
derivatives; reversing the direction is an amplitude passing smoothly through zero, and
starting and stopping are transitions from and to amplitude 0.

The input is the inverse of the held model (:class:`~stickslip._feedforward.held.HeldInverse`)
run block by block with its state carried over: the anticausal factor needs a preview of ``P``
desired samples (the sampling zero: 59 samples at 100 kHz for 1e-12), so the desired output is
planned that far ahead and a change asked between blocks starts at the first sample not yet
planned (:attr:`DriveStream.horizon`), after any transition in progress: an exact, smooth
continuation of the current state, not a restart. The output samples follow the planned
desired ones exactly (to the preview's truncation, 1e-12 of the amplitude by default); the
input carries the decaying transient of the model's zeros (8.4 ms for the paper's) after each
change.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from .._errors import InputLimitError, StickslipError
from .._feedforward.held import HeldInverse
from .._feedforward.limits import InputLimits
from .._model.model import ActuatorModel
from .._waveform.spectral import Spectrum, harmonic_count, sample_series
from .._waveform.waveform import Smoothing, Waveform, cycle_transform
from .dac import DAC, quantize

__all__ = ["DriveStream", "LoopPlayer", "Transition", "smoothstep", "smoothstep_integral"]

_ORDER = 7  # derivatives of the step that vanish at both ends
_REBASE = 1 << 20  # samples after which a steady piece restarts its phase count


def _smoothstep_coefficients(order: int) -> NDArray[np.float64]:
    """Monomial coefficients of the polynomial step of degree 2 order + 1 with ``order``
    derivatives zero at 0 and 1: x^(N+1) sum_k C(N+k, k) C(2N+1, N-k) (-x)^k."""
    c = np.zeros(2 * order + 2)
    for k in range(order + 1):
        c[order + 1 + k] = math.comb(order + k, k) * math.comb(2 * order + 1, order - k) * (-1) ** k
    return c


_STEP = np.polynomial.Polynomial(_smoothstep_coefficients(_ORDER))
_STEP_INT = _STEP.integ()


def smoothstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """The transition's step s(x): 0 for x <= 0, 1 for x >= 1, a polynomial between."""
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    return np.asarray(_STEP(x))


def smoothstep_integral(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """S(x) = int_0^x s (x - 1/2 + ... past 1: the step's integral, continued by x - 1/2)."""
    x = np.asarray(x, dtype=float)
    inside = np.clip(x, 0.0, 1.0)
    return np.asarray(_STEP_INT(inside) + np.maximum(x - 1.0, 0.0))


@numba.njit(cache=True, nogil=True, fastmath=True)
def _cycle_kernel(cr, ci, theta, out):  # pragma: no cover - compiled
    # out[s, j] = c[s, 0] + 2 Re sum_{k>=1} c[s, k] exp(2 pi i k theta_j) for each series s;
    # harmonics outer, samples inner (vectorized), the powers of exp(2 pi i theta) shared
    n = theta.shape[0]
    ns = cr.shape[0]
    zr = np.empty(n)
    zi = np.empty(n)
    pr = np.ones(n)
    pi = np.zeros(n)
    acc = np.zeros((ns, n))
    for j in range(n):
        ph = 2.0 * np.pi * (theta[j] - np.floor(theta[j]))
        zr[j] = np.cos(ph)
        zi[j] = np.sin(ph)
    for k in range(1, cr.shape[1]):
        for j in range(n):
            t = pr[j] * zr[j] - pi[j] * zi[j]
            pi[j] = pr[j] * zi[j] + pi[j] * zr[j]
            pr[j] = t
        for s in range(ns):
            a = cr[s, k]
            b = ci[s, k]
            for j in range(n):
                acc[s, j] += a * pr[j] - b * pi[j]
    for s in range(ns):
        for j in range(n):
            out[s, j] = cr[s, 0] + 2.0 * acc[s, j]


def _cycle_values(
    series: tuple[NDArray[np.complex128], ...], theta: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each cycle's series at arbitrary phases (cycles), one row per series."""
    m = max(c.size for c in series)
    c = np.zeros((len(series), m), dtype=complex)
    for i, ci in enumerate(series):
        c[i, : ci.size] = ci
    out = np.empty((len(series), theta.size))
    _cycle_kernel(
        np.ascontiguousarray(c.real), np.ascontiguousarray(c.imag), np.ascontiguousarray(theta), out
    )
    return out


@dataclass(frozen=True)
class Transition:
    """A change planned on the stream: it starts at sample ``start`` and is complete at sample
    ``stop`` (sample indices from the stream's first sample; seconds: divide by the rate)."""

    start: int
    stop: int
    frequency_hz: float
    amplitude: float
    direction: str


@dataclass(frozen=True, eq=False)
class _Piece:
    """Desired output over samples [k0, k1) (k1 None: on and on): a steady drive, or a
    transition from (f0, a0, c0) to (f1, a1, c1) over k1 - k0 samples; theta0 at k0."""

    k0: int
    k1: int | None
    f0: float
    f1: float
    a0: float
    a1: float
    c0: NDArray[np.complex128]
    c1: NDArray[np.complex128]
    theta0: float

    def theta(self, k: NDArray[np.float64], fs: float) -> NDArray[np.float64]:
        dk = k - self.k0
        if self.k1 is None or self.f1 == self.f0:
            return np.asarray(self.theta0 + self.f0 * dk / fs)
        t = float(self.k1 - self.k0)
        return np.asarray(
            self.theta0
            + (self.f0 * dk + (self.f1 - self.f0) * t * smoothstep_integral(dk / t)) / fs
        )

    def values(self, k: NDArray[np.float64], fs: float) -> NDArray[np.float64]:
        if self.k1 is None:  # steady: the series from the first sample's phase, by FFT
            th0 = float(self.theta(k[:1], fs)[0]) % 1.0
            m = np.arange(self.c0.size)
            spec = Spectrum(1.0 / self.f0, self.a0 * self.c0 * np.exp(2j * np.pi * m * th0))
            return np.asarray(sample_series(spec, fs, k.size)[0])
        th = self.theta(k, fs)
        s = smoothstep((k - self.k0) / float(self.k1 - self.k0))
        a = self.a0 + (self.a1 - self.a0) * s
        if self.c1 is self.c0:
            return np.asarray(a * _cycle_values((self.c0,), th)[0])
        w0, w1 = _cycle_values((self.c0, self.c1), th)
        return np.asarray(a * ((1 - s) * w0 + s * w1))


class DriveStream:
    """Input blocks of a periodic drive at the DAC rate, changeable between blocks.

    Parameters
    ----------
    model
        The actuator model.
    waveform
        The driving waveform (e.g. ``Sawtooth(0.8)``).
    frequency_hz, amplitude
        The drive to start with (amplitude peak-to-peak, model output unit).
    sample_rate_hz
        The DAC rate.
    direction
        ``"forward"`` or ``"backward"``.
    smoothing
        The zero-phase smoothing of the cycle (default 500 Hz Butterworth, as everywhere).
    hold
        The DAC's hold: ``"zoh"`` (default) or ``"foh"``.
    block_samples
        Samples per block of :meth:`read` without an argument and of iteration.
    start
        ``"rest"`` (default): from rest, ramping up over ``transition_s``; ``"periodic"``: on
        the periodic steady state of the drive from the first sample.
    transition_s
        Duration of each change (default 0.05 s).
    limits
        Amplifier limits: a change whose steady input leaves them is refused when asked; a
        block that leaves them raises :class:`~stickslip.InputLimitError`.
    dac
        The DAC (for :meth:`read_codes`; its range is checked like ``limits``).
    tolerance
        The preview's truncation, relative to the desired output's scale.
    latency_samples
        A DAC latency of this many samples is compensated: the stream starts that many samples
        into its drive, so what is written at position k is what the actuator must get at
        k + latency_samples (sample indices, :attr:`horizon` and transitions count the drive's
        samples).

    Notes
    -----
    :meth:`read` and :meth:`change` may be called from different threads (a lock orders
    them); each :meth:`read` returns the next samples, in order.
    """

    def __init__(
        self,
        model: ActuatorModel,
        waveform: Waveform,
        *,
        frequency_hz: float,
        amplitude: float,
        sample_rate_hz: float,
        direction: str = "forward",
        smoothing: Smoothing | None = None,
        hold: str = "zoh",
        block_samples: int = 1000,
        start: str = "rest",
        transition_s: float = 0.05,
        limits: InputLimits | None = None,
        dac: DAC | None = None,
        tolerance: float = 1e-12,
        latency_samples: int = 0,
    ) -> None:
        if hold not in ("zoh", "foh"):
            raise StickslipError(
                f"a stream plays through a DAC: hold must be 'zoh' or 'foh', not {hold!r}"
            )
        if start not in ("rest", "periodic"):
            raise StickslipError(f"start must be 'rest' or 'periodic', got {start!r}")
        if (
            isinstance(block_samples, bool)
            or not isinstance(block_samples, int)
            or block_samples < 1
        ):
            raise StickslipError(
                f"block_samples must be a positive whole number, got {block_samples!r}"
            )
        if not (math.isfinite(transition_s) and transition_s > 0):
            raise StickslipError(f"transition_s must be a positive time, got {transition_s!r}")
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
        if (
            isinstance(latency_samples, bool)
            or not isinstance(latency_samples, int)
            or latency_samples < 0
        ):
            raise StickslipError(
                f"latency_samples must be a whole number >= 0, got {latency_samples!r}"
            )
        self.model = model
        self.waveform = waveform
        self.sample_rate_hz = float(sample_rate_hz)
        self.smoothing = Smoothing() if smoothing is None else smoothing
        self.hold = hold
        self.block_samples = block_samples
        self.transition_s = float(transition_s)
        self.limits = limits
        self.dac = dac
        self._lock = threading.Lock()
        self._inv = HeldInverse.of(model, self.sample_rate_hz, hold)  # type: ignore[arg-type]
        self._preview = self._inv.preview_needed(tolerance)
        self._taps = self._inv.taps(self._preview)
        self._shapes: dict[float, NDArray[np.complex128]] = {}
        f, a = self._check_drive(frequency_hz, amplitude, direction)
        c = self._shape(f)
        self._k = 0  # next sample to play
        self._y = np.zeros(0)  # desired samples [self._k, self._k + self._y.size)
        self._target = (f, a, direction)
        self._busy_until = 0  # end of the last planned transition
        self._last_desired = np.zeros(0)
        if start == "periodic":
            self._pieces = [_Piece(0, None, f, f, a, a, c, c, 0.0)]
            spec = Spectrum(1.0 / f, a * c)
            self._x = self._inv.causal_periodic_state(spec, self._preview)
        else:
            self._pieces = [_Piece(0, None, f, f, 0.0, 0.0, c, c, 0.0)]
            self._x = np.zeros(model.state_space().order)
            self._plan(self._preview + self._inv.shift + latency_samples, f, a)
        self._target = (f, a, direction)
        if latency_samples:
            self.read(latency_samples)  # not written: the DAC's latency

    # ------------------------------------------------------------------ facts
    @property
    def samples_played(self) -> int:
        """Samples returned so far."""
        return self._k

    @property
    def horizon(self) -> int:
        """The first sample a change asked now can alter (the desired output is planned up to
        here for the preview), at least the end of a transition in progress."""
        return max(self._k + self._y.size, self._busy_until)

    @property
    def preview_samples(self) -> int:
        """The preview of the held inverse (samples)."""
        return self._preview + self._inv.shift

    @property
    def frequency_hz(self) -> float:
        """The frequency the stream is at or heading to."""
        return self._target[0]

    @property
    def amplitude(self) -> float:
        """The amplitude (peak-to-peak, unsigned) it is at or heading to."""
        return abs(self._target[1])

    @property
    def direction(self) -> str:
        return self._target[2]

    # ------------------------------------------------------------------ planning
    def _shape(self, f: float) -> NDArray[np.complex128]:
        c = self._shapes.get(f)
        if c is None:
            k = np.arange(harmonic_count(1.0 / f, self.sample_rate_hz) + 1, dtype=float)
            c = np.ascontiguousarray(
                cycle_transform(self.waveform, k) * self.smoothing.magnitude(k * f),
                dtype=np.complex128,
            )
            self._shapes[f] = c
        return c

    def _check_drive(
        self, frequency_hz: float, amplitude: float, direction: str
    ) -> tuple[float, float]:
        """(f, signed amplitude) after checking the drive's steady input against the limits."""
        f, a = float(frequency_hz), float(amplitude)
        if not (math.isfinite(f) and f > 0 and 2 * f < self.sample_rate_hz):
            raise StickslipError(
                f"frequency must be positive and below the Nyquist frequency, got {frequency_hz!r}"
            )
        if not (math.isfinite(a) and a >= 0):
            raise StickslipError(f"amplitude must be >= 0, got {amplitude!r}")
        if direction not in ("forward", "backward"):
            raise StickslipError(f"direction must be 'forward' or 'backward', got {direction!r}")
        signed = a if direction == "forward" else -a
        if a > 0 and (self.limits is not None or self.dac is not None):
            from .._feedforward.held import held_periodic_inverse

            spec = Spectrum(1.0 / f, signed * self._shape(f))
            u_spec = held_periodic_inverse(self.model, spec, self.sample_rate_hz, self.hold)  # type: ignore[arg-type]
            n = max(64, 4 * spec.coefficients.size)
            u = sample_series(Spectrum(1.0, u_spec.coefficients), float(n), n)[0]
            self._check_limits(u, what=f"the {f:g} Hz drive's steady input")
        return f, signed

    def _check_limits(self, u: NDArray[np.float64], *, what: str) -> None:
        lim = self.limits
        lo, hi = -math.inf, math.inf
        if lim is not None:
            lo, hi = lim.low, lim.high
        if self.dac is not None:
            dlo, dhi = self.dac.input_range()
            lo, hi = max(lo, dlo), min(hi, dhi)
        k = int(np.argmax(np.maximum(u - hi, lo - u)))
        if u[k] > hi or u[k] < lo:
            raise InputLimitError(
                f"{what} reaches {u[k]:.4g} {self.model.input_unit}, outside "
                f"[{lo:.4g}, {hi:.4g}] (amplifier limits and DAC range); lower the amplitude",
                size=float(max(u[k] - hi, lo - u[k])),
                time_s=(self._k + k) / self.sample_rate_hz,
            )
        if lim is not None and lim.slew_per_s is not None and u.size > 1:
            rate = np.max(np.abs(np.diff(u))) * self.sample_rate_hz
            if rate > lim.slew_per_s:
                raise InputLimitError(
                    f"{what} slews at {rate:.4g} {self.model.input_unit}/s, above the limit "
                    f"{lim.slew_per_s:g}; lower the amplitude or lengthen the transition",
                    size=float(rate - lim.slew_per_s),
                    time_s=self._k / self.sample_rate_hz,
                )

    def _plan(self, k_c: int, f1: float, a1: float, duration_s: float | None = None) -> Transition:
        """Cut the last (steady) piece at ``k_c`` and append a transition to (f1, a1)."""
        last = self._pieces[-1]
        fs = self.sample_rate_hz
        t = max(2, round((self.transition_s if duration_s is None else duration_s) * fs))
        theta_c = float(last.theta(np.array([float(k_c)]), fs)[0]) % 1.0
        c1 = self._shape(f1)
        trans = _Piece(k_c, k_c + t, last.f0, f1, last.a0, a1, last.c0, c1, theta_c)
        theta_e = float(trans.theta(np.array([float(k_c + t)]), fs)[0]) % 1.0
        steady = _Piece(k_c + t, None, f1, f1, a1, a1, c1, c1, theta_e)
        self._pieces[-1] = _Piece(last.k0, k_c, last.f0, last.f1, last.a0, last.a1, last.c0,
                                  last.c1, last.theta0)  # fmt: skip
        self._pieces += [trans, steady]
        self._busy_until = k_c + t
        return Transition(k_c, k_c + t, f1, abs(a1), "forward" if a1 >= 0 else "backward")

    def change(
        self,
        *,
        frequency_hz: float | None = None,
        amplitude: float | None = None,
        direction: str | None = None,
        transition_s: float | None = None,
    ) -> Transition:
        """Move the drive smoothly to a new frequency, amplitude and/or direction.

        Parameters
        ----------
        frequency_hz, amplitude, direction
            The new drive (None: keep the current target's).
        transition_s
            Duration of this change (default: the stream's).

        Returns
        -------
        Transition
            The samples over which the change happens (it starts at :attr:`horizon`).
        """
        if transition_s is not None and not (math.isfinite(transition_s) and transition_s > 0):
            raise StickslipError(f"transition_s must be a positive time, got {transition_s!r}")
        with self._lock:
            f0, a0, d0 = self._target
            f = f0 if frequency_hz is None else frequency_hz
            a = abs(a0) if amplitude is None else amplitude
            d = d0 if direction is None else direction
            f1, a1 = self._check_drive(f, a, d)
            tr = self._plan(self.horizon, f1, a1, transition_s)
            self._target = (f1, a1, d)
            return tr

    def stop(self, transition_s: float | None = None) -> Transition:
        """Ramp the amplitude down to rest (the frequency and direction kept)."""
        return self.change(amplitude=0.0, transition_s=transition_s)

    # ------------------------------------------------------------------ blocks
    def _desired(self, k_from: int, k_to: int) -> NDArray[np.float64]:
        """Desired samples [k_from, k_to) from the pieces."""
        out = np.empty(k_to - k_from)
        fs = self.sample_rate_hz
        for p in self._pieces:
            a = max(k_from, p.k0)
            b = k_to if p.k1 is None else min(k_to, p.k1)
            if a < b:
                out[a - k_from : b - k_from] = p.values(np.arange(a, b, dtype=float), fs)
        return out

    def _forget(self) -> None:
        """Drop the pieces that end before the next sample; restart a long steady piece's
        phase count (keeps the phase exact over hours)."""
        while (
            len(self._pieces) > 1
            and self._pieces[0].k1 is not None
            and self._pieces[0].k1 <= self._k
        ):
            self._pieces.pop(0)
        p = self._pieces[-1]
        start = self._k + self._y.size
        if len(self._pieces) == 1 and p.k1 is None and start - p.k0 > _REBASE:
            theta = float(p.theta(np.array([float(start)]), self.sample_rate_hz)[0]) % 1.0
            self._pieces[0] = _Piece(start, None, p.f0, p.f1, p.a0, p.a1, p.c0, p.c1, theta)

    def read(self, count: int | None = None) -> NDArray[np.float64]:
        """The next ``count`` input samples (default ``block_samples``), model input unit.

        Parameters
        ----------
        count
            Samples wanted.

        Returns
        -------
        numpy.ndarray
            The input block (amplifier volts).
        """
        n = self.block_samples if count is None else int(count)
        if n < 1:
            raise StickslipError(f"a block needs at least one sample, got {count!r}")
        with self._lock:
            d = self._inv.shift
            p = self._preview
            need = n + d + max(p - 1, 0)  # desired samples from self._k
            if self._y.size < need:
                k_from = self._k + self._y.size
                self._y = np.concatenate([self._y, self._desired(k_from, self._k + need)])
            y = self._y
            if self._inv.outside_zeros.size:
                w = np.correlate(y[:need], self._taps, mode="valid")[: n + d]
            else:
                w = y[: n + d]
            u, self._x = self._inv.causal(w, n, self._x)
            self._last_desired = np.array(y[:n])
            self._y = y[n:]
            self._k += n
            self._forget()
        if self.limits is not None or self.dac is not None:
            self._check_limits(u, what="the block's input")
        return u

    def read_codes(self, count: int | None = None) -> NDArray[np.signedinteger]:
        """The next block as DAC codes (needs ``dac``)."""
        if self.dac is None:
            raise StickslipError("read_codes needs the stream's dac (DriveStream(..., dac=DAC()))")
        return quantize(self.read(count), self.dac).codes

    def __iter__(self) -> DriveStream:
        return self

    def __next__(self) -> NDArray[np.float64]:
        return self.read()

    def __repr__(self) -> str:
        _, a, d = self._target
        return (
            f"DriveStream({self.frequency_hz:g} Hz, {abs(a):g} {self.model.output_unit} {d}, "
            f"{self.sample_rate_hz:g} Hz {self.hold}, {self._k} samples played)"
        )

    @property
    def last_desired(self) -> NDArray[np.float64]:
        """The desired output samples the last block's input is meant to give."""
        return self._last_desired

    def state(self) -> dict[str, Any]:
        """The stream's position and target (for logs)."""
        f, a, d = self._target
        return {
            "samples_played": self._k,
            "horizon": self.horizon,
            "frequency_hz": f,
            "amplitude": abs(a),
            "direction": d,
            "preview_samples": self.preview_samples,
        }


class LoopPlayer:
    """Plays an exported file's segments block by block: the ramp-in once, the loop over and
    over, and, after :meth:`stop`, the ramp-out from the end of the loop being played, then its
    last sample held (rest). What a DAQ callback feeds a non-regenerating output buffer with.

    Parameters
    ----------
    data
        The file's samples (codes, DAC volts or model input: any 1-D array).
    segments
        ``{"ramp_in": (a, b), "loop": (b, c), "ramp_out": (c, d)}`` as in the sidecar.
    """

    def __init__(self, data: NDArray[Any], segments: dict[str, Any]) -> None:
        self._data = np.asarray(data)
        try:
            (a, b), (b2, c), (c2, d) = (tuple(segments[k]) for k in ("ramp_in", "loop", "ramp_out"))
        except (KeyError, TypeError, ValueError):
            raise StickslipError(
                "segments must give ramp_in, loop and ramp_out as [start, stop) pairs (the "
                "sidecar's 'segments')"
            ) from None
        if not (a == 0 and b == b2 and c == c2 and a <= b < c <= d == self._data.size):
            raise StickslipError(
                f"the segments {segments} do not tile the {self._data.size} samples in order"
            )
        self._bounds = (int(b), int(c), int(d))
        self._pos = 0  # position in the file's index space
        self._stop = False
        self._lock = threading.Lock()
        self.loops_played = 0

    def stop(self) -> None:
        """Leave the loop at its next end and play the ramp-out."""
        with self._lock:
            self._stop = True

    @property
    def done(self) -> bool:
        """True once the ramp-out has been played to its last sample."""
        return self._pos >= self._bounds[2]

    def read(self, count: int) -> NDArray[Any]:
        """The next ``count`` samples."""
        if count < 1:
            raise StickslipError(f"a block needs at least one sample, got {count!r}")
        b, c, d = self._bounds
        out = []
        left = int(count)
        with self._lock:
            while left:
                if self._pos >= d:  # rest: hold the last sample
                    out.append(np.full(left, self._data[-1]))
                    break
                if self._pos == c and not self._stop:
                    self._pos = b  # around the loop once more
                    self.loops_played += 1
                end = c if self._pos < c else d
                take = min(left, end - self._pos)
                out.append(self._data[self._pos : self._pos + take])
                self._pos += take
                left -= take
        return np.concatenate(out)
