"""TOML model files."""

import numpy as np
import pytest

import stickslip as ss


def test_shipped_file_is_the_paper_model(paper):
    m = ss.load_model(ss.paper_model_path())
    f = np.linspace(0, 2000, 300)
    np.testing.assert_allclose(m.frequency_response(f), paper.frequency_response(f), rtol=1e-14)
    assert m.s_unit == "rad/ms" and m.input_unit == "V" and m.output_unit == "um"


def test_round_trip(tmp_path, paper):
    p = tmp_path / "m.toml"
    ss.save_model(paper, p)
    m = ss.load_model(p)
    np.testing.assert_array_equal(m.zeros, paper.zeros)
    np.testing.assert_array_equal(m.poles, paper.poles)
    assert m.gain == paper.gain and m.name == paper.name


def test_no_overwrite_without_force(tmp_path, paper):
    p = tmp_path / "m.toml"
    p.write_text("keep me")
    with pytest.raises(ss.StickslipError, match="--force"):
        ss.save_model(paper, p)
    assert p.read_text() == "keep me"
    ss.save_model(paper, p, force=True)
    assert ss.load_model(p).order == 6
    assert sorted(x.name for x in tmp_path.iterdir()) == ["m.toml"]  # no temp files left


@pytest.mark.parametrize(
    "text, message",
    [
        ("this is = = not toml", "not valid TOML"),
        ("[other]\nx = 1\n", r"no \[model\] table"),
        ('[model]\ns_unit = "rad/s"\npoles = [-1.0]\n', "missing key 'gain'"),
        ('[model]\ns_unit = "rad/s"\ngain = 1.0\npoles = ["a"]\n', r"poles\[0\]"),
        ('[model]\ns_unit = "rad/s"\ngain = 1.0\npoles = [1.0]\n', "unstable"),
        (
            '[model]\ns_unit = "rad/s"\ngain = 1.0\nzeros = [-1.0, -2.0]\npoles = [-1.0]\n',
            "improper",
        ),
        ('[model]\ns_unit = "rad/s"\ngain = 1.0\npoles = [-1.0]\nextra = 3\n', "unknown key"),
        ('[model]\ns_unit = "Hz"\ngain = 1.0\npoles = [-1.0]\n', "unknown s unit"),
    ],
)
def test_malformed_files(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ss.ModelError, match=message):
        ss.load_model(p)


def test_missing_file(tmp_path):
    with pytest.raises(ss.StickslipError, match="not found"):
        ss.load_model(tmp_path / "nope.toml")
