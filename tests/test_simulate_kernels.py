"""The section-by-section simulation kernels against the whole-state recursion they replace and
against independent references (closed forms, scipy.signal.sosfilt, a tight solve_ivp)."""

import gc
import math

import numpy as np
import pytest
import scipy.integrate
import scipy.signal
from hypothesis import given, reject, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._actuator import simulate as sim
from stickslip._errors import ModelError

FS = 100_000.0
HOLDS = ("zoh", "foh", "cubic")


def _resonance(f_hz, zeta):
    w = 2 * np.pi * f_hz
    p = -zeta * w + 1j * w * math.sqrt(1 - zeta**2)
    return [p, np.conj(p)]


def _unit_dc(zeros, poles):
    """The model with DC gain 1."""
    k = np.prod(-np.asarray(poles, dtype=complex)) / np.prod(-np.asarray(zeros, dtype=complex))
    return ss.ActuatorModel.from_zpk(zeros, poles, float(k.real))


def _models():
    """The paper's models and others: other resonances, relative degree 0, 1 and 3, odd orders,
    more sections than one group of the kernel holds."""
    return {
        "paper": ss.paper_model(),
        "lower": ss.paper_lower_order_model(),
        "first-order": ss.ActuatorModel.from_zpk([], [-1000.0], 1000.0),
        "relative-degree-1": _unit_dc([-2000.0], [-1000.0, *_resonance(900, 0.05)]),
        "relative-degree-3": _unit_dc(
            [-3000.0], [*_resonance(300, 0.02), *_resonance(2500, 0.1), -800.0]
        ),
        "eleven-poles": _unit_dc(
            [-3000 + 8000j, -3000 - 8000j, -500],
            [
                *(-300, -700, -5000 + 1e3j, -5000 - 1e3j, -40000),
                *_resonance(800, 0.2),
                *_resonance(2400, 0.05),
                *_resonance(4800, 0.007),
            ],
        ),
        "biproper": ss.ActuatorModel.from_zpk([-2000.0, -5000.0], [-1000.0, -3000.0], 1.0),
    }


MODELS = _models()


def _input(rng, n):
    return np.cumsum(rng.normal(size=n)) + 3 * np.sin(np.arange(n) * 0.01)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("name", list(MODELS))
@pytest.mark.parametrize("hold", HOLDS)
def test_sections_equal_the_whole_state_recursion(name, hold):
    model = MODELS[name]
    assert sim._sections(model, FS, hold) is not None  # these all take the section path
    rng = np.random.default_rng(7)
    for n in (1, 2, 3, 4, 5, 9, 513, 1030, 20_000):
        u = _input(rng, n)
        x0 = rng.normal(size=model.order)
        fast = ss.simulate(model, u, FS, hold=hold, x0=x0)
        ref = sim._simulate_reference(model, u, FS, x0, hold)
        assert _rel(fast.y, ref.y) < 1e-12, n
        assert _rel(fast.dy, ref.dy) < 1e-12, n
        assert _rel(fast.final_state, ref.final_state) < 1e-12, n
        np.testing.assert_array_equal(fast.t_s, ref.t_s)


@pytest.mark.parametrize("name", list(MODELS))
def test_zero_order_hold_equals_sosfilt(name):
    model = MODELS[name]
    u = _input(np.random.default_rng(3), 50_000)
    y = ss.simulate(model, u, FS, hold="zoh").y
    ref = scipy.signal.sosfilt(np.array(model.discretize(FS).sos), u)
    assert _rel(y, ref) < 1e-10


def test_first_order_closed_forms():
    # k / (tau s + 1): the holds are exact for inputs of their degree (the cubic hold, with its
    # one-sided end cubics, reproduces a cubic everywhere)
    k, tau = 2.0, 1e-3
    model = ss.ActuatorModel.from_zpk([], [-1 / tau], k / tau)
    t = np.arange(3000) / FS
    e = np.exp(-t / tau)
    step = k * (1 - e)
    ramp = k * (t - tau + tau * e)
    cubic = k * (t**3 - 3 * tau * t**2 + 6 * tau**2 * t - 6 * tau**3 * (1 - e))
    r = ss.simulate(model, np.ones(t.size), FS, hold="zoh")
    np.testing.assert_allclose(r.y, step, rtol=0, atol=1e-13 * k)
    np.testing.assert_allclose(r.dy, k / tau * e, rtol=0, atol=1e-11 * k / tau)
    r = ss.simulate(model, t, FS, hold="foh")
    np.testing.assert_allclose(r.y, ramp, rtol=0, atol=1e-13 * np.max(ramp))
    np.testing.assert_allclose(r.dy, k * (1 - e), rtol=0, atol=1e-11 * k)
    r = ss.simulate(model, t**3, FS, hold="cubic")
    np.testing.assert_allclose(r.y, cubic, rtol=0, atol=1e-12 * np.max(cubic))
    dcubic = k * (3 * t**2 - 6 * tau * t + 6 * tau**2 * (1 - e))
    np.testing.assert_allclose(r.dy, dcubic, rtol=0, atol=1e-10 * np.max(dcubic))


def _held(u, hold):
    """The hold's reconstruction of u between samples (in units of the sample interval), built
    independently of stickslip: linear, or the cubic through the four neighbouring samples with
    the ends extended by the cubic through the four end samples."""
    if hold == "foh":
        return lambda s: np.interp(s, np.arange(u.size), u)
    ext = np.concatenate([[4 * u[0] - 6 * u[1] + 4 * u[2] - u[3]], u])
    nxt = 4 * u[-1] - 6 * u[-2] + 4 * u[-3] - u[-4]
    ext = np.concatenate([ext, [nxt, 4 * nxt - 6 * u[-1] + 4 * u[-2] - u[-3]]])

    def f(s):
        k = min(math.floor(s), u.size - 1)
        x = s - k
        v = ext[k : k + 4]  # u[k-1], u[k], u[k+1], u[k+2]
        return (
            -v[0] * x * (x - 1) * (x - 2) / 6
            + v[1] * (x + 1) * (x - 1) * (x - 2) / 2
            - v[2] * (x + 1) * x * (x - 2) / 2
            + v[3] * (x + 1) * x * (x - 1) / 6
        )

    return f


@pytest.mark.parametrize("name", ["paper", "relative-degree-1", "relative-degree-3"])
@pytest.mark.parametrize("hold", ["foh", "cubic"])
def test_linear_and_cubic_holds_against_solve_ivp(name, hold):
    model = MODELS[name]
    st_ = model.state_space()
    rng = np.random.default_rng(11)
    n = 120
    u = rng.normal(size=n)
    x0 = rng.normal(size=model.order) * 0.1
    held = _held(u, hold)
    xs = [x0]
    x = x0
    for k in range(n - 1):  # interval by interval: the reconstruction is smooth inside each

        def rhs(t, x, k=k):
            return st_.a @ x + st_.b[:, 0] * held(k + t * FS)

        sol = scipy.integrate.solve_ivp(
            rhs, (0.0, 1 / FS), x, method="DOP853", rtol=1e-13, atol=1e-13 * np.max(np.abs(x))
        )
        x = sol.y[:, -1]
        xs.append(x)
    xs = np.array(xs)
    y_ref = xs @ st_.c[0] + st_.d * u
    dy_ref = xs @ (st_.c @ st_.a)[0] + float((st_.c @ st_.b)[0, 0]) * u
    r = ss.simulate(model, u, FS, hold=hold, x0=x0)
    assert _rel(r.y, y_ref) < 1e-9
    assert _rel(r.dy, dy_ref) < 1e-9
    assert _rel(r.final_state, xs[-1]) < 1e-9


@st.composite
def _random_model(draw):
    """A stable model of order 1..11 with resonances and real poles, and fewer zeros."""
    n_pairs = draw(st.integers(0, 4))
    n_real = draw(st.integers(0 if n_pairs else 1, 3))
    poles, zeros = [], []
    for _ in range(n_pairs):
        poles += _resonance(draw(st.floats(50.0, 20_000.0)), draw(st.floats(0.005, 0.9)))
    poles += [-draw(st.floats(300.0, 100_000.0)) for _ in range(n_real)]
    for _ in range(draw(st.integers(0, n_pairs))):
        zeros += _resonance(draw(st.floats(50.0, 20_000.0)), draw(st.floats(0.005, 0.9)))
    zeros += [-draw(st.floats(200.0, 50_000.0)) for _ in range(draw(st.integers(0, n_real)))]
    try:
        return _unit_dc(zeros, poles)
    except ModelError:  # e.g. zeros drawn on the poles: a model the library refuses to build
        reject()


@settings(max_examples=60, deadline=None)
@given(
    model=_random_model(),
    hold=st.sampled_from(HOLDS),
    n=st.integers(1, 3000),
    seed=st.integers(0, 2**32 - 1),
)
def test_property_fast_path_equals_reference_path(model, hold, n, seed):
    rng = np.random.default_rng(seed)
    u = rng.normal(size=n) * rng.uniform(0.1, 10.0)
    x0 = rng.normal(size=model.order)
    fast = ss.simulate(model, u, FS, hold=hold, x0=x0)
    ref = sim._simulate_reference(model, u, FS, x0, hold)
    assert _rel(fast.y, ref.y) < 1e-10
    assert _rel(fast.dy, ref.dy) < 1e-10
    assert _rel(fast.final_state, ref.final_state) < 1e-10


@pytest.mark.parametrize("hold", ["zoh", "foh"])
def test_blocks_of_random_sizes_equal_one_block(hold):
    # each block starts where the last ended (its last sample repeated, from its final state);
    # exact for holds that use no samples beyond an interval's ends
    rng = np.random.default_rng(5)
    for model in (MODELS["paper"], MODELS["eleven-poles"], MODELS["first-order"]):
        u = _input(rng, 5000)
        whole = ss.simulate(model, u, FS, hold=hold)
        ys, k, x = [], 0, None
        while k < u.size - 1:
            end = min(u.size, k + int(rng.integers(2, 1400)))
            r = ss.simulate(model, u[k:end], FS, hold=hold, x0=x)
            ys.append(r.y if k == 0 else r.y[1:])
            k, x = end - 1, r.final_state
        assert _rel(np.concatenate(ys), whole.y) < 1e-12
        assert _rel(x, whole.final_state) < 1e-12


@pytest.mark.parametrize("hold", HOLDS)
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_samples_are_refused_at_any_place(hold, bad):
    models = [MODELS["paper"], MODELS["first-order"], MODELS["biproper"]]
    models.append(ss.ActuatorModel.from_zpk([], [-1000.0] * 3, 1e9))  # no sections: reference
    for model in models:
        for n in (1, 2, 3, 4, 5, 8, 1100):
            for k in {0, 1, 2, n // 2, n - 3, n - 2, n - 1} & set(range(n)):
                u = np.ones(n)
                u[k] = bad
                with pytest.raises(ss.StickslipError, match="non-finite"):
                    ss.simulate(model, u, FS, hold=hold)


def test_close_poles_take_the_reference_path():
    model = ss.ActuatorModel.from_zpk([], [-1000.0] * 3, 1e9)  # one pole in two sections
    assert sim._sections(model, FS, "zoh") is None
    u = _input(np.random.default_rng(2), 3000)
    ref = scipy.signal.sosfilt(np.array(model.discretize(FS).sos), u)
    assert _rel(ss.simulate(model, u, FS, hold="zoh").y, ref) < 1e-10


def test_discretization_is_kept_with_the_model_only():
    model = ss.ActuatorModel.from_zpk([], _resonance(700, 0.1), 1e7)
    first = ss.simulate(model, np.ones(100), FS).y
    assert model in sim._CACHE
    np.testing.assert_array_equal(ss.simulate(model, np.ones(100), FS).y, first)
    for fs in np.linspace(1e5, 2e5, 3 * sim._CACHE_PER_MODEL):
        ss.simulate(model, np.ones(10), fs)
    assert len(sim._CACHE[model]) <= sim._CACHE_PER_MODEL
    size = len(sim._CACHE)
    del model
    gc.collect()
    assert len(sim._CACHE) == size - 1


def test_times_are_shared_read_only():
    a = ss.simulate(MODELS["paper"], np.ones(1000), FS)
    b = ss.simulate(MODELS["first-order"], np.zeros(1000), FS)
    np.testing.assert_array_equal(a.t_s, np.arange(1000) * (1 / FS))
    assert not a.t_s.flags.writeable and not b.t_s.flags.writeable
    with pytest.raises(ValueError):
        a.t_s[0] = 1.0
    c = ss.simulate(MODELS["paper"], np.ones(999), FS)
    np.testing.assert_array_equal(c.t_s, np.arange(999) * (1 / FS))


@pytest.mark.parametrize(
    "name", ["paper", "first-order", "relative-degree-3", "eleven-poles", "biproper", "close-poles"]
)
@pytest.mark.parametrize("hold", HOLDS)
def test_actuator_stream_is_one_simulate_call(name, hold):
    # the positioning plant's stream runs the same path as simulate (sections or whole state)
    from stickslip._control.plant import ActuatorStream

    model = (
        ss.ActuatorModel.from_zpk([], [-1000.0] * 3, 1e9) if name == "close-poles" else MODELS[name]
    )
    rng = np.random.default_rng(4)
    u = _input(rng, 3000)
    ref = ss.simulate(model, u, FS, hold=hold)
    stream = ActuatorStream(model, FS, hold=hold)
    ys, dys, i = [], [], 0
    sizes = iter([1, 1, 2, 1])  # the first blocks shorter than the hold's reach, then random
    while i < u.size:
        k = next(sizes, None) or int(rng.integers(1, 400))
        y, dy = stream.push(u[i : i + k])
        ys.append(y)
        dys.append(dy)
        i += k
    y, dy = stream.finish()
    assert np.array_equal(np.concatenate([*ys, y]), ref.y)
    assert np.array_equal(np.concatenate([*dys, dy]), ref.dy)


def test_a_cancelled_section_takes_the_reference_path():
    # zeros on a pole pair: that section is not seen at the output (found by hypothesis in
    # test_feedforward); the whole-state recursion handles it
    pair = _resonance(200, 0.5)
    model = ss.ActuatorModel.from_zpk(pair, [-1256.6370614359173, *pair], 1256.6370614359173)
    assert sim._sections(model, FS, "cubic") is None
    t = np.arange(3000) / FS
    r = ss.simulate(model, np.ones(t.size), FS, hold="zoh")
    np.testing.assert_allclose(r.y, 1 - np.exp(-1256.6370614359173 * t), atol=1e-12)
