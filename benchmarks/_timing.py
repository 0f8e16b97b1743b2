"""Shared timing helpers for the benchmarks (in seconds)."""

from __future__ import annotations

import math
import time
from collections.abc import Callable


def best_of(fn: Callable[[], object], repeats: int = 5) -> float:
    """The shortest of ``repeats`` runs."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def block_mean(fn: Callable[[], object], block_s: float = 2.0) -> float:
    """The mean time of a run over a block of back-to-back runs lasting about ``block_s`` (one
    run first, untimed, to size the block): a short run timed over a window as long as a slow
    baseline's run, so that both see the same load from elsewhere on a shared machine."""
    t0 = time.perf_counter()
    fn()
    once = time.perf_counter() - t0
    n = max(1, math.ceil(block_s / max(once, 1e-9)))
    t0 = time.perf_counter()
    for _ in range(n):
        fn()
    return (time.perf_counter() - t0) / n


def interleaved_best(fns: dict[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    """The shortest time of each function over ``rounds`` rounds, the functions taken in turn
    within each round (one warm-up call each first), so that all see the same drift of a
    shared machine."""
    for fn in fns.values():
        fn()
    best = dict.fromkeys(fns, math.inf)
    for _ in range(rounds):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t0)
    return best
