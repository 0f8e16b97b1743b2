"""Compiled inner loops (numba, cached on disk). Pure array in, array out; no allocation inside."""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import NDArray


@numba.njit(cache=True, nogil=True)
def _recursion_kernel(phi, w, x0, out):  # type: ignore[no-untyped-def]
    n = phi.shape[0]
    steps = out.shape[0]
    for i in range(n):
        out[0, i] = x0[i]
    for k in range(steps - 1):
        for i in range(n):
            acc = w[k, i]
            for j in range(n):
                acc += phi[i, j] * out[k, j]
            out[k + 1, i] = acc


def lti_recursion(
    phi: NDArray[np.float64], w: NDArray[np.float64], x0: NDArray[np.float64]
) -> NDArray[np.float64]:
    """States of x[k+1] = phi x[k] + w[k] from x[0] = x0; returns shape (len(w) + 1, n)."""
    phi = np.ascontiguousarray(phi, dtype=np.float64)
    w = np.ascontiguousarray(w, dtype=np.float64)
    x0 = np.ascontiguousarray(x0, dtype=np.float64).ravel()
    out = np.empty((w.shape[0] + 1, phi.shape[0]))
    _recursion_kernel(phi, w, x0, out)
    return out


@numba.njit(cache=True, nogil=True)
def _slew_kernel(u, max_step, out):  # type: ignore[no-untyped-def]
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
