"""The project's decorator for compiled helper functions (numba).

Kernels called from Python keep ``@numba.njit(cache=True, ...)``. A helper that only other
compiled functions call is compiled with :func:`inner`: without the wrappers that let Python
(or C) call it, which are much of the compile time of a small function. LLVM inlines such
helpers into their callers as numba's ``inline="always"`` did, without the cost of numba's
IR-level inlining on a cold cache (the machine code keeps the same calls, checked with
``inspect_asm``; the compile times are in ``benchmarks/bench_startup.py``). The LuGre kernels
keep ``inline="always"`` for their own helpers: there LLVM leaves calls that cost speed
(``benchmarks/bench_device.py``).

Calling an :func:`inner` function from Python crashes the interpreter: test one through a
compiled wrapper.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numba

__all__ = ["inner", "start_compiler"]

F = TypeVar("F", bound=Callable[..., Any])

_INNER: dict[str, Any] = {"cache": True, "no_cpython_wrapper": True, "no_cfunc_wrapper": True}


def inner(fn: F) -> F:
    """Compile ``fn`` (cached on disk) for calls from other compiled functions only."""
    compiled: F = numba.njit(**_INNER)(fn)
    return compiled


@numba.njit(cache=True)
def _one(x: float) -> float:
    return x + 1.0


def start_compiler() -> None:
    """Start numba in this process: its first compiled call, even one loaded from the cache,
    has a one-time cost (``benchmarks/bench_startup.py``). A process about to fork a helper
    calls this first, so that the helper inherits a started numba instead of paying again
    (``stickslip reproduce``)."""
    _one(1.0)
