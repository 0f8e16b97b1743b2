"""`make bench`: speed against named baselines, measured in the same run.

Each benchmark prints the time of ours and of the baseline (best of several repeats), their
ratio, and the accuracy check that makes the comparison fair. Nothing here asserts a time:
the machines are shared and noisy; the numbers are for reading.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path


def main() -> int:
    names = ("bench_actuator", "bench_device", "bench_sweep", "bench_fit", "bench_startup")
    for i, name in enumerate((*names, "bench_positioning", "bench_output", "bench_grid")):
        path = Path(__file__).with_name(f"{name}.py")
        spec = importlib.util.spec_from_file_location(name, path)
        assert spec and spec.loader
        mod = importlib.util.module_from_spec(spec)
        sys.modules[name] = mod  # dataclasses look their module up while the file executes
        spec.loader.exec_module(mod)
        if i:
            print()
        mod.main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
