"""The project's decorator for compiled helper functions (numba).

Kernels called from Python keep ``@numba.njit(cache=True, ...)``. A helper that only other
compiled functions call is compiled with :func:`inner`: without the wrappers that let Python
(or C) call it, a third of the compile time of a small function. LLVM inlines such helpers
into their callers as it did with numba's ``inline="always"``, whose IR-level inlining cost
about 2 s of compile time per kernel family on a cold cache (the event kernel: 4.1 s -> 2.1 s;
the machine code keeps the same calls, checked with ``inspect_asm``; bench_grid's cold
``stickslip reproduce``). The LuGre kernels keep ``inline="always"`` for their own helpers:
there LLVM leaves calls that cost 30 % (bench_device).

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
    """Start numba in this process: its first compiled call (even one loaded from the cache)
    costs 0.2-0.3 s once, measured on this project's machine. A process about to fork a
    helper calls this first, so that the helper inherits a started numba instead of paying
    again (``stickslip reproduce``)."""
    _one(1.0)
