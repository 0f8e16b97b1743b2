"""Fit device parameters to a measured speed curve (``stickslip calibrate``).

Speed files are CSV with a header row and the columns ``frequency_hz,method,speed`` (speed in the
device's unit: rad/s for a disk, m/s for a slider), optionally ``weight`` and ``relation``.

- ``relation`` is ``=`` (default), ``<`` or ``>``: a bound rather than a value, for what is
  known only as a bound or a sign ("the motor runs backwards at 130 Hz" is ``130,dc-gain,0,<``).
- With a measurement ``threshold`` (the paper's practice: speeds below 0.035 rad/s were reported
  as zero), a value of exactly 0 means "below what could be measured" and only asks the fitted
  speed to stay within the threshold; a bound at 0 means measurably below (or above) zero.
- ``relation`` ``~METHOD`` (e.g. ``~inverse``) is an agreement, for what is known only as "both
  drives perform alike here": the row's method's speed agrees with METHOD's at the same
  frequency, within the relative ``tolerance`` of the row (an optional column, a fraction of the
  larger of the two speeds; default :data:`AGREEMENT_TOLERANCE`, 25 %) or within the threshold
  (the speeds compared as reported, the threshold applied; no threshold: the relative part
  alone). Its ``speed`` is left empty (the other method's fitted speed is what it is compared
  with); METHOD need not have a row of its own. An agreement row may sit beside a value or bound
  row of the same frequency and method (``50,dc-gain,0,>`` and ``50,dc-gain,,~inverse``).
"""

from __future__ import annotations

import csv
import io
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize
import scipy.stats
from numpy.typing import NDArray

from .._device.vertical import VerticalCoupling
from .._errors import InputLimitError, StickslipError
from .._feedforward.registry import METHOD_ENTRIES
from .._io import atomic_write_text
from .._model.model import ActuatorModel
from .._motor.motor import Device, Drive, MotorTips, motor_speed, motor_tips
from .._motor.parameters import (
    FREE_PARAMETERS,
    SIGNED_PARAMETERS,
    apply_threshold,
    disagreement,
    get_parameter,
    parameter,
    set_parameters,
)
from .._summary import summary_repr
from .._sweep.engine import blas_limited

#: The methods a speed file may name: every registry method that needs no setting.
METHOD_NAMES = tuple(e.name for e in METHOD_ENTRIES if e.standalone)
#: Bounds of mu_kinetic / mu_static when both are fitted (handbook dry friction: 0.3-0.9).
KINETIC_RATIO = (0.3, 1.0)
DEFAULT_FREE = ("mu_static", "mu_kinetic", "inertia_kg_m2", "contact_radius_m")
#: The relative tolerance of an agreement row (relation ``~METHOD``) that gives none: 25 %.
AGREEMENT_TOLERANCE = 0.25


def agreed_method(relation: str) -> str | None:
    """The other method of an agreement relation (``"~inverse"`` -> ``"inverse"``), else None."""
    return relation[1:] if relation.startswith("~") else None


@dataclass(frozen=True)
class SpeedData:
    """A speed curve: one row per (frequency, method), and agreement rows.

    ``relation`` per row: ``=``, ``<``, ``>`` or ``~METHOD`` (an agreement with METHOD at the
    same frequency; its ``speed`` is NaN). ``tolerance``: the relative tolerance of each
    agreement row (ignored on the others; default :data:`AGREEMENT_TOLERANCE`).
    """

    frequency_hz: NDArray[np.float64]
    method: tuple[str, ...]
    speed: NDArray[np.float64]
    weight: NDArray[np.float64]
    relation: tuple[str, ...] = ()
    source: str = ""
    tolerance: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if not self.relation:
            object.__setattr__(self, "relation", ("=",) * len(self.method))
        if len(self.tolerance) == 0:
            tol = np.full(len(self.method), AGREEMENT_TOLERANCE)
            object.__setattr__(self, "tolerance", tol)

    def __len__(self) -> int:
        return int(self.frequency_hz.size)

    def __repr__(self) -> str:
        return summary_repr(self)


def read_speeds(path: str | os.PathLike[str]) -> SpeedData:
    """Read a speed CSV; a bad row is refused with its line number."""
    p = Path(path)
    if not p.is_file():
        raise StickslipError(f"speed file {p} not found; give a CSV with frequency_hz,method,speed")
    try:
        text = p.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise StickslipError(
            f"speed file {p} is not UTF-8 text; give a CSV with frequency_hz,method,speed"
        ) from None
    rows = [r for r in csv.reader(io.StringIO(text))]
    body = [(i, r) for i, r in enumerate(rows, start=1) if r and not r[0].lstrip().startswith("#")]
    if not body:
        raise StickslipError(f"speed file {p} is empty; it needs a header row and data rows")
    header_line, header = body[0]
    header = [h.strip() for h in header]
    for col in ("frequency_hz", "method", "speed"):
        if col not in header:
            raise StickslipError(
                f"speed file {p}, line {header_line}: no column {col!r}; the header must name "
                "frequency_hz,method,speed"
            )
    ix = {c: header.index(c) for c in header}
    f, m, s, w, rel, tol = [], [], [], [], [], []
    seen: set[tuple[float, str, bool]] = set()
    for line, row in body[1:]:
        try:
            rl = row[ix["relation"]].strip() if "relation" in ix else "="
            other = agreed_method(rl)
            freq = float(row[ix["frequency_hz"]])
            meth = row[ix["method"]].strip()
            spd_text = row[ix["speed"]].strip()
            spd = math.nan if other is not None and not spd_text else float(spd_text)
            wt = float(row[ix["weight"]]) if "weight" in ix and row[ix["weight"]].strip() else 1.0
            tl_text = row[ix["tolerance"]].strip() if "tolerance" in ix else ""
            tl = float(tl_text) if tl_text else AGREEMENT_TOLERANCE
        except (ValueError, IndexError):
            raise StickslipError(
                f"speed file {p}, line {line}: expected numbers in frequency_hz, speed"
                + (", weight" if "weight" in ix else "")
                + (", tolerance" if "tolerance" in ix else "")
            ) from None
        if not (math.isfinite(freq) and freq > 0):
            raise StickslipError(f"speed file {p}, line {line}: frequency_hz must be positive")
        if other is not None and spd_text:
            raise StickslipError(
                f"speed file {p}, line {line}: an agreement ({rl}) compares with the other "
                "method's speed; leave its speed empty"
            )
        if other is None and not (math.isfinite(spd) and abs(spd) <= 1e12):
            raise StickslipError(
                f"speed file {p}, line {line}: speed must be a finite number of at most 1e12"
            )
        if not (math.isfinite(wt) and 0 <= wt <= 1e12):
            raise StickslipError(f"speed file {p}, line {line}: weight must be in 0..1e12")
        if rl not in ("=", "<", ">") and other is None:
            raise StickslipError(
                f"speed file {p}, line {line}: relation must be =, <, > or ~METHOD (agrees "
                "with METHOD at this frequency)"
            )
        if other is None and tl_text:
            raise StickslipError(
                f"speed file {p}, line {line}: a tolerance belongs to an agreement row "
                "(relation ~METHOD); leave it empty here"
            )
        if not (math.isfinite(tl) and 0 <= tl <= 1):
            raise StickslipError(
                f"speed file {p}, line {line}: tolerance must be a fraction in 0..1 (0.25 is 25 %)"
            )
        if other == "":
            raise StickslipError(
                f"speed file {p}, line {line}: relation ~ names the method it agrees with, "
                "e.g. ~inverse"
            )
        for name in (meth, other):
            if name is not None and name not in METHOD_NAMES:
                raise StickslipError(
                    f"speed file {p}, line {line}: method {name!r} is unknown; use "
                    + ", ".join(METHOD_NAMES)
                )
        if other == meth:
            raise StickslipError(
                f"speed file {p}, line {line}: {meth} cannot agree with itself; name the "
                "other method (~" + next(x for x in METHOD_NAMES if x != meth) + ")"
            )
        if (freq, meth, other is not None) in seen:
            what = "agreement" if other is not None else "value"
            raise StickslipError(
                f"speed file {p}, line {line}: {freq:g} Hz / {meth} repeats (a second {what})"
            )
        seen.add((freq, meth, other is not None))
        f.append(freq)
        m.append(meth)
        s.append(spd)
        w.append(wt)
        rel.append(rl)
        tol.append(tl)
    if not f:
        raise StickslipError(f"speed file {p} has a header but no data rows")
    if not any(x > 0 for x in w):
        raise StickslipError(
            f"speed file {p}: every point has weight 0, so there is nothing to fit; give at "
            "least one point a positive weight"
        )
    return SpeedData(
        np.array(f), tuple(m), np.array(s), np.array(w), tuple(rel), str(p), np.array(tol)
    )


def speeds_csv(rows: list[dict[str, Any]]) -> str:
    """CSV text with the header frequency_hz,method,speed (+ any extra columns given)."""
    keys = ["frequency_hz", "method", "speed"]
    extra = [k for k in rows[0] if k not in keys] if rows else []
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(keys + extra)
    for r in rows:
        w.writerow([f"{r[k]:.10g}" if isinstance(r[k], float) else r[k] for k in keys + extra])
    return buf.getvalue()


def write_speeds(rows: list[dict[str, Any]], path: str | os.PathLike[str], *, force: bool) -> None:
    atomic_write_text(path, speeds_csv(rows), force=force)


@dataclass(frozen=True)
class CalibrationResult:
    """The fitted device and drive, the parameters before and after, and the residuals."""

    device: Device
    drive: Drive
    initial: dict[str, float]
    fitted: dict[str, float]
    points: tuple[dict[str, Any], ...]  # frequency_hz, method, measured, fitted, residual
    rms_residual: float
    evaluations: int
    elapsed_s: float
    threshold: float | None

    def summary(self) -> dict[str, Any]:
        return {
            "fitted": self.fitted,
            "initial": self.initial,
            "rms_residual": self.rms_residual,
            "evaluations": self.evaluations,
            "threshold": self.threshold,
            "points": list(self.points),
        }

    def __repr__(self) -> str:
        return summary_repr(self)


def _residual(measured: float, sim: float, threshold: float | None, relation: str = "=") -> float:
    thr = 0.0 if threshold is None else threshold
    if relation == "<":
        return max(sim - measured + (thr if measured == 0.0 else 0.0), 0.0)
    if relation == ">":
        return min(sim - measured - (thr if measured == 0.0 else 0.0), 0.0)
    if threshold is not None and measured == 0.0:
        return max(abs(sim) - threshold, 0.0)  # "below what could be measured"
    return apply_threshold(sim, threshold) - measured


class _Exhausted(Exception):
    """The evaluation budget is spent."""


def calibrate(
    data: SpeedData,
    model: ActuatorModel,
    start: Device,
    drive: Drive,
    *,
    free: tuple[str, ...] = DEFAULT_FREE,
    threshold: float | None = None,
    max_evaluations: int = 400,
    n_global: int = 32,
    n_local: int = 2,
    progress: Callable[[str], None] | None = None,
    bounds: dict[str, tuple[float, float]] | None = None,
) -> CalibrationResult:
    """Fit the ``free`` parameters so the simulated speeds match ``data`` (least squares).

    Parameters are searched in log space (signed ones, the vertical coupling's, linearly)
    within physical bounds (mu_kinetic / mu_static is kept
    in ``KINETIC_RATIO`` by fitting the ratio): ``n_global`` points of a Sobol sample of the box
    (and the start), then Nelder-Mead from the ``n_local`` best, within ``max_evaluations``
    evaluations in all. A derivative-free search, because the speed is a non-smooth function of
    the parameters (stick-slip events come and go). ``bounds`` replaces the registry's bounds
    of some free parameters (``{"inertia_kg_m2": (4e-7, 6e-5)}``: e.g. the disks a device can
    have); a start outside them is moved inside. An agreement row of ``data`` (relation
    ``~METHOD``: see the module's notes) also simulates METHOD at its frequency and scores the
    gap between the two speeds beyond the tolerance; its point's ``measured`` is METHOD's speed.
    """
    if not free:
        raise StickslipError("nothing to fit; free at least one parameter")
    for name in free:
        if name not in FREE_PARAMETERS:
            raise StickslipError(
                f"unknown parameter {name!r}; free any of {', '.join(FREE_PARAMETERS)}"
            )
    if len(data) < 1:
        raise StickslipError("the speed data has no points")
    if not np.any(np.asarray(data.weight) > 0):
        raise StickslipError("every point has weight 0, so there is nothing to fit")
    if isinstance(max_evaluations, bool) or not (
        isinstance(max_evaluations, int) and max_evaluations >= 1
    ):
        raise StickslipError(
            f"max_evaluations must be a whole number >= 1, got {max_evaluations!r}"
        )
    if start.vertical is None and any(parameter(k).group == "vertical" for k in free):
        start = replace(start, vertical=VerticalCoupling())  # its terms start at 0
    given = dict(bounds or {})
    for k, (lo, hi) in given.items():
        if k not in free:
            raise StickslipError(f"bounds given for {k!r}, which is not free; free it or drop it")
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise StickslipError(f"bounds of {k} must be finite with lower < upper, got {lo}, {hi}")
        if k not in SIGNED_PARAMETERS and lo <= 0:
            raise StickslipError(
                f"bounds of {k} must be positive (searched in log space), got {lo}"
            )
    initial = {k: get_parameter(start, drive, k) for k in free}
    bounds = {}
    for k, b in FREE_PARAMETERS.items():
        if k in free:
            b = given.get(k, b)
            bounds[k] = b if b is not None else (initial[k] / 100, initial[k] * 100)
            lo, hi = bounds[k]
            initial[k] = min(max(initial[k], lo), hi)
    ratio_mode = "mu_static" in free and "mu_kinetic" in free
    names = list(free)

    def unpack(theta: NDArray[np.float64]) -> dict[str, float]:
        vals = {}
        for k, t in zip(names, theta, strict=True):
            lo, hi = bounds[k]
            if ratio_mode and k == "mu_kinetic":
                continue
            s = 1 / (1 + math.exp(-t))
            if k in SIGNED_PARAMETERS:
                vals[k] = lo + s * (hi - lo)
            else:
                vals[k] = math.exp(math.log(lo) + s * (math.log(hi) - math.log(lo)))
        if ratio_mode:
            t = theta[names.index("mu_kinetic")]
            lo_r, hi_r = KINETIC_RATIO
            vals["mu_kinetic"] = vals["mu_static"] * (lo_r + (hi_r - lo_r) / (1 + math.exp(-t)))
        return vals

    def pack(vals: dict[str, float]) -> NDArray[np.float64]:
        out = []
        for k in names:
            if ratio_mode and k == "mu_kinetic":
                lo_r, hi_r = KINETIC_RATIO
                r = (vals["mu_kinetic"] / vals["mu_static"] - lo_r) / (hi_r - lo_r)
                r = min(max(r, 1e-3), 1 - 1e-3)
                out.append(math.log(r / (1 - r)))
                continue
            lo, hi = bounds[k]
            if k in SIGNED_PARAMETERS:
                s = (vals[k] - lo) / (hi - lo)
            else:
                s = (math.log(vals[k]) - math.log(lo)) / (math.log(hi) - math.log(lo))
            s = min(max(s, 1e-6), 1 - 1e-6)
            out.append(math.log(s / (1 - s)))
        return np.array(out)

    count = 0
    t0 = time.perf_counter()
    # the points to simulate: each row's, and the other method's of each agreement row
    keys: list[tuple[float, str]] = []
    for f, m, rel in zip(data.frequency_hz, data.method, data.relation, strict=True):
        for key in ((float(f), str(m)), (float(f), agreed_method(rel))):
            if key[1] is not None and key not in keys:
                keys.append(key)  # type: ignore[arg-type]

    # the tip motion depends on the drive only (not on the friction or the body): kept for the
    # drive of the last evaluation, so a fit of device parameters computes it once per point
    tips_memo: dict[tuple[float, str], MotorTips] = {}
    memo_drive: Drive | None = None

    def simulate_all(vals: dict[str, float]) -> dict[tuple[float, str], float]:
        nonlocal memo_drive
        dev, drv = set_parameters(start, drive, vals)
        if drv != memo_drive:  # a freed drive parameter moved: the old tips are of no use
            tips_memo.clear()
            memo_drive = drv
        speeds = {}
        # BLAS held to one thread: the motor's solves are small, a second thread only costs
        with blas_limited(1):
            for key in keys:
                if key not in tips_memo:
                    tips_memo[key] = motor_tips(dev, model, key[0], key[1], drv)
                point = motor_speed(dev, model, key[0], key[1], drv, tips=tips_memo[key])
                speeds[key] = point.speed
        return speeds

    def residuals(speeds: dict[tuple[float, str], float]) -> list[tuple[float, float, float]]:
        """(residual, fitted speed, what it is compared with) of each row."""
        out = []
        for f, m, meas, rel, tol in zip(
            data.frequency_hz, data.method, data.speed, data.relation, data.tolerance, strict=True
        ):
            sim = speeds[(float(f), str(m))]
            other = agreed_method(rel)
            if other is None:
                out.append((_residual(float(meas), sim, threshold, rel), sim, float(meas)))
                continue
            a = apply_threshold(sim, threshold)
            b = apply_threshold(speeds[(float(f), other)], threshold)
            gap = disagreement(a, b, float(tol), 0.0 if threshold is None else threshold)
            out.append((math.copysign(gap, a - b) if gap else 0.0, sim, b))
        return out

    best_seen: list[tuple[float, NDArray[np.float64]]] = []

    def cost(theta: NDArray[np.float64]) -> float:
        nonlocal count
        if count >= max_evaluations:
            raise _Exhausted
        count += 1
        try:
            sims = simulate_all(unpack(theta))
        except StickslipError:
            c = 1e9
        else:
            r = [
                math.sqrt(w) * res
                for (res, _, _), w in zip(residuals(sims), data.weight, strict=True)
            ]
            c = float(np.sum(np.square(r)))
        if progress is not None and count % 25 == 0:
            progress(f"evaluation {count}: cost {c:.4g}")
        if not best_seen or c < best_seen[0][0]:
            best_seen[:] = [(c, np.array(theta, dtype=float))]
        return c

    # Every point checked at the start values before any search (a request that cannot be
    # simulated, e.g. a point too long for the memory budget, is refused here, not scored as
    # a bad fit); an input beyond the amplifier limits is a legitimate bad score.
    try:
        simulate_all(initial)
    except InputLimitError:
        pass
    if progress is not None:
        progress(f"fitting {', '.join(free)} to {len(data)} points")

    # A global look first (a scrambled Sobol sample of the bounded parameter box, fixed seed so
    # the fit is reproducible), then Nelder-Mead from the best few points; never more than
    # max_evaluations evaluations in all (a small budget shrinks the global look first).
    theta0 = pack(initial)
    dim = len(names)
    n_sobol = min(n_global, max(0, max_evaluations // 2 - 1))
    # the first n_sobol points of the n_global sample: the same points as an unbounded fit's
    sample = scipy.stats.qmc.Sobol(dim, scramble=True, seed=20260613).random(max(n_global, 1))
    candidates = [theta0, *list(-3.0 + 6.0 * sample[:n_sobol])]
    try:
        scored = sorted(((cost(t), i) for i, t in enumerate(candidates)), key=lambda c: c[0])
        budget = max_evaluations - count
        for _, i in scored[:n_local]:
            if budget // n_local < 1:
                break
            t_start = candidates[i]
            simplex = t_start + np.vstack([np.zeros(dim), 0.5 * np.eye(dim)])
            scipy.optimize.minimize(
                cost,
                t_start,
                method="Nelder-Mead",
                options={
                    "maxfev": budget // n_local,
                    "xatol": 1e-3,
                    "fatol": 1e-7,
                    "initial_simplex": simplex,
                },
            )
    except _Exhausted:
        pass  # the budget is spent: keep the best point seen
    fitted = unpack(best_seen[0][1])
    device, drv = set_parameters(start, drive, fitted)
    final = residuals(simulate_all(fitted))
    # an agreement row's "measured" is the other method's fitted speed (as reported)
    points = tuple(
        {
            "frequency_hz": float(f),
            "method": m,
            "relation": rel,
            "measured": target,
            "fitted": apply_threshold(s, threshold),
            "fitted_raw": s,
            "residual": res,
        }
        for f, m, rel, (res, s, target) in zip(
            data.frequency_hz, data.method, data.relation, final, strict=True
        )
    )
    rms = float(np.sqrt(np.mean([float(p["residual"]) ** 2 for p in points])))  # type: ignore[arg-type]
    return CalibrationResult(
        device=device,
        drive=drv,
        initial=initial,
        fitted=fitted,
        points=points,
        rms_residual=rms,
        evaluations=count,
        elapsed_s=time.perf_counter() - t0,
        threshold=threshold,
    )


__all__ = [
    "AGREEMENT_TOLERANCE",
    "DEFAULT_FREE",
    "KINETIC_RATIO",
    "METHOD_NAMES",
    "CalibrationResult",
    "SpeedData",
    "agreed_method",
    "calibrate",
    "read_speeds",
    "speeds_csv",
    "write_speeds",
]
