"""What the device simulator returns: the body's motion, stick/slip, and per-cycle metrics."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from .._errors import StickslipError
from .checks import count

__all__ = ["DeviceResult", "cycle_metrics", "frozen"]


def frozen(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class DeviceResult:
    """Body motion sampled at the tip sample times.

    Attributes:
        t_s: sample times (s), ``k / sample_rate_hz``.
        position: body position at ``t_s`` (rad for a disk, m for a slider).
        velocity: body velocity at ``t_s`` (rad/s or m/s).
        position_unit, velocity_unit: ``"rad"``/``"rad/s"`` or ``"m"``/``"m/s"``.
        friction_force_n: total friction force on the body along the positive direction at the
            contacts (N; multiply by ``R`` for the torque on a disk). For Coulomb while stuck it
            is the force needed to follow the tip.
        stick: ``True`` where the body sticks to (at least one) actuator tip at ``t_s``. For
            LuGre this is a diagnostic: ``|v_rel| < 10 %`` of the Stribeck velocity.
        transition_t_s: times (s) at which the body switched between stick and slip; exact for
            the ``"event"`` scheme, at substep resolution otherwise.
        transition_to_stick: ``True`` where that switch was slip -> stick.
        transitions_truncated: ``True`` if more transitions occurred than could be recorded.
        scheme: ``"event"``, ``"timestep"``, ``"sdirk2"`` or ``"expmid"`` (see the module
            docstring).
        period_s: drive period given to :func:`simulate_device` (s), or ``None``.
        cycle_start_s: start time of each complete cycle (s); empty without ``period_s``.
        cycle_step: net advance per complete cycle (rad or m), ``position(t+T) - position(t)``
            with positions at cycle boundaries from cubic Hermite interpolation of the samples.
        cycle_back_slip: backward travel within each cycle, the sum of the decreases of the
            sampled position (rad or m, >= 0; "backward" is the negative direction).
    """

    t_s: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    position_unit: str
    velocity_unit: str
    friction_force_n: NDArray[np.float64]
    stick: NDArray[np.bool_]
    transition_t_s: NDArray[np.float64]
    transition_to_stick: NDArray[np.bool_]
    transitions_truncated: bool
    scheme: str
    period_s: float | None = None
    cycle_start_s: NDArray[np.float64] = field(default_factory=lambda: frozen(np.empty(0)))
    cycle_step: NDArray[np.float64] = field(default_factory=lambda: frozen(np.empty(0)))
    cycle_back_slip: NDArray[np.float64] = field(default_factory=lambda: frozen(np.empty(0)))

    @property
    def n_cycles(self) -> int:
        """Number of complete drive cycles in the record."""
        return int(self.cycle_step.size)

    @property
    def stick_fraction(self) -> float:
        """Fraction of the samples at which the body sticks."""
        return float(np.mean(self.stick))

    def mean_speed(self, steady_cycles: int | None = None) -> float:
        """Mean speed over the last ``steady_cycles`` complete cycles (rad/s or m/s).

        ``None`` uses the last half of the cycles (at least one). Needs ``period_s``.
        """
        if self.period_s is None:
            raise StickslipError("mean_speed needs cycles; pass period_s to simulate_device")
        n = self.n_cycles
        if n == 0:
            raise StickslipError(
                "the record holds no complete cycle; simulate for longer than period_s"
            )
        if steady_cycles is None:
            steady_cycles = max(1, n // 2)
        k = count("steady_cycles", steady_cycles, f"use 1..{n} (the record has {n} cycles)")
        if k > n:
            raise StickslipError(
                f"steady_cycles={k} exceeds the {n} complete cycles; use 1..{n} or simulate longer"
            )
        return float(np.sum(self.cycle_step[n - k :]) / (k * self.period_s))

    def stick_intervals(self) -> NDArray[np.float64]:
        """Stick intervals as a ``(k, 2)`` array of ``[start, end]`` times (s)."""
        t0, t1 = float(self.t_s[0]), float(self.t_s[-1])
        starts: list[float] = [t0] if bool(self.stick[0]) else []
        ends: list[float] = []
        for t, to_stick in zip(self.transition_t_s, self.transition_to_stick, strict=True):
            if to_stick:
                starts.append(float(t))
            elif starts and len(ends) < len(starts):
                ends.append(float(t))
        if len(ends) < len(starts):
            ends.append(t1)
        return np.column_stack([np.asarray(starts), np.asarray(ends)]).reshape(-1, 2)


def cycle_metrics(
    t: NDArray[np.float64], x: NDArray[np.float64], v: NDArray[np.float64], period: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Start time, net step and backward travel of each complete cycle of the record."""
    n_cycles = math.floor((t[-1] - t[0]) / period * (1.0 + 1e-12) + 1e-9)
    if n_cycles < 1 or t.size < 2:
        e = np.empty(0)
        return e, e, e
    tb = t[0] + period * np.arange(n_cycles + 1)
    tb[-1] = min(tb[-1], t[-1])
    step = np.empty(n_cycles)
    back = np.empty(n_cycles)
    _cycle_kernel(t, x, v, tb, step, back)
    return tb[:-1], step, back


@numba.njit(cache=True)
def _cycle_kernel(
    t: NDArray[np.float64],
    x: NDArray[np.float64],
    v: NDArray[np.float64],
    tb: NDArray[np.float64],
    step: NDArray[np.float64],
    back: NDArray[np.float64],
) -> None:
    """Per cycle between the boundaries ``tb`` (sorted, within ``[t[0], t[-1]]``, ``t``
    uniform): the net step ``step[j] = xb[j + 1] - xb[j]`` and the backward travel ``back[j]``.

    ``xb`` are the positions at the boundaries, from the cubic Hermite interpolant of the
    samples ``(t, x, v)``. The backward travel of a cycle is the sum of the decreases of the
    samples merged with its two boundary points in time order (a boundary after a sample at
    the same time).
    """
    n = t.size
    nb = tb.size
    h = t[1] - t[0]
    xb = np.empty(nb)
    last = np.empty(nb, dtype=np.int64)  # the last sample at or before each boundary
    for j in range(nb):
        lo = 0
        hi = n
        while lo < hi:  # the first sample after tb[j] (searchsorted side="right")
            mid = (lo + hi) // 2
            if t[mid] <= tb[j]:
                lo = mid + 1
            else:
                hi = mid
        last[j] = max(lo - 1, 0)
        k = min(last[j], n - 2)
        th = (tb[j] - t[k]) / h
        h00 = (1 + 2 * th) * (1 - th) ** 2
        h10 = th * (1 - th) ** 2
        h01 = th**2 * (3 - 2 * th)
        h11 = th**2 * (th - 1)
        xb[j] = h00 * x[k] + h10 * h * v[k] + h01 * x[k + 1] + h11 * h * v[k + 1]
    for j in range(nb - 1):
        step[j] = xb[j + 1] - xb[j]
        a = last[j] + 1  # the cycle's samples: a .. b
        b = last[j + 1]
        if a > b:
            back[j] = max(xb[j] - xb[j + 1], 0.0)
        else:
            back[j] = max(xb[j] - x[a], 0.0) + _decreases(x, a, b) + max(x[b] - xb[j + 1], 0.0)


@numba.njit(cache=True, fastmath={"reassoc", "nsz"})
def _decreases(x: NDArray[np.float64], a: int, b: int) -> float:
    """``sum(max(x[i - 1] - x[i], 0) for i in a + 1 .. b)``, summed in any order (vectorized)."""
    total = 0.0
    for i in range(a + 1, b + 1):
        total += max(x[i - 1] - x[i], 0.0)
    return total
