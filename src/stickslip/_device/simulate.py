"""Stick-slip device simulator: a body driven through friction by imposed actuator-tip motion.

Two devices are modelled:

* :class:`RotaryDisk` -- the paper's device (Section II-A, Fig. 2): a glass disk resting on
  steel balls carried by ``n_actuators`` piezo actuators at equal angles (three at 120°), all
  driven with the same voltage. Actuator tip ``i`` moves tangentially by ``x_tip,i(t)`` (m) at
  the contact radius ``R`` (m). With disk angle ``theta`` (rad) and rotational inertia ``J``
  (kg·m²)::

      J theta'' = R * sum_i F_i,      v_rel,i = R theta' - x_tip,i'(t),

  where ``F_i`` is the friction force on the disk at contact ``i`` (opposing ``v_rel,i``). The
  static normal force per contact is ``N0_i = (m g + preload_n) / n_actuators`` with
  ``g = 9.81 m/s²``; ``normal_force_n`` gives a varying ``N_i(t)`` instead (the benders' tips
  also move vertically: ``N_i = max(0, N0_i + m_i z_i''(t))``, see
  :class:`~stickslip.VerticalCoupling`), which scales both friction levels of every scheme.
* :class:`LinearSlider` -- a mass ``m`` (kg) on one or more actuators: ``m x'' = sum_i F_i``
  with ``v_rel,i = x' - x_tip,i'(t)``.

Internally both are the same problem in *contact coordinates*: ``s = R theta`` (or ``s = x``),
an effective mass ``m_eff = J / R²`` (or ``m``), and ``m_eff s'' = sum_i F_i``.

Actuator coupling: the reaction of friction on the actuators is neglected, as in the paper;
the tip motion is an imposed input (kinematic drive). A compliant actuator would add its own
states driven by ``-F_i``; the place where that coupling would enter is marked
``COUPLING`` in the kernels (:mod:`.coulomb`, :mod:`.lugre`: the tip velocity used in each
contact law).

Numerical schemes (``scheme`` argument of :func:`simulate_device`): ``"event"`` and
``"timestep"`` for Coulomb friction (:mod:`.coulomb`), ``"sdirk2"`` and ``"expmid"`` for LuGre
(:mod:`.lugre`); each module's docstring describes its schemes.

Everything inside the time loop is compiled with numba and allocation-free. Identical actuators
are lumped into one contact carrying the totals.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._errors import StickslipError
from .arguments import BodyConstants, Record, Start, Tips
from .bodies import BODIES, Body
from .checks import count, positive
from .coulomb import CoulombLaw, StepWork, coulomb_event_kernel, coulomb_step_kernel
from .friction import FRICTION_LAWS, Coulomb, FrictionModel, LuGre
from .lugre import (
    ExpmidWork,
    LuGreLaw,
    SdirkWork,
    expmid_kernel,
    expmid_kernel_single,
    expmid_substeps,
    sdirk2_kernel,
)
from .numerics import times_and_body_units
from .result import DeviceResult, cycle_metrics, frozen

__all__ = ["prepare_event_scheme", "simulate_device"]

_LUGRE_MIN_NORMAL = 1e-6  # LuGre: the normal force kept at lift-off, relative to the static load


def _as_tips(a: ArrayLike, name: str, n_act: int) -> NDArray[np.float64]:
    """The tip samples as a C-contiguous ``(rows, n_samples)`` array (NaN/inf not checked:
    :func:`_check_finite`)."""
    arr = np.asarray(a, dtype=np.float64)
    if arr.ndim == 1:
        arr = arr[None, :]
    elif arr.ndim != 2 or arr.shape[0] != n_act:
        raise StickslipError(
            f"{name} has shape {arr.shape}; give (n_samples,) or (n_actuators={n_act}, n_samples)"
        )
    if arr.shape[1] < 2:
        raise StickslipError(f"{name} has {arr.shape[1]} samples; give at least 2")
    return np.ascontiguousarray(arr)


def _check_finite(arr: NDArray[np.float64], name: str) -> None:
    if not np.isfinite(arr).all():
        raise _not_finite(name)


def _not_finite(name: str) -> StickslipError:
    return StickslipError(f"{name} contains NaN or inf; pass finite tip samples")


def simulate_device(
    device: Body,
    tip_position_m: ArrayLike,
    tip_velocity_m_per_s: ArrayLike,
    sample_rate_hz: float,
    *,
    friction: FrictionModel = Coulomb(),  # noqa: B008 (frozen, immutable default)
    substeps: int | None = None,
    period_s: float | None = None,
    initial_position: float = 0.0,
    initial_velocity: float = 0.0,
    scheme: str = "auto",
    normal_force_n: ArrayLike | None = None,
) -> DeviceResult:
    """Simulate the body of a stick-slip device driven by sampled actuator-tip motion.

    Parameters
    ----------
    device
        a :class:`RotaryDisk` or :class:`LinearSlider`.
    tip_position_m
        tangential tip displacement (m), shape ``(n_samples,)`` (all actuators
        identical) or ``(n_actuators, n_samples)``.
    tip_velocity_m_per_s
        tip velocity (m/s), same shape. Between samples the tip motion is
        the cubic Hermite interpolant of position and velocity.
    sample_rate_hz
        tip sample rate (Hz); samples are at ``k / sample_rate_hz``.
    friction
        :class:`~stickslip.Coulomb` (default) or
        :class:`~stickslip.LuGre`, same law at every contact.
    substeps
        integration substeps per sample interval. Ignored by the exact ``"event"``
        scheme; default 16 for ``"timestep"`` (first order: on the paper device with one
        actuator 5 % off resonance, 60-200 Hz in 10 Hz steps, the settled speed is within
        about 0.3 % of a 256-substep run, against about 1 % with 4 substeps, whose coarser
        stick decisions also left the periodic-orbit map with steps that flagged two points
        unsettled) and 2 for
        ``"sdirk2"`` (second order; at 100 kHz tip samples this resolves the bristle
        dynamics of the defaults).
        For ``"expmid"`` (second order) the default resolves the contact resonance and
        damping (1 at 100 kHz for the default LuGre on the paper-like disk) and it is a
        base count that the scheme refines where a relative velocity sweeps quickly
        through the Stribeck range.
    period_s
        drive period (s); enables ``cycle_step``, ``cycle_back_slip`` and
        :meth:`DeviceResult.mean_speed`.
    initial_position
        body position at t = 0 (rad or m).
    initial_velocity
        body velocity at t = 0 (rad/s or m/s). Coulomb: the body starts stuck
        if this equals the tip velocity (and the tip acceleration is within the stick
        limit). LuGre: the bristles start undeflected (z = 0) if the body moves with the tip,
        otherwise in steady sliding (``z = sign(v_rel) g(v_rel) / sigma0``).
    scheme
        ``"auto"`` (``"event"`` for Coulomb with identical tips, ``"timestep"`` for
        Coulomb with differing tips, ``"expmid"`` for LuGre), one of those names, or
        ``"sdirk2"`` (LuGre, L-stable SDIRK; slower than ``"expmid"``).
    normal_force_n
        the normal force at each contact (N) at the tip samples, same shape as the tips;
        None (default): the static load ``device.normal_force_n / n_actuators`` at every
        contact. Between samples it is linear in time; negative values are a lift-off: the
        force used is ``max(0, N_i(t))`` (the ``"event"`` scheme locates its zero crossings
        exactly; LuGre keeps at least 1e-6 of the static load, its ``g(v)`` must stay
        positive). Both friction levels scale with it (``mu_s N_i(t)``, ``mu_k N_i(t)``);
        the viscous term and LuGre's bristle stiffness and damping do not.

    Returns
    -------
    DeviceResult
        The body's motion. The reaction of friction on the actuators is neglected: the tip
        motion is an imposed input.

    Examples
    --------
    A disk carried by tips moving at a constant 1 mm/s sticks to them: 10 ms turn it by
    10 um / 20 mm = 0.5 mrad.

    >>> import numpy as np
    >>> import stickslip as ss
    >>> disk = ss.RotaryDisk(inertia_kg_m2=2.5e-5, contact_radius_m=0.02, mass_kg=0.034)
    >>> t = np.arange(1001) / 100_000.0
    >>> res = ss.simulate_device(disk, 1e-3 * t, np.full_like(t, 1e-3), 100_000.0,
    ...                          initial_velocity=0.05)
    >>> f"{res.position[-1]:.6f} {res.position_unit}", bool(res.stick.all())
    ('0.000500 rad', True)
    """
    if not isinstance(device, tuple(BODIES.values())):
        names = " or ".join(cls.__name__ for cls in BODIES.values())
        raise StickslipError(f"device must be a {names}, got {type(device).__name__}")
    if not isinstance(friction, tuple(FRICTION_LAWS.values())):
        names = " or ".join(f"{cls.__name__}(...)" for cls in FRICTION_LAWS.values())
        raise StickslipError(f"friction must be {names}, got {type(friction).__name__}")
    n_act = device.n_actuators
    p = _as_tips(tip_position_m, "tip_position_m", n_act)
    vt = _as_tips(tip_velocity_m_per_s, "tip_velocity_m_per_s", n_act)
    if p.shape != vt.shape:
        raise StickslipError(
            f"tip_position_m {p.shape} and tip_velocity_m_per_s {vt.shape} differ in shape; "
            "give both the same shape"
        )
    nf = None
    if normal_force_n is not None:
        nf = _as_tips(normal_force_n, "normal_force_n", n_act)
        if nf.shape != p.shape:
            raise StickslipError(
                f"normal_force_n has shape {nf.shape}, the tips {p.shape}; give it the tips' shape"
            )
        if not np.isfinite(nf).all():
            raise StickslipError("normal_force_n contains NaN or inf; pass finite forces in N")
    identical = p.shape[0] == 1 or (
        bool(np.all(p == p[:1]))
        and bool(np.all(vt == vt[:1]))
        and (nf is None or bool(np.all(nf == nf[:1])))
    )
    # NaN/inf in the tips: refused here, before any other argument, except on the path of the
    # single-contact "expmid" kernel, which checks them in its last pass (one pass less over
    # the record; it stops integrating where the state turns NaN, and the error is the same)
    checked_by_kernel = isinstance(friction, LuGre) and scheme in ("auto", "expmid") and identical
    if not checked_by_kernel:
        _check_finite(p, "tip_position_m")
        _check_finite(vt, "tip_velocity_m_per_s")
    rate_hz = positive("sample_rate_hz", sample_rate_hz, "give the tip sample rate in Hz")
    if period_s is not None:
        period_s = positive("period_s", period_s, "give the drive period in seconds or None")
    for name, val in (
        ("initial_position", initial_position),
        ("initial_velocity", initial_velocity),
    ):
        if not math.isfinite(float(val)):
            raise StickslipError(f"{name} must be finite, got {val!r}")
    valid = ("auto", "event", "timestep", "sdirk2", "expmid")
    if scheme not in valid:
        raise StickslipError(f"scheme={scheme!r} is unknown; use one of {valid}")
    if scheme == "auto":
        if isinstance(friction, LuGre):
            scheme = "expmid"
        else:
            scheme = "event" if identical else "timestep"
    if scheme in ("sdirk2", "expmid") and not isinstance(friction, LuGre):
        raise StickslipError(f"scheme={scheme!r} is for LuGre friction; use 'event' or 'timestep'")
    if scheme in ("event", "timestep") and not isinstance(friction, Coulomb):
        raise StickslipError(
            f"scheme={scheme!r} is for Coulomb friction; use 'expmid' or 'sdirk2' for LuGre"
        )
    if scheme == "event" and not identical:
        raise StickslipError("scheme='event' needs identical tips; use 'timestep' or 'auto'")

    n = p.shape[1]
    h = 1.0 / rate_hz
    lever = device.lever_m
    n_tot = device.normal_force_n
    if scheme == "expmid":
        assert isinstance(friction, LuGre)
        substeps = expmid_substeps(friction, device, h, substeps)
    elif substeps is None:
        substeps = {"event": 1, "timestep": 16, "sdirk2": 2}[scheme]
    substeps = count("substeps", substeps, "use e.g. 4")
    s_start = float(initial_position) * lever
    v_start = float(initial_velocity) * lever
    # an initial velocity equal to a tip velocity up to unit-conversion rounding means "stuck"
    d_v = np.abs(v_start - vt[:, 0])
    j_near = int(np.argmin(d_v))
    if d_v[j_near] <= 1e-12 * max(abs(v_start), abs(float(vt[j_near, 0]))):
        v_start = float(vt[j_near, 0])
    # identical tips collapse into one contact carrying the totals
    nc = 1 if identical else n_act
    n_i = n_tot / nc  # normal force per contact
    if nf is None:
        ratio = np.empty((nc, 0))
    else:
        # the contact's force relative to its static load (n_tot / n_act per actuator)
        ratio = np.ascontiguousarray(nf[:nc] * (n_act / n_tot))
        if isinstance(friction, LuGre):
            ratio = np.maximum(ratio, _LUGRE_MIN_NORMAL)
    tips = Tips(p[:nc] if identical else p, vt[:nc] if identical else vt, h, ratio)
    body = BodyConstants(device.effective_mass_kg, lever)
    start = Start(s_start, v_start)
    record = Record.empty(n)
    scale = n_act / nc  # actuators per contact

    if isinstance(friction, Coulomb):
        law = CoulombLaw(
            friction.mu_static * n_i,
            friction.mu_kinetic * n_i,
            friction.viscous_n_s_per_m * scale,
        )
        if scheme == "event":
            nrec = coulomb_event_kernel(tips, body, start, law, record)
        else:
            work = StepWork.empty(nc)
            nrec = coulomb_step_kernel(tips, body, start, law, substeps, record, work)
    else:
        assert isinstance(friction, LuGre)
        lugre = LuGreLaw(
            friction.mu_kinetic * n_i,
            friction.mu_static * n_i,
            friction.sigma0_n_per_m * scale,
            friction.sigma1_n_s_per_m * scale,
            friction.sigma2_n_s_per_m * scale,
            friction.stribeck_velocity_m_per_s,
        )
        z = _initial_bristles(lugre, v_start, tips)
        if scheme == "sdirk2":
            nrec = sdirk2_kernel(tips, body, start, lugre, substeps, record, SdirkWork.empty(z))
        else:
            single = nc == 1
            # one contact: its bristle states go where its friction forces will be
            zrec = record.friction_force_n[None, :] if single else np.empty((nc, n))
            work_e = ExpmidWork.empty(z, zrec)
            kernel = expmid_kernel_single if single else expmid_kernel
            nrec = kernel(tips, body, start, lugre, substeps, record, work_e)
            if nrec < 0:
                raise _not_finite("tip_position_m" if nrec == -1 else "tip_velocity_m_per_s")

    if scheme != "expmid":  # the expmid kernel finishes its record itself
        times_and_body_units(h, lever, record.t_s, record.position, record.velocity)
    t, pos, vel = record.t_s, record.position, record.velocity
    cap = record.transition_t_s.size
    kept = min(nrec, cap)
    if period_s is not None:
        c_start, c_step, c_back = cycle_metrics(t, pos, vel, period_s)
    else:
        c_start = c_step = c_back = np.empty(0)
    return DeviceResult(
        t_s=frozen(t),
        position=frozen(pos),
        velocity=frozen(vel),
        position_unit=device.position_unit,
        velocity_unit=device.velocity_unit,
        friction_force_n=frozen(record.friction_force_n),
        stick=frozen(record.stick),
        transition_t_s=frozen(record.transition_t_s[:kept].copy()),
        transition_to_stick=frozen(record.transition_to_stick[:kept].copy()),
        transitions_truncated=bool(nrec > cap),
        scheme=scheme,
        period_s=period_s,
        cycle_start_s=frozen(c_start),
        cycle_step=frozen(c_step),
        cycle_back_slip=frozen(c_back),
    )


def _initial_bristles(law: LuGreLaw, v_start: float, tips: Tips) -> NDArray[np.float64]:
    """Bristles undeflected where the body moves with the tip, else in steady sliding,
    ``z = sign(w) g(w) / sigma0``."""
    vc = tips.velocity_m_per_s
    z = np.zeros(vc.shape[0])
    for i in range(z.size):
        w0 = v_start - float(vc[i, 0])
        r = float(tips.normal_ratio[i, 0]) if tips.normal_ratio.shape[1] else 1.0
        f_kin, f_sta = law.f_kinetic_n * r, law.f_static_n * r
        if w0 != 0.0:
            r0 = w0 / law.stribeck_velocity_m_per_s
            g0 = f_kin + (f_sta - f_kin) * math.exp(-(r0 * r0))  # not **: no OverflowError
            z[i] = math.copysign(g0, w0) / law.sigma0_n_per_m
    return z


def prepare_event_scheme() -> None:
    """Compile the kernels of the Coulomb ``"event"`` scheme and of the cycle metrics (or
    load them from numba's disk cache) on a problem of 64 samples.

    On a cold cache they take seconds to compile (``benchmarks/bench_startup.py``). A process
    that will need them soon while another compiles other kernels calls this first, so that
    each kernel is compiled once and the other process loads it from the cache (``stickslip
    reproduce`` does, in its second process); on a warm cache it costs milliseconds.
    """
    from .bodies import RotaryDisk

    rate_hz = 100_000.0
    t = np.arange(64) / rate_hz
    w = 2 * np.pi * 2000.0
    tips = 1e-6 * np.sin(w * t)
    simulate_device(
        RotaryDisk(inertia_kg_m2=2.5e-5, contact_radius_m=0.02, mass_kg=0.034),
        tips,
        1e-6 * w * np.cos(w * t),
        rate_hz,
        period_s=16 / rate_hz,
        normal_force_n=np.full(64, 0.1),
    )
