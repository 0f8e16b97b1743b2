"""The bodies of a stick-slip device: the paper's rotary disk and a linear slider.

Both are the same problem in *contact coordinates* for the simulator: ``s = R theta`` (or
``s = x``), an effective mass ``m_eff = J / R²`` (or ``m``), ``m_eff s'' = sum_i F_i``, and a
total normal force ``m g + preload`` shared equally by the contacts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

from .._errors import StickslipError
from .checks import MAX_ACTUATORS, count, one_of, physical
from .friction import Coulomb, FrictionModel

__all__ = ["BODIES", "G_M_PER_S2", "Body", "LinearSlider", "RotaryDisk", "body_kind"]

G_M_PER_S2 = 9.81
"""Gravitational acceleration used for the normal force (m/s²)."""


@dataclass(frozen=True, slots=True)
class RotaryDisk:
    """A disk resting on ``n_actuators`` actuator tips at contact radius ``R`` (the paper's device).

    Parameters
    ----------
    inertia_kg_m2
        rotational inertia ``J`` about the axis (kg·m²). A uniform disk of mass
        ``m`` and radius ``a`` has ``J = m a² / 2``.
    contact_radius_m
        radius ``R`` of the contact points (m); of the order of 1-2 cm for the
        paper's device.
    mass_kg
        disk mass ``m`` (kg); sets the normal force.
    preload_n
        extra normal force pressing the disk on the contacts, total over all
        contacts (N); default 0 (the disk rests under its own weight).
    n_actuators
        number of actuators (contacts); default 3 (the paper's 120° layout).

    The disk sticks to identical tips while the tip acceleration stays below
    ``mu_s g (R / R_g)² (1 + preload / (m g))`` with ``J = m R_g²``
    (see :meth:`stick_acceleration_limit_m_per_s2`).
    """

    kind: ClassVar[str] = "disk"  # its key in BODIES
    inertia_kg_m2: float
    contact_radius_m: float
    mass_kg: float
    preload_n: float = 0.0
    n_actuators: int = 3

    def __post_init__(self) -> None:
        physical("inertia_kg_m2", self.inertia_kg_m2, "give J in kg m^2, e.g. 2.5e-5")
        physical("contact_radius_m", self.contact_radius_m, "give R in metres, e.g. 0.02")
        physical("mass_kg", self.mass_kg, "give the disk mass in kg, e.g. 0.034")
        physical(
            "preload_n", self.preload_n, "use 0 for a disk resting under its weight", zero=True
        )
        count(
            "n_actuators", self.n_actuators, "use 3 for the paper's device", maximum=MAX_ACTUATORS
        )

    @classmethod
    def paper_like(cls) -> RotaryDisk:
        """A plausible version of the paper's device (not measured values).

        Glass disk (density 2500 kg/m³) of radius 38 mm and thickness 3 mm: mass 0.0340 kg,
        ``J = m a² / 2 = 2.45e-5 kg·m²`` (radius of gyration 26.9 mm); contacts at
        ``R = 20 mm`` on three actuators; no preload. With ``mu_s = 0.5`` the stick limit is
        about 2.7 m/s² (PHYSICS.md: 2.5-3 m/s²).
        """
        radius, thickness, density = 0.038, 0.003, 2500.0
        mass = density * math.pi * radius**2 * thickness
        return cls(
            inertia_kg_m2=0.5 * mass * radius**2,
            contact_radius_m=0.020,
            mass_kg=mass,
            preload_n=0.0,
            n_actuators=3,
        )

    @property
    def lever_m(self) -> float:
        """Contact displacement per unit of body coordinate: ``R`` (m/rad)."""
        return float(self.contact_radius_m)

    @property
    def effective_mass_kg(self) -> float:
        """Mass seen at the contact radius, ``J / R²`` (kg)."""
        return float(self.inertia_kg_m2) / float(self.contact_radius_m) ** 2

    @property
    def normal_force_n(self) -> float:
        """Total normal force on all contacts, ``m g + preload`` (N)."""
        return float(self.mass_kg) * G_M_PER_S2 + float(self.preload_n)

    @property
    def position_unit(self) -> str:
        return "rad"

    @property
    def velocity_unit(self) -> str:
        return "rad/s"

    def stick_acceleration_limit_m_per_s2(self, friction: FrictionModel | None = None) -> float:
        """Largest tip acceleration (m/s², tangential) the disk follows without slipping.

        ``mu_s (m g + preload) / (J / R²) = mu_s g (R/R_g)² (1 + preload/(m g))`` for identical
        tips; ``friction`` defaults to ``Coulomb()``.
        """
        mu_s = (friction or Coulomb()).mu_static
        return mu_s * self.normal_force_n / self.effective_mass_kg


@dataclass(frozen=True, slots=True)
class LinearSlider:
    """A mass carried by ``n_actuators`` tips moving along one axis.

    Parameters
    ----------
    mass_kg
        slider mass ``m`` (kg).
    n_actuators
        number of actuators (contacts); default 1.
    preload_n
        extra normal force pressing the slider on the contacts, total (N); default 0.

    Stick limit for identical tips: ``mu_s g (1 + preload / (m g))``.
    """

    kind: ClassVar[str] = "slider"  # its key in BODIES
    mass_kg: float
    n_actuators: int = 1
    preload_n: float = 0.0

    def __post_init__(self) -> None:
        physical("mass_kg", self.mass_kg, "give the slider mass in kg, e.g. 0.01")
        count(
            "n_actuators",
            self.n_actuators,
            "use 1 for a slider on one actuator",
            maximum=MAX_ACTUATORS,
        )
        physical(
            "preload_n", self.preload_n, "use 0 for a slider resting under its weight", zero=True
        )

    @property
    def lever_m(self) -> float:
        """Contact displacement per unit of body coordinate: 1 (m/m)."""
        return 1.0

    @property
    def effective_mass_kg(self) -> float:
        return float(self.mass_kg)

    @property
    def normal_force_n(self) -> float:
        """Total normal force on all contacts, ``m g + preload`` (N)."""
        return float(self.mass_kg) * G_M_PER_S2 + float(self.preload_n)

    @property
    def position_unit(self) -> str:
        return "m"

    @property
    def velocity_unit(self) -> str:
        return "m/s"

    def stick_acceleration_limit_m_per_s2(self, friction: FrictionModel | None = None) -> float:
        """Largest tip acceleration (m/s²) the slider follows without slipping (identical tips)."""
        mu_s = (friction or Coulomb()).mu_static
        return mu_s * self.normal_force_n / self.effective_mass_kg


Body = RotaryDisk | LinearSlider
"""A body the device simulator can drive."""

BODIES: dict[str, type[RotaryDisk] | type[LinearSlider]] = {
    RotaryDisk.kind: RotaryDisk,
    LinearSlider.kind: LinearSlider,
}
"""The bodies by their ``kind``: what device files accept (``[device] kind``, its other keys
the body's fields). A new body is its class (a frozen dataclass with ``kind``, ``n_actuators``,
``lever_m``, ``effective_mass_kg``, ``normal_force_n`` and its units) and its entry here."""


def body_kind(kind: str, *, what: str = "kind") -> type[RotaryDisk] | type[LinearSlider]:
    """The body class called ``kind`` in :data:`BODIES`.

    Parameters
    ----------
    kind
        A key of :data:`BODIES` (``"disk"``, ``"slider"``).
    what
        What the caller calls the name, for the error message.

    Returns
    -------
    type
        The body's class.
    """
    cls = BODIES.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise StickslipError(f"{what} must be {one_of(BODIES)}, got {kind!r}")
    return cls
