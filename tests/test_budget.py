"""The memory budget (stickslip._budget) and the refusals it gives before any allocation."""

from __future__ import annotations

import pytest

from stickslip._budget import ENV_VAR, budget_bytes, check_size, human_bytes
from stickslip._cli.main import main
from stickslip._errors import StickslipError


@pytest.mark.parametrize(
    ("text", "value"), [("500M", 500 * 2**20), ("8G", 8 * 2**30), ("2.5e9", 2.5e9), ("1gib", 2**30)]
)
def test_budget_from_the_environment(monkeypatch, text, value):
    monkeypatch.setenv(ENV_VAR, text)
    assert budget_bytes() == value


@pytest.mark.parametrize("text", ["lots", "-1G", "0", "inf"])
def test_bad_budget_is_refused(monkeypatch, text):
    monkeypatch.setenv(ENV_VAR, text)
    with pytest.raises(StickslipError, match=ENV_VAR):
        budget_bytes()


def test_default_budget_is_a_quarter_of_memory_at_most(monkeypatch):
    monkeypatch.delenv(ENV_VAR, raising=False)
    import os

    phys = os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    assert 0 < budget_bytes() <= phys / 4


def test_check_size_names_the_size_and_the_fix(monkeypatch):
    monkeypatch.setenv(ENV_VAR, "1G")
    check_size(1e6, 8, what="x needs", fix="lower y")  # 8 MB: fine
    with pytest.raises(StickslipError) as info:
        check_size(4.8e10, 8, what="this needs", fix="lower --sample-rate-hz")
    msg = str(info.value)
    assert msg.startswith("this needs 4.8e+10 samples (358 GiB)")
    assert "memory budget of 1 GiB; lower --sample-rate-hz" in msg
    with pytest.raises(StickslipError, match="unboundedly many"):
        check_size(float("inf"), 8, what="this needs", fix="lower it")


def test_human_bytes():
    assert human_bytes(358 * 2**30) == "358 GiB"
    assert human_bytes(512) == "512 B"


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--sample-rate-hz", "1e12"], "this trajectory needs 9.61e+10 samples"),
        (["--sample-rate-hz", "1e9"], "this trajectory needs 9.61e+07 samples"),
        (["--cycles", "1000000000"], "this trajectory needs 5e+11 samples"),
        (["--frequency-hz", "0.001"], "raise the frequency"),
        (["--frequency-hz", "1e308"], "cannot be sampled at any finite rate"),
        (["--cutoff-hz", "1e308"], "lower the cutoff (--cutoff-hz)"),
    ],
)
def test_invert_refuses_sizes_before_allocating(tmp_path, capsys, monkeypatch, extra, message):
    monkeypatch.setenv(ENV_VAR, "2G")
    argv = ["invert", "--waveform", "sawtooth", "--frequency-hz", "200", "--amplitude", "50",
            "-o", str(tmp_path / "o.csv"), *extra]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1
    assert list(tmp_path.iterdir()) == []
