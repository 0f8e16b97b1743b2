"""Packaging (issue 16 item 4): the core computes without matplotlib and python-control.

The commands run in a subprocess where ``import matplotlib`` and ``import control`` fail (their
``sys.modules`` entries are ``None``), as on ``pip install stickslip`` without extras: a command
writes its data and skips its figure with one line naming the extra; ``reproduce`` (whose
report is its figures) refuses before any work; conversions to python-control say how to get
it.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import stickslip as ss

ROOT = Path(__file__).resolve().parents[1]
BLOCK = "import sys; sys.modules['matplotlib'] = None; sys.modules['control'] = None; "
CLI = BLOCK + "from stickslip._cli.main import main; sys.exit(main(sys.argv[1:]))"


def _cli(args: list[str], cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", CLI, *args], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def _py(code: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", BLOCK + code], cwd=cwd, capture_output=True, text=True, timeout=300
    )


def _skip_line(err: str, name: str) -> None:
    lines = [ln for ln in err.splitlines() if name in ln]
    assert len(lines) == 1, err
    assert "matplotlib is not installed" in lines[0]
    assert "pip install 'stickslip[plot]'" in lines[0]


def test_metadata_core_and_extras():
    meta = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    core = " ".join(meta["dependencies"])
    assert "matplotlib" not in core and "control" not in core
    assert "tomli-w" in core
    extras = meta["optional-dependencies"]
    assert any(d.startswith("matplotlib") for d in extras["plot"])
    assert any(d.startswith("control") for d in extras["control"])
    assert {d.split(">")[0] for d in extras["dev"]} >= {"ruff", "mypy"}
    assert any(d.startswith("sphinx") for d in extras["docs"])
    assert not any(d.startswith(("ruff", "mypy")) for d in extras["test"])
    assert any(c.startswith("Topic :: Scientific/Engineering") for c in meta["classifiers"])


def test_core_imports_and_computes_without_extras(tmp_path):
    """Every public name resolves, a feedforward runs, the conversions say what they need."""
    code = """
import numpy as np
import stickslip as ss
for name in ss.__all__:
    getattr(ss, name)
assert 'matplotlib' not in [m for m in sys.modules if sys.modules[m] is not None]
model = ss.paper_model()
traj = ss.periodic_trajectory(ss.Sawtooth(duty=0.8), frequency_hz=200.0, amplitude=50.0,
                              sample_rate_hz=100_000.0, cycles=4)
ff = ss.feedforward(model, traj, ss.ExactInverse())
y = ss.simulate(model, ff.input, traj.sample_rate_hz, x0=ff.initial_state).y
print('error', float(np.max(np.abs(y - traj.y))))
for call in (model.to_control, model.discretize(10_000.0).to_control):
    try:
        call()
    except ss.StickslipError as exc:
        print('refused:', exc)
try:
    ss.bode_figure('b.png', [1.0, 2.0], [1.0, 1.0], {'m': model})
except ss.StickslipError as exc:
    print('refused:', exc)
"""
    res = _py(code, tmp_path)
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    assert float(lines[0].split()[1]) < 1e-3
    refusals = [ln for ln in lines if ln.startswith("refused:")]
    assert len(refusals) == 3
    assert "pip install 'stickslip[control]'" in refusals[0]
    assert "DiscreteModel.to_control()" in refusals[1]
    assert "pip install 'stickslip[plot]'" in refusals[2]
    assert not (tmp_path / "b.png").exists()


def test_invert_without_extras(tmp_path):
    args = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50"]
    res = _cli([*args, "-o", "d.csv"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert (tmp_path / "d.csv").is_file() and (tmp_path / "d.json").is_file()
    assert res.stderr == ""


def test_figures_skipped_without_matplotlib(tmp_path):
    """sweep, compare, move and fit --report write their data and skip their figures."""
    res = _cli(
        ["sweep", "--out", "sw", "--frequencies-hz", "180", "--methods", "inverse", "--serial"],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr
    _skip_line(res.stderr, "speed.png")
    assert {p.name for p in (tmp_path / "sw").iterdir()} >= {"speed.csv", "sweep.json"}
    assert not (tmp_path / "sw" / "speed.png").exists()
    assert "speed.png" not in res.stdout

    res = _cli(
        ["compare", "--frequencies-hz", "200", "--methods", "dc-gain,inverse", "--out", "cmp"],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr
    _skip_line(res.stderr, "compare.png")
    assert {p.name for p in (tmp_path / "cmp").iterdir()} >= {"compare.csv", "compare.json"}
    assert not (tmp_path / "cmp" / "compare.png").exists()

    res = _cli(["move", "--to", "0.05", "--tolerance", "1e-5", "--out", "mv"], tmp_path)
    assert res.returncode == 0, res.stderr
    _skip_line(res.stderr, "move.png")
    assert json.loads((tmp_path / "mv" / "move.json").read_text())["settled"]
    assert (tmp_path / "mv" / "trace.csv").is_file()
    assert not (tmp_path / "mv" / "move.png").exists()

    f = ss.paper_model()
    grid = [float(x) for x in range(10, 2001, 10)]
    data = ss.FrequencyResponseData(grid, f.frequency_response(grid))
    ss.write_frequency_response(data, tmp_path / "frf.csv")
    res = _cli(
        ["fit", "frf.csv", "--poles", "4", "--zeros", "2", "--band-hz", "10:1000", "-o", "m.toml",
         "--report", "rep"],
        tmp_path,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    _skip_line(res.stderr, "bode.png")
    assert (tmp_path / "m.toml").is_file() and (tmp_path / "rep" / "fit.json").is_file()
    assert not (tmp_path / "rep" / "bode.png").exists()


def test_reproduce_refuses_before_work_without_matplotlib(tmp_path):
    res = _cli(["reproduce", "--out", "rep"], tmp_path)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1, res.stderr
    assert "needs matplotlib" in res.stderr and "pip install 'stickslip[plot]'" in res.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("extra", ["plot", "control"])
def test_readme_names_the_extras(extra):
    assert f"stickslip[{extra}]" in (ROOT / "README.md").read_text()


def test_every_module_names_its_public_surface() -> None:
    """Every module of the package has ``__all__``, and each name in it is defined there."""
    import importlib
    import pkgutil

    missing, unknown = [], []
    for info in pkgutil.walk_packages(ss.__path__, "stickslip."):
        if info.name.endswith("__main__"):
            continue
        mod = importlib.import_module(info.name)
        names = getattr(mod, "__all__", None)
        if names is None:
            missing.append(info.name)
            continue
        unknown += [f"{info.name}.{n}" for n in names if not hasattr(mod, n)]
    assert not missing, f"modules without __all__: {missing}"
    assert not unknown, f"names in __all__ that the module does not define: {unknown}"
