"""The parameter registry (stickslip._motor.parameters): named groups, one entry per parameter,
read by the sweep axes, the fit's free parameters, the CLI and the motor tasks."""

from dataclasses import replace

import pytest

import stickslip as ss
from stickslip._cli.main import build_parser
from stickslip._device.bodies import LinearSlider, RotaryDisk
from stickslip._device.friction import Coulomb
from stickslip._motor.devicefile import load_device, paper_device_path
from stickslip._motor.motor import Device, Drive
from stickslip._motor.parameters import (
    FREE_PARAMETERS,
    GROUPS,
    MOTOR_AXES,
    PARAMETERS,
    TIP_GROUPS,
    axes_in,
    get_parameter,
    parameter,
    set_parameters,
)
from stickslip._motor.tasks import check_motor_result, motor_group
from stickslip._waveform.waveform import Smoothing


def test_axes_and_free_parameters_are_those_of_before():
    # the order of the CLI's axis options and of speed.csv's columns
    assert MOTOR_AXES == (
        "amplitude",
        "duty",
        "cutoff_hz",
        "mu_static",
        "mu_kinetic",
        "inertia_kg_m2",
        "contact_radius_m",
        "frequency_scale",
        "damping_scale",
        "gain_scale",
        "participation_1",
        "participation_2",
        "tilt",
        "tracking",
    )
    assert list(FREE_PARAMETERS.items()) == [
        ("mu_static", (0.1, 1.0)),
        ("mu_kinetic", (0.05, 1.0)),
        ("inertia_kg_m2", None),
        ("contact_radius_m", (3e-3, 0.06)),
        ("amplitude", (1.0, 500.0)),
        ("duty", (0.5, 1.0)),
        ("cutoff_hz", (50.0, 5000.0)),
        ("participation_1", (-0.2, 0.2)),
        ("participation_2", (-0.2, 0.2)),
        ("tilt", (-0.05, 0.05)),
        ("tracking", (-0.2, 0.2)),
    ]


def test_groups():
    assert axes_in("drive") == ("amplitude", "duty", "cutoff_hz")
    assert axes_in("friction") == ("mu_static", "mu_kinetic")
    assert axes_in("body") == ("inertia_kg_m2", "contact_radius_m")
    assert axes_in("actuator") == ("frequency_scale", "damping_scale", "gain_scale")
    assert axes_in("vertical") == ("participation_1", "participation_2", "tilt", "tracking")
    assert set(GROUPS) == {p.group for p in PARAMETERS}
    assert TIP_GROUPS == {"drive", "actuator"}
    with pytest.raises(ss.StickslipError, match="unknown parameter group"):
        axes_in("colour")  # type: ignore[arg-type]
    with pytest.raises(ss.StickslipError, match="unknown parameter 'colour'"):
        parameter("colour")


def _old_set_parameters(device, drive, values):
    """The implementation before the registry (calibrate.set_parameters at 9c5962a)."""
    fr = device.friction
    fkw = {k: values[k] for k in ("mu_static", "mu_kinetic") if k in values}
    if fkw:
        fr = replace(fr, **fkw)
    body = device.body
    bkw = {k: values[k] for k in ("inertia_kg_m2", "contact_radius_m") if k in values}
    if bkw:
        body = replace(body, **bkw)
    if "amplitude" in values:
        drive = replace(drive, amplitude=values["amplitude"])
    if "duty" in values:
        drive = replace(drive, waveform=replace(drive.waveform, duty=values["duty"]))
    if "cutoff_hz" in values:
        drive = replace(
            drive,
            smoothing=Smoothing(values["cutoff_hz"], drive.smoothing.kind, drive.smoothing.order),
        )
    return replace(device, body=body, friction=fr), drive


@pytest.mark.parametrize(
    "values",
    [
        {},
        {"mu_static": 0.55},
        {"mu_static": 0.55, "mu_kinetic": 0.3, "contact_radius_m": 0.02},
        {"amplitude": 42.0, "duty": 0.7, "cutoff_hz": 800.0, "inertia_kg_m2": 2e-5},
    ],
)
def test_set_parameters_is_what_it_was(values):
    device, drive = load_device(paper_device_path())
    assert set_parameters(device, drive, values) == _old_set_parameters(device, drive, values)
    dev, drv = set_parameters(device, drive, values)
    for k, v in values.items():
        assert get_parameter(dev, drv, k) == v


def test_parameters_a_body_lacks_are_refused():
    slider = Device(LinearSlider(mass_kg=0.01), Coulomb())
    with pytest.raises(ss.StickslipError, match="inertia_kg_m2 is not a parameter of a"):
        get_parameter(slider, Drive(), "inertia_kg_m2")
    with pytest.raises(ss.StickslipError, match="contact_radius_m is not a parameter of a"):
        set_parameters(slider, Drive(), {"contact_radius_m": 0.01})
    with pytest.raises(ss.StickslipError, match="perturbs the actuator"):
        set_parameters(slider, Drive(), {"gain_scale": 1.1})
    with pytest.raises(ss.StickslipError, match="finite"):
        set_parameters(
            Device(RotaryDisk.paper_like(), Coulomb()), Drive(), {"mu_static": float("nan")}
        )


def test_every_parameter_is_a_sweep_option():
    sweep = build_parser()._subparsers._group_actions[0].choices["sweep"]  # type: ignore[union-attr]
    options = {o for a in sweep._actions for o in a.option_strings}
    for p in PARAMETERS:
        name = {"amplitude": "amplitudes", "cutoff_hz": "cutoffs_hz"}.get(p.name, p.name)
        assert "--" + name.replace("_", "-") in options


def test_points_share_a_group_when_only_the_body_or_friction_differ():
    base = {"frequency_hz": 100.0, "method": "inverse", "amplitude": 40.0, "context": {}}
    same = [base | {"mu_static": 0.5}, base | {"mu_static": 0.6, "inertia_kg_m2": 1e-5}]
    assert len({motor_group(t) for t in same}) == 1
    other = [base | {"amplitude": 41.0}, base | {"gain_scale": 1.1}, base | {"frequency_hz": 90.0}]
    assert len({motor_group(t) for t in [base, *other]}) == 4


def test_check_motor_result():
    good = {
        "speed": 0.1, "raw_speed": 0.1, "feasible": True, "unit": "rad/s", "step_per_cycle": 1.0,
        "back_slip_per_cycle": 0.0, "stick_fraction": 0.5, "peak_input": 70.0,
        "max_tracking_error": 1e-6, "velocity_drift": 0.0, "settled": True,
    }  # fmt: skip
    check_motor_result(good)
    check_motor_result({"speed": None, "feasible": False, "reason": "input beyond the range"})
    for bad, problem in (
        (good | {"speed": None}, "speed must be a finite number"),
        (good | {"stick_fraction": float("inf")}, "stick_fraction must be a finite number"),
        (good | {"speed": True}, "speed must be a finite number"),
        (good | {"settled": 1}, "settled must be true or false"),
        ({"speed": 0.2, "feasible": False}, "an infeasible point has speed null"),
        ({k: v for k, v in good.items() if k != "peak_input"}, "peak_input is missing"),
    ):
        with pytest.raises(ValueError, match=problem):
            check_motor_result(bad)


def test_friction_numbers_are_set_together():
    # one at a time, mu_static 0.1 would meet the old mu_kinetic 0.3 and be refused
    dev = Device(RotaryDisk.paper_like(), Coulomb(0.5, 0.3))
    d, _ = set_parameters(dev, Drive(), {"mu_static": 0.1, "mu_kinetic": 0.09})
    assert (d.friction.mu_static, d.friction.mu_kinetic) == (0.1, 0.09)
