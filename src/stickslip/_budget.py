"""The memory budget: what a request is about to build is sized first, and refused above it.

Every place that allocates in proportion to a user's numbers (samples of a trajectory or a
record, harmonics, rows) calls :func:`check_size` before allocating, so a request that cannot
fit is one line naming its size and what to lower, never a ``MemoryError`` or a machine that
swaps for minutes.

The budget is a quarter of the machine's physical memory, or half of the address-space limit
when a ``ulimit -v`` is set and that is smaller. Set ``STICKSLIP_MEMORY_BUDGET`` to change it:
a number of bytes with an optional unit (``500M``, ``8G``, ``2.5e9``).
"""

from __future__ import annotations

import math
import os
import re
import resource

from ._errors import StickslipError

__all__ = ["ENV_VAR", "TASK_BYTES", "budget_bytes", "check_size", "human_bytes"]

#: The environment variable that sets the budget.
ENV_VAR = "STICKSLIP_MEMORY_BUDGET"
#: What one task of a sweep or a study holds while it waits and runs (its description, its
#: result, its journal line), in bytes: a rough upper figure for sizing a grid.
TASK_BYTES = 4096
_UNITS = {"": 1, "K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}


def _physical_bytes() -> float:
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 8.0 * 2**30


def budget_bytes() -> float:
    """The memory budget in bytes (see the module docstring)."""
    text = os.environ.get(ENV_VAR, "").strip()
    if text:
        m = re.fullmatch(r"([0-9.eE+]+)\s*([KMGT]?)i?B?", text, flags=re.IGNORECASE)
        value = None
        if m:
            try:
                value = float(m.group(1)) * _UNITS[m.group(2).upper()]
            except ValueError:
                value = None
        if value is None or not (math.isfinite(value) and value > 0):
            raise StickslipError(
                f"{ENV_VAR}={text!r} is not a size; give bytes with an optional unit, e.g. 8G"
            )
        return value
    limit = math.inf
    soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    if soft not in (resource.RLIM_INFINITY, -1) and soft > 0:
        limit = float(soft)
    return min(_physical_bytes() / 4, limit / 2)


def human_bytes(n: float) -> str:
    """A size in B, KiB, MiB, GiB or TiB, e.g. ``358 GiB``."""
    if not math.isfinite(n):
        return "an unbounded amount of memory"
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} B"


def check_size(
    count: float, bytes_each: float, *, what: str, fix: str, unit: str = "samples"
) -> None:
    """Refuse ``count`` items of ``bytes_each`` bytes when they exceed the budget.

    ``what`` names the items (e.g. ``"this trajectory needs"``), ``fix`` says what to lower
    (e.g. ``"lower --sample-rate-hz or --cycles"``).
    """
    need = float(count) * float(bytes_each)
    budget = budget_bytes()
    if not (math.isfinite(need) and need <= budget):
        amount = f"{count:.3g}" if math.isfinite(count) else "unboundedly many"
        raise StickslipError(
            f"{what} {amount} {unit} ({human_bytes(need)}), more than the memory budget "
            f"of {human_bytes(budget)}; {fix} (or set {ENV_VAR})"
        )
