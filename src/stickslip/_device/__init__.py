"""The device: bodies (bodies.py), friction laws (friction.py), the device itself (device.py),
and the body simulation under the actuators' tip motion: simulate.py (the entry point, which
dispatches to a scheme), one module of kernels per friction family (coulomb.py, lugre.py), the
result and its cycle metrics (result.py), shared compiled helpers (numerics.py) and argument
checks (checks.py).
"""

__all__: list[str] = []
