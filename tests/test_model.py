"""Actuator models: Table I facts, Eq. (5), closed forms, conversions, discretization."""

import control
import numpy as np
import pytest
import scipy.signal

import stickslip as ss
from stickslip import ActuatorModel, ModelError
from stickslip._model.paper import PAPER_A, PAPER_B, PAPER_C

F_2K = np.linspace(1.0, 2000.0, 4000)


def test_table_i_facts(paper):
    # PHYSICS.md: DC gain 1.39995 um/V, resonances 453.9 Hz (0.042) and 507.8 Hz (0.034)
    assert paper.dc_gain == pytest.approx(1.39995, abs=5e-5)
    (f1, z1), (f2, z2) = paper.resonances()
    assert f1 == pytest.approx(453.9, abs=0.1) and z1 == pytest.approx(0.042, abs=0.0005)
    assert f2 == pytest.approx(507.8, abs=0.1) and z2 == pytest.approx(0.034, abs=0.0005)
    assert paper.relative_degree == 2
    assert paper.is_minimum_phase and paper.is_stable
    zpair = paper.zeros_rad_s()[np.argmax(paper.zeros.imag)]
    assert abs(zpair) / (2 * np.pi) == pytest.approx(465.6, abs=0.1)
    assert paper.gain_rad_s() == pytest.approx(0.2173e6)


def test_table_i_magnitudes(paper):
    # |G(j2 pi f)/G(0)| from PHYSICS.md
    g0 = paper.dc_gain
    for f, ratio in [(80, 1.03), (200, 1.18), (450, 5.1), (510, 10.5)]:
        assert abs(paper.frequency_response(f)) / g0 == pytest.approx(ratio, rel=0.01)
    assert np.degrees(np.angle(paper.frequency_response(200.0))) == pytest.approx(-12.5, abs=0.1)


def test_eq5_matches_table_i_up_to_2khz(paper):
    eq5 = ss.paper_state_space_model()
    g_table = paper.frequency_response(F_2K)
    g_eq5 = eq5.frequency_response(F_2K)
    mag = np.max(np.abs(np.abs(g_eq5) / np.abs(g_table) - 1))
    phase = np.max(np.abs(np.degrees(np.angle(g_eq5 / g_table))))
    assert mag < 0.01 and phase < 1.0
    # and the raw matrices (not our zpk of them) give the same response
    h = [
        (PAPER_C @ np.linalg.solve(1j * 2 * np.pi * f / 1e3 * np.eye(6) - PAPER_A, PAPER_B))[0, 0]
        for f in F_2K[::50]
    ]
    np.testing.assert_allclose(h, g_eq5[::50], rtol=1e-9)
    # Eq. (7) ingredients: CB = 0 and CAB ~ 0.224 (rounded matrices)
    assert abs((PAPER_C @ PAPER_B)[0, 0]) < 1e-12
    assert (PAPER_C @ PAPER_A @ PAPER_B)[0, 0] == pytest.approx(0.224, abs=0.001)


def test_lower_order_model(paper):
    low = ss.paper_lower_order_model()
    assert low.order == 4 and low.zeros.size == 2
    assert low.dc_gain == pytest.approx(paper.dc_gain, rel=1e-12)
    # phase differs by more than 20 degrees near 1 kHz (the paper's reason for z3,4, p5,6)
    d = np.degrees(np.angle(paper.frequency_response(1000.0) / low.frequency_response(1000.0)))
    assert abs(d) > 20


def test_first_order_closed_form():
    k, tau = 2.0, 1e-3
    m = ss.ActuatorModel.from_zpk([], [-1 / tau], k / tau)
    f = np.array([0.0, 10.0, 159.15, 1e4])
    expected = k / (1 + 1j * 2 * np.pi * f * tau)
    np.testing.assert_allclose(m.frequency_response(f), expected, rtol=1e-12)
    assert m.dc_gain == pytest.approx(2.0)


def test_second_order_closed_form_and_units():
    wn, zeta = 2 * np.pi * 300, 0.1
    p = -zeta * wn + 1j * wn * np.sqrt(1 - zeta**2)
    m = ss.ActuatorModel.from_zpk([], [p, np.conj(p)], wn**2)
    f = np.linspace(0, 2000, 101)
    s = 1j * 2 * np.pi * f
    np.testing.assert_allclose(
        m.frequency_response(f), wn**2 / (s**2 + 2 * zeta * wn * s + wn**2), rtol=1e-12
    )
    ms = m.with_s_unit("rad/ms")
    np.testing.assert_allclose(ms.frequency_response(f), m.frequency_response(f), rtol=1e-12)
    assert ms.gain == pytest.approx(wn**2 / 1e6)


def test_state_space_realization_matches_zpk(paper):
    st = paper.state_space()
    for f in [0.0, 10.0, 454.0, 508.0, 1900.0, 15000.0]:
        s = 1j * 2 * np.pi * f
        h = (st.c @ np.linalg.solve(s * np.eye(st.order) - st.a, st.b))[0, 0] + st.d
        assert h == pytest.approx(paper.frequency_response(f), rel=1e-12)
    assert st.order == 6 and st.d == 0.0


def test_from_state_space_round_trip(paper):
    st = paper.state_space()
    again = ss.ActuatorModel.from_state_space(st.a, st.b, st.c, st.d, s_unit="rad/s")
    np.testing.assert_allclose(
        again.frequency_response(F_2K), paper.frequency_response(F_2K), rtol=1e-8
    )
    np.testing.assert_allclose(
        np.sort_complex(again.poles_rad_s()), np.sort_complex(paper.poles_rad_s()), rtol=1e-7
    )


def test_python_control_and_scipy_interop(paper):
    sys_c = paper.to_control()
    resp = sys_c(1j * 2 * np.pi * F_2K[::100])
    np.testing.assert_allclose(np.squeeze(resp), paper.frequency_response(F_2K[::100]), rtol=1e-10)
    back = ss.ActuatorModel.from_control(sys_c)
    np.testing.assert_allclose(
        back.frequency_response(F_2K), paper.frequency_response(F_2K), rtol=1e-8
    )
    tf = control.tf([2.0, 2000.0], [1.0, 300.0, 1e6])
    m = ss.ActuatorModel.from_control(tf)
    np.testing.assert_allclose(
        m.frequency_response([0.0, 100.0]),
        np.squeeze(tf(1j * 2 * np.pi * np.array([0.0, 100.0]))),
        rtol=1e-12,
    )
    zpk = paper.to_scipy()
    _, h = scipy.signal.freqresp(zpk, w=2 * np.pi * F_2K[::100])
    np.testing.assert_allclose(h, paper.frequency_response(F_2K[::100]), rtol=1e-10)
    back = ss.ActuatorModel.from_scipy(zpk)
    np.testing.assert_allclose(
        back.frequency_response(F_2K), paper.frequency_response(F_2K), rtol=1e-12
    )
    sss = scipy.signal.StateSpace(
        *[
            np.asarray(x)
            for x in (paper.state_space().a, paper.state_space().b, paper.state_space().c, [[0.0]])
        ]
    )
    np.testing.assert_allclose(
        ss.ActuatorModel.from_scipy(sss).frequency_response(F_2K),
        paper.frequency_response(F_2K),
        rtol=1e-8,
    )


@pytest.mark.parametrize("fs, zero", [(1e4, -3.84), (1e5, -1.65), (2e5, -1.31)])
def test_zoh_sampling_zero_outside_unit_circle(paper, fs, zero):
    d = paper.discretize(fs)
    assert np.min(d.zeros.real) == pytest.approx(zero, abs=0.01)
    assert not d.is_minimum_phase


def test_zoh_discretization_against_python_control(paper):
    fs = 1e5
    d = paper.discretize(fs)
    ref = control.c2d(paper.to_control(), 1 / fs, method="zoh")
    np.testing.assert_allclose(d.a, ref.A, rtol=1e-10, atol=1e-14)
    np.testing.assert_allclose(d.b, ref.B, rtol=1e-10, atol=1e-16)
    f = np.array([0.0, 50.0, 454.0, 5000.0])
    np.testing.assert_allclose(
        d.frequency_response(f), np.squeeze(ref(np.exp(1j * 2 * np.pi * f / fs))), rtol=1e-6
    )
    # second-order sections give the same response
    _, h = scipy.signal.sosfreqz(d.sos, worN=f, fs=fs)
    np.testing.assert_allclose(h, d.frequency_response(f), rtol=1e-6)


@pytest.mark.parametrize(
    "zeros, poles, gain, message",
    [
        ([-1.0, -2.0, -3.0], [-1.0, -2.0], 1.0, "improper"),
        ([], [1.0, -2.0], 1.0, "unstable"),
        ([], [-1 + 2j], 1.0, "conjugate"),
        ([], [-1.0], 0.0, "gain"),
        ([], [], 1.0, "no poles"),
        ([np.nan], [-1.0], 1.0, "finite"),
    ],
)
def test_bad_models_are_refused(zeros, poles, gain, message):
    with pytest.raises(ss.ModelError, match=message):
        ss.ActuatorModel.from_zpk(zeros, poles, gain)


def test_unknown_s_unit():
    with pytest.raises(ss.ModelError, match="unit"):
        ss.ActuatorModel.from_zpk([], [-1.0], 1.0, s_unit="Hz")


def test_repeated_pole_pairs_keep_the_cascade():
    # two sections with the same poles: the block-diagonalizing Sylvester equation is singular,
    # so the recursion stays on the (exact) cascade realization
    w = 2 * np.pi * 200
    p = -0.1 * w + 1j * w * np.sqrt(0.99)
    m = ss.ActuatorModel.from_zpk([], [p, np.conj(p), p, np.conj(p)], w**4)
    assert m.modal_state_space() is None
    u = np.ones(20000)
    y = ss.simulate(m, u, 100_000.0, hold="zoh").y
    assert y[-1] == pytest.approx(m.dc_gain, rel=1e-6)


# ---------------------------------------------------------------- numbers a model may not have
PAIR = [-0.1209 + 2.8495j, -0.1209 - 2.8495j]


@pytest.mark.parametrize(
    ("zeros", "poles", "gain", "message"),
    [
        ([], PAIR, 1e300, "gain is 1.45e\\+300 at 453.9 Hz, outside"),
        ([], PAIR, 1e-300, "gain is 1.45e-300 at 453.9 Hz, outside"),
        ([], [-1e200, *PAIR], 0.2, "pole -1e\\+200 rad/ms is 1e\\+203 rad/s, outside"),
        ([], [-1e-200, *PAIR], 0.2, "pole -1e-200 rad/ms is 1e-197 rad/s, outside"),
        ([-1e-15], [-1.0, *PAIR], 0.2, "zero -1e-15 rad/ms"),
        ([], [-1.0] * 101, 1.0, "101 poles, more than the 100"),
    ],
)
def test_numbers_that_overflow_are_refused_when_the_model_is_built(zeros, poles, gain, message):
    with pytest.raises(ModelError, match=message) as info:
        ActuatorModel(zeros, poles, gain, s_unit="rad/ms")
    assert "\n" not in str(info.value)


def test_zero_at_the_origin_is_allowed():
    m = ActuatorModel([0.0], [-1.0, -2.0], 2.0, s_unit="rad/ms")
    assert m.dc_gain == 0.0


def test_high_order_response_does_not_overflow():
    # 50 lightly damped pairs up to ~8 MHz: a plain product of the 100 denominator terms
    # overflows at 10 MHz
    wn = np.linspace(1.0, 50.0, 50) * 1e3  # rad/ms
    poles = np.concatenate([-0.01 * wn + 1j * wn, -0.01 * wn - 1j * wn])
    zeros = np.concatenate([-0.01 * wn[:-1] * 1.01 + 1j * wn[:-1] * 1.01,
                            -0.01 * wn[:-1] * 1.01 - 1j * wn[:-1] * 1.01])  # fmt: skip
    gain = 1.0
    m = ActuatorModel(zeros, poles, gain, s_unit="rad/ms")
    f = np.array([10.0, 1e5, 1e7])
    g = m.frequency_response(f)
    assert np.all(np.isfinite(g))
    # against a log-domain evaluation
    s = 1j * 2 * np.pi * f / 1e3
    logg = np.sum(np.log(s[:, None] - zeros[None]), axis=1) - np.sum(
        np.log(s[:, None] - poles[None]), axis=1
    )
    np.testing.assert_allclose(g, gain * np.exp(logg), rtol=1e-9)


def test_model_file_with_overflowing_gain_is_one_line_on_the_cli(tmp_path, capsys):
    from stickslip._cli.main import main

    path = tmp_path / "m.toml"
    path.write_text('[model]\ns_unit = "rad/ms"\ngain = 1e300\nzeros = []\n'
                    'poles = [[-0.1209, 2.8495], [-0.1209, -2.8495]]\n')  # fmt: skip
    for argv in (["model", str(path)],
                 ["invert", "--model", str(path), "--waveform", "sawtooth", "--frequency-hz",
                  "200", "--amplitude", "50", "-o", str(tmp_path / "o.csv")]):  # fmt: skip
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "outside 1e-30-1e+30" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.toml"]
