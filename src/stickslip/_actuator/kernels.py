"""Compiled inner loops (numba, cached on disk). Pure array in, array out."""

from __future__ import annotations

import functools
from typing import Any

import numba
import numpy as np
from numpy.typing import NDArray

from .._jit import inner


@numba.njit(cache=True, nogil=True)
def _simulate_kernel(phi, first, last, weights, c, ca, d, cb, up, lag, x0, y, dy, x):
    # x[k+1] = phi x[k] + sum_j weights[j] * up[k + j]; y = c x + d u; dy = ca x + cb u
    # phi[i, m] is zero outside first[i] <= m < last[i] (block lower-triangular cascade)
    n = phi.shape[0]
    width = weights.shape[0]
    steps = y.shape[0]
    xn = np.empty(n)
    for i in range(n):
        x[i] = x0[i]
    for k in range(steps):
        uk = up[k + lag]
        acc_y = d * uk
        acc_dy = cb * uk
        for i in range(n):
            acc_y += c[i] * x[i]
            acc_dy += ca[i] * x[i]
        y[k] = acc_y
        dy[k] = acc_dy
        if k == steps - 1:
            break
        for i in range(n):
            acc = 0.0
            for j in range(width):
                acc += weights[j, i] * up[k + j]
            for m in range(first[i], last[i]):
                acc += phi[i, m] * x[m]
            xn[i] = acc
        for i in range(n):
            x[i] = xn[i]


@numba.njit(cache=True, nogil=True)
def _simulate_pairs_kernel(phi, n_pairs, weights, c, ca, d, cb, up, lag, x0, y, dy, x):
    # the same recursion for a block-diagonal phi: n_pairs 2x2 blocks, then at most one 1x1
    n = phi.shape[0]
    width = weights.shape[0]
    steps = y.shape[0]
    for i in range(n):
        x[i] = x0[i]
    for k in range(steps):
        uk = up[k + lag]
        acc_y = d * uk
        acc_dy = cb * uk
        for i in range(n):
            acc_y += c[i] * x[i]
            acc_dy += ca[i] * x[i]
        y[k] = acc_y
        dy[k] = acc_dy
        if k == steps - 1:
            break
        for b in range(n_pairs):
            i = 2 * b
            f0 = 0.0
            f1 = 0.0
            for j in range(width):
                f0 += weights[j, i] * up[k + j]
                f1 += weights[j, i + 1] * up[k + j]
            x0_ = x[i]
            x1_ = x[i + 1]
            x[i] = phi[i, i] * x0_ + phi[i, i + 1] * x1_ + f0
            x[i + 1] = phi[i + 1, i] * x0_ + phi[i + 1, i + 1] * x1_ + f1
        if 2 * n_pairs < n:
            i = n - 1
            f0 = 0.0
            for j in range(width):
                f0 += weights[j, i] * up[k + j]
            x[i] = phi[i, i] * x[i] + f0


def _pairs(phi: NDArray[np.float64]) -> int | None:
    """Number of leading 2x2 diagonal blocks when phi is block diagonal as the pairs kernel
    expects (pairs, then at most one 1x1 block); None otherwise."""
    n = phi.shape[0]
    n_pairs = n // 2
    mask = np.zeros((n, n), dtype=bool)
    for b in range(n_pairs):
        mask[2 * b : 2 * b + 2, 2 * b : 2 * b + 2] = True
    if n % 2:
        mask[n - 1, n - 1] = True
    return n_pairs if not np.any(phi[~mask]) else None


def simulate_recursion(
    phi: NDArray[np.float64],
    weights: NDArray[np.float64],
    c: NDArray[np.float64],
    ca: NDArray[np.float64],
    d: float,
    cb: float,
    u_padded: NDArray[np.float64],
    lag: int,
    x0: NDArray[np.float64],
    n_samples: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Outputs y, dy at n_samples samples and the state at the last one."""
    y = np.empty(n_samples)
    dy = np.empty(n_samples)
    x = np.empty(phi.shape[0])
    phi = np.ascontiguousarray(phi)
    args = (
        np.ascontiguousarray(weights),
        np.ascontiguousarray(c),
        np.ascontiguousarray(ca),
        float(d),
        float(cb),
        np.ascontiguousarray(u_padded),
        int(lag),
        np.ascontiguousarray(x0, dtype=np.float64),
        y,
        dy,
        x,
    )
    n_pairs = _pairs(phi)
    if n_pairs is not None:
        _simulate_pairs_kernel(phi, n_pairs, *args)
    else:
        nz = np.abs(phi) > 0
        first = np.array([np.nonzero(r)[0].min() if r.any() else 0 for r in nz], dtype=np.int64)
        last = np.array([np.nonzero(r)[0].max() + 1 if r.any() else 0 for r in nz], dtype=np.int64)
        _simulate_kernel(phi, first, last, *args)
    return y, dy, x


# ---------------------------------------------------------------------- sections (fast path)
# The model in block-diagonal coordinates is a sum of independent sections (2x2 or 1x1 blocks).
# Each section is run as a 2x2 recursion whose states are its contributions to y and to
# dy / omega_s, driven by one input sample: the hold's other input samples are taken out of the
# state and put back as three taps on the outputs (the coordinates are set up by
# ``simulate._Sections``). The outputs are then sums of states: per sample and section, six
# multiply-adds for the step and one for dy.
#
# The samples go in chunks; a chunk reads the input record in place, or (at the two ends, where
# the hold needs samples before or after the record) a small buffer of the padded input. Each
# chunk is run by groups of at most 4 sections whose states stay in registers; the first group
# writes the outputs, the others add to them, then a pass of its own adds the hold's taps (inside
# a group of 4 they spilled its registers). Indices are unsigned in the loops (no code for
# negative indices), which with the registers makes the difference (bench_actuator).
# No fastmath (not even contraction to multiply-adds): every operation rounds as written, so a
# sample's result does not depend on which compiled variant (buffer or in place, read-only input
# or not) ran it, and a stream of blocks gives one call's results bit for bit.

_CHUNK = 512


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    """A read-only view of ``a`` (no copy): numba types read-only and writable arrays apart,
    so a kernel called with both compiles twice (seconds each on a cold cache); the inputs of
    the big kernels are always passed read-only."""
    if not a.flags.writeable:
        return a
    view = a.view()
    view.flags.writeable = False
    return view


_TAPS = 3  # taps on up[k], up[k + 1], up[k + 2]


@inner
def _u(i):
    # an index as unsigned: no code for negative (wrap-around) indices in the loops
    return numba.uint64(i)


@inner
def _coefs(m, s):
    return m[s, 0], m[s, 1], m[s, 2], m[s, 3], m[s, 4], m[s, 5], m[s, 6]


@inner
def _step(c, p, q, v):
    # one section: [p, q] <- [[c0, c1], [c2, c3]] [p, q] + [c4, c5] v
    return (c[4] * v + c[0] * p) + c[1] * q, (c[5] * v + c[2] * p) + c[3] * q


@inner
def _out(first, yk, dyk, sy, sd):
    # the outputs at a sample (outputs so far yk, dyk) with the sums sy, sd of a group's
    # states: the first group writes them, the others add to them (the taps come after)
    if first:
        return sy, sd
    return yk + sy, dyk + sd


@inner
def _taps(src, ty, td, y, dy, c0, n_out):
    # the hold's taps on the input: y[c0 + i] += ty . src[i : i + 3] (and dy), a pass of its
    # own after the groups (inside a group of 4 they spilled its registers)
    c0 = _u(c0)
    for i in range(_u(n_out)):
        k = c0 + i
        v0, v1, v2 = src[i], src[i + numba.uint64(1)], src[i + numba.uint64(2)]
        y[k] = y[k] + ((ty[0] * v0 + ty[1] * v1) + ty[2] * v2)
        dy[k] = dy[k] + ((td[0] * v0 + td[1] * v1) + td[2] * v2)


@inner
def _group1(m, w, s, src, first, y, dy, c0, n_out, n_upd):
    a = _coefs(m, s)
    p0, q0 = w[s, 0], w[s, 1]
    c0, n_upd = _u(c0), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = i, c0 + i
        y[k], dy[k] = _out(first, y[k], dy[k], p0, a[6] * q0)
        if i < n_upd:
            p0, q0 = _step(a, p0, q0, src[j])
    w[s, 0], w[s, 1] = p0, q0


@inner
def _group2(m, w, s, src, first, y, dy, c0, n_out, n_upd):
    a, b = _coefs(m, s), _coefs(m, s + 1)
    p0, q0, p1, q1 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1]
    c0, n_upd = _u(c0), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = i, c0 + i
        sy = p0 + p1
        sd = a[6] * q0 + b[6] * q1
        y[k], dy[k] = _out(first, y[k], dy[k], sy, sd)
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1


@inner
def _group3(m, w, s, src, first, y, dy, c0, n_out, n_upd):
    a, b, c = _coefs(m, s), _coefs(m, s + 1), _coefs(m, s + 2)
    p0, q0, p1, q1, p2, q2 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1], w[s + 2, 0], w[s + 2, 1]
    c0, n_upd = _u(c0), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = i, c0 + i
        sy = (p0 + p1) + p2
        sd = (a[6] * q0 + b[6] * q1) + c[6] * q2
        y[k], dy[k] = _out(first, y[k], dy[k], sy, sd)
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
            p2, q2 = _step(c, p2, q2, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1
    w[s + 2, 0], w[s + 2, 1] = p2, q2


@inner
def _group4(m, w, s, src, first, y, dy, c0, n_out, n_upd):
    a, b, c, d = _coefs(m, s), _coefs(m, s + 1), _coefs(m, s + 2), _coefs(m, s + 3)
    p0, q0, p1, q1 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1]
    p2, q2, p3, q3 = w[s + 2, 0], w[s + 2, 1], w[s + 3, 0], w[s + 3, 1]
    c0, n_upd = _u(c0), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = i, c0 + i
        sy = (p0 + p1) + (p2 + p3)
        sd = (a[6] * q0 + b[6] * q1) + (c[6] * q2 + d[6] * q3)
        y[k], dy[k] = _out(first, y[k], dy[k], sy, sd)
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
            p2, q2 = _step(c, p2, q2, v)
            p3, q3 = _step(d, p3, q3, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1
    w[s + 2, 0], w[s + 2, 1], w[s + 3, 0], w[s + 3, 1] = p2, q2, p3, q3


def _make_sections_kernel(big: int, small: int) -> Any:
    """The sections kernel for groups of ``big`` and ``small`` sections (the two sizes
    :func:`section_groups` gives): compiled (and cached) for those sizes only, so a cold
    cache compiles one or two of the four groups (``benchmarks/bench_startup.py``)."""

    @numba.njit(cache=True, nogil=True)
    def kernel(m, groups, taps_y, taps_dy, u, pre, post, w, y, dy):
        # up = [pre, u, post]; chunk samples k = c0 .. c1 - 1 read up[k .. k + 2]
        n = y.shape[0]
        lag = pre.shape[0]
        ty = (taps_y[0], taps_y[1], taps_y[2])
        td = (taps_dy[0], taps_dy[1], taps_dy[2])
        # taps and the first section of each group as values of plain types (not literals such
        # as False or 0): a literal argument compiles the groups a second time
        taps = (ty[0] != 0.0 or ty[1] != 0.0 or ty[2] != 0.0) or (
            td[0] != 0.0 or td[1] != 0.0 or td[2] != 0.0
        )
        starts = np.zeros(groups.shape[0] + 1, dtype=np.int64)
        for g in range(groups.shape[0]):
            starts[g + 1] = starts[g] + groups[g]
        buf = np.empty(_CHUNK + _TAPS - 1)
        for c0 in range(0, n, _CHUNK):
            c1 = min(n, c0 + _CHUNK)
            size = c1 - c0
            base = c0 - lag  # index in u of up[c0]
            # the chunk's input always goes through buf (a copy of 514 samples, small next to the
            # sections' work; bench_actuator's ratio to sosfilt): one type for the groups' source,
            # so each group compiles once (reading u directly gave four specializations of each)
            if base >= 0 and base + size + _TAPS - 1 <= n:
                for i in range(size + _TAPS - 1):
                    buf[i] = u[base + i]
            else:
                for i in range(size + _TAPS - 1):
                    j = base + i
                    buf[i] = pre[j + lag] if j < 0 else (u[j] if j < n else post[j - n])
            n_upd = size if c1 < n else size - 1  # no step after the last sample
            for g in range(groups.shape[0]):
                s, first = starts[g], g == 0
                # big and small are constants of this kernel: the branches of the other
                # sizes are pruned before typing, so their groups are not compiled (written
                # out twice: a helper taking the size as an argument compiled all four)
                if groups[g] == big:
                    if big == 1:
                        _group1(m, w, s, buf, first, y, dy, c0, size, n_upd)
                    elif big == 2:
                        _group2(m, w, s, buf, first, y, dy, c0, size, n_upd)
                    elif big == 3:
                        _group3(m, w, s, buf, first, y, dy, c0, size, n_upd)
                    else:
                        _group4(m, w, s, buf, first, y, dy, c0, size, n_upd)
                elif small == 1:
                    _group1(m, w, s, buf, first, y, dy, c0, size, n_upd)
                elif small == 2:
                    _group2(m, w, s, buf, first, y, dy, c0, size, n_upd)
                elif small == 3:
                    _group3(m, w, s, buf, first, y, dy, c0, size, n_upd)
                else:
                    _group4(m, w, s, buf, first, y, dy, c0, size, n_upd)
            if taps:
                _taps(buf, ty, td, y, dy, c0, size)

    return kernel


@functools.cache
def _sections_kernel(big: int, small: int) -> Any:
    return _make_sections_kernel(big, small)


def section_groups(n_sections: int) -> NDArray[np.int64]:
    """Sizes of the groups of sections run together (at most 4 each, as even as possible)."""
    n_groups = -(-n_sections // 4)
    base, more = divmod(n_sections, n_groups)
    return np.array([base + 1] * more + [base] * (n_groups - more), dtype=np.int64)


def sections_recursion(
    coefs: NDArray[np.float64],
    groups: NDArray[np.int64],
    taps_y: NDArray[np.float64],
    taps_dy: NDArray[np.float64],
    u: NDArray[np.float64],
    pre: NDArray[np.float64],
    post: NDArray[np.float64],
    w0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Outputs y, dy at the samples of ``u`` and the section states at the last one.

    ``coefs`` has one row ``[m00, m01, m10, m11, g0, g1]`` per section, ``w0`` (sections, 2)
    the states at the first sample; the input seen by the recursion and the taps is
    ``[pre, u, post]`` (``len(pre)`` is the hold's lag). See the comment above the kernels.
    """
    n = u.shape[0]
    # one allocation for both: two large arrays freed together make glibc give the memory back
    # to the system and fault it in again on the next call (1e6 samples: 4.6 ns/sample with
    # one allocation, 6-11 with two, in the same run; bench_actuator)
    out = np.empty((2, n))
    y, dy = out[0], out[1]
    w = np.array(w0, dtype=np.float64, order="C")
    kernel = _sections_kernel(int(groups.max()), int(groups.min()))
    kernel(coefs, groups, taps_y, taps_dy, _readonly(u), pre, post, w, y, dy)
    return y, dy, w


@numba.njit(cache=True, nogil=True)
def _inverse_kernel(phi, weights, k_xi, k_eta, cab, d, eta0, u, eta):
    # d: rows y, y', ..., y^(r+1) in scaled time, shape (r + 2, N)
    # eta[k+1] = phi eta[k] + sum_{j<3} W_j xi^(j)[k] + sum_{j<3} W_{3+j} xi^(j)[k+1]
    # u[k] = (y^(r)[k] - k_xi . xi[k] - k_eta . eta[k]) / cab
    ni = phi.shape[0]
    r = k_xi.shape[0]
    steps = u.shape[0]
    en = np.empty(ni)
    for i in range(ni):
        eta[i] = eta0[i]
    for k in range(steps):
        acc = d[r, k]
        for m in range(r):
            acc -= k_xi[m] * d[m, k]
        for i in range(ni):
            acc -= k_eta[i] * eta[i]
        u[k] = acc / cab
        if k == steps - 1:
            break
        for i in range(ni):
            a = 0.0
            for m in range(ni):
                a += phi[i, m] * eta[m]
            for j in range(3):
                for m in range(r):
                    a += weights[j, i, m] * d[m + j, k] + weights[3 + j, i, m] * d[m + j, k + 1]
            en[i] = a
        for i in range(ni):
            eta[i] = en[i]


def inverse_recursion(
    phi: NDArray[np.float64],
    weights: NDArray[np.float64],
    k_xi: NDArray[np.float64],
    k_eta: NDArray[np.float64],
    cab: float,
    scaled_derivatives: NDArray[np.float64],
    eta0: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Exact-inverse input over a block and the internal state at its last sample."""
    n = scaled_derivatives.shape[1]
    u = np.empty(n)
    eta = np.empty(phi.shape[0])
    _inverse_kernel(
        np.ascontiguousarray(phi),
        np.ascontiguousarray(weights),
        np.ascontiguousarray(k_xi),
        np.ascontiguousarray(k_eta),
        float(cab),
        np.ascontiguousarray(scaled_derivatives),
        np.ascontiguousarray(eta0, dtype=np.float64),
        u,
        eta,
    )
    return u, eta


# ---------------------------------------------------------------------- exact inverse, streamed
# The recursion of _inverse_kernel with the same floating-point operations in the same order (so
# the same results, bit for bit), arranged for speed: the internal state (at most _LANES
# entries, padded with zeros) in registers, the input terms unrolled, and what does not depend on
# the state (the time scaling of the derivatives and the start of u's numerator) done first for a
# chunk of samples. Padding adds exact zeros: an accumulator that starts at +0.0 is never -0.0,
# so adding +-0.0 leaves it unchanged, and the padded states stay +0.0. The chain of dependent
# operations per sample (1 + n_internal + 3 r additions) sets the speed.

_INVERSE_CHUNK = 256
_LANES = 4  # internal states held in registers by the stream kernel
_MAX_TERMS = 9  # input terms (3 r, r <= 3) it unrolls


@inner
def _term(a0, a1, a2, a3, wa, wb, t, x0, x1):
    # the four accumulators plus input term t: W_j[q, m] xi^(j)_m[k] + W_{3+j}[q, m] ...[k+1]
    return (
        a0 + (wa[t, 0] * x0 + wb[t, 0] * x1),
        a1 + (wa[t, 1] * x0 + wb[t, 1] * x1),
        a2 + (wa[t, 2] * x0 + wb[t, 2] * x1),
        a3 + (wa[t, 3] * x0 + wb[t, 3] * x1),
    )


@numba.njit(cache=True, nogil=True)
def _inverse_stream_kernel(raw, strided, params, r, state, u):
    # u at the columns of raw (rows y, y', ..., y^(r+1), time in s). params: see inverse_params;
    # state: [eta (_LANES), 1 if a previous block's last column follows, that column (r + 2),
    # scratch]:
    # eta is at that column (or, without one, at raw's first column); the kernel leaves eta at
    # raw's last column and that column in the state. The columns run as v = 0 .. nv - 1:
    # [previous, raw] or [raw].
    rows = r + 2
    nt = 3 * r
    cab = params[0]
    div = params[1 : 1 + rows]
    o = 1 + rows
    p00, p01, p02, p03 = params[o], params[o + 1], params[o + 2], params[o + 3]
    p10, p11, p12, p13 = params[o + 4], params[o + 5], params[o + 6], params[o + 7]
    p20, p21, p22, p23 = params[o + 8], params[o + 9], params[o + 10], params[o + 11]
    p30, p31, p32, p33 = params[o + 12], params[o + 13], params[o + 14], params[o + 15]
    o += 16
    wa = params[o : o + _LANES * nt].reshape((nt, _LANES))
    o += _LANES * nt
    wb = params[o : o + _LANES * nt].reshape((nt, _LANES))
    o += _LANES * nt
    k_xi = params[o : o + r]
    o += r
    k0, k1, k2, k3 = params[o], params[o + 1], params[o + 2], params[o + 3]
    # the derivative row m + j of input term t = j r + m
    r0, r1, r2 = 0, 1 % r + 1 // r, 2 % r + 2 // r
    r3, r4, r5 = 3 % r + 3 // r, 4 % r + 4 // r, 5 % r + 5 // r
    r6, r7, r8 = 6 % r + 6 // r, 7 % r + 7 // r, 8 % r + 8 // r
    # the terms' numbers as values of a plain type (a literal 0 .. 8 compiles _term 9 times)
    t0 = r - r
    t1, t2, t3, t4, t5, t6, t7, t8 = t0 + 1, t0 + 2, t0 + 3, t0 + 4, t0 + 5, t0 + 6, t0 + 7, t0 + 8
    e0, e1, e2, e3 = state[0], state[1], state[2], state[3]
    lead = 1 if state[_LANES] != 0.0 else 0
    n = raw.shape[1]
    nv = n + lead
    head = _LANES + 1 + rows  # the scratch space of the state after its head
    d = state[head : head + rows * (_INVERSE_CHUNK + 1)].reshape((rows, _INVERSE_CHUNK + 1))
    acc = state[head + rows * (_INVERSE_CHUNK + 1) : head + (rows + 1) * (_INVERSE_CHUNK + 1)]
    for c0 in range(0, nv, _INVERSE_CHUNK):
        size = min(_INVERSE_CHUNK, nv - c0)
        cols = min(size + 1, nv - c0)  # and the next chunk's first column
        for q in range(rows):
            dv = div[q]
            start = 0
            if c0 == 0 and lead:
                d[q, 0] = state[_LANES + 1 + q] / dv
                start = 1
            if strided:  # copy, then scale (vectorized)
                for i in range(start, cols):
                    d[q, i] = raw[q, c0 + i - lead]
                for i in range(start, cols):
                    d[q, i] /= dv
            else:
                for i in range(start, cols):
                    d[q, i] = raw[q, c0 + i - lead] / dv
        for i in range(size):
            acc[i] = d[r, i]
        for m in range(r):
            km = k_xi[m]
            for i in range(size):
                acc[i] -= km * d[m, i]
        for i in range(size):
            acc[i] = (((acc[i] - k0 * e0) - k1 * e1) - k2 * e2) - k3 * e3
            if i < cols - 1:  # eta at the next column (none after the last)
                a0 = (((0.0 + p00 * e0) + p10 * e1) + p20 * e2) + p30 * e3
                a1 = (((0.0 + p01 * e0) + p11 * e1) + p21 * e2) + p31 * e3
                a2 = (((0.0 + p02 * e0) + p12 * e1) + p22 * e2) + p32 * e3
                a3 = (((0.0 + p03 * e0) + p13 * e1) + p23 * e2) + p33 * e3
                a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t0, d[r0, i], d[r0, i + 1])
                a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t1, d[r1, i], d[r1, i + 1])
                a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t2, d[r2, i], d[r2, i + 1])
                if nt > 3:
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t3, d[r3, i], d[r3, i + 1])
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t4, d[r4, i], d[r4, i + 1])
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t5, d[r5, i], d[r5, i + 1])
                if nt > 6:
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t6, d[r6, i], d[r6, i + 1])
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t7, d[r7, i], d[r7, i + 1])
                    a0, a1, a2, a3 = _term(a0, a1, a2, a3, wa, wb, t8, d[r8, i], d[r8, i + 1])
                e0, e1, e2, e3 = a0, a1, a2, a3
        for i in range(lead if c0 == 0 else 0, size):
            u[c0 + i - lead] = acc[i] / cab
    state[0], state[1], state[2], state[3] = e0, e1, e2, e3
    if n > 0:
        state[_LANES] = 1.0
        for q in range(rows):
            state[_LANES + 1 + q] = raw[q, n - 1]


def inverse_params(
    phi: NDArray[np.float64],
    weights: NDArray[np.float64],
    k_xi: NDArray[np.float64],
    k_eta: NDArray[np.float64],
    cab: float,
    time_scale: float,
) -> NDArray[np.float64] | None:
    """The parameters of :func:`inverse_stream` for the recursion of :func:`inverse_recursion`
    (the same arguments, and the time scale of the derivatives), or None when the internal
    state (above 4) or the relative degree (above 3) is too large for the stream kernel.

    One array: cab, the divisors time_scale**k (rows d^k y/dt^k -> d^k y/dtau^k), phi
    transposed (padded to 4 x 4), the input weights W_j[:, m] and W_{3+j}[:, m] of the terms
    t = j r + m (padded to 4 states), k_xi and k_eta (padded)."""
    ni = phi.shape[0]
    r = k_xi.shape[0]
    if ni > _LANES or not 1 <= r <= _MAX_TERMS // 3:
        return None
    phi_t = np.zeros((_LANES, _LANES))
    phi_t[:ni, :ni] = phi.T
    wa = np.zeros((3 * r, _LANES))
    wb = np.zeros((3 * r, _LANES))
    for t, (j, m) in enumerate((j, m) for j in range(3) for m in range(r)):
        wa[t, :ni] = weights[j, :, m]
        wb[t, :ni] = weights[3 + j, :, m]
    k_pad = np.zeros(_LANES)
    k_pad[:ni] = k_eta
    divisors = time_scale ** np.arange(r + 2)
    parts = [[cab], divisors, phi_t.ravel(), wa.ravel(), wb.ravel(), k_xi, k_pad]
    return np.concatenate([np.asarray(x, dtype=np.float64).ravel() for x in parts])


def inverse_state(eta: NDArray[np.float64], r: int) -> NDArray[np.float64]:
    """A new state of :func:`inverse_stream` holding the internal state ``eta`` (no previous
    block), with the kernel's scratch space."""
    state = np.zeros(_LANES + 1 + (r + 2) + (r + 3) * (_INVERSE_CHUNK + 1))
    state[: eta.shape[0]] = eta
    return state


def inverse_stream(
    raw: NDArray[np.float64], params: NDArray[np.float64], r: int, state: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Exact-inverse input at the columns of ``raw`` (rows y_d, y_d', ..., y_d^(r+1), time in
    s), continuing from ``state`` (:func:`inverse_state`; updated in place, so the next block
    continues from this one): bit for bit the input of :func:`inverse_recursion` on the scaled
    derivatives of all blocks at once."""
    u = np.empty(raw.shape[1])
    _inverse_stream_kernel(_readonly(raw), not raw.flags.c_contiguous, params, r, state, u)
    return u


@numba.njit(cache=True, nogil=True)
def _slew_kernel(u, max_step, out):
    out[0] = u[0]
    for k in range(1, u.shape[0]):
        d = u[k] - out[k - 1]
        if d > max_step:
            d = max_step
        elif d < -max_step:
            d = -max_step
        out[k] = out[k - 1] + d


def slew_limit(u: NDArray[np.float64], max_step: float) -> NDArray[np.float64]:
    """Follow u as closely as a signal whose sample-to-sample change is at most max_step."""
    u = np.ascontiguousarray(u, dtype=np.float64)
    out = np.empty_like(u)
    if u.size:
        _slew_kernel(u, float(max_step), out)
    return out


__all__ = [
    "inverse_params",
    "inverse_recursion",
    "inverse_state",
    "inverse_stream",
    "section_groups",
    "sections_recursion",
    "simulate_recursion",
    "slew_limit",
]
