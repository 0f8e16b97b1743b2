"""The grouped arguments of the device kernels (named tuples, which numba compiles as structs).

Every kernel takes the same first groups, then its friction law and its own work arrays::

    kernel(tips, body, start, record, law, work)

* :class:`Tips` -- what is imposed at each contact, sampled: the tip position and velocity
  (``(n_contacts, n_samples)``), the sample interval, and the normal force at each contact
  relative to its static load (``(n_contacts, n_samples)``, or ``(n_contacts, 0)``: constant).
* :class:`BodyConstants` -- the body in contact coordinates: effective mass and lever.
* :class:`Start` -- the body's initial position and velocity (contact coordinates).
* :class:`Record` -- the output arrays the kernel fills, one entry per sample, and the
  stick/slip transitions.
* the law -- :class:`~stickslip._device.coulomb.CoulombLaw` or
  :class:`~stickslip._device.lugre.LuGreLaw`, the contact law per contact in forces (N).
* the work arrays of the scheme (states, per-contact scratch), defined beside its kernel.

All lengths in m, velocities in m/s, forces in N, times in s; positions and velocities are in
contact coordinates (``s = R theta`` on a disk) until the kernel or :func:`simulate_device`
divides them by the lever.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

__all__ = ["BodyConstants", "Record", "Start", "Tips"]


class Tips(NamedTuple):
    """The imposed motion at each contact: samples at ``k * sample_interval_s``.

    Between samples the tip motion is the cubic Hermite interpolant of position and velocity.
    ``normal_ratio`` is ``N_i(t) / N0_i`` at the samples, not clipped (the kernels take
    ``max(0, .)`` of its linear interpolant, so a zero crossing inside an interval is a
    lift-off or touchdown there); with no columns the normal force is the static ``N0_i``.
    """

    position_m: NDArray[np.float64]  # (n_contacts, n_samples), C-contiguous
    velocity_m_per_s: NDArray[np.float64]  # (n_contacts, n_samples), C-contiguous
    sample_interval_s: float
    normal_ratio: NDArray[np.float64] = np.empty((1, 0))  # (n_contacts, n_samples), or no columns


class BodyConstants(NamedTuple):
    """The body in contact coordinates: ``m_eff s'' = sum_i F_i``."""

    effective_mass_kg: float  # J / R² for a disk, m for a slider
    lever_m: float  # contact displacement per unit of body coordinate (R, or 1)


class Start(NamedTuple):
    """The body's state at t = 0, in contact coordinates."""

    position_m: float
    velocity_m_per_s: float


class Record(NamedTuple):
    """What a kernel writes: one entry per sample, and the transitions (up to their capacity).

    ``position`` and ``velocity`` hold contact coordinates (m, m/s) during the run; ``t_s`` and
    the body units are filled afterwards (:func:`~stickslip._device.numerics.times_and_body_units`,
    or by the kernel itself where it says so).
    """

    t_s: NDArray[np.float64]
    position: NDArray[np.float64]
    velocity: NDArray[np.float64]
    friction_force_n: NDArray[np.float64]
    stick: NDArray[np.bool_]
    transition_t_s: NDArray[np.float64]
    transition_to_stick: NDArray[np.bool_]

    @classmethod
    def empty(cls, n_samples: int) -> Record:
        """Uninitialised arrays for ``n_samples`` samples and room for ``n_samples // 2 + 64``
        (at least 64) transitions."""
        cap = max(64, n_samples // 2 + 64)
        return cls(
            np.empty(n_samples),
            np.empty(n_samples),
            np.empty(n_samples),
            np.empty(n_samples),
            np.empty(n_samples, dtype=np.bool_),
            np.empty(cap),
            np.empty(cap, dtype=np.bool_),
        )
