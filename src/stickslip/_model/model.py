"""Continuous-time SISO actuator models kept as zeros, poles and gain.

The numbers of a model are written in a stated unit of the Laplace variable ``s`` (``"rad/s"``,
``"rad/ms"`` as in the paper's Table I, or ``"rad/us"``). Frequencies handed to the model are in Hz.
Time-domain objects derived from a model (state space, discretizations) are in seconds.

High-order polynomials are never formed: the state-space realization is a cascade of first- and
second-order sections, each written in the model's own ``s`` unit (so its entries stay of order
one) and rescaled to seconds by a scalar.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .._errors import ModelError
from .._summary import summary_repr

#: rad/s represented by one unit of ``s`` in each supported unit.
S_UNITS: dict[str, float] = {"rad/s": 1.0, "rad/ms": 1.0e3, "rad/us": 1.0e6}

_CONJ_RTOL = 1e-9


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a = np.array(a, copy=True)
    a.setflags(write=False)
    return a


def _sort_roots(roots: NDArray[np.complex128]) -> NDArray[np.complex128]:
    """Canonical order: by magnitude, then real part, conjugate pairs adjacent (+imag first)."""
    return np.array(
        sorted(roots, key=lambda r: (round(abs(r), 12), r.real, -r.imag)), dtype=complex
    )


def _check_conjugate(roots: NDArray[np.complex128], what: str) -> NDArray[np.complex128]:
    """Check that complex roots come in conjugate pairs and make the pairs exact."""
    out = roots.copy()
    used = np.zeros(len(roots), dtype=bool)
    for i, r in enumerate(roots):
        if used[i]:
            continue
        scale = max(abs(r), 1.0)
        if abs(r.imag) <= _CONJ_RTOL * scale:
            out[i] = r.real
            used[i] = True
            continue
        candidates = [
            j
            for j in range(len(roots))
            if not used[j] and j != i and abs(roots[j] - np.conj(r)) <= 1e-6 * scale
        ]
        if not candidates:
            raise ModelError(
                f"{what} {r:.6g} has no complex-conjugate partner; list both {r:.6g} and "
                f"{np.conj(r):.6g} so the model is real"
            )
        j = candidates[0]
        used[i] = used[j] = True
        mean = 0.5 * (r + np.conj(roots[j]))
        out[i], out[j] = mean, np.conj(mean)
    return out


@dataclass(frozen=True)
class StateSpace:
    """A continuous-time state-space realization ``x' = A x + B u, y = C x + D u``, time in s.

    ``b`` is a column (n, 1), ``c`` a row (1, n), ``d`` a scalar.
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: float

    @property
    def order(self) -> int:
        return int(self.a.shape[0])

    def __repr__(self) -> str:
        return summary_repr(self)


@dataclass(frozen=True)
class DiscreteModel:
    """Exact zero-order-hold discretization of an :class:`ActuatorModel`.

    ``x[k+1] = a x[k] + b u[k]``, ``y[k] = c x[k] + d u[k]``, sample interval ``dt_s``.
    Poles, zeros and gain are those of G(z); ``sos`` are second-order sections in the layout
    of :func:`scipy.signal.sosfilt`.
    """

    a: NDArray[np.float64]
    b: NDArray[np.float64]
    c: NDArray[np.float64]
    d: float
    dt_s: float
    zeros: NDArray[np.complex128]
    poles: NDArray[np.complex128]
    gain: float
    sos: NDArray[np.float64]

    @property
    def sample_rate_hz(self) -> float:
        return 1.0 / self.dt_s

    @property
    def is_minimum_phase(self) -> bool:
        """True when every zero of G(z) lies strictly inside the unit circle."""
        return bool(np.all(np.abs(self.zeros) < 1.0))

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """G(e^{j 2 pi f dt}) at frequencies in Hz."""
        z = np.exp(1j * 2 * np.pi * np.asarray(frequency_hz, dtype=float) * self.dt_s)
        return _eval_zpk(z, self.zeros, self.poles, self.gain)

    def to_scipy(self) -> scipy.signal.StateSpace:
        """As a discrete-time :class:`scipy.signal.StateSpace` (``dt = dt_s``).

        A state space rather than zeros/poles/gain: a relative degree of two or more puts
        zeros at infinity of G(z) that zeros/poles/gain would have to drop.
        """
        return scipy.signal.StateSpace(self.a, self.b, self.c, self.d, dt=self.dt_s)

    def to_control(self) -> Any:
        """As a discrete-time python-control ``StateSpace`` (``dt = dt_s``)."""
        from .._optional import import_control

        control = import_control("DiscreteModel.to_control()")

        return control.ss(self.a, self.b, self.c, self.d, self.dt_s)

    def __repr__(self) -> str:
        return summary_repr(self)


def _eval_zpk(
    s: NDArray[Any], zeros: NDArray[np.complex128], poles: NDArray[np.complex128], gain: float
) -> NDArray[np.complex128]:
    """gain * prod(s - z) / prod(s - p), as a product of (s - z_k)/(s - p_k) factors (zeros and
    poles paired by size), so that a high order neither overflows nor underflows."""
    s = np.asarray(s, dtype=complex)
    zs = zeros[np.argsort(np.abs(zeros), kind="stable")]
    ps = poles[np.argsort(np.abs(poles), kind="stable")]
    out = np.full_like(s, gain)
    for k in range(max(zs.size, ps.size)):
        if k < zs.size:
            out = out * (s - zs[k])
        if k < ps.size:
            out = out / (s - ps[k])
    return out


def invariant_zeros(
    a: ArrayLike, b: ArrayLike, c: ArrayLike, d: ArrayLike
) -> NDArray[np.complex128]:
    """Finite transmission zeros of a SISO state-space system (Rosenbrock pencil)."""
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    b = np.asarray(b, dtype=float).reshape(n, 1)
    c = np.asarray(c, dtype=float).reshape(1, n)
    d = np.asarray(d, dtype=float).reshape(1, 1)
    m = np.block([[a, b], [c, d]])
    nn = np.zeros_like(m)
    nn[:n, :n] = np.eye(n)
    alpha, beta = scipy.linalg.eig(m, nn, right=False, homogeneous_eigvals=True)
    scale = max(1.0, float(np.max(np.abs(m))))
    finite = np.abs(beta) > 1e-9 * np.abs(alpha) / scale
    zeros = alpha[finite] / beta[finite]
    # Infinite eigenvalues can show up as huge finite ones; drop anything absurdly large.
    zeros = zeros[np.abs(zeros) < 1e8 * scale]
    return _sort_roots(zeros)


#: The most poles a model may have (realization and inversion cost grow as the cube or worse).
MAX_ORDER = 100
#: Root magnitudes a model may have, in rad/s (0.16 uHz to 160 GHz); a zero may also be 0.
ROOT_RANGE_RAD_S = (1e-6, 1e12)
#: |G| a model may have at its poles' geometric-mean frequency, in output/input units.
GAIN_RANGE = (1e-30, 1e30)


def _check_scale(
    zeros: NDArray[np.complex128], poles: NDArray[np.complex128], gain: float, s_unit: str
) -> None:
    """Refuse numbers that overflow or underflow once scaled to rad/s and seconds."""
    scale = S_UNITS[s_unit]
    lo, hi = ROOT_RANGE_RAD_S
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        for kind, roots in (("pole", poles), ("zero", zeros)):
            mag = np.abs(roots) * scale
            bad = ~np.isfinite(mag) | (mag > hi) | ((mag < lo) & ((mag > 0) | (kind == "pole")))
            if np.any(bad):
                r = roots[bad][0]
                text = f"{r.real:.4g}" if r.imag == 0 else f"{r:.4g}"
                raise ModelError(
                    f"{kind} {text} {s_unit} is {abs(r) * scale:.3g} rad/s, outside the "
                    f"{lo:g}-{hi:g} rad/s stickslip handles; check the {kind}s and the s unit"
                )
        k = gain * scale ** float(poles.size - zeros.size)
        w = float(np.exp(np.mean(np.log(np.abs(poles)))))  # in units of s
        g = abs(_eval_zpk(np.array([1j * w]), zeros, poles, gain)[0])
    if not (math.isfinite(k) and k != 0.0):
        raise ModelError(
            f"gain {gain:.4g} in {s_unit} is {k:.3g} with s in rad/s: it overflows or vanishes; "
            "check the gain and the s unit"
        )
    if not (GAIN_RANGE[0] <= g <= GAIN_RANGE[1]):
        raise ModelError(
            f"the model's gain is {g:.3g} at {w * scale / (2 * np.pi):.4g} Hz, outside "
            f"{GAIN_RANGE[0]:g}-{GAIN_RANGE[1]:g}; check the gain (K, not the DC gain) and the "
            "units"
        )


def _check_realization(
    ss: StateSpace,
    zeros: NDArray[np.complex128],
    poles: NDArray[np.complex128],
    gain: float,
    s_scale: float,
) -> None:
    """Refuse a realization that does not reproduce the zeros/poles/gain response (it would be
    too ill-conditioned to simulate or invert)."""
    mags = np.abs(poles) * s_scale
    w = np.array([0.0, mags.min(), float(np.exp(np.mean(np.log(mags)))), mags.max()])
    want = _eval_zpk(1j * w / s_scale, zeros, poles, gain)
    n = ss.order
    with np.errstate(all="ignore"):
        try:
            got = np.array(
                [
                    (ss.c @ np.linalg.solve(1j * wk * np.eye(n) - ss.a, ss.b))[0, 0] + ss.d
                    for wk in w
                ]
            )
        except np.linalg.LinAlgError:
            got = np.full(w.size, np.nan)
        err = np.abs(got - want) / np.maximum(np.abs(want), 1e-300)
    if not np.all(np.isfinite(got)) or np.max(err) > 1e-6:
        k = int(np.nanargmax(np.where(np.isfinite(err), err, np.inf)))
        raise ModelError(
            "the model's state-space realization is ill-conditioned (it misses the zeros/poles "
            f"response by {err[k]:.2g} relative at {w[k] / (2 * np.pi):.4g} Hz); spread out "
            "nearly coincident poles and zeros or use a lower order"
        )


@dataclass(frozen=True, eq=False)
class ActuatorModel:
    """A stable, proper SISO continuous-time model ``G(s) = gain * prod(s - z) / prod(s - p)``.

    Parameters
    ----------
    zeros, poles:
        Roots in units of ``s_unit`` (complex roots in conjugate pairs).
    gain:
        The leading coefficient ``K`` in the same ``s`` unit (not the DC gain).
    s_unit:
        ``"rad/s"``, ``"rad/ms"`` or ``"rad/us"``: the unit in which roots and gain are written.
    input_unit, output_unit:
        Units of u and y, e.g. ``"V"`` and ``"um"``; the frequency response is in
        output_unit / input_unit.
    name:
        Free text shown in reports.
    """

    zeros: NDArray[np.complex128]
    poles: NDArray[np.complex128]
    gain: float
    s_unit: str = "rad/s"
    input_unit: str = "V"
    output_unit: str = "um"
    name: str = ""
    _ss: StateSpace = field(init=False, repr=False, compare=False)
    _modal: tuple[StateSpace, NDArray[np.float64]] | None = field(
        init=False, repr=False, compare=False
    )

    def __post_init__(self) -> None:
        if self.s_unit not in S_UNITS:
            raise ModelError(
                f"unknown s unit {self.s_unit!r}; use one of {', '.join(map(repr, S_UNITS))}"
            )
        zeros = np.atleast_1d(np.asarray(self.zeros, dtype=complex)).ravel()
        poles = np.atleast_1d(np.asarray(self.poles, dtype=complex)).ravel()
        if zeros.size and not np.all(np.isfinite(zeros)):
            raise ModelError("a zero is not finite; give every zero as a finite number")
        if not np.all(np.isfinite(poles)):
            raise ModelError("a pole is not finite; give every pole as a finite number")
        gain = float(np.real(self.gain))
        if not math.isfinite(gain) or gain == 0.0:
            raise ModelError(f"gain must be a finite non-zero number, got {self.gain!r}")
        if poles.size == 0:
            raise ModelError("the model has no poles; an actuator model needs at least one pole")
        if zeros.size > poles.size:
            raise ModelError(
                f"improper model: {zeros.size} zeros but only {poles.size} poles; "
                "a physical actuator model needs at least as many poles as zeros"
            )
        zeros = _sort_roots(_check_conjugate(zeros, "zero"))
        poles = _sort_roots(_check_conjugate(poles, "pole"))
        if np.any(poles.real >= 0):
            bad = poles[poles.real >= 0][0]
            raise ModelError(
                f"unstable model: pole {bad:.6g} {self.s_unit} is not in the left half plane; "
                "an actuator model must be stable (all poles with negative real part)"
            )
        if poles.size > MAX_ORDER:
            raise ModelError(
                f"the model has {poles.size} poles, more than the {MAX_ORDER} stickslip handles; "
                "use a model of lower order (e.g. stickslip fit --poles N with N <= "
                f"{MAX_ORDER})"
            )
        _check_scale(zeros, poles, gain, self.s_unit)
        object.__setattr__(self, "zeros", _readonly(zeros))
        object.__setattr__(self, "poles", _readonly(poles))
        object.__setattr__(self, "gain", gain)
        ss, sizes = _cascade_realization(zeros, poles, gain, S_UNITS[self.s_unit])
        _check_realization(ss, zeros, poles, gain, S_UNITS[self.s_unit])
        object.__setattr__(self, "_ss", ss)
        object.__setattr__(self, "_modal", _block_diagonalize(ss, sizes))

    # ------------------------------------------------------------------ basic facts
    @property
    def s_scale(self) -> float:
        """rad/s per unit of ``s`` (1000 for rad/ms)."""
        return S_UNITS[self.s_unit]

    @property
    def order(self) -> int:
        return int(self.poles.size)

    @property
    def relative_degree(self) -> int:
        return int(self.poles.size - self.zeros.size)

    @property
    def is_stable(self) -> bool:
        return bool(np.all(self.poles.real < 0))

    @property
    def is_minimum_phase(self) -> bool:
        """True when every zero lies strictly in the left half plane."""
        return bool(np.all(self.zeros.real < 0))

    @property
    def unit(self) -> str:
        """Unit of the frequency response, e.g. ``"um/V"``."""
        return f"{self.output_unit}/{self.input_unit}"

    @property
    def dc_gain(self) -> float:
        """G(0) in output_unit/input_unit."""
        return float(np.real(_eval_zpk(np.zeros(1), self.zeros, self.poles, self.gain)[0]))

    def poles_rad_s(self) -> NDArray[np.complex128]:
        return self.poles * self.s_scale

    def zeros_rad_s(self) -> NDArray[np.complex128]:
        return self.zeros * self.s_scale

    def gain_rad_s(self) -> float:
        """The leading coefficient when ``s`` is in rad/s."""
        return self.gain * self.s_scale**self.relative_degree

    def frequency_response(self, frequency_hz: ArrayLike) -> NDArray[np.complex128]:
        """Complex response G(j 2 pi f) at frequencies in Hz (output_unit/input_unit)."""
        f = np.asarray(frequency_hz, dtype=float)
        s = 1j * 2 * np.pi * f / self.s_scale
        return _eval_zpk(s, self.zeros, self.poles, self.gain)

    def resonances(self) -> list[tuple[float, float]]:
        """(natural frequency in Hz, damping ratio) of each complex pole pair."""
        out = []
        for p in self.poles_rad_s():
            if p.imag > 0:
                wn = abs(p)
                out.append((wn / (2 * np.pi), -p.real / wn))
        return out

    def internal_time_constant_s(self) -> float:
        """Slowest decay time of the internal dynamics (zeros), in s; 0 without zeros."""
        if self.zeros.size == 0:
            return 0.0
        return float(1.0 / np.min(np.abs(self.zeros_rad_s().real)))

    def settling_time_s(self, tolerance: float = 1e-9) -> float:
        """Time for the slowest pole's transient to fall to ``tolerance`` of its start, in s."""
        return float(np.log(1.0 / tolerance) / np.min(np.abs(self.poles_rad_s().real)))

    # ------------------------------------------------------------------ realizations
    def state_space(self) -> StateSpace:
        """A minimal real state-space realization (cascade of sections), time in seconds."""
        return self._ss

    def modal_state_space(self) -> tuple[StateSpace, NDArray[np.float64]] | None:
        """The realization made block diagonal (one block per section), and the transform.

        Returns ``(ss_modal, t)`` with ``x_modal = t @ x`` for the states of
        :meth:`state_space`, or None when the sections' poles are too close for a
        well-conditioned transform (then use the cascade as it is).
        """
        return self._modal

    def discretize(self, sample_rate_hz: float) -> DiscreteModel:
        """Exact zero-order-hold discretization at ``sample_rate_hz``.

        The discrete poles are exp(p dt); the zeros are the transmission zeros of the
        discretized state space. For relative degree >= 2 some of them (sampling zeros) lie
        on or outside the unit circle, so ``1/G(z)`` must not be used as an inverse.
        """
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise ModelError(f"sample rate must be a positive number of Hz, got {sample_rate_hz}")
        dt = 1.0 / sample_rate_hz
        ss = self._ss
        n = ss.order
        # a sample of more than 1e12 of the fastest pole's time constants overflows the
        # exponential's scaling and squaring
        fastest = float(np.max(np.abs(self.poles_rad_s())))
        if not fastest * dt <= 1e12:
            raise ModelError(
                f"sample rate {sample_rate_hz:g} Hz is too low to discretize this model; raise "
                f"it to at least {fastest / 1e12:.3g} Hz"
            )
        m = np.zeros((n + 1, n + 1))
        m[:n, :n] = ss.a * dt
        m[:n, n:] = ss.b * dt
        with np.errstate(all="ignore"):
            e = scipy.linalg.expm(m)
        if not np.all(np.isfinite(e)):
            raise ModelError(
                f"sample rate {sample_rate_hz:g} Hz is too low to discretize this model; raise it"
            )
        ad, bd = e[:n, :n], e[:n, n:]
        poles = _sort_roots(np.exp(self.poles_rad_s() * dt))
        zeros = invariant_zeros(ad, bd, ss.c, ss.d)
        zeros = _sort_roots(_check_conjugate(zeros, "discrete zero"))
        # ZOH preserves the DC gain: G(z=1) = G(0).
        shape = _eval_zpk(np.ones(1), zeros, poles, 1.0)[0].real
        gain = self.dc_gain / shape if shape != 0 else float(ss.d)
        sos = _discrete_sos(zeros, poles, gain)
        return DiscreteModel(
            a=_readonly(ad),
            b=_readonly(bd),
            c=_readonly(ss.c),
            d=ss.d,
            dt_s=dt,
            zeros=_readonly(zeros),
            poles=_readonly(poles),
            gain=float(gain),
            sos=_readonly(sos),
        )

    # ------------------------------------------------------------------ derived models
    def with_s_unit(self, s_unit: str) -> ActuatorModel:
        """The same model with its numbers written in another ``s`` unit."""
        if s_unit not in S_UNITS:
            raise ModelError(f"unknown s unit {s_unit!r}; use one of {', '.join(S_UNITS)}")
        r = self.s_scale / S_UNITS[s_unit]
        return ActuatorModel(
            self.zeros * r,
            self.poles * r,
            self.gain * r**self.relative_degree,
            s_unit=s_unit,
            input_unit=self.input_unit,
            output_unit=self.output_unit,
            name=self.name,
        )

    def without(
        self,
        *,
        zeros: Sequence[complex] = (),
        poles: Sequence[complex] = (),
        keep_dc_gain: bool = True,
        name: str | None = None,
    ) -> ActuatorModel:
        """The model with the given zeros and poles removed (e.g. the lower-order model).

        With ``keep_dc_gain`` the gain is adjusted so that the DC gain is unchanged.
        """
        new_z = list(self.zeros)
        new_p = list(self.poles)
        for root, pool, what in [(z, new_z, "zero") for z in zeros] + [
            (p, new_p, "pole") for p in poles
        ]:
            if not pool:
                raise ModelError(f"cannot remove {what} {root}: none left")
            dist = [abs(r - root) for r in pool]
            i = int(np.argmin(dist))
            if dist[i] > 1e-6 * max(1.0, abs(root)):
                raise ModelError(f"the model has no {what} at {root} {self.s_unit}")
            pool.pop(i)
        m = ActuatorModel(
            np.array(new_z, dtype=complex),
            np.array(new_p, dtype=complex),
            self.gain,
            s_unit=self.s_unit,
            input_unit=self.input_unit,
            output_unit=self.output_unit,
            name=self.name if name is None else name,
        )
        if keep_dc_gain:
            m = ActuatorModel(
                m.zeros,
                m.poles,
                m.gain * self.dc_gain / m.dc_gain,
                s_unit=m.s_unit,
                input_unit=m.input_unit,
                output_unit=m.output_unit,
                name=m.name,
            )
        return m

    def perturbed(
        self,
        *,
        frequency_scale: float = 1.0,
        damping_scale: float = 1.0,
        gain_scale: float = 1.0,
        name: str | None = None,
    ) -> ActuatorModel:
        """A model error: every pole and zero moved to ``frequency_scale`` times its frequency,
        the damping of each complex pair scaled by ``damping_scale``, the DC gain by
        ``gain_scale`` (for robustness sweeps and Monte Carlo studies)."""
        for label, v in (
            ("frequency_scale", frequency_scale),
            ("damping_scale", damping_scale),
            ("gain_scale", gain_scale),
        ):
            if not (math.isfinite(v) and 1e-6 <= v <= 1e6):
                raise ModelError(f"{label} must be a positive factor in 1e-6..1e6, got {v!r}")

        def move(roots: NDArray[np.complex128]) -> NDArray[np.complex128]:
            wn = np.abs(roots) * frequency_scale
            zeta = np.where(
                roots.imag != 0,
                -roots.real / np.maximum(np.abs(roots), 1e-300),
                np.sign(-roots.real),
            )
            zeta = np.where(roots.imag != 0, np.clip(zeta * damping_scale, -0.999, 0.999), zeta)
            im = np.sign(roots.imag) * wn * np.sqrt(np.maximum(1 - zeta**2, 0.0))
            re = np.where(roots.imag != 0, -zeta * wn, roots.real * frequency_scale)
            return np.asarray(re + 1j * np.where(roots.imag != 0, im, 0.0))

        m = ActuatorModel(
            move(self.zeros),
            move(self.poles),
            1.0,
            s_unit=self.s_unit,
            input_unit=self.input_unit,
            output_unit=self.output_unit,
            name=self.name if name is None else name,
        )
        return ActuatorModel(
            m.zeros,
            m.poles,
            gain_scale * self.dc_gain / m.dc_gain,
            s_unit=self.s_unit,
            input_unit=self.input_unit,
            output_unit=self.output_unit,
            name=m.name,
        )

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_zpk(
        cls,
        zeros: ArrayLike,
        poles: ArrayLike,
        gain: float,
        *,
        s_unit: str = "rad/s",
        input_unit: str = "V",
        output_unit: str = "um",
        name: str = "",
    ) -> ActuatorModel:
        return cls(
            np.asarray(zeros, dtype=complex),
            np.asarray(poles, dtype=complex),
            gain,
            s_unit=s_unit,
            input_unit=input_unit,
            output_unit=output_unit,
            name=name,
        )

    @classmethod
    def from_state_space(
        cls,
        a: ArrayLike,
        b: ArrayLike,
        c: ArrayLike,
        d: float = 0.0,
        *,
        s_unit: str = "rad/s",
        input_unit: str = "V",
        output_unit: str = "um",
        name: str = "",
    ) -> ActuatorModel:
        """From matrices whose time unit matches ``s_unit`` (ms for ``"rad/ms"``).

        The realization must be minimal (controllable and observable); the zeros are the
        transmission zeros and the gain is matched to the realization's frequency response.
        """
        a = np.atleast_2d(np.asarray(a, dtype=float))
        n = a.shape[0]
        if a.shape != (n, n):
            raise ModelError(f"A must be square, got shape {a.shape}")
        try:
            b = np.asarray(b, dtype=float).reshape(n, 1)
            c = np.asarray(c, dtype=float).reshape(1, n)
        except ValueError as exc:
            raise ModelError(
                f"B must have {n} rows and C {n} columns to match A ({n}x{n}); "
                "only single-input single-output models are supported"
            ) from exc
        d = float(np.asarray(d, dtype=float).reshape(()))
        poles = np.linalg.eigvals(a)
        zeros = invariant_zeros(a, b, c, d)
        # Gain: match C (sI - A)^-1 B + D at a few points away from the roots.
        scale = float(np.max(np.abs(poles))) if poles.size else 1.0
        pts = 1j * scale * np.array([0.731, 1.37, 2.91]) + 0.1 * scale
        ratios = []
        for s0 in pts:
            h = (c @ np.linalg.solve(s0 * np.eye(n) - a, b))[0, 0] + d
            ratios.append(h / _eval_zpk(np.array([s0]), zeros, poles, 1.0)[0])
        k = np.median(np.real(ratios))
        return cls(
            zeros,
            poles,
            k,
            s_unit=s_unit,
            input_unit=input_unit,
            output_unit=output_unit,
            name=name,
        )

    @classmethod
    def from_scipy(
        cls, system: Any, *, input_unit: str = "V", output_unit: str = "um", name: str = ""
    ) -> ActuatorModel:
        """From a continuous-time :mod:`scipy.signal` LTI object (s in rad/s).

        A python-control system is accepted too (it is passed to :meth:`from_control`).
        """
        units = dict(input_unit=input_unit, output_unit=output_unit, name=name)
        if _is_control(system):
            return cls.from_control(system, **units)
        if not isinstance(system, scipy.signal.lti | scipy.signal.dlti):
            raise ModelError(
                f"expected a scipy.signal LTI system, got {type(system).__name__}; give a "
                "scipy.signal.lti, ZerosPolesGain, TransferFunction or StateSpace"
            )
        if getattr(system, "dt", None) is not None:
            raise ModelError(
                "the scipy system is discrete-time (dt = "
                f"{system.dt!r}); give a continuous-time system"
            )
        if isinstance(system, scipy.signal.StateSpace):
            b, c = np.atleast_2d(system.B), np.atleast_2d(system.C)
            if b.shape[1] != 1 or c.shape[0] != 1:
                raise ModelError(
                    f"the scipy system has {b.shape[1]} inputs and {c.shape[0]} outputs; only "
                    "single-input single-output models are supported"
                )
            return cls.from_state_space(system.A, system.B, system.C, system.D, **units)
        zpk = system.to_zpk()
        return cls.from_zpk(zpk.zeros, zpk.poles, zpk.gain, s_unit="rad/s", **units)

    @classmethod
    def from_control(
        cls, system: Any, *, input_unit: str = "V", output_unit: str = "um", name: str = ""
    ) -> ActuatorModel:
        """From a continuous-time python-control system (s in rad/s).

        A :mod:`scipy.signal` LTI object is accepted too (it is passed to :meth:`from_scipy`).
        """
        units = dict(input_unit=input_unit, output_unit=output_unit, name=name)
        if not _is_control(system):
            if isinstance(system, scipy.signal.lti | scipy.signal.dlti):
                return cls.from_scipy(system, **units)
            raise ModelError(
                f"expected a python-control system, got {type(system).__name__}; give a "
                "control.TransferFunction or control.StateSpace"
            )
        import control

        dt = getattr(system, "dt", 0)
        if dt not in (0, None):
            raise ModelError(
                f"the python-control system is discrete-time (dt = {dt!r}); give a "
                "continuous-time system"
            )
        if system.ninputs != 1 or system.noutputs != 1:
            raise ModelError(
                f"the python-control system has {system.ninputs} inputs and {system.noutputs} "
                "outputs; only single-input single-output models are supported"
            )
        if isinstance(system, control.StateSpace):
            return cls.from_state_space(system.A, system.B, system.C, system.D, **units)
        num = np.atleast_1d(np.squeeze(system.num[0][0]))
        den = np.atleast_1d(np.squeeze(system.den[0][0]))
        num = np.trim_zeros(num, "f")
        if num.size == 0:
            raise ModelError("the python-control system is zero; give a model with a gain")
        zeros = np.roots(num) if num.size > 1 else np.array([], dtype=complex)
        poles = np.roots(den)
        return cls.from_zpk(zeros, poles, num[0] / den[0], s_unit="rad/s", **units)

    def to_scipy(self) -> scipy.signal.ZerosPolesGain:
        """As :class:`scipy.signal.ZerosPolesGain` with s in rad/s."""
        return scipy.signal.ZerosPolesGain(
            self.zeros_rad_s(), self.poles_rad_s(), self.gain_rad_s()
        )

    def to_control(self) -> Any:
        """As a python-control ``StateSpace`` (rad/s, seconds) built from the cascade realization.

        A state space is returned rather than a transfer function so that no high-order
        polynomial is formed.
        """
        from .._optional import import_control

        control = import_control("ActuatorModel.to_control()")
        ss = self._ss
        return control.ss(ss.a, ss.b, ss.c, ss.d)

    def __repr__(self) -> str:
        return (
            f"ActuatorModel(zeros={np.round(self.zeros, 6).tolist()}, "
            f"poles={np.round(self.poles, 6).tolist()}, gain={self.gain:.6g}, "
            f"s_unit={self.s_unit!r}, unit={self.unit!r}, name={self.name!r})"
        )


def _is_control(system: Any) -> bool:
    return type(system).__module__.split(".")[0] == "control"


def as_model(system: Any, *, input_unit: str = "V", output_unit: str = "um") -> ActuatorModel:
    """The :class:`ActuatorModel` of anything a user may pass as a model.

    Accepts an :class:`ActuatorModel` (returned as it is), a python-control
    ``TransferFunction``/``StateSpace`` or a :mod:`scipy.signal` ``lti``
    (``ZerosPolesGain``, ``TransferFunction``, ``StateSpace``), continuous-time and single-input
    single-output, with s in rad/s and the given units. Anything else, a discrete-time or a
    MIMO system is refused in one line.
    """
    if isinstance(system, ActuatorModel):
        return system
    if _is_control(system):
        return ActuatorModel.from_control(system, input_unit=input_unit, output_unit=output_unit)
    if type(system).__module__.split(".")[0] == "scipy":
        return ActuatorModel.from_scipy(system, input_unit=input_unit, output_unit=output_unit)
    raise ModelError(
        f"expected an actuator model, got {type(system).__name__}; give a stickslip "
        "ActuatorModel, a python-control TransferFunction/StateSpace or a scipy.signal lti"
    )


def _discrete_sos(
    zeros: NDArray[np.complex128], poles: NDArray[np.complex128], gain: float
) -> NDArray[np.float64]:
    """Second-order sections of k prod(z - zi) / prod(z - pi) with fewer zeros than poles.

    :func:`scipy.signal.zpk2sos` adds the missing zeros at the origin, which multiplies the
    response by z**(np - nz); each added origin zero is turned back into a one-sample delay.
    """
    missing = poles.size - zeros.size
    padded = np.concatenate([zeros, np.zeros(missing)])
    sos = scipy.signal.zpk2sos(padded, poles, gain)
    for _ in range(missing):
        for row in sos:
            if row[2] == 0.0 and row[0] != 0.0:
                row[:3] = [0.0, row[0], row[1]]
                break
        else:  # pragma: no cover - zpk2sos always keeps an origin zero as an exact 0
            raise ModelError("could not build second-order sections for this model")
    return np.asarray(sos)


# ---------------------------------------------------------------------- realization helpers
def _group(roots: NDArray[np.complex128]) -> list[list[complex]]:
    """Split roots into conjugate pairs and single reals (reals listed last, in order)."""
    pairs = [[r, np.conj(r)] for r in roots if r.imag > 0]
    reals = [complex(r.real) for r in roots if r.imag == 0]
    return [*pairs, *([x] for x in reals)]


def _sections(
    zeros: NDArray[np.complex128], poles: NDArray[np.complex128]
) -> list[tuple[list[complex], list[complex]]]:
    """Pair poles into sections of order <= 2 and give each at most as many zeros as poles."""
    pole_groups = _group(poles)
    # Merge single real poles two by two into second-order sections.
    merged: list[list[complex]] = [g for g in pole_groups if len(g) == 2]
    reals = [g[0] for g in pole_groups if len(g) == 1]
    for i in range(0, len(reals) - 1, 2):
        merged.append([reals[i], reals[i + 1]])
    if len(reals) % 2:
        merged.append([reals[-1]])
    sections: list[tuple[list[complex], list[complex]]] = [([], g) for g in merged]
    zero_groups = _group(zeros)
    # Split real zeros into singles so they can fill any remaining capacity.
    singles = [g for g in zero_groups if len(g) == 1]
    pairs = [g for g in zero_groups if len(g) == 2]
    for g in pairs + singles:
        target = abs(g[0])
        best, best_d = -1, np.inf
        for i, (zs, ps) in enumerate(sections):
            if len(zs) + len(g) <= len(ps):
                dist = abs(np.log(max(target, 1e-300)) - np.log(max(abs(ps[0]), 1e-300)))
                if dist < best_d:
                    best, best_d = i, dist
        if best < 0:  # pragma: no cover - cannot happen for proper models
            raise ModelError("could not distribute the zeros over the sections")
        sections[best][0].extend(g)
    return sections


def _section_ss(
    zs: list[complex], ps: list[complex]
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], float]:
    """Balanced real realization of g * prod(s - z)/prod(s - p) for one section (order <= 2).

    The section is scaled by g so that its gain at its natural frequency is one, and the state
    is scaled so that its size is that of the section's output; the overall gain is put back by
    the caller. This keeps every entry of a cascade of order-one size relative to the poles,
    whatever the unit of s.
    """
    num = np.real(np.poly(zs)) if zs else np.array([1.0])
    den = np.real(np.poly(ps))
    if len(ps) == 1:
        a0 = den[1]
        bb = np.pad(num, (2 - len(num), 0))  # b1 s + b0
        d = bb[0]
        a = np.array([[-a0]])
        b = np.array([[a0]])
        c = np.array([[(bb[1] - d * a0) / a0]])
        w0 = abs(a0)
    else:
        a1, a0 = den[1], den[2]
        bb = np.pad(num, (3 - len(num), 0))  # b2 s^2 + b1 s + b0
        d = bb[0]
        c1 = bb[1] - d * a1
        c0 = bb[2] - d * a0
        w0 = math.sqrt(a0)  # a0 = p1 p2 > 0 for stable real pairs and complex pairs
        a = np.array([[0.0, w0], [-w0, -a1]])
        b = np.array([[0.0], [w0]])
        c = np.array([[c0 / w0**2, c1 / w0]])
    h = abs(
        _eval_zpk(
            np.array([1j * w0]), np.array(zs, dtype=complex), np.array(ps, dtype=complex), 1.0
        )[0]
    )
    g = 1.0 / h if h > 0 else 1.0
    return a, b, c * g, float(d * g)


def _section_gain(zs: list[complex], ps: list[complex]) -> float:
    """The factor g that :func:`_section_ss` applied to the section."""
    w0 = abs(ps[0]) if len(ps) == 1 else math.sqrt(abs(ps[0] * ps[1]))
    h = abs(
        _eval_zpk(
            np.array([1j * w0]), np.array(zs, dtype=complex), np.array(ps, dtype=complex), 1.0
        )[0]
    )
    return 1.0 / h if h > 0 else 1.0


def _block_diagonalize(
    ss: StateSpace, sizes: list[int], max_condition: float = 1e6
) -> tuple[StateSpace, NDArray[np.float64]] | None:
    """Block-diagonalize a block lower-triangular A by Sylvester equations, section by section.

    With T = [[I, 0], [X, I]] and A22 X - X A11 = A21 the first block decouples; recurse on
    the rest. Returns None when the transform would be ill-conditioned (close poles).
    """
    try:
        return _block_diagonalize_unchecked(ss, sizes, max_condition)
    except (np.linalg.LinAlgError, scipy.linalg.LinAlgError):
        return None  # sections share a pole (singular Sylvester equation): keep the cascade


def _block_diagonalize_unchecked(
    ss: StateSpace, sizes: list[int], max_condition: float
) -> tuple[StateSpace, NDArray[np.float64]] | None:
    n = ss.order
    t = np.eye(n)
    a = np.array(ss.a, dtype=float)
    start = 0
    for size in sizes[:-1]:
        s1 = slice(start, start + size)
        s2 = slice(start + size, n)
        x = scipy.linalg.solve_sylvester(a[s2, s2], -a[s1, s1], a[s2, s1])
        step = np.eye(n)
        step[s2, s1] = x
        t = step @ t
        a = step @ a @ np.linalg.inv(step)
        a[s2, s1] = 0.0
        a[s1, s2] = 0.0
        start += size
    t_inv = np.linalg.inv(t)
    if not np.all(np.isfinite(t)) or np.linalg.cond(t) > max_condition:
        return None
    modal = StateSpace(a=_readonly(a), b=_readonly(t @ ss.b), c=_readonly(ss.c @ t_inv), d=ss.d)
    return modal, _readonly(t)


def _cascade_realization(
    zeros: NDArray[np.complex128], poles: NDArray[np.complex128], gain: float, s_scale: float
) -> tuple[StateSpace, list[int]]:
    sections = _sections(zeros, poles)
    # what is left of the gain after each section's normalization, spread evenly
    rest = gain / math.prod(_section_gain(zs, ps) for zs, ps in sections)
    share = abs(rest) ** (1.0 / len(sections))
    a = np.zeros((0, 0))
    b = np.zeros((0, 1))
    c = np.zeros((1, 0))
    d = 1.0
    for i, (zs, ps) in enumerate(sections):
        a2, b2, c2, d2 = _section_ss(zs, ps)
        k = share * (np.sign(rest) if i == len(sections) - 1 else 1.0)
        c2, d2 = c2 * k, d2 * k
        n1, n2 = a.shape[0], a2.shape[0]
        a_new = np.zeros((n1 + n2, n1 + n2))
        a_new[:n1, :n1] = a
        a_new[n1:, :n1] = b2 @ c
        a_new[n1:, n1:] = a2
        b = np.vstack([b, b2 * d])
        c = np.hstack([d2 * c, c2])
        d = d2 * d
        a = a_new
    # Time in seconds: x' = s_scale * (A x + B u) when A, B are written per unit of s.
    ss = StateSpace(
        a=_readonly(a * s_scale),
        b=_readonly(b * s_scale),
        c=_readonly(c),
        d=float(d),
    )
    return ss, [len(ps) for _, ps in sections]


__all__ = [
    "GAIN_RANGE",
    "MAX_ORDER",
    "ROOT_RANGE_RAD_S",
    "S_UNITS",
    "ActuatorModel",
    "DiscreteModel",
    "StateSpace",
    "as_model",
    "invariant_zeros",
]
