"""TOML files written by tomli-w: any name round-trips through save/load (issue 16 item 4)."""

from __future__ import annotations

import dataclasses
import tomllib

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip import _toml
from stickslip._model.modelfile import model_to_toml
from stickslip._motor.devicefile import device_to_toml

HOSTILE = [
    'line one\nline two "quoted" back\\slash',
    "tab\tcarriage\rreturn form\x0cfeed bell\x07 del\x7f nul\x00",
    "unicode: µm, Ångström, 日本語, emoji 😀",
    '\'single\' and """triple""" and \'\'\' and \\u0041 as text',
    "[model]\nname = 'injected'",
    "",
]


def _model(name: str, output_unit: str = "um") -> ss.ActuatorModel:
    p = ss.paper_model()
    return ss.ActuatorModel.from_zpk(
        p.zeros, p.poles, p.gain, s_unit=p.s_unit, name=name, output_unit=output_unit
    )


@pytest.mark.parametrize("name", HOSTILE)
def test_model_name_round_trips(tmp_path, name):
    path = tmp_path / "m.toml"
    ss.save_model(_model(name, output_unit=name or "um"), path)
    back = ss.load_model(path)
    assert back.name == name
    assert back.output_unit == (name or "um")
    assert back.gain == ss.paper_model().gain
    # the leading comment lines stay comments, on their own lines
    lines = path.read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("# stickslip actuator model")
    assert lines[2].startswith("# DC gain 1.39995")
    assert lines[3] == "[model]"


@given(st.text(max_size=40))
@settings(max_examples=150, deadline=None)
def test_any_model_name_parses_back(name):
    text = model_to_toml(_model(name))
    assert tomllib.loads(text)["model"]["name"] == name


@pytest.mark.parametrize("name", HOSTILE)
def test_device_name_round_trips(tmp_path, name):
    device, drive = ss.load_device(ss.paper_device_path())
    device = dataclasses.replace(device, name=name)
    path = tmp_path / "d.toml"
    ss.save_device(device, path, drive=drive, calibration={"note": name, "free": ["a", name]})
    back, back_drive = ss.load_device(path)
    assert back.name == name
    assert back == device and back_drive == drive
    data = tomllib.loads(path.read_text(encoding="utf-8"))
    assert data["calibration"] == {"note": name, "free": ["a", name]}


def test_ordinary_files_keep_their_layout(paper):
    """The shipped model file and the paper device: compact one-line arrays, the comments."""
    text = model_to_toml(paper)
    assert "zeros = [[-0.1184, 2.9233], [-0.1184, -2.9233], -94.248, -94.248]\n" in text
    assert tomllib.loads(text) == tomllib.loads(ss.paper_model_path().read_text())
    device, drive = ss.load_device(ss.paper_device_path())
    cal = tomllib.loads(ss.paper_device_path().read_text())["calibration"]
    dtext = device_to_toml(device, drive, cal)
    assert dtext.startswith("# stickslip device file")
    assert '\nfree = ["mu_static", "mu_kinetic",' in dtext
    assert "# written by `stickslip calibrate`; informational, not read back\n" in dtext
    assert tomllib.loads(dtext) == tomllib.loads(ss.paper_device_path().read_text())


def test_keys_and_values_are_escaped():
    text = _toml.dumps([("a table", {"odd key\n": 'v"', "ok_key": [1, 2.5, "x\n"]}, "c\nd")])
    assert tomllib.loads(text) == {"a table": {"odd key\n": 'v"', "ok_key": [1, 2.5, "x\n"]}}
    assert "# c d\n" in text  # a comment stays on one line
