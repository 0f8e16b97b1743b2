"""The model of the paper, Table I and Eq. (5), built in.

Source: "Inversion-based Precision-Positioning of Switching Inertial Reaction Devices",
Sec. II-A. s is in rad/ms, K = 0.2173, input in V, output (actuator-tip displacement) in um.
"""

from __future__ import annotations

import numpy as np

from .._model.model import ActuatorModel

#: Table I zeros (rad/ms).
PAPER_ZEROS = (-0.1184 + 2.9233j, -0.1184 - 2.9233j, -94.248, -94.248)
#: Table I poles (rad/ms).
PAPER_POLES = (
    -0.1209 + 2.8495j,
    -0.1209 - 2.8495j,
    -0.1097 + 3.1888j,
    -0.1097 - 3.1888j,
    -11.938,
    -11.938,
)
#: Gain K of Eq. (2) with s in rad/ms.
PAPER_GAIN = 0.2173
#: The phase-compensating pairs z3,4 and p5,6 (rad/ms).
PHASE_COMPENSATING_ZEROS = (-94.248, -94.248)
PHASE_COMPENSATING_POLES = (-11.938, -11.938)

#: Eq. (5): the paper's (rounded) minimal realization, time in ms.
PAPER_A = np.array(
    [
        [-0.110, 3.189, 0.085, 0, 0, 0],
        [-3.189, -0.110, -2.486, 0, -0.006, 0],
        [0, 0, -0.121, 5.699, 0.422, 0],
        [0, 0, -1.425, -0.121, 3.480, 0],
        [0, 0, 0, 0, -11.938, 4.000],
        [0, 0, 0, 0, 0, -11.938],
    ]
)
PAPER_B = np.array([0, 0, 0, 0, 0, 3.729]).reshape(6, 1)
PAPER_C = np.array([1.330, 0, 6.501, 0, 0.015, 0]).reshape(1, 6)

#: The maximum tracking errors the paper measured at 200 Hz (Sec. III-C), um.
PAPER_MEASURED_MAX_ERROR_200HZ_UM = {"dc_gain": 17.4, "inverse": 1.6}


def paper_model() -> ActuatorModel:
    """The phase-compensated model of Table I (6 poles, 4 zeros, DC gain 1.3999 um/V).

    Returns
    -------
    ActuatorModel
        Eq. (2) with Table I's zeros and poles and ``K = 0.2173``, written with ``s`` in rad/ms;
        input in V, output (the actuator-tip displacement) in um.

    Examples
    --------
    >>> import stickslip as ss
    >>> model = ss.paper_model()
    >>> f"{model.dc_gain:.5f} {model.unit}", model.relative_degree, model.is_minimum_phase
    ('1.39995 um/V', 2, True)
    >>> [round(float(f), 1) for f, zeta in model.resonances()]  # Hz
    [453.9, 507.8]
    """
    return ActuatorModel.from_zpk(
        PAPER_ZEROS,
        PAPER_POLES,
        PAPER_GAIN,
        s_unit="rad/ms",
        input_unit="V",
        output_unit="um",
        name="paper Table I (phase-compensated)",
    )


def paper_lower_order_model() -> ActuatorModel:
    """Table I without z3,4 and p5,6 (Fig. 3, dashed line), with the same DC gain."""
    return paper_model().without(
        zeros=PHASE_COMPENSATING_ZEROS,
        poles=PHASE_COMPENSATING_POLES,
        keep_dc_gain=True,
        name="paper lower-order (no phase compensation)",
    )


def paper_state_space_model() -> ActuatorModel:
    """The model given by the rounded matrices of Eq. (5) (time in ms)."""
    return ActuatorModel.from_state_space(
        PAPER_A, PAPER_B, PAPER_C, 0.0, s_unit="rad/ms", name="paper Eq. (5)"
    )


__all__ = [
    "PAPER_A",
    "PAPER_B",
    "PAPER_C",
    "PAPER_GAIN",
    "PAPER_MEASURED_MAX_ERROR_200HZ_UM",
    "PAPER_POLES",
    "PAPER_ZEROS",
    "PHASE_COMPENSATING_POLES",
    "PHASE_COMPENSATING_ZEROS",
    "paper_lower_order_model",
    "paper_model",
    "paper_state_space_model",
]
