"""The streamed exact inverse (kernels.inverse_stream) against the recursion it replaces
(kernels.inverse_recursion on the scaled derivatives): the same inputs, bit for bit, for any
split into blocks."""

import gc
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import stickslip as ss
from stickslip._actuator import kernels
from stickslip._feedforward import core, normalform

FS = 100_000.0


def _resonance(f_hz, zeta):
    w = 2 * np.pi * f_hz
    p = -zeta * w + 1j * w * math.sqrt(1 - zeta**2)
    return [p, np.conj(p)]


def _unit_dc(zeros, poles):
    k = np.prod(-np.asarray(poles, dtype=complex)) / np.prod(-np.asarray(zeros, dtype=complex))
    return ss.ActuatorModel.from_zpk(zeros, poles, float(k.real))


MODELS = {
    "paper": ss.paper_model(),  # r = 2, 4 internal states
    "lower": ss.paper_lower_order_model(),  # r = 2, 2
    "r1-n3": _unit_dc([-2000.0, *_resonance(700, 0.1)], [-1000.0, -5000.0, *_resonance(900, 0.05)]),
    "r3-n1": _unit_dc([-3000.0], [*_resonance(300, 0.02), *_resonance(2500, 0.1)]),
    "r2-n0": _unit_dc([], _resonance(400, 0.05)),
    "r1-n0": _unit_dc([], [-1000.0]),
    # five internal states: more than the stream kernel holds, the whole-state recursion
    "r1-n5": _unit_dc(
        [-2000.0, *_resonance(700, 0.1), *_resonance(1500, 0.2)],
        [-1000.0, -5000.0, *_resonance(900, 0.05), *_resonance(2000, 0.3)],
    ),
}


def _derivatives(model, cycles=12):
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8),
        frequency_hz=200,
        amplitude=50,
        sample_rate_hz=FS,
        cycles=cycles,
        derivatives=model.relative_degree + 1,
    )
    return traj.derivatives


def _old(plan, derivatives, eta0):
    """The recursion as it was: the scaled derivatives through inverse_recursion."""
    r = plan.form.r
    d = plan.form.scale_derivatives(derivatives[: r + 2])
    k = plan.form.ca_r[0] @ plan.form.t_inv
    w = np.stack(plan.weights) if plan.form.n_internal else np.zeros((6, 0, r))
    return kernels.inverse_recursion(plan.phi, w, k[:r], k[r:], plan.form.cab, d, eta0)


@pytest.mark.parametrize("name", list(MODELS))
def test_plan_run_is_the_old_recursion_bit_for_bit(name):
    model = MODELS[name]
    plan = core.InversePlan.build(model, FS)
    assert (plan.stream_params is None) == (name == "r1-n5")
    d = _derivatives(model)
    for eta0 in (np.zeros(plan.form.n_internal), np.linspace(-2, 3, plan.form.n_internal)):
        u, eta = plan.run(d, eta0)
        u_old, eta_old = _old(plan, d, eta0)
        assert np.array_equal(u, u_old)
        assert np.array_equal(eta, eta_old)
        assert np.all(np.isfinite(u)) and np.max(np.abs(u)) > 0


@settings(max_examples=40, deadline=None)
@given(
    name=st.sampled_from(list(MODELS)),
    cuts=st.lists(st.integers(1, 900), min_size=1, max_size=30),
    seed=st.integers(0, 1000),
)
def test_blocks_of_any_sizes_equal_one_block(name, cuts, seed):
    model = MODELS[name]
    plan = core.InversePlan.build(model, FS)
    d = _derivatives(model, cycles=60)
    eta0 = np.random.default_rng(seed).normal(size=plan.form.n_internal)
    edges = np.cumsum([0, *cuts])
    edges = edges[edges < d.shape[1]]
    blocks = [d[:, a:b] for a, b in zip(edges, [*edges[1:], d.shape[1]], strict=True)]
    blocks.insert(len(blocks) // 2, d[:, :0])  # an empty block is skipped
    streamed = list(core.exact_inverse_blocks(model, blocks, FS, eta0=eta0))
    assert [u.size for u in streamed] == [b.shape[1] for b in blocks if b.shape[1]]
    u_old, _ = _old(plan, d, eta0)
    assert np.array_equal(np.concatenate(streamed), u_old)


def test_blocks_as_views_copies_read_only_and_with_more_rows():
    model = MODELS["paper"]
    d = _derivatives(model)  # read-only, 4 + rows beyond r + 1 are not there: add one
    extra = np.vstack([d, np.ones(d.shape[1])])
    plan = core.InversePlan.build(model, FS)
    ref, _ = _old(plan, d, np.zeros(4))
    for source in (d, extra, np.array(d), np.asfortranarray(d)):
        blocks = [source[:, i : i + 777] for i in range(0, source.shape[1], 777)]
        out = np.concatenate(list(core.exact_inverse_blocks(model, blocks, FS)))
        assert np.array_equal(out, ref)


def test_too_few_rows_are_refused():
    model = MODELS["paper"]
    d = _derivatives(model)
    with pytest.raises(ss.StickslipError, match="derivatives up to order 3"):
        list(core.exact_inverse_blocks(model, [d[:3]], FS))


def test_feedforward_input_unchanged():
    # ExactInverse through feedforward: the old recursion's input, bit for bit
    model = MODELS["paper"]
    traj = ss.periodic_trajectory(
        ss.Sawtooth(0.8), frequency_hz=200, amplitude=50, sample_rate_hz=FS, cycles=20
    )
    ff = ss.feedforward(model, traj, ss.ExactInverse(internal_state="zero"))
    plan = core.InversePlan.build(model, FS)
    u_old, _ = _old(plan, traj.derivatives, np.zeros(plan.form.n_internal))
    assert np.array_equal(ff.input, u_old)


def test_stream_params_are_packed_once():
    plan = core.InversePlan.build(MODELS["paper"], FS)
    assert plan.stream_params is plan.stream_params


def test_discretization_is_kept_with_the_model_only():
    model = _unit_dc([-2000.0], [-1000.0, *_resonance(900, 0.05)])
    a = core.InversePlan.build(model, FS)
    b = core.InversePlan.build(model, FS)
    assert a.phi is b.phi and a.model is model
    assert core.InversePlan.build(model, 2 * FS).phi is not a.phi
    size = len(normalform._DISCRETIZED)
    del model, a, b
    gc.collect()
    assert len(normalform._DISCRETIZED) == size - 1
