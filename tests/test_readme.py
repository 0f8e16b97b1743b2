"""The README's identification commands, run as printed (excite -> records -> estimate -> fit ->
invert on the paper's model as the synthetic actuator).

The commands are parsed out of README.md's section "Identifying your actuator": an edit there
that breaks them fails this test.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from _helpers import run
from stickslip._identify.measure import read_frequency_response

README = Path(__file__).resolve().parents[1] / "README.md"


def identification_commands() -> list[list[str]]:
    """The ``stickslip ...`` commands of the first ``sh`` block of the README's section
    "Identifying your actuator", continuation lines joined, as argument lists."""
    text = README.read_text(encoding="utf-8")
    parts = text.split("\n## Identifying your actuator", 1)
    assert len(parts) == 2, "README.md has no section 'Identifying your actuator'"
    section = parts[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block is not None, "the section has no ```sh block of commands"
    commands = []
    for line in block.group(1).replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        if not words:
            continue
        assert words[0] == "stickslip", f"not a stickslip command: {line!r}"
        commands.append(words[1:])
    return commands


def test_readme_block_is_the_whole_workflow():
    names = [c[0] for c in identification_commands()]
    assert names == ["excite", "simulate", "estimate", "fit", "invert"]


@pytest.mark.slow
def test_readme_identification_commands_work_as_printed(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    outputs = {}
    for args in identification_commands():
        code, out, err = run(args, capsys)
        assert code == 0, f"stickslip {shlex.join(args)} failed: {err}"
        outputs[args[0]] = out
    assert "found beside the records" in outputs["estimate"]  # EXC.json, by itself
    paper = ss.paper_model()
    # the estimate: within 2 % of the truth near the resonances (measured: ~2e-5)
    frf = read_frequency_response(tmp_path / "FRF.csv")
    near = (frf.frequency_hz > 400.0) & (frf.frequency_hz < 560.0)
    assert near.sum() > 30
    est_err = np.abs(frf.response / paper.frequency_response(frf.frequency_hz) - 1)
    assert np.max(est_err[near]) < 0.02
    assert frf.relative_noise is not None
    # the fitted model: the paper's, within a per cent over the fitted band
    model = ss.load_model(tmp_path / "model.toml")
    grid = np.geomspace(12.0, 1000.0, 400)
    fit_err = np.abs(model.frequency_response(grid) / paper.frequency_response(grid) - 1)
    assert np.max(fit_err) < 0.01
    assert model.dc_gain == pytest.approx(paper.dc_gain, rel=0.002)
    for (f, z), (f0, z0) in zip(model.resonances(), paper.resonances(), strict=True):
        assert f == pytest.approx(f0, rel=0.002) and z == pytest.approx(z0, rel=0.05)
    assert "band edge 10 Hz" in outputs["fit"]  # snapped onto the first line, with a note
    report = json.loads((tmp_path / "fit-report" / "fit.json").read_text())
    assert report["fit"]["refined"] and report["model"]["minimum_phase"]
    # the inverse of the fitted model tracks (in simulation, through that model)
    drive = json.loads((tmp_path / "drive.json").read_text())
    assert drive["results"]["max_tracking_error"] < 1e-3
    assert drive["results"]["max_abs_input"] <= 150.0
