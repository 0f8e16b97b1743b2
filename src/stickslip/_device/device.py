"""The device: a body on its actuators, the friction at the contacts, and the actuators' models."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .._errors import StickslipError
from .._model.model import ActuatorModel
from .._summary import summary_repr
from .bodies import LinearSlider, RotaryDisk
from .friction import Coulomb, FrictionModel
from .vertical import VerticalCoupling

__all__ = ["Device"]


@dataclass(frozen=True)
class Device:
    """A stick-slip device: the body, the friction at its contacts, and its actuators.

    The same input voltage drives every actuator. ``actuators`` gives each actuator's own model
    (V -> um), when they differ from the model the drive is computed from; ``actuator_gains``
    scales each actuator's tip motion. By default both are None: identical actuators, each the
    drive's model. The friction reaction on the actuators is neglected, as in the paper.
    ``vertical`` is the vertical motion of the actuator tips (:class:`VerticalCoupling`), which
    modulates the normal force at the contacts; None (default): the static load.
    """

    body: RotaryDisk | LinearSlider
    friction: FrictionModel = field(default_factory=Coulomb)
    actuator_gains: tuple[float, ...] | None = None
    name: str = ""
    actuators: tuple[ActuatorModel, ...] | None = None
    vertical: VerticalCoupling | None = None

    def __post_init__(self) -> None:
        if self.vertical is not None and not isinstance(self.vertical, VerticalCoupling):
            raise StickslipError(
                f"vertical must be a VerticalCoupling or None, got {type(self.vertical).__name__}"
            )
        if self.actuators is not None:
            a = tuple(self.actuators)
            if len(a) != self.body.n_actuators or not all(isinstance(m, ActuatorModel) for m in a):
                raise StickslipError(
                    f"actuators needs {self.body.n_actuators} actuator models (one per actuator), "
                    f"got {len(a)}"
                )
            bad = [m.output_unit for m in a if m.output_unit != "um"]
            if bad:
                raise StickslipError(
                    f"the actuator models must give the tip motion in um, got {bad[0]!r}"
                )
            object.__setattr__(self, "actuators", a)
        if self.actuator_gains is not None:
            g = tuple(float(x) for x in self.actuator_gains)
            if len(g) != self.body.n_actuators or not all(math.isfinite(x) for x in g):
                raise StickslipError(
                    f"actuator_gains needs {self.body.n_actuators} finite numbers, got {g}"
                )
            object.__setattr__(self, "actuator_gains", g)

    @property
    def speed_unit(self) -> str:
        return self.body.velocity_unit

    def __repr__(self) -> str:
        return summary_repr(self)
