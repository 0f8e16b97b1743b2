"""Motor speed: the actuator's motion under a drive, turned into the device's mean speed.

For one driving frequency and feedforward method: the desired periodic trajectory, the input,
the actuator-tip motion on its periodic steady state (the drive has been running), and the body.
By default (``drive.steady_state = "periodic"``) the body is put on its own periodic steady
state (:mod:`~stickslip._motor.steady`: the fixed point of the block map, then a warm-up block)
and the mean speed is taken over at least ``drive.steady_cycles`` cycles of it — what a
measurement of a settled motor sees. With ``"from-rest"`` the body starts at rest and runs
``drive.cycles`` cycles, the mean speed over the last ``drive.steady_cycles`` (a short run: the
body may not have settled). Speeds in rad/s for a disk, m/s for a slider.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import NDArray

from .._actuator.simulate import periodic_initial_state, simulate
from .._device.device import Device
from .._device.result import DeviceResult
from .._device.simulate import simulate_device
from .._device.vertical import VerticalCoupling, modal_pairs
from .._errors import StickslipError
from .._feedforward.base import FeedforwardMethod
from .._feedforward.core import feedforward
from .._feedforward.limits import InputLimits
from .._feedforward.normalform import periodic_state
from .._feedforward.periodic import PeriodicInverse
from .._feedforward.registry import method_for
from .._model.model import ActuatorModel, as_model
from .._motor.steady import block_cycles, periodic_orbit
from .._summary import summary_repr
from .._waveform.spectral import Spectrum
from .._waveform.waveform import Sawtooth, Smoothing, Waveform, periodic_trajectory

UM = 1e-6  # m per um
#: Most integration substeps per tip sample (the default is 16; 256 is a reference run).
MAX_SUBSTEPS = 4096
#: How the body's steady state is reached (see :class:`Drive`).
STEADY_STATES = ("periodic", "from-rest")


@dataclass(frozen=True)
class Drive:
    """The driving waveform and how long to run it.

    ``amplitude`` is in the model's output unit (um). ``steady_state``: ``"periodic"``
    (default) puts the body on its periodic steady state and averages at least
    ``steady_cycles`` cycles of it; ``"from-rest"`` simulates ``cycles`` cycles from rest and
    averages the last ``steady_cycles`` (``cycles`` is used only then). ``substeps``: the body
    simulation's integration substeps per tip sample (see
    :func:`~stickslip._device.simulate_device`); None (default) keeps the scheme's own default.
    It matters for time-stepped schemes: Coulomb friction with differing tips (first order) and
    LuGre; identical tips with Coulomb friction are solved exactly.
    """

    waveform: Waveform = field(default_factory=lambda: Sawtooth(0.8))
    amplitude: float = 50.0
    smoothing: Smoothing = field(default_factory=Smoothing)
    sample_rate_hz: float = 100_000.0
    cycles: int = 24
    steady_cycles: int = 12
    direction: str = "forward"
    steady_state: str = "periodic"
    substeps: int | None = None

    def __post_init__(self) -> None:
        if self.substeps is not None:
            if not (
                isinstance(self.substeps, numbers.Integral)
                and not isinstance(self.substeps, bool)
                and 1 <= self.substeps <= MAX_SUBSTEPS
            ):
                raise StickslipError(
                    f"substeps must be a whole number from 1 to {MAX_SUBSTEPS}, got "
                    f"{self.substeps!r}; or None (left out of a device file) for the scheme's "
                    "default"
                )
            object.__setattr__(self, "substeps", int(self.substeps))
        if self.steady_state not in STEADY_STATES:
            raise StickslipError(
                f"steady_state must be one of {', '.join(STEADY_STATES)}, got {self.steady_state!r}"
            )
        if not (
            isinstance(self.cycles, int) and not isinstance(self.cycles, bool) and self.cycles >= 1
        ):
            raise StickslipError(f"cycles must be a whole number >= 1, got {self.cycles!r}")
        if not (isinstance(self.steady_cycles, int) and self.steady_cycles >= 1):
            raise StickslipError(
                f"steady_cycles must be a whole number >= 1, got {self.steady_cycles!r}"
            )
        if self.steady_state == "from-rest" and self.steady_cycles > self.cycles:
            raise StickslipError(
                f"need steady_cycles <= cycles for a run from rest, got {self.steady_cycles} "
                f"and {self.cycles}"
            )
        if not (math.isfinite(self.amplitude) and self.amplitude > 0):
            raise StickslipError(f"drive amplitude must be positive, got {self.amplitude!r}")


@dataclass(frozen=True)
class SpeedPoint:
    """The motor at one driving frequency and method.

    ``velocity_drift`` is the change of the body velocity over the averaged cycles (body unit;
    about 0 once settled); ``settled`` says the periodic steady state was found to tolerance,
    attracts (the block map contracts there) and repeats, on a tip motion that repeats; False
    flags a speed to distrust (always False for a run from rest, which is not checked).
    """

    frequency_hz: float
    method: str
    speed: float
    step_per_cycle: float
    back_slip_per_cycle: float
    stick_fraction: float
    peak_input: float
    max_tracking_error: float
    unit: str
    velocity_drift: float = 0.0
    settled: bool = True

    def __repr__(self) -> str:
        return summary_repr(self)


def tip_motion(
    model: ActuatorModel,
    frequency_hz: float,
    method: FeedforwardMethod,
    drive: Drive,
    *,
    limits: InputLimits | None = None,
    actuator: ActuatorModel | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """Actuator-tip position and velocity (output unit, unit/s) on the periodic steady state.

    The input is computed from ``model``; it drives ``actuator`` (default: the model itself; a
    perturbed actuator shows what model error costs). Returns (y, dy, peak |input|, max
    tracking error).
    """
    y, dy, peak, err = tip_motions(
        model, frequency_hz, method, drive, limits=limits, actuators=(actuator,)
    )
    return y[0], dy[0], peak, err


def tip_motions(
    model: ActuatorModel,
    frequency_hz: float,
    method: FeedforwardMethod,
    drive: Drive,
    *,
    limits: InputLimits | None = None,
    actuators: Sequence[ActuatorModel | None] = (None,),
    vertical: bool = False,
) -> tuple[NDArray[np.float64], NDArray[np.float64], float, float]:
    """:func:`tip_motion` of several actuators driven by the same input, computed once.

    Returns (y, dy) of shape ``(len(actuators), n)`` (None: the model itself), the peak
    |input| and the largest tracking error of them. ``vertical``: also the vertical
    accelerations of :func:`vertical_basis` (a fifth item): exact for a continuous (cubic-hold)
    input; for a sampled drive (zoh, foh) those of the band-limited input through the same
    samples (the hold's steps are not seen by the normal force).
    """
    traj = periodic_trajectory(
        drive.waveform,
        frequency_hz=frequency_hz,
        amplitude=drive.amplitude,
        sample_rate_hz=drive.sample_rate_hz,
        cycles=drive.cycles,
        direction=drive.direction,  # type: ignore[arg-type]
        smoothing=drive.smoothing,
        derivatives=model.relative_degree + 1,
        unit=model.output_unit,
    )
    ff = feedforward(model, traj, method, limits=limits)
    spec = ff.spectrum
    ys, dys, err = [], [], 0.0
    for actuator in actuators:
        plant = model if actuator is None else actuator
        if actuator is None:
            x0 = ff.initial_state
        elif ff.hold != "cubic":  # a sampled drive (e.g. ZPETC through a DAC)
            per = round(drive.sample_rate_hz / frequency_hz)
            x0 = periodic_initial_state(plant, ff.input[:per], drive.sample_rate_hz, hold=ff.hold)
        else:  # the periodic state of the plant under this input
            if spec is None:  # the exact inverse on a periodic trajectory equals the periodic one
                spec = feedforward(model, traj, PeriodicInverse()).spectrum
            assert spec is not None
            x0 = periodic_state(plant, spec)
        resp = simulate(plant, ff.input, drive.sample_rate_hz, x0=x0, hold=ff.hold)
        err = max(err, float(np.max(np.abs(resp.y - traj.y))))
        ys.append(resp.y)
        dys.append(resp.dy)
    out = np.array(ys), np.array(dys), float(np.max(np.abs(ff.input))), err
    if vertical:
        if spec is None and ff.hold == "cubic":  # the exact inverse: the periodic one's
            spec = feedforward(model, traj, PeriodicInverse()).spectrum
        if spec is None:
            raise StickslipError(
                f"the vertical tip motion needs a periodic input spectrum; method "
                f"{method.name!r} at {frequency_hz:g} Hz gives none (a sampled drive needs whole "
                "samples per period): choose another frequency or method, or no vertical coupling"
            )
        plants = [model if a is None else a for a in actuators]
        basis = vertical_basis(plants, spec, traj.spectrum, drive.sample_rate_hz, out[0].shape[1])
        return (*out, basis)  # type: ignore[return-value]
    return out


def vertical_basis(
    plants: Sequence[ActuatorModel],
    input_spectrum: Spectrum,
    desired_spectrum: Spectrum,
    sample_rate_hz: float,
    n_samples: int,
) -> NDArray[np.float64]:
    """The vertical tip accelerations of each term of a
    :class:`~stickslip._device.vertical.VerticalCoupling`, each at unit coefficient.

    Shape ``(n_modes + 2, len(plants), n_samples)`` in output unit/s²: the modal terms of the
    lightly damped pairs (lowest first; a plant with fewer modes has zero rows), then the tilt
    term (the tip acceleration), then the tracking-error term. Exact at the samples: the
    second derivative of the periodic series ``G_k(j w) U``, ``G(j w) U`` and ``G U - Y_d``.
    """
    pairs = [modal_pairs(p) for p in plants]
    n_modes = max(len(pr) for pr in pairs)
    out = np.zeros((n_modes + 2, len(plants), n_samples))
    f = input_spectrum.frequencies_hz
    for i, (plant, pr) in enumerate(zip(plants, pairs, strict=True)):
        s = 1j * 2 * np.pi * f / plant.s_scale
        for k, (p, r) in enumerate(pr):
            term = input_spectrum.scaled(r / (s - p) + np.conj(r) / (s - np.conj(p)))
            out[k, i] = term.sample(sample_rate_hz, n_samples, (2,))[0]
        tip = input_spectrum.scaled(plant.frequency_response(f))
        out[n_modes, i] = tip.sample(sample_rate_hz, n_samples, (2,))[0]
        c_tip, c_des = tip.coefficients, desired_spectrum.coefficients
        size = max(c_tip.size, c_des.size)
        c_err = np.zeros(size, dtype=complex)
        c_err[: c_tip.size] += c_tip
        c_err[: c_des.size] -= c_des
        err = Spectrum(tip.period_s, c_err)
        out[n_modes + 1, i] = err.sample(sample_rate_hz, n_samples, (2,))[0]
    return out


def vertical_coefficients(coupling: VerticalCoupling, n_modes: int) -> NDArray[np.float64]:
    """The coefficients of :func:`vertical_basis`'s terms for ``coupling``."""
    if len(coupling.participations) > n_modes:
        raise StickslipError(
            f"the vertical coupling gives {len(coupling.participations)} participations, the "
            f"actuator model has {n_modes} lightly damped mode(s); give at most {n_modes}"
        )
    c = [coupling.participation(k) for k in range(n_modes)]
    return np.array([*c, coupling.tilt, coupling.tracking])


def normal_forces(device: Device, tips: MotorTips) -> NDArray[np.float64] | None:
    """The normal force at each actuator's contact on these tips (N), not clipped.

    ``N0_i + m_i z_i''`` with ``N0_i`` the static load per contact, ``m_i`` the body's mass over
    the contacts and ``z_i''`` the vertical tip acceleration of ``device.vertical``
    (:class:`~stickslip.VerticalCoupling`) from the terms of :func:`vertical_basis` carried by
    the tips; shape ``(rows, n_samples)`` like ``tips.pos_m`` (one row for identical
    actuators). None when the device has no coupling or every term is 0: the static load.
    The simulation uses ``max(0, N_i)``; a negative value is a lift-off.
    """
    basis = tips.vertical_basis
    if device.vertical is None or device.vertical.is_zero:
        return None
    if basis is None:
        raise StickslipError(
            "these tips were computed without the vertical motion; compute them with "
            "motor_tips for this device (it has a vertical coupling)"
        )
    coef = vertical_coefficients(device.vertical, basis.shape[0] - 2)
    z_dd = np.tensordot(coef, basis, axes=1) * UM  # (rows, n), m/s²
    if device.actuator_gains is not None:  # one row for identical actuators: one per gain
        g = np.asarray(device.actuator_gains, dtype=np.float64)[:, None]
        z_dd = g * z_dd
        b = device.vertical.tracking
        if b != 0.0:
            # the tracking term is the tip's own error (g_i y - y_d)'', not g_i (y - y_d)'':
            # add b (g_i - 1) y_d'' back, with y_d'' = y'' - (y - y_d)'' (the last two terms)
            z_dd = z_dd + b * (g - 1.0) * (basis[-2] - basis[-1]) * UM
    return contact_loads(device, z_dd)


def contact_loads(device: Device, z_dd_m_per_s2: NDArray[np.float64]) -> NDArray[np.float64]:
    """The normal force at each contact (N, not clipped) for these vertical tip accelerations
    (m/s²): ``N0_i + m_i z_i''``, the static load per contact plus the body's mass over the
    contacts times the tip's upward acceleration."""
    body = device.body
    n_act = body.n_actuators
    return body.normal_force_n / n_act + body.mass_kg / n_act * z_dd_m_per_s2


@dataclass(frozen=True)
class MotorTips:
    """The actuator-tip motion a motor point runs on, before the body: what
    :func:`simulate_motor` computes from the model and the drive alone (it does not depend on
    the body or the friction, so a fit of those reuses it). Positions in m, velocities in m/s,
    one row per actuator (one row for identical actuators); for a periodic steady state also
    the block layout and whether the tip motion repeats. The arrays are shared by every run
    given these tips: treat them as read-only. ``frequency_hz``, ``method`` and ``drive`` say
    which point they belong to (:func:`simulate_motor` refuses them for another)."""

    frequency_hz: float
    method: str
    drive: Drive
    pos_m: NDArray[np.float64]
    vel_m_per_s: NDArray[np.float64]
    peak_input: float
    max_tracking_error: float
    block_samples: int = 0
    measured_blocks: int = 0
    repeats: bool = True
    vertical_basis: NDArray[np.float64] | None = None

    def __repr__(self) -> str:
        return summary_repr(self)


def check_plants(device: Device, model: ActuatorModel, actuator: ActuatorModel | None) -> None:
    """Refuse, in one line, a model whose output is not in um (the device's unit) and a true
    ``actuator`` given although the device lists its own actuators' models."""
    if model.output_unit != "um":
        raise StickslipError(
            f"the device simulation needs the model's output in um, got {model.output_unit!r}"
        )
    if device.actuators is not None and actuator is not None:
        raise StickslipError(
            "the device lists its actuators' models; give those, or one true actuator, not both"
        )


def motor_tips(
    device: Device,
    model: ActuatorModel,
    frequency_hz: float,
    method: FeedforwardMethod | str,
    drive: Drive | None = None,
    *,
    limits: InputLimits | None = None,
    actuator: ActuatorModel | None = None,
) -> MotorTips:
    """The tip motion of :func:`simulate_motor` (uses the device's actuators and gains only).

    With a vertical coupling on the device (``device.vertical``, even all zero) the vertical
    accelerations of each of its terms come too (:func:`vertical_basis`), so that a fit of the
    coupling, the body or the friction reuses them."""
    drive = Drive() if drive is None else drive
    model = as_model(model)
    meth = method_for(method, model) if isinstance(method, str) else method
    check_plants(device, model, actuator)
    plants: tuple[ActuatorModel | None, ...] = (
        device.actuators if device.actuators is not None else (actuator,)
    )
    n_block = blocks = 0
    repeats = True
    basis = None
    want = device.vertical is not None
    if drive.steady_state == "periodic":
        c, n_block, blocks, record = periodic_record(drive, frequency_hz)
        got = tip_motions(
            model, frequency_hz, meth, record, limits=limits, actuators=plants, vertical=want
        )
        y, dy, peak, err = got[:4]
        basis = got[4] if want else None  # type: ignore[misc]
        if not _repeats(dy, n_block):
            # a sampled drive (a DAC at a period of no whole samples) starts the actuator off
            # its steady state: let that transient die out over a few blocks first
            lead = _LEAD_BLOCKS * n_block
            record = replace(record, cycles=record.cycles + _LEAD_BLOCKS * c)
            y, dy, peak, err = tip_motions(
                model, frequency_hz, meth, record, limits=limits, actuators=plants
            )
            y, dy = y[:, lead:], dy[:, lead:]
            repeats = _repeats(dy, n_block)
    else:
        got = tip_motions(
            model, frequency_hz, meth, drive, limits=limits, actuators=plants, vertical=want
        )
        y, dy, peak, err = got[:4]
        basis = got[4] if want else None  # type: ignore[misc]
    # one row per actuator, or one row for identical actuators
    pos, vel = y * UM, dy * UM
    if device.actuator_gains is not None:
        g = np.asarray(device.actuator_gains)[:, None]
        pos, vel = g * pos, g * vel
    if pos.shape[0] == 1:
        pos, vel = pos[0], vel[0]
    return MotorTips(
        float(frequency_hz), meth.name, drive, pos, vel, peak, err, n_block, blocks, repeats, basis
    )


def simulate_motor(
    device: Device,
    model: ActuatorModel,
    frequency_hz: float,
    method: FeedforwardMethod | str,
    drive: Drive | None = None,
    *,
    limits: InputLimits | None = None,
    actuator: ActuatorModel | None = None,
    tips: MotorTips | None = None,
) -> tuple[DeviceResult, SpeedPoint]:
    """Run the device at one frequency and method; returns the body's record and the summary.

    ``actuator`` is the true actuator when it differs from the ``model`` the drive is computed
    from (all actuators of the device alike); ``device.actuators`` gives each its own model
    instead, and ``device.actuator_gains`` scale them. ``tips``: the tip motion from
    :func:`motor_tips` for the same model, frequency, method, drive, limits and actuators
    (computed here when None); a fit of the body or the friction computes it once.
    """
    drive = Drive() if drive is None else drive
    model = as_model(model)
    meth = method_for(method, model) if isinstance(method, str) else method
    if tips is None:
        tips = motor_tips(
            device, model, frequency_hz, meth, drive, limits=limits, actuator=actuator
        )
    else:
        other = [
            what
            for what, same in (
                (f"{tips.frequency_hz:g} Hz", tips.frequency_hz == float(frequency_hz)),
                (f"method {tips.method}", tips.method == meth.name),
                ("another drive", tips.drive == drive),
            )
            if not same
        ]
        if other:
            raise StickslipError(
                f"these tips were computed for {', '.join(other)}; compute them with "
                "motor_tips for this frequency, method and drive"
            )
    pos, vel = tips.pos_m, tips.vel_m_per_s
    if device.vertical is not None and tips.vertical_basis is None:
        raise StickslipError(
            "these tips were computed without the vertical motion; compute them with "
            "motor_tips for this device (it has a vertical coupling)"
        )
    normal = normal_forces(device, tips)
    if normal is not None and pos.ndim == 1 and normal.shape[0] > 1:
        pos, vel = np.tile(pos, (normal.shape[0], 1)), np.tile(vel, (normal.shape[0], 1))
    if normal is not None and pos.ndim == 1:
        normal = normal[0]
    if drive.steady_state == "periodic":
        orbit = periodic_orbit(
            device.body,
            pos,
            vel,
            drive.sample_rate_hz,
            period_s=1.0 / frequency_hz,
            block_samples=tips.block_samples,
            measured_blocks=tips.measured_blocks,
            friction=device.friction,
            substeps=drive.substeps,
            normal_force_n=normal,
        )
        res, k, speed = orbit.record, orbit.measured_cycles, orbit.speed
        drift, settled = orbit.drift, orbit.settled and tips.repeats
    else:
        res = simulate_device(
            device.body,
            pos,
            vel,
            drive.sample_rate_hz,
            friction=device.friction,
            period_s=1.0 / frequency_hz,
            substeps=drive.substeps,
            normal_force_n=normal,
        )
        k = min(drive.steady_cycles, res.n_cycles)
        speed = res.mean_speed(k)
        t_a = float(res.cycle_start_s[-k]) if 0 < k <= res.cycle_start_s.size else 0.0
        t_b = t_a + k * (1.0 / frequency_hz)
        drift = float(np.interp(t_b, res.t_s, res.velocity) - np.interp(t_a, res.t_s, res.velocity))
        settled = False  # a run from rest: not checked
    point = SpeedPoint(
        frequency_hz=float(frequency_hz),
        method=meth.name,
        speed=speed,
        step_per_cycle=float(np.mean(res.cycle_step[-k:])),
        back_slip_per_cycle=float(np.mean(res.cycle_back_slip[-k:])),
        stick_fraction=res.stick_fraction,
        peak_input=tips.peak_input,
        max_tracking_error=tips.max_tracking_error,
        unit=device.speed_unit,
        velocity_drift=drift,
        settled=settled,
    )
    return res, point


def periodic_record(drive: Drive, frequency_hz: float) -> tuple[int, int, int, Drive]:
    """The tip record the periodic steady state needs: ``(cycles per block, samples per block,
    measured blocks, drive)``, the drive's record holding the warm-up block, the measured blocks
    (at least ``drive.steady_cycles`` cycles) and one cycle more (for the closing sample)."""
    c, n_block = block_cycles(frequency_hz, drive.sample_rate_hz)
    blocks = math.ceil(drive.steady_cycles / c)
    return c, n_block, blocks, replace(drive, cycles=(1 + blocks) * c + 1, steady_cycles=1)


_LEAD_BLOCKS = 3  # blocks dropped when the tip motion does not repeat from the start
_REPEAT_RTOL = 1e-6  # tip velocity, relative to its largest value


def _repeats(dy: NDArray[np.float64], n: int) -> bool:
    """Does the tip velocity (one row per actuator) repeat from the first block to the second?"""
    scale = float(np.max(np.abs(dy[:, : 2 * n + 1])))
    err = float(np.max(np.abs(dy[:, n : 2 * n + 1] - dy[:, : n + 1])))
    return err <= _REPEAT_RTOL * max(scale, 1e-300)


def motor_speed(
    device: Device,
    model: ActuatorModel,
    frequency_hz: float,
    method: FeedforwardMethod | str,
    drive: Drive | None = None,
    *,
    limits: InputLimits | None = None,
    actuator: ActuatorModel | None = None,
    tips: MotorTips | None = None,
) -> SpeedPoint:
    """Mean speed of the device at one driving frequency and method (see :func:`simulate_motor`).

    Parameters
    ----------
    device
        The device: body, friction, actuators.
    model
        The actuator model the drive is computed from.
    frequency_hz
        The driving frequency (Hz).
    method
        A feedforward method, or its registry name (``"dc-gain"``, ``"inverse"``, ...).
    drive
        Waveform, amplitude, smoothing, sampling and steady state (default :class:`Drive`).
    limits
        The amplifier range and slew rate.
    actuator
        The actuator that plays the drive when it is not ``model`` (a model error).
    tips
        The tip motion from :func:`motor_tips`, when it is reused (over bodies or friction).

    Returns
    -------
    SpeedPoint
        The mean speed (rad/s for a disk, m/s for a slider; of the settled motor unless the
        drive says ``steady_state = "from-rest"``), the step and back-slip per cycle, the
        stick fraction, the peak input and the tracking error.

    Examples
    --------
    >>> import stickslip as ss
    >>> device, drive = ss.load_device(ss.paper_device_path())
    >>> point = ss.motor_speed(device, ss.paper_model(), 180.0, "inverse", drive)
    >>> f"{point.speed:.3f} {point.unit}", point.settled
    ('0.412 rad/s', True)
    """
    return simulate_motor(
        device, model, frequency_hz, method, drive, limits=limits, actuator=actuator, tips=tips
    )[1]


__all__ = [
    "Device",
    "Drive",
    "MotorTips",
    "SpeedPoint",
    "contact_loads",
    "motor_speed",
    "motor_tips",
    "normal_forces",
    "simulate_motor",
    "tip_motion",
    "tip_motions",
    "vertical_basis",
]
