"""The examples stay green (run at reduced size)."""

import importlib.util
from pathlib import Path

EXAMPLES = Path(__file__).parents[1] / "examples"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_quickstart(capsys):
    errors = _load("quickstart").main(cycles=40)
    assert errors["dc-gain"] > 10.0 and errors["inverse"] < 1e-4
    assert "max tracking error" in capsys.readouterr().out
