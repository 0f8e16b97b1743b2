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
