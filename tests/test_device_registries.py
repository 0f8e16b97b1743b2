"""The friction-law and body registries (stickslip._device: FRICTION_LAWS, BODIES) are what
device files, ``stickslip calibrate --friction`` and the sweep tasks read."""

from __future__ import annotations

import argparse
import math
import subprocess
import sys

import pytest

from stickslip._cli.calibrate import _start_device
from stickslip._cli.main import build_parser
from stickslip._device.bodies import BODIES, LinearSlider, RotaryDisk, body_kind
from stickslip._device.friction import FRICTION_LAWS, Coulomb, LuGre, friction_law
from stickslip._errors import StickslipError
from stickslip._motor.devicefile import device_from_dict, device_to_dict, load_device, save_device
from stickslip._motor.motor import Device
from stickslip._motor.tasks import speed_task

# one sample body per registered kind (a new body needs one here: checked below)
SAMPLE_BODIES = {
    "disk": RotaryDisk(2e-5, 0.015, 0.03, 0.2, 3),
    "slider": LinearSlider(0.01, n_actuators=2, preload_n=0.05),
}


def test_registries_are_keyed_by_their_members_names():
    assert set(FRICTION_LAWS) == {"coulomb", "lugre"}
    assert set(BODIES) == {"disk", "slider"}
    for name, law in FRICTION_LAWS.items():
        assert law.name == name == law().name
        assert friction_law(name) is law
    for kind, body in BODIES.items():
        assert body.kind == kind
        assert body_kind(kind) is body
    assert set(SAMPLE_BODIES) == set(BODIES)
    for kind, body in SAMPLE_BODIES.items():
        assert type(body) is BODIES[kind]


@pytest.mark.parametrize("kind", sorted(BODIES))
@pytest.mark.parametrize("name", sorted(FRICTION_LAWS))
def test_every_registered_law_and_body_round_trips_through_a_device_file(tmp_path, name, kind):
    """Each registered law on each registered body is written under its name and kind and
    read back equal."""
    device = Device(SAMPLE_BODIES[kind], FRICTION_LAWS[name](mu_static=0.55, mu_kinetic=0.35))
    assert device_to_dict(device)["friction"]["model"] == name
    assert device_to_dict(device)["device"]["kind"] == kind
    path = tmp_path / "d.toml"
    save_device(device, path)
    back, _ = load_device(path)
    assert back == device
    assert device_from_dict(device_to_dict(device)) == device


def test_device_files_refuse_names_outside_the_registries_listing_them():
    body = {"kind": "slider", "mass_kg": 0.01}
    with pytest.raises(StickslipError, match="friction model") as info:
        device_from_dict({"device": body, "friction": {"model": "glue"}}, source="f.toml")
    assert all(repr(name) in str(info.value) for name in FRICTION_LAWS)
    with pytest.raises(StickslipError, match="kind") as info:
        device_from_dict({"device": {"kind": "cube"}, "friction": {}}, source="f.toml")
    assert all(repr(kind) in str(info.value) for kind in BODIES)


def _calibrate_friction_action() -> argparse.Action:
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    calibrate = sub.choices["calibrate"]
    return next(a for a in calibrate._actions if "--friction" in a.option_strings)


def test_calibrate_offers_exactly_the_registered_laws():
    """``--friction`` takes the registry's names, and each gives a start device with that law
    (keeping the start device's coefficients)."""
    assert list(_calibrate_friction_action().choices) == list(FRICTION_LAWS)
    parser = build_parser()
    for name, law in FRICTION_LAWS.items():
        args = parser.parse_args(["calibrate", "s.csv", "-o", "o.toml", "--friction", name])
        device, _ = _start_device(None, args.friction)
        assert type(device.friction) is law
        assert device.friction.mu_static == Coulomb().mu_static
    with pytest.raises(SystemExit):
        parser.parse_args(["calibrate", "s.csv", "-o", "o.toml", "--friction", "glue"])


def test_speed_task_takes_the_registered_laws():
    with pytest.raises(StickslipError, match="friction must be") as info:
        speed_task({"frequency_hz": 100, "method": "dc-gain", "friction": "glue"})
    assert all(repr(name) in str(info.value) for name in FRICTION_LAWS)
    speeds = {
        name: speed_task(
            {
                "frequency_hz": 200,
                "method": "dc-gain",
                "friction": name,
                "cycles": 4,
                "steady_cycles": 2,
            }
        )["speed"]
        for name in FRICTION_LAWS
    }
    assert all(math.isfinite(s) for s in speeds.values())
    assert speeds["coulomb"] != speeds["lugre"]  # each name ran its own law


def test_friction_law_and_body_kind_refuse_non_strings():
    with pytest.raises(StickslipError, match="friction must be"):
        friction_law(LuGre)  # type: ignore[arg-type]
    with pytest.raises(StickslipError, match="kind must be"):
        body_kind(3)  # type: ignore[arg-type]


def test_the_friction_registry_loads_without_numerics():
    """The CLI reads FRICTION_LAWS when it builds its parser: the registry imports neither
    numpy, scipy nor numba."""
    probe = (
        "import sys\nfrom stickslip._device.friction import FRICTION_LAWS\n"
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('numpy', 'scipy', 'numba')))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "[]"
