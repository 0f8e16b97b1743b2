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

Feedforward (``_feedforward``: one module per method, a base and a registry of names)
    feedforward(model, trajectory, method) -> Feedforward
    DCGain (Eq. 1), ExactInverse (Eqs. 6-9), PeriodicInverse (frequency domain)
    FeedforwardMethod, SampledMethod -> MethodOutput   the base of every method (own methods)
    exact_inverse_blocks     streaming exact inverse with carried state
    hold=... on every method "cubic" (smooth, default), "zoh"/"foh" (a DAC's: the held model)
    HeldModel, held_preview_needed_s   the model sampled with a DAC's hold, its response
    InputLimits              amplifier range and slew rate
    NormalForm, InversePlan

Actuator (``_actuator``)
    simulate(model, u, fs) -> ActuatorResponse   exact discretization, compiled recursion

Friction and device (``_friction``, ``_device``, ``_devicefile``)
    Coulomb, LuGre           friction laws (physical units)
    RotaryDisk, LinearSlider the paper's disk on three actuators; a slider
    simulate_device -> DeviceResult   body motion, stick/slip, per-cycle step, mean speed
    Device, load_device, save_device, paper_device_path

Motor, sweeps, calibration, design (``_speed``, ``_steady``, ``_sweep``, ``_speedsweep``,
``_calibrate``, ``_design``)
    Drive, motor_speed, simulate_motor -> SpeedPoint; motor_tips -> MotorTips (reusable)
    periodic_orbit -> PeriodicOrbit, block_cycles   the body's periodic steady state
    speed_sweep, fig8_findings; run_tasks, grid, EngineSettings, SweepResult, SweepInterrupted
    read_speeds, calibrate -> CalibrationResult; design -> DesignResult

Identification (``_measure``, ``_excite``, ``_fit``, ``_uncertainty``, ``_identify``)
    read_frequency_response, write_frequency_response, FrequencyResponseData   analyzer CSVs
    estimate_frequency_response (H1, Welch), estimate_periodic_response, read_time_records
    chirp, multisine, band_limited_noise -> Excitation   within an amplifier range
    write_excitation (CSV + JSON sidecar), read_excitation_sidecar -> ExcitationInfo
    fit_model -> FitResult, order_scan, fit_errors, bode_figure
    model_uncertainty -> ModelUncertainty   |dG/G|, inversion band, recommended cutoff
    identify -> Identification   the Fig. 3 workflow in one call

Beyond exact inversion (``_feedforward``: ``stable``, ``optimal``, ``zpetc``, ``shaping``;
``_control``, ``_actuator``, ``_studies``)
    NoncausalInverse, PreviewInverse, OptimalInverse, BandLimitedInverse   feedforward methods
    ZPETC, InputShaping (zv, zvd, ei shapers)                               the usual rivals
    start_iteration, IterationSettings, iterate_step   inversion-based iterative control
    PrandtlIshlinskii, TrueActuator, paper_true_actuator
    monte_carlo, compare

Hardware output (``_output``: ``dac``, ``segments``, ``formats``, ``stream``)
    DAC, quantize -> Quantized   DAC codes through the amplifier's gain, refused out of range
    with_reconstruction_filter   the actuator behind a DAC's known output low-pass
    loop_grid -> LoopGrid    whole samples holding whole periods: the frequency played
    looped_drive -> LoopedDrive   ramp-in, a seamless loop, ramp-out (``stickslip export``)
    DriveStream, Transition  input blocks at the DAC rate, changed smoothly between blocks
    LoopPlayer               an exported file's ramp-in, loop (repeated), ramp-out, by blocks
    CodeFile                 inputs as code files (``iterate``)

Positioning (``_control.positioning``, ``_control.plant``)
    plan_positioning -> PositioningPlan   the drive's pieces, steps and fine stroke for a device
    PositioningController    sensor readings in (SensorReadings), next InputBlock out
    PositionSensor, PositioningSettings, DriveEvent, Plant
    simulate_move -> MoveResult   the controller on the device model, block by block
    ActuatorStream, DevicePlant   actuator and body continued from block to block

Report (``_reproduce``)
    reproduce(out)           the paper's Sec. II and III, as ``stickslip reproduce``

Units: input in V, output in um (as the model file says), frequency in Hz, time in s; the unit of
``s`` in which a model's numbers are written is explicit (``rad/s`` or ``rad/ms``).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

# The public names load on first use (PEP 562), so ``import stickslip`` and ``stickslip --help``
# do not pay for scipy.signal and numba until something needs them.
_EXPORTS: dict[str, str] = {
    "PrandtlIshlinskii": "._actuator.hysteresis",
    "hysteresis_inverse": "._actuator.hysteresis",
    "ActuatorResponse": "._actuator.simulate",
    "simulate": "._actuator.simulate",
    "TrueActuator": "._actuator.true_actuator",
    "paper_true_actuator": "._actuator.true_actuator",
    "ActuatorStream": "._control.plant",
    "DevicePlant": "._control.plant",
    "DriveEvent": "._control.positioning",
    "InputBlock": "._control.positioning",
    "MoveResult": "._control.positioning",
    "Plant": "._control.positioning",
    "PositionSensor": "._control.positioning",
    "PositioningController": "._control.positioning",
    "PositioningPlan": "._control.positioning",
    "PositioningSettings": "._control.positioning",
    "SensorReadings": "._control.positioning",
    "plan_positioning": "._control.positioning",
    "simulate_move": "._control.positioning",
    "IterationSettings": "._control.iterative",
    "iterate_step": "._control.iterative",
    "run_iterations": "._control.iterative",
    "start_iteration": "._control.iterative",
    "Coulomb": "._device.friction",
    "LuGre": "._device.friction",
    "DeviceResult": "._device.result",
    "LinearSlider": "._device.bodies",
    "RotaryDisk": "._device.bodies",
    "simulate_device": "._device.simulate",
    "VerticalCoupling": "._device.vertical",
    "modal_pairs": "._device.vertical",
    "InputLimitError": "._errors",
    "ModelError": "._errors",
    "StickslipError": "._errors",
    "WaveformError": "._errors",
    "FeedforwardMethod": "._feedforward.base",
    "MethodOutput": "._feedforward.base",
    "SampledMethod": "._feedforward.base",
    "Feedforward": "._feedforward.core",
    "feedforward": "._feedforward.core",
    "DCGain": "._feedforward.dcgain",
    "ExactInverse": "._feedforward.exact",
    "exact_inverse_blocks": "._feedforward.exact",
    "InputLimits": "._feedforward.limits",
    "StickslipWarning": "._feedforward.limits",
    "InversePlan": "._feedforward.normalform",
    "NormalForm": "._feedforward.normalform",
    "BandLimitedInverse": "._feedforward.optimal",
    "OptimalInverse": "._feedforward.optimal",
    "PeriodicInverse": "._feedforward.periodic",
    "InputShaping": "._feedforward.shaping",
    "ei": "._feedforward.shaping",
    "zv": "._feedforward.shaping",
    "zvd": "._feedforward.shaping",
    "HeldModel": "._feedforward.held",
    "NoncausalInverse": "._feedforward.stable",
    "held_preview_needed_s": "._feedforward.stable",
    "PreviewInverse": "._feedforward.stable",
    "preview_needed_s": "._feedforward.stable",
    "with_lead_in": "._feedforward.stable",
    "actuation_times": "._feedforward.stable",
    "ActuationTimes": "._feedforward.stable",
    "ZPETC": "._feedforward.zpetc",
    "Excitation": "._identify.excite",
    "ExcitationInfo": "._identify.excite",
    "band_limited_noise": "._identify.excite",
    "chirp": "._identify.excite",
    "multisine": "._identify.excite",
    "read_excitation_sidecar": "._identify.excite",
    "write_excitation": "._identify.excite",
    "FitResult": "._identify.fit",
    "OrderScan": "._identify.fit",
    "bode_figure": "._identify.fit",
    "fit_errors": "._identify.fit",
    "fit_model": "._identify.fit",
    "order_scan": "._identify.fit",
    "FrequencyResponseData": "._identify.measure",
    "estimate_frequency_response": "._identify.measure",
    "estimate_periodic_response": "._identify.measure",
    "read_frequency_response": "._identify.measure",
    "read_time_records": "._identify.measure",
    "write_frequency_response": "._identify.measure",
    "ModelUncertainty": "._identify.uncertainty",
    "model_uncertainty": "._identify.uncertainty",
    "Identification": "._identify.workflow",
    "identify": "._identify.workflow",
    "ActuatorModel": "._model.model",
    "DiscreteModel": "._model.model",
    "S_UNITS": "._model.model",
    "StateSpace": "._model.model",
    "load_model": "._model.modelfile",
    "paper_model_path": "._model.modelfile",
    "save_model": "._model.modelfile",
    "paper_lower_order_model": "._model.paper",
    "paper_model": "._model.paper",
    "paper_state_space_model": "._model.paper",
    "load_device": "._motor.devicefile",
    "paper_device_path": "._motor.devicefile",
    "paper_speeds_path": "._motor.devicefile",
    "save_device": "._motor.devicefile",
    "Device": "._motor.motor",
    "Drive": "._motor.motor",
    "MotorTips": "._motor.motor",
    "SpeedPoint": "._motor.motor",
    "motor_speed": "._motor.motor",
    "motor_tips": "._motor.motor",
    "normal_forces": "._motor.motor",
    "simulate_motor": "._motor.motor",
    "PeriodicOrbit": "._motor.steady",
    "block_cycles": "._motor.steady",
    "periodic_orbit": "._motor.steady",
    "DAC": "._output.dac",
    "Quantized": "._output.dac",
    "quantize": "._output.dac",
    "with_reconstruction_filter": "._output.dac",
    "CodeFile": "._output.formats",
    "LoopGrid": "._output.segments",
    "LoopedDrive": "._output.segments",
    "loop_grid": "._output.segments",
    "looped_drive": "._output.segments",
    "DriveStream": "._output.stream",
    "LoopPlayer": "._output.stream",
    "Transition": "._output.stream",
    "ReproduceSettings": "._report.reproduce",
    "reproduce": "._report.reproduce",
    "CalibrationResult": "._studies.calibrate",
    "SpeedData": "._studies.calibrate",
    "calibrate": "._studies.calibrate",
    "read_speeds": "._studies.calibrate",
    "compare": "._studies.compare",
    "DesignResult": "._studies.design",
    "design": "._studies.design",
    "MonteCarloResult": "._studies.montecarlo",
    "monte_carlo": "._studies.montecarlo",
    "SpeedCurve": "._studies.speedsweep",
    "fig8_findings": "._studies.speedsweep",
    "speed_sweep": "._studies.speedsweep",
    "EngineSettings": "._sweep.engine",
    "SweepInterrupted": "._sweep.engine",
    "SweepResult": "._sweep.engine",
    "grid": "._sweep.engine",
    "run_tasks": "._sweep.engine",
    "Spectrum": "._waveform.spectral",
    "Cycloidal": "._waveform.waveform",
    "Hybrid": "._waveform.waveform",
    "Parabolic": "._waveform.waveform",
    "Samples": "._waveform.waveform",
    "Sawtooth": "._waveform.waveform",
    "Smoothing": "._waveform.waveform",
    "Trajectory": "._waveform.waveform",
    "finite_move": "._waveform.waveform",
    "periodic_trajectory": "._waveform.waveform",
    "required_sample_rate_hz": "._waveform.waveform",
}

if TYPE_CHECKING:
    from ._actuator.hysteresis import PrandtlIshlinskii, hysteresis_inverse
    from ._actuator.simulate import ActuatorResponse, simulate
    from ._actuator.true_actuator import TrueActuator, paper_true_actuator
    from ._control.iterative import IterationSettings, iterate_step, run_iterations, start_iteration
    from ._control.plant import ActuatorStream, DevicePlant
    from ._control.positioning import (
        DriveEvent,
        InputBlock,
        MoveResult,
        Plant,
        PositioningController,
        PositioningPlan,
        PositioningSettings,
        PositionSensor,
        SensorReadings,
        plan_positioning,
        simulate_move,
    )
    from ._device.bodies import LinearSlider, RotaryDisk
    from ._device.friction import Coulomb, LuGre
    from ._device.result import DeviceResult
    from ._device.simulate import simulate_device
    from ._device.vertical import VerticalCoupling, modal_pairs
    from ._errors import InputLimitError, ModelError, StickslipError, WaveformError
    from ._feedforward.base import FeedforwardMethod, MethodOutput, SampledMethod
    from ._feedforward.core import Feedforward, feedforward
    from ._feedforward.dcgain import DCGain
    from ._feedforward.exact import ExactInverse, exact_inverse_blocks
    from ._feedforward.held import HeldModel
    from ._feedforward.limits import InputLimits, StickslipWarning
    from ._feedforward.normalform import InversePlan, NormalForm
    from ._feedforward.optimal import BandLimitedInverse, OptimalInverse
    from ._feedforward.periodic import PeriodicInverse
    from ._feedforward.shaping import InputShaping, ei, zv, zvd
    from ._feedforward.stable import (
        ActuationTimes,
        NoncausalInverse,
        PreviewInverse,
        actuation_times,
        held_preview_needed_s,
        preview_needed_s,
        with_lead_in,
    )
    from ._feedforward.zpetc import ZPETC
    from ._identify.excite import (
        Excitation,
        ExcitationInfo,
        band_limited_noise,
        chirp,
        multisine,
        read_excitation_sidecar,
        write_excitation,
    )
    from ._identify.fit import FitResult, OrderScan, bode_figure, fit_errors, fit_model, order_scan
    from ._identify.measure import (
        FrequencyResponseData,
        estimate_frequency_response,
        estimate_periodic_response,
        read_frequency_response,
        read_time_records,
        write_frequency_response,
    )
    from ._identify.uncertainty import ModelUncertainty, model_uncertainty
    from ._identify.workflow import Identification, identify
    from ._model.model import S_UNITS, ActuatorModel, DiscreteModel, StateSpace
    from ._model.modelfile import load_model, paper_model_path, save_model
    from ._model.paper import paper_lower_order_model, paper_model, paper_state_space_model
    from ._motor.devicefile import load_device, paper_device_path, paper_speeds_path, save_device
    from ._motor.motor import (
        Device,
        Drive,
        MotorTips,
        SpeedPoint,
        motor_speed,
        motor_tips,
        normal_forces,
        simulate_motor,
    )
    from ._motor.steady import PeriodicOrbit, block_cycles, periodic_orbit
    from ._output.dac import DAC, Quantized, quantize, with_reconstruction_filter
    from ._output.formats import CodeFile
    from ._output.segments import LoopedDrive, LoopGrid, loop_grid, looped_drive
    from ._output.stream import DriveStream, LoopPlayer, Transition
    from ._report.reproduce import ReproduceSettings, reproduce
    from ._studies.calibrate import CalibrationResult, SpeedData, calibrate, read_speeds
    from ._studies.compare import compare
    from ._studies.design import DesignResult, design
    from ._studies.montecarlo import MonteCarloResult, monte_carlo
    from ._studies.speedsweep import SpeedCurve, fig8_findings, speed_sweep
    from ._sweep.engine import EngineSettings, SweepInterrupted, SweepResult, grid, run_tasks
    from ._waveform.spectral import Spectrum
    from ._waveform.waveform import (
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


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'stickslip' has no attribute {name!r}")
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value  # later lookups skip this function
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_EXPORTS])


__all__ = [
    "DAC",
    "S_UNITS",
    "ZPETC",
    "ActuationTimes",
    "ActuatorModel",
    "ActuatorResponse",
    "ActuatorStream",
    "BandLimitedInverse",
    "CalibrationResult",
    "CodeFile",
    "Coulomb",
    "Cycloidal",
    "DCGain",
    "DesignResult",
    "Device",
    "DevicePlant",
    "DeviceResult",
    "DiscreteModel",
    "Drive",
    "DriveEvent",
    "DriveStream",
    "EngineSettings",
    "ExactInverse",
    "Excitation",
    "ExcitationInfo",
    "Feedforward",
    "FeedforwardMethod",
    "FitResult",
    "FrequencyResponseData",
    "HeldModel",
    "Hybrid",
    "Identification",
    "InputBlock",
    "InputLimitError",
    "InputLimits",
    "InputShaping",
    "InversePlan",
    "IterationSettings",
    "LinearSlider",
    "LoopGrid",
    "LoopPlayer",
    "LoopedDrive",
    "LuGre",
    "MethodOutput",
    "ModelError",
    "ModelUncertainty",
    "MonteCarloResult",
    "MotorTips",
    "MoveResult",
    "NoncausalInverse",
    "NormalForm",
    "OptimalInverse",
    "OrderScan",
    "Parabolic",
    "PeriodicInverse",
    "PeriodicOrbit",
    "Plant",
    "PositionSensor",
    "PositioningController",
    "PositioningPlan",
    "PositioningSettings",
    "PrandtlIshlinskii",
    "PreviewInverse",
    "Quantized",
    "ReproduceSettings",
    "RotaryDisk",
    "SampledMethod",
    "Samples",
    "Sawtooth",
    "SensorReadings",
    "Smoothing",
    "Spectrum",
    "SpeedCurve",
    "SpeedData",
    "SpeedPoint",
    "StateSpace",
    "StickslipError",
    "StickslipWarning",
    "SweepInterrupted",
    "SweepResult",
    "Trajectory",
    "Transition",
    "TrueActuator",
    "VerticalCoupling",
    "WaveformError",
    "actuation_times",
    "band_limited_noise",
    "block_cycles",
    "bode_figure",
    "calibrate",
    "chirp",
    "compare",
    "design",
    "ei",
    "estimate_frequency_response",
    "estimate_periodic_response",
    "exact_inverse_blocks",
    "feedforward",
    "fig8_findings",
    "finite_move",
    "fit_errors",
    "fit_model",
    "grid",
    "held_preview_needed_s",
    "hysteresis_inverse",
    "identify",
    "iterate_step",
    "load_device",
    "load_model",
    "loop_grid",
    "looped_drive",
    "modal_pairs",
    "model_uncertainty",
    "monte_carlo",
    "motor_speed",
    "motor_tips",
    "multisine",
    "normal_forces",
    "order_scan",
    "paper_device_path",
    "paper_lower_order_model",
    "paper_model",
    "paper_model_path",
    "paper_speeds_path",
    "paper_state_space_model",
    "paper_true_actuator",
    "periodic_orbit",
    "periodic_trajectory",
    "plan_positioning",
    "preview_needed_s",
    "quantize",
    "read_excitation_sidecar",
    "read_frequency_response",
    "read_speeds",
    "read_time_records",
    "reproduce",
    "required_sample_rate_hz",
    "run_iterations",
    "run_tasks",
    "save_device",
    "save_model",
    "simulate",
    "simulate_device",
    "simulate_motor",
    "simulate_move",
    "speed_sweep",
    "start_iteration",
    "with_lead_in",
    "with_reconstruction_filter",
    "write_excitation",
    "write_frequency_response",
    "zv",
    "zvd",
]
