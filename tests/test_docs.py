"""The documentation's checks that need no Sphinx build (``make docs`` builds the site, with
warnings as errors, in ``make test``).

- Every ``>>>`` example in the package's docstrings runs and prints what it says.
- The main public functions have examples.
- Every public name belongs to a page of the API reference.
- The README's Python example prints what its comments say.
"""

from __future__ import annotations

import contextlib
import doctest
import importlib
import io
import pkgutil
import re
import sys
from pathlib import Path

import pytest

import stickslip as ss

ROOT = Path(__file__).resolve().parents[1]

#: Public functions a lab starts from: each shows itself in an example.
MAIN = [
    "paper_model",
    "load_model",
    "save_model",
    "periodic_trajectory",
    "finite_move",
    "feedforward",
    "simulate",
    "simulate_device",
    "load_device",
    "motor_speed",
    "multisine",
    "fit_model",
    "simulate_move",
]


def _modules() -> list[str]:
    names = ["stickslip"]
    for info in pkgutil.walk_packages(ss.__path__, "stickslip."):
        if info.name.endswith("__main__"):
            continue
        names.append(info.name)
    return sorted(names)


MODULES = _modules()
FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def _doctests(module_name: str) -> list[doctest.DocTest]:
    module = importlib.import_module(module_name)
    tests = doctest.DocTestFinder(exclude_empty=True).find(module, module_name)
    return [t for t in tests if t.examples]


def test_docstring_examples_exist():
    count = sum(len(t.examples) for name in MODULES for t in _doctests(name))
    assert count >= 40, count
    for name in MAIN:
        doc = getattr(ss, name).__doc__ or ""
        assert ">>>" in doc, f"stickslip.{name} has no example"
        assert "\n    Examples\n    --------\n" in doc, f"stickslip.{name}: no Examples section"


@pytest.mark.parametrize("module_name", [m for m in MODULES if _doctests(m)])
def test_docstring_examples_run(module_name):
    runner = doctest.DocTestRunner(optionflags=FLAGS)
    out = io.StringIO()
    for test in _doctests(module_name):
        runner.run(test, out=out.write)
    result = runner.summarize(verbose=False)
    assert result.failed == 0, out.getvalue()
    assert result.attempted > 0


def test_every_public_name_is_in_the_api_reference():
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        stickslip_docs = importlib.import_module("stickslip_docs")
    except ImportError as exc:  # Sphinx is in the [docs] extra, which `make venv` installs
        pytest.fail(f"docs extension not importable ({exc}); pip install -e '.[docs]'")
    finally:
        sys.path.pop(0)
    assert stickslip_docs.unassigned_names() == []
    listed = [n for names in stickslip_docs.names_by_topic().values() for n in names]
    assert sorted(listed) == sorted(ss.__all__)
    for slug in stickslip_docs.TOPICS:
        page = ROOT / "docs" / "api" / f"{slug}.rst"
        assert f".. stickslip-api:: {slug}" in page.read_text(), page
        assert f"   {slug}\n" in (ROOT / "docs" / "api" / "index.rst").read_text()


def test_bars_are_escaped_outside_literals():
    sys.path.insert(0, str(ROOT / "docs" / "_ext"))
    try:
        stickslip_docs = importlib.import_module("stickslip_docs")
    finally:
        sys.path.pop(0)
    lines = ["|H(f)| falls; ``|x|`` stays; :math:`|G|` stays", "+---+---+"]
    stickslip_docs.escape_bars(lines)
    assert lines == ["\\|H(f)\\| falls; ``|x|`` stays; :math:`|G|` stays", "+---+---+"]


def test_readme_python_example_prints_what_it_says():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    block = re.search(r"## Python\n\n```python\n(.*?)```", text, re.S)
    assert block is not None
    code = block.group(1)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(code, "README.md", "exec"), {})
    printed = out.getvalue().splitlines()
    comments = [ln.split("#", 1)[1] for ln in code.splitlines() if ln.startswith("print(")]
    assert len(printed) == len(comments) == 2
    # print(np.max(np.abs(resp.y - traj.y)))  # 6.55e-06 um; ...
    said = float(comments[0].split()[0])
    assert float(printed[0]) == pytest.approx(said, rel=0.01)
    # print(p.speed, p.settled)  # 0.394 rad/s on the settled motor, True
    speed, settled = printed[1].split()
    assert float(speed) == pytest.approx(float(comments[1].split()[0]), abs=5e-4)
    assert settled == "True" and "True" in comments[1]


def test_tutorials_use_the_public_api_and_a_temporary_folder():
    tutorials = sorted((ROOT / "docs" / "tutorials").glob("plot_*.py"))
    assert len(tutorials) == 4
    for path in tutorials:
        text = path.read_text(encoding="utf-8")
        assert "stickslip._" not in text, f"{path.name} imports a private module"
        for call in re.findall(r"(?:save_\w+|write_\w+|savetxt)\(([^)]*)\)", text):
            assert "work" in call or "tmp" in call, f"{path.name} writes outside a temp folder"
