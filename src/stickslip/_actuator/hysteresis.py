"""Rate-independent hysteresis: play operators and the Prandtl-Ishlinskii (PI) operator.

A play (backlash) operator of threshold ``r >= 0`` on samples ``u[k]`` is

    p[k] = max(u[k] - r, min(u[k] + r, p[k-1])),    p[-1] the initial state,

and a PI operator is a weighted sum of plays, ``y = sum_i w_i F_{r_i}[u]`` with
``0 = r_0 < r_1 < ... < r_n`` (the play of threshold 0 is the identity, so ``w_0`` is the
linear part). Its loading curve is piecewise linear with slopes ``w_0, w_0 + w_1, ...``; when
every partial sum is positive the operator is invertible and the inverse is again a PI operator
with the analytic thresholds and weights (Krejci and Kuhnen)

    r'_i = sum_{j<=i} w_j (r_i - r_j),   w'_0 = 1 / w_0,
    w'_i = -w_i / ((w_0 + ... + w_i) (w_0 + ... + w_{i-1})),

and initial states ``p'_i = sum_{j<=i} w_j p_i + sum_{j>i} w_j p_j``.

The per-sample recursion runs in a compiled kernel (numba): no Python loop over samples.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import StickslipError

__all__ = [
    "PrandtlIshlinskii",
    "hysteresis_inverse",
    "periodic_hysteresis",
    "periodic_hysteresis_inverse",
    "play",
]


@numba.njit(cache=True, nogil=True)
def _pi_kernel(u, r, w, p, y):  # pragma: no cover - compiled
    # p: play states (updated in place); y[k] = sum_i w_i p_i after sample k
    n = r.shape[0]
    for k in range(u.shape[0]):
        uk = u[k]
        acc = 0.0
        for i in range(n):
            lo = uk - r[i]
            hi = uk + r[i]
            q = p[i]
            if q < lo:
                q = lo
            elif q > hi:
                q = hi
            p[i] = q
            acc += w[i] * q
        y[k] = acc


@numba.njit(cache=True, nogil=True)
def _plays_kernel(u, r, p, out):  # pragma: no cover - compiled
    # every play's output: out[i, k]
    n = r.shape[0]
    for k in range(u.shape[0]):
        uk = u[k]
        for i in range(n):
            q = p[i]
            if q < uk - r[i]:
                q = uk - r[i]
            elif q > uk + r[i]:
                q = uk + r[i]
            p[i] = q
            out[i, k] = q


def _as_samples(u: ArrayLike) -> NDArray[np.float64]:
    x = np.ascontiguousarray(np.asarray(u, dtype=float).ravel())
    if not np.all(np.isfinite(x)):
        raise StickslipError("the signal has non-finite samples; remove NaN/inf values")
    return x


def play(u: ArrayLike, threshold: float, initial: float = 0.0) -> NDArray[np.float64]:
    """The play operator of ``threshold`` applied to the samples ``u`` from state ``initial``."""
    if not (math.isfinite(threshold) and threshold >= 0):
        raise StickslipError(f"a play threshold must be >= 0, got {threshold!r}")
    x = _as_samples(u)
    out = np.empty((1, x.size))
    _plays_kernel(x, np.array([float(threshold)]), np.array([float(initial)]), out)
    return out[0]


@dataclass(frozen=True, eq=False)
class PrandtlIshlinskii:
    """``y = sum_i weights[i] * play_{thresholds[i]}[u]``, thresholds ascending from 0.

    ``thresholds`` are in input units, ``weights`` in output/input units. The operator is
    invertible when every partial sum ``weights[0] + ... + weights[i]`` is positive (a strictly
    increasing loading curve); :meth:`inverse` then gives the exact inverse PI operator.
    """

    thresholds: NDArray[np.float64]
    weights: NDArray[np.float64]

    def __post_init__(self) -> None:
        r = np.asarray(self.thresholds, dtype=float).ravel().copy()
        w = np.asarray(self.weights, dtype=float).ravel().copy()
        if r.size == 0 or r.size != w.size:
            raise StickslipError(
                f"a PI operator needs as many weights as thresholds (>= 1), got {r.size} "
                f"thresholds and {w.size} weights"
            )
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(w))):
            raise StickslipError("PI thresholds and weights must be finite numbers")
        if r[0] != 0.0 or np.any(np.diff(r) <= 0):
            raise StickslipError(
                "PI thresholds must start at 0 (the linear part) and increase strictly"
            )
        r.setflags(write=False)
        w.setflags(write=False)
        object.__setattr__(self, "thresholds", r)
        object.__setattr__(self, "weights", w)

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_loop(
        cls,
        *,
        input_half_range: float,
        hysteresis: float,
        n_plays: int = 10,
        shape: float = 1.5,
    ) -> PrandtlIshlinskii:
        """A PI operator normalized to unit chord slope on the major loop of ``+-input_half_range``.

        ``hysteresis`` is the major loop's maximum width (output difference between the rising
        and the falling branch at the same input) as a fraction of the loop's output range
        (e.g. 0.1 for 10 %). Thresholds are spread evenly over [0, input_half_range); the hysteretic
        weights decay as ``exp(-shape * r / input_half_range)``.
        """
        a = float(input_half_range)
        if not (math.isfinite(a) and a > 0):
            raise StickslipError(f"input_half_range must be positive, got {input_half_range!r}")
        if not (0 <= hysteresis < 0.5):
            raise StickslipError(f"hysteresis must be a fraction in [0, 0.5), got {hysteresis!r}")
        if n_plays < 1:
            raise StickslipError(f"n_plays must be >= 1, got {n_plays!r}")
        r = np.arange(n_plays + 1) * a / (n_plays + 1)
        shape_w = np.exp(-shape * r[1:] / a)

        def build(c: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
            w = np.concatenate([[1.0], c * shape_w])
            # major loop on [-a, a]: output range 2 sum w_i (a - r_i); normalize to 2 a
            w = w * a / float(np.sum(w * (a - r)))
            return r, w

        def width(c: float) -> float:
            rr, w = build(c)
            # widest at input 0: play i's branches differ there by 2 min(r_i, a - r_i)
            return float(np.sum(2 * w * np.minimum(rr, a - rr))) / (2 * a)

        lo, hi = 0.0, 1.0
        if hysteresis > 0:
            while width(hi) < hysteresis:
                hi *= 2
                if hi > 1e9:
                    raise StickslipError(f"hysteresis {hysteresis} is not reachable")
            for _ in range(100):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if width(mid) < hysteresis else (lo, mid)
        r, w = build(0.5 * (lo + hi) if hysteresis > 0 else 0.0)
        return cls(r, w)

    # ------------------------------------------------------------------ facts
    @property
    def n_plays(self) -> int:
        return int(self.thresholds.size)

    @property
    def slopes(self) -> NDArray[np.float64]:
        """Slopes of the loading curve: partial sums of the weights."""
        return np.asarray(np.cumsum(self.weights))

    @property
    def is_invertible(self) -> bool:
        return bool(np.all(self.slopes > 0))

    def to_dict(self) -> dict[str, Any]:
        return {"thresholds": self.thresholds.tolist(), "weights": self.weights.tolist()}

    @classmethod
    def from_dict(cls, data: dict[str, Sequence[float]]) -> PrandtlIshlinskii:
        return cls(np.asarray(data["thresholds"], float), np.asarray(data["weights"], float))

    # ------------------------------------------------------------------ evaluation
    def initial_state(self, u0: float = 0.0) -> NDArray[np.float64]:
        """Play states of a demagnetized (virgin) operator whose input rests at ``u0``."""
        return np.full(self.n_plays, float(u0))

    def apply(
        self, u: ArrayLike, state: ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Output samples and the play states after the last sample.

        ``state``: play states before the first sample (default 0: virgin at input 0).
        """
        x = _as_samples(u)
        p = (
            np.zeros(self.n_plays)
            if state is None
            else np.array(np.asarray(state, dtype=float).ravel(), copy=True)
        )
        if p.size != self.n_plays:
            raise StickslipError(f"a PI state needs {self.n_plays} play states, got {p.size}")
        y = np.empty(x.size)
        _pi_kernel(x, self.thresholds, self.weights, p, y)
        return y, p

    def __call__(self, u: ArrayLike, state: ArrayLike | None = None) -> NDArray[np.float64]:
        return self.apply(u, state)[0]

    def plays(self, u: ArrayLike, state: ArrayLike | None = None) -> NDArray[np.float64]:
        """Each play's output, shape (n_plays, n_samples)."""
        x = _as_samples(u)
        p = np.zeros(self.n_plays) if state is None else np.array(state, dtype=float).ravel()
        out = np.empty((self.n_plays, x.size))
        _plays_kernel(x, self.thresholds, p, out)
        return out

    # ------------------------------------------------------------------ inverse
    def inverse(self) -> PrandtlIshlinskii:
        """The inverse PI operator (analytic thresholds and weights)."""
        if not self.is_invertible:
            raise StickslipError(
                "the PI operator is not invertible: a partial sum of its weights is <= 0 "
                "(the loading curve must increase); make the hysteretic weights smaller"
            )
        r, w = self.thresholds, self.weights
        s = self.slopes
        r_inv = np.array([float(np.sum(w[: i + 1] * (r[i] - r[: i + 1]))) for i in range(r.size)])
        w_inv = np.empty_like(w)
        w_inv[0] = 1.0 / w[0]
        w_inv[1:] = -w[1:] / (s[1:] * s[:-1])
        return PrandtlIshlinskii(r_inv, w_inv)

    def inverse_state(self, state: ArrayLike | None = None) -> NDArray[np.float64]:
        """Play states of :meth:`inverse` that match this operator's play states ``state``."""
        p = np.zeros(self.n_plays) if state is None else np.asarray(state, dtype=float).ravel()
        w = self.weights
        tail = np.concatenate([np.cumsum((w * p)[::-1])[::-1][1:], [0.0]])  # sum_{j>i} w_j p_j
        return np.asarray(self.slopes * p + tail)


def hysteresis_inverse(
    pi: PrandtlIshlinskii, y: ArrayLike, state: ArrayLike | None = None
) -> NDArray[np.float64]:
    """The input ``u`` with ``pi(u, state) == y`` (the inverse PI operator applied to ``y``).

    ``state`` is the forward operator's play states before the first sample (default virgin).
    """
    inv = pi.inverse()
    return inv(y, pi.inverse_state(state))


def periodic_hysteresis(
    operator: PrandtlIshlinskii, u_period: ArrayLike, *, warmup_periods: int = 1
) -> NDArray[np.float64]:
    """The periodic output of a PI operator driven by one period of samples repeated.

    The operator starts virgin at the period's first sample, runs ``warmup_periods`` periods
    (after one period every play output is periodic), and the next period is returned.
    """
    x = _as_samples(u_period)
    state = operator.initial_state(float(x[0]))
    for _ in range(max(warmup_periods, 1)):
        _, state = operator.apply(x, state)
    return operator.apply(x, state)[0]


def periodic_hysteresis_inverse(
    operator: PrandtlIshlinskii, v_period: ArrayLike, *, warmup_periods: int = 1
) -> NDArray[np.float64]:
    """One period of the periodic input ``u`` whose periodic PI output is ``v_period``.

    The feedforward stage in series with the linear inverse: with ``v = G_hat^-1 y_d`` (one
    period), ``u = periodic_hysteresis_inverse(pi, v)`` gives ``periodic_hysteresis(pi, u) == v``
    once every play is wiped out by the loop (its threshold below half the input's range).
    """
    inv = operator.inverse()
    x = _as_samples(v_period)
    if inv.thresholds[-1] >= 0.5 * float(np.ptp(x)):
        raise StickslipError(
            f"the output's range {np.ptp(x):.4g} does not wipe out the inverse's largest play "
            f"(threshold {inv.thresholds[-1]:.4g}), so its periodic inverse depends on the "
            "history; use a PI operator with smaller thresholds or invert the whole record with "
            "hysteresis_inverse"
        )
    return periodic_hysteresis(inv, x, warmup_periods=warmup_periods)
