"""Friction laws for the contacts of a stick-slip device (steel ball on glass).

Two interchangeable models, both small frozen dataclasses in physical (SI) units that satisfy
the :class:`FrictionModel` protocol, registered by name in :data:`FRICTION_LAWS`:

* :class:`Coulomb` -- static/kinetic (set-valued) Coulomb friction with an optional viscous term.
  The device simulator integrates it with an exact, event-located stick/slip scheme.
* :class:`LuGre` -- the dynamic bristle model of Canudas de Wit, Olsson, Åström and Lischinsky,
  "A new model for control of systems with friction", IEEE TAC 40(3), 1995, with pre-sliding
  (bristle) compliance and the Stribeck effect.

Sign convention used everywhere: ``v`` is the relative sliding velocity of the *body* with
respect to the actuator tip at a contact (m/s), and the friction force on the body at that
contact opposes ``v``.

The coefficients are per contact and scaled by that contact's normal force ``N`` (N):
``F_C = mu_kinetic * N`` (Coulomb level) and ``F_S = mu_static * N`` (static level).

Default values are plausible for dry steel on glass (handbook ranges: static 0.3-0.7,
kinetic 0.2-0.4); they are not measured values of the paper's device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

from .._errors import StickslipError
from .checks import PHYSICAL_RANGE, one_of

__all__ = ["FRICTION_LAWS", "Coulomb", "FrictionModel", "LuGre", "friction_law"]


@runtime_checkable
class FrictionModel(Protocol):
    """What the device simulator needs from a friction model.

    Attributes
    ----------
    mu_static
        static friction coefficient (dimensionless), ``F_S = mu_static * N``.
    mu_kinetic
        kinetic (Coulomb) coefficient (dimensionless), ``F_C = mu_kinetic * N``.
    name
        short model name, its key in :data:`FRICTION_LAWS` (``"coulomb"``, ``"lugre"``).
    """

    @property
    def mu_static(self) -> float: ...

    @property
    def mu_kinetic(self) -> float: ...

    @property
    def name(self) -> str: ...


def _check_finite(name: str, value: float, *, positive: bool, fix: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise StickslipError(f"{name} must be a real number, got {value!r}; {fix}") from None
    if not math.isfinite(x) or (x <= 0.0 if positive else x < 0.0):
        bound = "> 0" if positive else ">= 0"
        raise StickslipError(f"{name} must be finite and {bound}, got {value!r}; {fix}")
    if x > PHYSICAL_RANGE[1]:
        raise StickslipError(
            f"{name} = {value!r} is more than the {PHYSICAL_RANGE[1]:g} (SI units) the "
            f"simulation handles; {fix}"
        )
    return x


def _check_mu(mu_static: float, mu_kinetic: float) -> None:
    _check_finite("mu_kinetic", mu_kinetic, positive=True, fix="use e.g. 0.3 for steel on glass")
    _check_finite("mu_static", mu_static, positive=True, fix="use e.g. 0.5 for steel on glass")
    if mu_static < mu_kinetic:
        raise StickslipError(
            f"mu_static ({mu_static}) is below mu_kinetic ({mu_kinetic}); "
            "set mu_static >= mu_kinetic"
        )


@dataclass(frozen=True, slots=True)
class Coulomb:
    """Static/kinetic Coulomb friction with an optional viscous term, per contact.

    While a contact sticks (zero relative velocity) it transmits any tangential force up to
    ``mu_static * N``; while it slips the force on the body is
    ``-mu_kinetic * N * sign(v) - viscous_n_s_per_m * v``.

    Parameters
    ----------
    mu_static
        static coefficient (dimensionless); default 0.5 (dry steel on glass).
    mu_kinetic
        kinetic coefficient (dimensionless); default 0.3 (dry steel on glass).
    viscous_n_s_per_m
        viscous coefficient per contact (N·s/m); default 0 (dry contact).
    """

    name: ClassVar[str] = "coulomb"  # its key in FRICTION_LAWS
    mu_static: float = 0.5
    mu_kinetic: float = 0.3
    viscous_n_s_per_m: float = 0.0

    def __post_init__(self) -> None:
        _check_mu(self.mu_static, self.mu_kinetic)
        _check_finite(
            "viscous_n_s_per_m", self.viscous_n_s_per_m, positive=False, fix="use 0 for dry"
        )


@dataclass(frozen=True, slots=True)
class LuGre:
    """LuGre dynamic friction (Canudas de Wit et al., IEEE TAC 40(3), 1995), per contact.

    With ``v`` the relative sliding velocity (m/s) and ``z`` the mean bristle deflection (m)::

        g(v)  = F_C + (F_S - F_C) * exp(-(v / v_s)**2)          [N]
        dz/dt = v - sigma0 * |v| * z / g(v)                     [m/s]
        F     = sigma0 * z + sigma1 * dz/dt + sigma2 * v        [N], opposing v

    with ``F_C = mu_kinetic * N`` and ``F_S = mu_static * N``. In steady sliding
    ``F = g(v) sign(v) + sigma2 v`` (Stribeck curve); at small displacements the contact
    behaves as a spring ``sigma0`` with damping ``sigma1 + sigma2`` (pre-sliding).

    Defaults (plausible for a ~3 mm steel ball pressed by ~0.1 N on glass, not measured):

    * ``sigma0_n_per_m = 1e6`` N/m -- Hertz-Mindlin tangential contact stiffness
      ``8 G* a`` is of order 1e6 N/m for a contact radius ``a`` of about 10 µm; pre-sliding
      displacement ``F_S / sigma0`` is then tens of nm.
    * ``sigma1_n_s_per_m = 100`` N·s/m -- bristle damping, damping ratio of order 0.3 for the
      contact resonance of a ~0.02 kg share of the body on one contact.
    * ``sigma2_n_s_per_m = 0`` N·s/m -- no viscous friction (dry contact).
    * ``mu_static = 0.5``, ``mu_kinetic = 0.3``.
    * ``stribeck_velocity_m_per_s = 1e-3`` m/s (the value used by Canudas de Wit et al.).
    """

    name: ClassVar[str] = "lugre"  # its key in FRICTION_LAWS
    sigma0_n_per_m: float = 1.0e6
    sigma1_n_s_per_m: float = 100.0
    sigma2_n_s_per_m: float = 0.0
    mu_static: float = 0.5
    mu_kinetic: float = 0.3
    stribeck_velocity_m_per_s: float = 1.0e-3

    def __post_init__(self) -> None:
        _check_finite("sigma0_n_per_m", self.sigma0_n_per_m, positive=True, fix="use e.g. 1e6")
        _check_finite("sigma1_n_s_per_m", self.sigma1_n_s_per_m, positive=False, fix="use e.g. 100")
        _check_finite("sigma2_n_s_per_m", self.sigma2_n_s_per_m, positive=False, fix="use 0")
        _check_mu(self.mu_static, self.mu_kinetic)
        _check_finite(
            "stribeck_velocity_m_per_s",
            self.stribeck_velocity_m_per_s,
            positive=True,
            fix="use e.g. 1e-3",
        )


FRICTION_LAWS: dict[str, type[Coulomb] | type[LuGre]] = {Coulomb.name: Coulomb, LuGre.name: LuGre}
"""The friction laws by their ``name``: what device files (``[friction] model``),
``stickslip calibrate --friction`` and the sweep tasks accept. A new law is its class (a frozen
dataclass with ``mu_static``, ``mu_kinetic`` and a ``name``), its entry here, and its scheme in
the device simulator."""


def friction_law(name: str, *, what: str = "friction") -> type[Coulomb] | type[LuGre]:
    """The friction law called ``name`` in :data:`FRICTION_LAWS`.

    Parameters
    ----------
    name
        A key of :data:`FRICTION_LAWS` (``"coulomb"``, ``"lugre"``).
    what
        What the caller calls the name, for the error message.

    Returns
    -------
    type
        The law's class.
    """
    law = FRICTION_LAWS.get(name) if isinstance(name, str) else None
    if law is None:
        raise StickslipError(f"{what} must be {one_of(FRICTION_LAWS)}, got {name!r}")
    return law
