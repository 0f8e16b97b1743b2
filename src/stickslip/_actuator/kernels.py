"""Compiled inner loops (numba, cached on disk). Pure array in, array out; no allocation inside."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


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
# writes the outputs (with the taps), the others add to them. Indices are unsigned in the loops
# (no code for negative indices), which with the registers makes the difference: about 3x.

_CHUNK = 512
_TAPS = 3  # taps on up[k], up[k + 1], up[k + 2]


@numba.njit(cache=True, nogil=True, inline="always")
def _u(i):
    # an index as unsigned: no code for negative (wrap-around) indices in the loops
    return numba.uint64(i)


@numba.njit(cache=True, nogil=True, inline="always")
def _coefs(m, s):
    return m[s, 0], m[s, 1], m[s, 2], m[s, 3], m[s, 4], m[s, 5], m[s, 6]


@numba.njit(cache=True, nogil=True, inline="always", fastmath={"contract"})
def _step(c, p, q, v):
    # one section: [p, q] <- [[c0, c1], [c2, c3]] [p, q] + [c4, c5] v
    return (c[4] * v + c[0] * p) + c[1] * q, (c[5] * v + c[2] * p) + c[3] * q


@numba.njit(cache=True, nogil=True, inline="always", fastmath={"contract"})
def _out(first, taps, ty, td, v0, v1, v2, yk, dyk, sy, sd):
    # the outputs at a sample (inputs v0, v1, v2 there and after it; outputs so far yk, dyk)
    # with the sums sy, sd of a group's states: the first group writes them (with the taps,
    # if any), the others add to them
    if first and taps:
        ay = (ty[0] * v0 + ty[1] * v1) + ty[2] * v2
        ad = (td[0] * v0 + td[1] * v1) + td[2] * v2
        return ay + sy, ad + sd
    if first:
        return sy, sd
    return yk + sy, dyk + sd


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _group1(m, w, s, src, off, first, taps, ty, td, y, dy, c0, n_out, n_upd):
    a = _coefs(m, s)
    p0, q0 = w[s, 0], w[s, 1]
    c0, off, n_upd = _u(c0), _u(off), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = off + i, c0 + i
        y[k], dy[k] = _out(
            first, taps, ty, td, src[j], src[j + _u(1)], src[j + _u(2)], y[k], dy[k], p0, a[6] * q0
        )
        if i < n_upd:
            p0, q0 = _step(a, p0, q0, src[j])
    w[s, 0], w[s, 1] = p0, q0


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _group2(m, w, s, src, off, first, taps, ty, td, y, dy, c0, n_out, n_upd):
    a, b = _coefs(m, s), _coefs(m, s + 1)
    p0, q0, p1, q1 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1]
    c0, off, n_upd = _u(c0), _u(off), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = off + i, c0 + i
        sy = p0 + p1
        sd = a[6] * q0 + b[6] * q1
        y[k], dy[k] = _out(
            first, taps, ty, td, src[j], src[j + _u(1)], src[j + _u(2)], y[k], dy[k], sy, sd
        )
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _group3(m, w, s, src, off, first, taps, ty, td, y, dy, c0, n_out, n_upd):
    a, b, c = _coefs(m, s), _coefs(m, s + 1), _coefs(m, s + 2)
    p0, q0, p1, q1, p2, q2 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1], w[s + 2, 0], w[s + 2, 1]
    c0, off, n_upd = _u(c0), _u(off), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = off + i, c0 + i
        sy = (p0 + p1) + p2
        sd = (a[6] * q0 + b[6] * q1) + c[6] * q2
        y[k], dy[k] = _out(
            first, taps, ty, td, src[j], src[j + _u(1)], src[j + _u(2)], y[k], dy[k], sy, sd
        )
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
            p2, q2 = _step(c, p2, q2, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1
    w[s + 2, 0], w[s + 2, 1] = p2, q2


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _group4(m, w, s, src, off, first, taps, ty, td, y, dy, c0, n_out, n_upd):
    a, b, c, d = _coefs(m, s), _coefs(m, s + 1), _coefs(m, s + 2), _coefs(m, s + 3)
    p0, q0, p1, q1 = w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1]
    p2, q2, p3, q3 = w[s + 2, 0], w[s + 2, 1], w[s + 3, 0], w[s + 3, 1]
    c0, off, n_upd = _u(c0), _u(off), _u(n_upd)
    for i in range(_u(n_out)):
        j, k = off + i, c0 + i
        sy = (p0 + p1) + (p2 + p3)
        sd = (a[6] * q0 + b[6] * q1) + (c[6] * q2 + d[6] * q3)
        y[k], dy[k] = _out(
            first, taps, ty, td, src[j], src[j + _u(1)], src[j + _u(2)], y[k], dy[k], sy, sd
        )
        if i < n_upd:
            v = src[j]
            p0, q0 = _step(a, p0, q0, v)
            p1, q1 = _step(b, p1, q1, v)
            p2, q2 = _step(c, p2, q2, v)
            p3, q3 = _step(d, p3, q3, v)
    w[s, 0], w[s, 1], w[s + 1, 0], w[s + 1, 1] = p0, q0, p1, q1
    w[s + 2, 0], w[s + 2, 1], w[s + 3, 0], w[s + 3, 1] = p2, q2, p3, q3


@numba.njit(cache=True, nogil=True, fastmath={"contract"})
def _sections_kernel(m, groups, taps_y, taps_dy, u, pre, post, w, y, dy):
    # up = [pre, u, post]; chunk samples k = c0 .. c1 - 1 read up[k .. k + 2]
    n = y.shape[0]
    lag = pre.shape[0]
    ty = (taps_y[0], taps_y[1], taps_y[2])
    td = (taps_dy[0], taps_dy[1], taps_dy[2])
    taps = False
    for j in range(_TAPS):
        taps = taps or ty[j] != 0.0 or td[j] != 0.0
    buf = np.empty(_CHUNK + _TAPS - 1)
    for c0 in range(0, n, _CHUNK):
        c1 = min(n, c0 + _CHUNK)
        size = c1 - c0
        base = c0 - lag  # index in u of up[c0]
        if base >= 0 and base + size + _TAPS - 1 <= n:
            src, off = u, base
        else:
            for i in range(size + _TAPS - 1):
                j = base + i
                buf[i] = pre[j + lag] if j < 0 else (u[j] if j < n else post[j - n])
            src, off = buf, 0
        n_upd = size if c1 < n else size - 1  # no step after the last sample
        s = 0
        for g in range(groups.shape[0]):
            count = groups[g]
            if count == 1:
                _group1(m, w, s, src, off, g == 0, taps, ty, td, y, dy, c0, size, n_upd)
            elif count == 2:
                _group2(m, w, s, src, off, g == 0, taps, ty, td, y, dy, c0, size, n_upd)
            elif count == 3:
                _group3(m, w, s, src, off, g == 0, taps, ty, td, y, dy, c0, size, n_upd)
            else:
                _group4(m, w, s, src, off, g == 0, taps, ty, td, y, dy, c0, size, n_upd)
            s += count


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
    y = np.empty(n)
    dy = np.empty(n)
    w = np.array(w0, dtype=np.float64, order="C")
    _sections_kernel(coefs, groups, taps_y, taps_dy, u, pre, post, w, y, dy)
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
