"""The motor: a drive run through the actuators into the device, on its periodic steady state;
device files; sweep tasks.
"""

__all__: list[str] = []
