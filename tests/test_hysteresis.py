"""Play and Prandtl-Ishlinskii operators, their analytic inverse, and the true actuator."""

import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._actuator.hysteresis import (
    PrandtlIshlinskii,
    hysteresis_inverse,
    periodic_hysteresis,
    periodic_hysteresis_inverse,
    play,
)
from stickslip._actuator.true_actuator import TrueActuator, paper_true_actuator


def _sine(amplitude: float, n_per_period: int, periods: int) -> np.ndarray:
    theta = 2 * np.pi * np.arange(n_per_period * periods) / n_per_period
    return amplitude * np.sin(theta)


def test_play_on_a_sine_matches_the_closed_form():
    a, r, n = 2.0, 0.5, 400  # samples hit the peaks (k = 100) and troughs (k = 300) exactly
    u = _sine(a, n, 3)
    p = play(u, r)
    theta = np.mod(2 * np.pi * np.arange(u.size) / n, 2 * np.pi)
    # virgin start at 0: the play follows u - r once u exceeds r, up to the first peak
    first = np.arange(u.size) <= n // 4
    np.testing.assert_allclose(p[first], np.maximum(u[first] - r, 0.0), atol=1e-14)
    # afterwards: falling half (pi/2..3pi/2) min(A - r, u + r); rising half max(-A + r, u - r)
    later = ~first
    falling = (theta >= np.pi / 2) & (theta <= 3 * np.pi / 2)
    closed = np.where(falling, np.minimum(a - r, u + r), np.maximum(-a + r, u - r))
    np.testing.assert_allclose(p[later], closed[later], atol=1e-12)
    assert np.ptp(p[n:]) == pytest.approx(2 * (a - r), abs=1e-12)


def test_play_basics():
    u = _sine(1.0, 64, 2)
    np.testing.assert_array_equal(play(u, 0.0), u)  # threshold 0: the identity
    assert np.all(play(u, 1.5) == 0.0)  # threshold above the amplitude: never moves
    np.testing.assert_allclose(play(u, 0.3, initial=0.2)[0], 0.2)  # |u0 - p0| <= r: held
    with pytest.raises(ss.StickslipError, match="threshold"):
        play(u, -1.0)


def _random_pi(rng: np.random.Generator, n: int) -> PrandtlIshlinskii:
    r = np.concatenate([[0.0], np.cumsum(rng.uniform(0.1, 1.0, n - 1))])
    w = np.concatenate([[rng.uniform(0.5, 1.5)], rng.uniform(-0.05, 0.3, n - 1)])
    return PrandtlIshlinskii(r, w)


def test_pi_inverse_round_trip_from_virgin_and_from_a_reached_state(rng):
    pi = _random_pi(rng, 12)
    assert pi.is_invertible
    y = np.cumsum(rng.normal(size=20_000))
    u = hysteresis_inverse(pi, y)
    np.testing.assert_allclose(pi(u), y, atol=1e-9 * np.max(np.abs(y)))
    # and the other way round
    uu = np.cumsum(rng.normal(size=5000))
    np.testing.assert_allclose(hysteresis_inverse(pi, pi(uu)), uu, atol=1e-9 * np.ptp(uu))
    # from a state reached by some history (the inverse's states follow analytically)
    _, state = pi.apply(np.cumsum(rng.normal(size=500)))
    y2 = pi.weights @ state + np.cumsum(rng.normal(size=3000))
    u2 = hysteresis_inverse(pi, y2, state)
    np.testing.assert_allclose(pi(u2, state), y2, atol=1e-9 * np.max(np.abs(y2)))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 15))
def test_pi_inverse_round_trip_property(seed, n):
    g = np.random.default_rng(seed)
    pi = _random_pi(g, n)
    y = np.cumsum(g.normal(size=400)) * g.uniform(0.1, 10)
    np.testing.assert_allclose(pi(hysteresis_inverse(pi, y)), y, atol=1e-9 * (1 + np.ptp(y)))


def test_inverse_weights_and_thresholds_are_the_analytic_ones():
    pi = PrandtlIshlinskii(np.array([0.0, 1.0, 3.0]), np.array([1.0, 0.5, 0.25]))
    inv = pi.inverse()
    # r'_i = sum_{j<=i} w_j (r_i - r_j): 0, 1*1, 1*3 + 0.5*2
    np.testing.assert_allclose(inv.thresholds, [0.0, 1.0, 4.0])
    # w'_0 = 1/w_0, w'_i = -w_i / (s_i s_{i-1}) with s the partial sums 1, 1.5, 1.75
    np.testing.assert_allclose(inv.weights, [1.0, -0.5 / 1.5, -0.25 / (1.75 * 1.5)])
    np.testing.assert_allclose(inv.slopes, 1.0 / pi.slopes)  # the inverse loading curve
    with pytest.raises(ss.StickslipError, match="not invertible"):
        PrandtlIshlinskii(np.array([0.0, 1.0]), np.array([1.0, -1.5])).inverse()
    with pytest.raises(ss.StickslipError, match="start at 0"):
        PrandtlIshlinskii(np.array([0.5, 1.0]), np.array([1.0, 0.5]))


def test_from_loop_gives_the_requested_loop_width_and_unit_chord():
    a = 10.0
    pi = PrandtlIshlinskii.from_loop(input_half_range=a, hysteresis=0.08, n_plays=10)
    n = 2000
    tri = a * (2 * np.abs(2 * (np.arange(2 * n) / n % 1.0) - 1) - 1)  # -a..a triangle, 2 periods
    v = periodic_hysteresis(pi, tri[:n])
    assert np.ptp(v) == pytest.approx(2 * a, rel=1e-9)  # unit chord slope on the major loop
    rising = tri[:n] - np.roll(tri[:n], 1) > 0
    zero_up = np.argmin(np.where(rising, np.abs(tri[:n]), np.inf))
    zero_dn = np.argmin(np.where(~rising, np.abs(tri[:n]), np.inf))
    assert abs(v[zero_dn] - v[zero_up]) / (2 * a) == pytest.approx(0.08, rel=1e-2)


def test_periodic_inverse_stage_and_the_compiled_kernel_speed(rng):
    pi = PrandtlIshlinskii.from_loop(input_half_range=3.5, hysteresis=0.1)
    v = 5 * np.sin(2 * np.pi * np.arange(500) / 500) + np.sin(6 * np.pi * np.arange(500) / 500)
    u = periodic_hysteresis_inverse(pi, v)  # with minor loops
    np.testing.assert_allclose(periodic_hysteresis(pi, u), v, atol=1e-12)
    with pytest.raises(ss.StickslipError, match="wipe out"):
        periodic_hysteresis_inverse(pi, 0.1 * v)
    x = rng.normal(size=2_000_000)
    pi(x[:10])  # compiled already; time a long record
    t0 = time.perf_counter()
    pi(x)
    assert time.perf_counter() - t0 < 2.0


def test_true_actuator_without_effects_is_the_model(paper):
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200.0, amplitude=50.0, sample_rate_hz=100_000.0, cycles=1
    )
    ff = ss.feedforward(paper, traj, ss.PeriodicInverse())
    y = TrueActuator(paper).respond(ff.input, 100_000.0, periods=2)
    assert y.size == 2 * traj.n_samples
    np.testing.assert_allclose(y, np.tile(traj.y, 2), atol=1e-9)


def test_true_actuator_noise_is_seeded_and_creep_adds_dc_gain(paper):
    u = np.full(100, 10.0)
    a = paper_true_actuator(seed=7).respond(u, 1e5, 3)
    b = paper_true_actuator(seed=7).respond(u, 1e5, 3)
    np.testing.assert_array_equal(a, b)
    assert np.std(a - np.mean(a)) == pytest.approx(0.02, rel=0.1)
    t = TrueActuator(paper, creep=0.02)
    assert np.mean(t.respond(u, 1e5)) == pytest.approx(10 * paper.dc_gain * 1.02, rel=1e-9)
    young = TrueActuator(paper, creep=0.02, creep_age_s=0.05).respond(u, 1e5, 50)
    assert young[-1] > young[0]  # still creeping: the output drifts up within the record
