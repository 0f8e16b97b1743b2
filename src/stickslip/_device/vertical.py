"""The vertical motion of the actuator tips, and the normal force it makes at the contacts.

Bimorph benders also move their tips vertically: the ringing of a drive loads and unloads the
body, and the friction limit follows the normal force (``../shared/PHYSICS.md``, "Fig. 8's
DC-gain shape": of the mechanisms refitted to the paper's data only this one gives the DC-gain
curve its shape). The model, per actuator, in the actuator's output unit::

    z(t) = sum_k beta_k q_k(t) + gamma y_tip(t) + epsilon (y_tip(t) - y_d(t))

* ``q_k`` -- the modal term of the actuator model's ``k``-th lightly damped pole pair (lowest
  frequency first; damping ratio below :data:`LIGHT_DAMPING`): the part
  ``r / (s - p) + conj(r) / (s - conj(p))`` of the partial fractions of ``G(s)`` driven by
  the input, so that ``y_tip`` is the sum of all modal terms. ``beta_k`` is its signed
  participation (``participations``).
* ``gamma`` (``tilt``) -- a geometric tilt: a bender whose tip path is tilted by ``gamma`` rad
  from the tangent.
* ``epsilon`` (``tracking``) -- a term in the tracking error ``y_tip - y_d`` of the drive (its
  dynamic ringing); phenomenological, the form of PHYSICS.md's best refit.

The vertical acceleration is computed exactly from the periodic input spectrum (a factor
``(j w)^2 Z(j w) / U(j w)`` on every harmonic, then the series evaluated at the samples:
:func:`~stickslip._motor.motor.vertical_basis`), as the tangential motion is on its periodic
steady state. The quasi-static normal force at
contact ``i`` is ``N_i(t) = max(0, N0_i + m_i z_i''(t))`` with ``N0_i`` the static load and
``m_i`` the body's mass over the contacts (``m / n_actuators``): a tip accelerating upwards
presses on the body. The disk has no vertical state of its own (no flight dynamics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._summary import summary_repr

__all__ = ["LIGHT_DAMPING", "VerticalCoupling", "modal_model", "modal_pairs"]

#: A complex pole pair with a damping ratio below this is a lightly damped (resonant) mode.
LIGHT_DAMPING = 0.3


@dataclass(frozen=True)
class VerticalCoupling:
    """How each actuator's tip moves vertically (the same coupling for every actuator).

    Parameters
    ----------
    participations
        signed participation of each lightly damped mode of the actuator's model, lowest
        frequency first (:func:`modal_pairs`): vertical tip motion per unit of that mode's
        tangential motion. Fewer numbers than modes leave the others at 0.
    tilt
        vertical tip motion per unit of tangential tip motion (a tilted bender, rad).
    tracking
        vertical tip motion per unit of tracking error ``y_tip - y_d`` (phenomenological).

    All zero (the default) is no vertical motion: the static normal force, today's results.
    """

    participations: tuple[float, ...] = ()
    tilt: float = 0.0
    tracking: float = 0.0

    def __post_init__(self) -> None:
        try:
            parts = tuple(float(x) for x in self.participations)
        except (TypeError, ValueError):
            raise StickslipError(
                f"participations must be a list of numbers, got {self.participations!r}"
            ) from None
        for name, vals in (("participations", parts), ("tilt", (self.tilt,))):
            if not all(math.isfinite(float(x)) for x in vals):
                raise StickslipError(f"{name} must be finite numbers, got {vals}")
        if not math.isfinite(float(self.tracking)):
            raise StickslipError(f"tracking must be a finite number, got {self.tracking!r}")
        object.__setattr__(self, "participations", parts)
        object.__setattr__(self, "tilt", float(self.tilt))
        object.__setattr__(self, "tracking", float(self.tracking))

    @property
    def is_zero(self) -> bool:
        """True when no term is set: the normal force stays static."""
        return self.tilt == 0.0 and self.tracking == 0.0 and not any(self.participations)

    def participation(self, k: int) -> float:
        """The participation of mode ``k`` (0-based), 0 beyond those given."""
        return self.participations[k] if k < len(self.participations) else 0.0

    def __repr__(self) -> str:
        return summary_repr(self)


def modal_pairs(model: ActuatorModel) -> list[tuple[complex, complex]]:
    """The lightly damped pole pairs of ``model`` and their residues, lowest frequency first.

    Returns ``[(p, r), ...]`` with ``p`` the upper pole (``Im p > 0``) and ``r`` its residue in
    the model's own ``s`` unit (``G(s) = r / (s - p) + conj(r) / (s - conj(p)) + ...``),
    computed from zeros, poles and gain as products of differences (no polynomial).
    """
    poles = np.asarray(model.poles, dtype=complex)
    zeros = np.asarray(model.zeros, dtype=complex)
    out = []
    for j, p in enumerate(poles):
        if p.imag <= 0 or abs(p) == 0 or -p.real / abs(p) >= LIGHT_DAMPING:
            continue
        others = np.delete(poles, j)
        if np.any(np.abs(others - p) <= 1e-12 * abs(p)):
            f_hz = abs(p) * model.s_scale / 2 / np.pi
            raise StickslipError(
                f"the actuator model has a repeated pole pair at {f_hz:.6g} Hz; its modal term "
                "is not a simple fraction: give distinct poles"
            )
        r = model.gain * np.prod(p - zeros) / np.prod(p - others)
        out.append((complex(p), complex(r)))
    out.sort(key=lambda pr: abs(pr[0]))
    return out


def modal_model(model: ActuatorModel, pole: complex, residue: complex) -> ActuatorModel:
    """The modal term ``r / (s - p) + conj(r) / (s - conj(p))`` of :func:`modal_pairs` as a
    model of its own (input and output units of ``model``): ``2 Re(r) (s - z)`` over
    ``(s - p)(s - conj(p))`` with ``z = Re(r conj(p)) / Re(r)``, to be simulated on any input
    (the block-by-block plant), not only on a periodic one."""
    a = 2.0 * residue.real
    b = -2.0 * (residue * np.conj(pole)).real
    poles = [pole, np.conj(pole)]
    zeros = [] if a == 0.0 else [-b / a]
    return ActuatorModel(
        np.array(zeros, dtype=complex),
        np.array(poles, dtype=complex),
        a if a != 0.0 else b,
        s_unit=model.s_unit,
        input_unit=model.input_unit,
        output_unit=model.output_unit,
        name=f"{model.name} modal term at {abs(pole) * model.s_scale / 2 / np.pi:.4g} Hz",
    )
