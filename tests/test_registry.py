"""The feedforward family and its registry: every registered method runs through `feedforward`
on the paper model and on other models, the command line and `compare` offer exactly the
registry's names, and the names load without numpy, scipy or numba (fast start-up)."""

import ast
import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import stickslip as ss
from stickslip._cli.main import build_parser, main
from stickslip._feedforward.base import FeedforwardMethod, MethodOutput, SampledMethod
from stickslip._feedforward.core import METHODS
from stickslip._feedforward.registry import (
    COMPARE_METHODS,
    METHOD_ENTRIES,
    NAMES,
    method_entry,
    method_for,
)
from stickslip._feedforward.stable import with_lead_in
from stickslip._studies.compare import compare

FS = 100_000.0
SRC = Path(ss.__file__).parent

#: Settings for the methods that cannot be named alone.
SETTINGS = {"band-limited": {"band_hz": (0.0, 5000.0)}}
#: Largest tracking error (relative to the trajectory's range) on the periodic steady state;
#: None: the method does not invert the dynamics (it must then miss by more than 5 %).
BOUNDS = {
    "dc-gain": None,
    "inverse": 1e-6,
    "periodic": 1e-6,
    "noncausal": 1e-6,
    "preview": 1e-5,
    "optimal": 1e-6,
    "band-limited": 1e-5,
    "zpetc": 1e-3,
    "input-shaping": None,
}


def _scaled(zeros, poles, dc_gain):
    m = ss.ActuatorModel.from_zpk(zeros, poles, 1.0)
    return ss.ActuatorModel.from_zpk(zeros, poles, dc_gain / m.dc_gain)


OTHER = _scaled(
    [-1500 + 6000j, -1500 - 6000j], [-800 + 3000j, -800 - 3000j, -2000 + 9000j, -2000 - 9000j], 2.0
)
NMP = ss.ActuatorModel.from_zpk([2000.0], [-1500.0, -3000.0 + 4000j, -3000.0 - 4000j], -1e7)


def _periodic(model):
    return ss.periodic_trajectory(
        ss.Sawtooth(0.8),
        frequency_hz=200,
        amplitude=10,
        sample_rate_hz=FS,
        cycles=2,
        derivatives=model.relative_degree + 1,
    )


def test_registry_entries_match_their_classes():
    assert set(BOUNDS) == set(NAMES), "give every registered method a tracking bound here"
    assert len(set(NAMES)) == len(NAMES)
    for entry in METHOD_ENTRIES:
        cls = entry.load()
        assert issubclass(cls, FeedforwardMethod) and dataclasses.is_dataclass(cls)
        assert cls.__dataclass_params__.frozen
        assert {f.name: f.default for f in dataclasses.fields(cls)}["name"] == entry.name
        for o in entry.options:  # each setting is a field of the class
            assert o.name in {f.name for f in dataclasses.fields(cls)}, (entry.name, o.name)
    # the methods that need no setting are exactly the old default instances
    no_fields_required = [
        e.name
        for e in METHOD_ENTRIES
        if all(f.default is not dataclasses.MISSING for f in dataclasses.fields(e.load()))
    ]
    assert list(METHODS) == no_fields_required
    assert all(METHODS[n] == method_for(n, ss.paper_model()) for n in METHODS)


@pytest.mark.parametrize("model_name", ["paper", "other", "nmp"])
@pytest.mark.parametrize("name", NAMES)
def test_every_registered_method_through_feedforward(paper, model_name, name):
    model = {"paper": paper, "other": OTHER, "nmp": NMP}[model_name]
    tr = _periodic(model)
    method = method_for(name, model, SETTINGS.get(name))
    assert method.name == name
    if method.minimum_phase_only and not model.is_minimum_phase:
        with pytest.raises(ss.ModelError, match="periodic"):
            ss.feedforward(model, tr, method)
        return
    ff = ss.feedforward(model, tr, method)
    assert ff.method == name and ff.hold == method.hold
    assert ff.input.shape == tr.t_s.shape and np.all(np.isfinite(ff.input))
    assert not ff.input.flags.writeable
    y = ss.simulate(model, ff.input, FS, x0=ff.initial_state, hold=ff.hold).y
    err = np.max(np.abs(y - tr.y)) / tr.range()
    bound = BOUNDS[name]
    if bound is None:
        assert err > 0.05  # the drive ignores (or only shapes around) the dynamics
    elif name == "zpetc" and not model.is_minimum_phase:
        # the right-half-plane zero becomes a sampled zero near +1: ZPETC's zero-phase
        # treatment of it costs magnitude, so it does not track this drive
        assert err < 1.0
    else:
        assert err < bound, err
    # what the method says a finite move needs is what `invert` builds: a move with that much
    # rest is accepted
    rest = method.finite_move_rest(model)
    move = ss.finite_move(
        ss.Sawtooth(0.8),
        frequency_hz=200,
        amplitude=10,
        sample_rate_hz=FS,
        cycles=1,
        settle_s=rest.after_s + rest.before_s,
        derivatives=model.relative_degree + 1,
    )
    if rest.before_s > 0:
        move = with_lead_in(move, rest.before_s)
    assert np.all(np.isfinite(ss.feedforward(model, move, method).input))


def test_method_for_refuses_unknown_names_and_settings(paper):
    with pytest.raises(ss.StickslipError, match="unknown method 'magic'; use one of dc-gain"):
        method_for("magic", paper)
    with pytest.raises(ss.StickslipError, match="--method band-limited needs --band-hz LOW:HIGH"):
        method_for("band-limited", paper)
    with pytest.raises(
        ss.StickslipError, match="--input-weight does not apply to --method inverse"
    ):
        method_for("inverse", paper, {"input_weight": 0.1})
    assert method_for("inverse", paper, {"input_weight": None}) == ss.ExactInverse()
    opt = method_for("optimal", paper, {"input_weight": 0.01})
    assert opt == ss.OptimalInverse(input_weight=0.01 * paper.dc_gain**2)
    assert method_for("preview", paper, {"preview_s": 1e-3}) == ss.PreviewInverse(1e-3)
    assert method_entry("band-limited").standalone is False
    assert method_entry("preview").standalone is True


def test_a_new_method_is_one_class(paper):
    """A method outside the registry works through `feedforward` by subclassing the base."""

    @dataclasses.dataclass(frozen=True)
    class Doubled(SampledMethod):
        name: str = "doubled"

        def input_for(self, model, trajectory):
            return 2 * trajectory.y / model.dc_gain

    tr = _periodic(paper)
    ff = ss.feedforward(paper, tr, Doubled())
    np.testing.assert_array_equal(ff.input, 2 * ss.feedforward(paper, tr, ss.DCGain()).input)
    assert ff.method == "doubled" and ff.spectrum is not None

    @dataclasses.dataclass(frozen=True)
    class Zero(FeedforwardMethod):
        name: str = "zero"

        def compute(self, model, trajectory):
            n = model.state_space().order
            return MethodOutput(np.zeros(trajectory.n_samples), np.zeros(n), None)

    assert np.all(ss.feedforward(paper, tr, Zero()).input == 0)
    with pytest.raises(ss.StickslipError, match="unknown feedforward method"):
        ss.feedforward(paper, tr, "inverse")  # type: ignore[arg-type]


def test_cli_choices_are_the_registry_names():
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    invert = sub.choices["invert"]
    method = next(a for a in invert._actions if a.dest == "method")
    assert tuple(method.choices) == NAMES and method.default == "inverse"
    flags = {o.flag for e in METHOD_ENTRIES for o in e.options}
    assert flags <= {s for a in invert._actions for s in a.option_strings}
    comp = sub.choices["compare"]
    methods = next(a for a in comp._actions if a.dest == "methods")
    assert methods.default == ",".join(COMPARE_METHODS)
    assert set(COMPARE_METHODS) - {"iterative"} <= set(NAMES)


def test_invert_refuses_a_setting_the_method_does_not_take(tmp_path, capsys):
    out = tmp_path / "o.csv"
    args = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "5"]
    code = main([*args, "--input-weight", "0.1", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "--input-weight does not apply to --method inverse" in err
    assert len(err.strip().splitlines()) == 1 and not out.exists()
    code = main([*args, "--method", "band-limited", "--band-hz", "9:3", "-o", str(out)])
    err = capsys.readouterr().err
    assert code == 2 and "LOW < HIGH" in err and not out.exists()


def test_compare_accepts_every_registered_method(paper):
    drive = ss.Drive()
    device, _ = ss.load_device(ss.paper_device_path())
    rows = compare(
        paper,
        device,
        drive,
        frequencies_hz=(200.0,),
        methods=[*NAMES, "iterative"],
        settings=SETTINGS["band-limited"],
        speed=False,
    )
    assert [r.method for r in rows] == [*NAMES, "iterative"]
    by = {r.method: r for r in rows}
    for name, bound in BOUNDS.items():
        if bound is not None and name != "optimal":  # compare's optimal has a weight
            assert by[name].max_error < 10 * bound * drive.amplitude, name
    assert by["inverse"].max_error < by["optimal"].max_error < by["dc-gain"].max_error


def test_compare_cli_with_every_registered_method(tmp_path, capsys):
    out = tmp_path / "cmp"
    methods = ",".join([*NAMES, "iterative"])
    code = main(
        [
            *("compare", "--frequencies-hz", "200", "--methods", methods),
            *("--band-hz", "0:5000", "--out", str(out)),
        ]
    )
    assert code == 0, capsys.readouterr().err
    rows = json.loads((out / "compare.json").read_text())
    assert [r["method"] for r in rows] == [*NAMES, "iterative"]
    assert all(r["speed"] is not None for r in rows)


def test_feedforward_repr_is_one_short_line(paper):
    ff = ss.feedforward(paper, _periodic(paper), ss.ExactInverse())
    text = repr(ff)
    assert "\n" not in text and len(text) < 200
    assert text.startswith("Feedforward(method='inverse', 1000 samples at 100000 Hz")
    assert f"peak |input| {np.max(np.abs(ff.input)):.4g} V" in text and "hold='cubic'" in text


# ---------------------------------------------------------------------------- start-up
_HEAVY = ("numpy", "scipy", "numba")


def _loaded_after(code: str) -> list[str]:
    probe = (
        f"import sys\n{code}\n"
        f"print(','.join(sorted(m for m in sys.modules if m.split('.')[0] in {_HEAVY!r})))"
    )
    done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    return [m for m in done.stdout.strip().split(",") if m]


def test_import_and_cli_parser_load_no_numerics():
    """`import stickslip`, building the CLI parser, `--help` and an argument refusal import
    neither numpy, scipy nor numba (they cost ~0.3, ~1.3 and ~1 s at start-up)."""
    assert _loaded_after("import stickslip") == []
    assert _loaded_after("from stickslip._cli.main import build_parser; build_parser()") == []
    refusal = (
        "from stickslip._cli.main import main\n"
        "assert main(['invert', '--waveform', 'sawtooth', '--frequency-hz', '-1', "
        "'--amplitude', '1', '-o', 'x.csv']) == 2"
    )
    assert _loaded_after(refusal) == []
    names = "from stickslip._feedforward.registry import NAMES, METHOD_ENTRIES"
    assert _loaded_after(names) == []
    # and the public API still loads on use
    assert "numpy" in _loaded_after("import stickslip; stickslip.feedforward")


def test_no_import_cycles():
    """No module of the package imports (at its top level) one that imports it back."""
    graph: dict[str, set[str]] = {}
    for path in SRC.rglob("*.py"):
        parts = path.relative_to(SRC.parent).with_suffix("").parts
        mod = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        pkg = mod if path.name == "__init__.py" else mod.rpartition(".")[0]
        deps = set()
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ImportFrom) and node.level:
                base = pkg.split(".")[: len(pkg.split(".")) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
                deps |= {target, *(f"{target}.{a.name}" for a in node.names)}
        graph[mod] = deps
    edges = {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}
    state: dict[str, int] = {}
    cycles = []

    def visit(m, stack):
        state[m] = 1
        stack.append(m)
        for d in sorted(edges[m]):
            if state.get(d) == 1:
                cycles.append([*stack[stack.index(d) :], d])
            elif d not in state:
                visit(d, stack)
        stack.pop()
        state[m] = 2

    for m in sorted(edges):
        if m not in state:
            visit(m, [])
    assert cycles == []
