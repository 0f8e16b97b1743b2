"""The device driven block by block: what a positioning controller's input blocks play into.

A controller emits its input in blocks as it goes (it reads a sensor between them), so the
simulated device must be continued from block to block with its state carried:

* :class:`ActuatorStream` runs an actuator model on input samples that arrive in blocks. It uses
  the exact discretization of :func:`~stickslip._actuator.simulate.simulate` (computed once) and
  the same compiled recursion (section by section, or on the whole state), and it holds back
  the last input samples until the hold needs them (the cubic hold on an interval reads the
  sample after it), so the outputs of any split into blocks are those of one ``simulate`` call
  on the whole input, sample for sample. Outputs lag the input by one sample for the cubic
  hold; :meth:`ActuatorStream.finish` produces the rest with the end extrapolation
  ``simulate`` uses. Calling ``simulate`` block by block instead would extrapolate the input
  at every block's ends.
* :class:`DevicePlant` feeds the tip motion of the device's actuators to
  :func:`~stickslip._device.simulate.simulate_device` block by block, each block starting from
  the body's position and velocity at the previous block's last sample (``initial_position``,
  ``initial_velocity``). For Coulomb friction this continues the body exactly: a body that
  sticks there has the tip's velocity and starts stuck; one that slips keeps the sign of its
  relative velocity. LuGre friction is refused: ``simulate_device`` cannot be given the bristle
  state, so a block would restart it (undeflected or steady sliding) and the chain would not be
  the device's motion.

  A device with a vertical coupling (``Device.vertical``, normal-force modulation, issue 14) has
  its normal force computed from the motion the plant simulates, not from a periodic spectrum:
  each lightly damped mode's modal term (:func:`~stickslip._device.vertical.modal_model`) runs
  as a stream of its own beside the actuator's, the vertical tip velocity
  ``z' = sum_k beta_k q_k' + gamma y'`` is taken at every sample and ``z''`` from it by the
  three-point backward difference (second order: a relative error of about
  ``(2 pi f / f_s)^2 / 3``, 3e-4 at 454 Hz and 100 kHz), carried across blocks, so that the
  normal force ``N_i = N0_i + m_i z_i''`` of any split into blocks is that of one block.
  The coupling's ``tracking`` term needs the desired trajectory, which blocks of input do not
  carry: it is refused.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._actuator.kernels import _TAPS, sections_recursion, simulate_recursion
from .._actuator.simulate import Hold, _hold_weights, _sections, polynomial_hold
from .._device.device import Device
from .._device.friction import Coulomb
from .._device.simulate import simulate_device
from .._device.vertical import modal_model, modal_pairs
from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._motor.motor import check_plants, contact_loads, vertical_coefficients

__all__ = ["ActuatorStream", "DevicePlant"]

UM = 1e-6  # m per um


class ActuatorStream:
    """An actuator model run on input samples given in blocks, state carried.

    Parameters
    ----------
    model : ActuatorModel
        The actuator (input unit -> output unit).
    sample_rate_hz : float
        Sample rate of the input (Hz).
    hold : {"cubic", "foh", "zoh"}
        How the input is reconstructed between samples (as in ``simulate``).

    Notes
    -----
    :meth:`push` returns the output samples whose state is known once the given samples are
    in: all but the last one for ``"cubic"`` (the cubic on an interval needs the sample after
    it), every one for ``"foh"`` and ``"zoh"``. :meth:`finish` returns the rest. The
    concatenated outputs equal ``simulate(model, u, sample_rate_hz, hold=hold)`` on the
    concatenated input, bit for bit.
    """

    def __init__(self, model: ActuatorModel, sample_rate_hz: float, *, hold: Hold = "cubic"):
        if not (math.isfinite(sample_rate_hz) and sample_rate_hz > 0):
            raise StickslipError(f"sample rate must be positive, got {sample_rate_hz!r}")
        ss = model.state_space()
        modal = model.modal_state_space()
        if modal is not None:
            ss = modal[0]
        h = 1.0 / sample_rate_hz
        phi, gammas = polynomial_hold(ss.a, ss.b, h)
        weights, lag = _hold_weights(hold, gammas)
        self.model = model
        self.sample_rate_hz = float(sample_rate_hz)
        self.hold = hold
        self._phi = phi
        self._weights = np.stack([wj[:, 0] for wj in weights])
        self._c = ss.c[0]
        self._ca = (ss.c @ ss.a)[0]
        self._d = float(ss.d)
        self._cb = float((ss.c @ ss.b)[0, 0])
        self._lag = lag
        self._ahead = len(weights) - lag - 1  # input samples after k needed to leave sample k
        self._x = np.zeros(ss.order)  # state at sample self._next - 1 (modal coordinates)
        # simulate's section-by-section path when the model has one (then its states instead)
        self._sec = _sections(model, sample_rate_hz, hold)
        self._w: NDArray[np.float64] | None = None
        self._buf = np.empty(0)  # the input samples from global index self._base on
        self._base = 0
        self._first4: NDArray[np.float64] | None = None  # the first four samples
        self._next = 0  # index of the next output sample to produce
        self._done = False

    @property
    def produced(self) -> int:
        """How many output samples have been returned so far."""
        return self._next

    def _run(
        self, stop: int, tail: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Outputs self._next .. stop - 1; ``tail`` extends the input past its last sample."""
        start = self._next
        if stop <= start:
            return np.empty(0), np.empty(0)
        n_u = self._base + self._buf.size  # input samples so far
        first = start - 1 if start > 0 else 0  # repeat the last sample: its state is known
        lo = first - self._lag
        hi = stop - 1 + self._ahead  # the padded input runs to here, as in simulate
        head = self._before(-lo) if lo < 0 else np.empty(0)
        body = self._buf[max(lo, 0) - self._base : min(hi, n_u - 1) + 1 - self._base]
        extra = tail[: max(0, hi - (n_u - 1))]
        up = np.concatenate([head, body, extra])
        sec = self._sec
        if sec is not None:  # as simulate runs it: sections, the hold's taps, the same states
            lag, count = self._lag, stop - first
            if self._w is None:  # rest at the first sample, as simulate starts from x0 = 0
                x_init = np.zeros(self.model.state_space().order)
                self._w = (sec.to_w @ x_init - up[: sec.width - 1] @ sec.e).reshape(-1, 2)
            post = np.zeros(_TAPS - 1 - lag)  # the kernel's taps read up[k + 2] at most
            tail_in = up[lag + count : lag + count + post.size]
            post[: tail_in.size] = tail_in
            y, dy, self._w = sections_recursion(
                sec.coefs,
                sec.groups,
                sec.taps_y,
                sec.taps_dy,
                np.ascontiguousarray(up[lag : lag + count]),
                np.ascontiguousarray(up[:lag]),
                post,
                self._w,
            )
        else:
            y, dy, self._x = simulate_recursion(
                self._phi,
                self._weights,
                self._c,
                self._ca,
                self._d,
                self._cb,
                up,
                self._lag,
                self._x,
                stop - first,
            )
        self._next = stop
        keep = min(stop - 1 - self._lag, n_u - 4)  # the next call reads from here on
        if keep > self._base:
            self._buf = self._buf[keep - self._base :].copy()
            self._base = keep
        if start > 0:
            y, dy = y[1:], dy[1:]
        return y, dy

    def _before(self, count: int) -> NDArray[np.float64]:
        """Samples before the first, extrapolated as ``simulate`` does (cubic through 4)."""
        u = self._first4
        assert u is not None
        if u.size < 4:
            return np.full(count, u[0])
        return _extend(u[3::-1], count)[::-1]

    def push(self, u_block: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Take input samples; return the output and its rate for the samples now known.

        Returns
        -------
        y, dy : ndarray
            Output (model output unit) and its time derivative (unit/s) for the output samples
            from ``produced`` (before the call) on.
        """
        if self._done:
            raise StickslipError("this actuator stream is finished; start a new one")
        block = np.asarray(u_block, dtype=float).ravel()
        if not np.all(np.isfinite(block)):
            raise StickslipError("the input has non-finite samples; remove NaN/inf values")
        self._buf = np.concatenate([self._buf, block])
        n = self._base + self._buf.size
        if self._base == 0:
            self._first4 = self._buf[:4].copy()
        if n < 4 and self._lag:  # the first interval's extrapolation needs four samples
            return np.empty(0), np.empty(0)
        return self._run(min(n, n + 1 - self._ahead), np.empty(0))

    def finish(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The outputs still held back, the input extrapolated past its end as ``simulate``
        does; the stream takes no more input afterwards."""
        self._done = True
        n = self._base + self._buf.size
        if n == 0:
            return np.empty(0), np.empty(0)
        if n < 4:
            tail = np.full(self._ahead, self._buf[-1])
        else:
            tail = _extend(self._buf[-4:], self._ahead)
        return self._run(n, tail)


def _extend(last4: NDArray[np.float64], count: int) -> NDArray[np.float64]:
    """``count`` samples continuing the cubic through four samples (oldest first)."""
    t = [float(v) for v in last4]
    out = []
    for _ in range(count):
        nxt = 4 * t[-1] - 6 * t[-2] + 4 * t[-3] - t[-4]
        out.append(nxt)
        t = [*t[1:], nxt]
    return np.asarray(out, dtype=float)


class DevicePlant:
    """The simulated device (actuators and body) played block by block.

    The device's vertical coupling (``Device.vertical``, normal-force modulation) is simulated
    from the actuators' motion itself (the module's notes): its modal and tilt terms; a
    ``tracking`` term is refused (blocks carry no desired trajectory).

    Parameters
    ----------
    device : Device
        Body, friction (Coulomb), and optionally each actuator's model and gain.
    model : ActuatorModel
        The actuators' model when the device does not list its own (output in um).
    sample_rate_hz : float
        Input sample rate (Hz).
    hold : {"cubic", "foh", "zoh"}
        Input reconstruction of the actuators (the drive's: ``"zoh"`` for a sampled method such
        as ZPETC).
    initial_position : float
        Body position at t = 0 (rad or m); the body starts at rest on actuators at rest.
    actuator : ActuatorModel, optional
        The true actuator, when it differs from ``model`` (all actuators alike).

    Notes
    -----
    :meth:`play` returns the body samples that are known once a block is in (one sample less
    than given, for the cubic hold); :meth:`finish` the rest.
    """

    def __init__(
        self,
        device: Device,
        model: ActuatorModel,
        sample_rate_hz: float,
        *,
        hold: Hold = "cubic",
        initial_position: float = 0.0,
        actuator: ActuatorModel | None = None,
    ) -> None:
        if not isinstance(device.friction, Coulomb):
            raise StickslipError(
                f"block-by-block simulation needs Coulomb friction, got {device.friction.name}: "
                "simulate_device cannot carry LuGre's bristle state from one block to the next"
            )
        check_plants(device, model, actuator)
        if not math.isfinite(float(initial_position)):
            raise StickslipError(f"initial_position must be finite, got {initial_position!r}")
        plants = device.actuators if device.actuators is not None else (actuator or model,)
        self.device = device
        self.sample_rate_hz = float(sample_rate_hz)
        self._streams = [ActuatorStream(p, sample_rate_hz, hold=hold) for p in plants]
        # the vertical coupling: per plant, (participation, stream of the modal term) of each
        # mode that moves the tip vertically, and the tilt (vertical per tangential motion)
        self._modal: list[list[tuple[float, ActuatorStream]]] | None = None
        self._tilt = 0.0
        vertical = device.vertical
        if vertical is not None and not vertical.is_zero:
            if vertical.tracking != 0.0:
                raise StickslipError(
                    "block-by-block simulation cannot take the vertical coupling's tracking "
                    f"term (tracking = {vertical.tracking:g}): it needs the desired trajectory, "
                    "which a controller's input blocks do not carry; set tracking = 0 (the "
                    "participations and the tilt are simulated)"
                )
            self._modal = []
            for p in plants:
                pairs = modal_pairs(p)
                coef = vertical_coefficients(vertical, len(pairs))
                self._modal.append(
                    [
                        (
                            float(c),
                            ActuatorStream(modal_model(p, pole, r), sample_rate_hz, hold=hold),
                        )
                        for c, (pole, r) in zip(coef, pairs, strict=False)
                        if c != 0.0
                    ]
                )
            self._tilt = vertical.tilt
        n_act = device.body.n_actuators
        # tip rows: one per actuator model, or one per actuator when one model is scaled by gains
        rows = n_act if (len(plants) > 1 or device.actuator_gains is not None) else 1
        gains = np.ones(rows) if device.actuator_gains is None else device.actuator_gains
        self._rows = rows
        self._gains = np.asarray(gains, dtype=float)[:, None]
        self._x = float(initial_position)
        self._v = 0.0
        self._tip: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None  # last sample
        self._count = 0  # body samples produced
        # the vertical tip velocity at the two samples before the next (rest before the start)
        # and the normal force at the last sample given to the body
        self._zv_before = np.zeros((rows, 2))
        self._normal_last: NDArray[np.float64] | None = None

    @property
    def produced(self) -> int:
        """How many body samples have been returned so far."""
        return self._count

    def _rows_of(self, per_plant: list[NDArray[np.float64]]) -> NDArray[np.float64]:
        """One row per tip row (m or m/s from um or um/s), scaled by the actuators' gains."""
        a = np.vstack(per_plant) * UM
        if a.shape[0] != self._rows:  # one model, actuators scaled by their gains
            a = np.repeat(a, self._rows, axis=0)
        return self._gains * a

    def _tips(
        self, parts: list[tuple[NDArray[np.float64], NDArray[np.float64]]]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        return self._rows_of([p[0] for p in parts]), self._rows_of([p[1] for p in parts])

    def _normal(
        self,
        parts: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
        modal: list[list[NDArray[np.float64]]],
    ) -> NDArray[np.float64]:
        """The normal force at each contact (N) at these samples, from the vertical tip
        velocity ``z'`` (modal velocities and the tilt's share of the tip velocity) by the
        three-point backward difference, with the two samples before carried over."""
        assert self._modal is not None
        zv_plants = []
        for (_, dy), terms, dq in zip(parts, self._modal, modal, strict=True):
            zv = self._tilt * dy
            for (beta, _), dq_k in zip(terms, dq, strict=True):
                zv = zv + beta * dq_k
            zv_plants.append(np.asarray(zv, dtype=float))
        zv = self._rows_of(zv_plants)  # m/s, one row per tip row
        ext = np.hstack([self._zv_before, zv])
        self._zv_before = ext[:, -2:]
        z_dd = (3.0 * ext[:, 2:] - 4.0 * ext[:, 1:-1] + ext[:, :-2]) * (0.5 * self.sample_rate_hz)
        return contact_loads(self.device, z_dd)

    def _advance(
        self,
        parts: list[tuple[NDArray[np.float64], NDArray[np.float64]]],
        modal: list[list[NDArray[np.float64]]] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        n = parts[0][0].size
        if n == 0:
            return np.empty(0), np.empty(0)
        pos, vel = self._tips(parts)
        normal = None if modal is None else self._normal(parts, modal)
        if self._tip is not None:  # start from the previous block's last sample
            pos = np.hstack([self._tip[0], pos])
            vel = np.hstack([self._tip[1], vel])
            if normal is not None:
                assert self._normal_last is not None
                normal = np.hstack([self._normal_last, normal])
        if normal is not None:
            self._normal_last = normal[:, -1:]
        res = simulate_device(
            self.device.body,
            pos[0] if pos.shape[0] == 1 else pos,
            vel[0] if vel.shape[0] == 1 else vel,
            self.sample_rate_hz,
            friction=self.device.friction,
            initial_position=self._x,
            initial_velocity=self._v,
            normal_force_n=None
            if normal is None
            else (normal[0] if normal.shape[0] == 1 else normal),
        )
        x, v = np.asarray(res.position), np.asarray(res.velocity)
        if self._tip is not None:
            x, v = x[1:], v[1:]
        self._tip = (pos[:, -1:], vel[:, -1:])
        self._x, self._v = float(x[-1]), float(v[-1])
        self._count += x.size
        return x, v

    def play(self, u_block: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Play input samples; return the body position and velocity (rad or m, per s) of the
        body samples now known, from sample ``produced`` (before the call) on."""
        modal = None
        if self._modal is not None:
            modal = [[st.push(u_block)[1] for _, st in terms] for terms in self._modal]
        return self._advance([s.push(u_block) for s in self._streams], modal)

    def finish(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The body samples still held back (the input ends with the last block played)."""
        modal = None
        if self._modal is not None:
            modal = [[st.finish()[1] for _, st in terms] for terms in self._modal]
        return self._advance([s.finish() for s in self._streams], modal)
