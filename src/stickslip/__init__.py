"""stickslip: drive piezo stick-slip (inertial reaction) positioners fast and precisely.

The pipeline, one module per step (implementation in private modules; import from here):

Models (``_model``, ``_modelfile``, ``_paper``)
    ActuatorModel            zeros/poles/gain with explicit units; frequency_response(f_hz),
                             state_space(), discretize(fs) (ZOH), conversions to/from scipy and
                             python-control
    StateSpace, DiscreteModel
    load_model, save_model   human-editable TOML model files
    paper_model, paper_lower_order_model, paper_state_space_model, paper_model_path

Waveforms (``_waveform``)
    Sawtooth, Parabolic, Cycloidal, Hybrid, Samples   one-cycle shapes (ramp fraction ``duty``)
    Smoothing                zero-phase smoothing of Remark 2 (default 500 Hz Butterworth)
    periodic_trajectory, finite_move -> Trajectory   samples with exact derivatives
    required_sample_rate_hz

Feedforward (``_feedforward``)
    feedforward(model, trajectory, method) -> Feedforward
    DCGain (Eq. 1), ExactInverse (Eqs. 6-9), PeriodicInverse (frequency domain)
    exact_inverse_blocks     streaming exact inverse with carried state
    InputLimits              amplifier range and slew rate
    NormalForm, InversePlan

Actuator (``_actuator``)
    simulate(model, u, fs) -> ActuatorResponse   exact discretization, compiled recursion

Report (``_reproduce``)
    reproduce(out)           the paper's Sec. II and III-B, as ``stickslip reproduce``

Units: input in V, output in um (as the model file says), frequency in Hz, time in s; the unit of
``s`` in which a model's numbers are written is explicit (``rad/s`` or ``rad/ms``).
"""

from __future__ import annotations

__version__ = "0.1.0"

from ._actuator import ActuatorResponse, simulate
from ._errors import InputLimitError, ModelError, StickslipError, WaveformError
from ._feedforward import (
    DCGain,
    ExactInverse,
    Feedforward,
    InputLimits,
    InversePlan,
    NormalForm,
    PeriodicInverse,
    StickslipWarning,
    exact_inverse_blocks,
    feedforward,
)
from ._model import S_UNITS, ActuatorModel, DiscreteModel, StateSpace
from ._modelfile import load_model, paper_model_path, save_model
from ._paper import paper_lower_order_model, paper_model, paper_state_space_model
from ._reproduce import ReproduceSettings, reproduce
from ._spectral import Spectrum
from ._waveform import (
    Cycloidal,
    Hybrid,
    Parabolic,
    Samples,
    Sawtooth,
    Smoothing,
    Trajectory,
    finite_move,
    periodic_trajectory,
    required_sample_rate_hz,
)

__all__ = [
    "S_UNITS",
    "ActuatorModel",
    "ActuatorResponse",
    "Cycloidal",
    "DCGain",
    "DiscreteModel",
    "ExactInverse",
    "Feedforward",
    "Hybrid",
    "InputLimitError",
    "InputLimits",
    "InversePlan",
    "ModelError",
    "NormalForm",
    "Parabolic",
    "PeriodicInverse",
    "ReproduceSettings",
    "Samples",
    "Sawtooth",
    "Smoothing",
    "Spectrum",
    "StateSpace",
    "StickslipError",
    "StickslipWarning",
    "Trajectory",
    "WaveformError",
    "exact_inverse_blocks",
    "feedforward",
    "finite_move",
    "load_model",
    "paper_lower_order_model",
    "paper_model",
    "paper_model_path",
    "paper_state_space_model",
    "periodic_trajectory",
    "reproduce",
    "required_sample_rate_hz",
    "save_model",
    "simulate",
]
