"""The actuator: exact simulation of a model under a sampled input and its hold (simulate,
kernels), hysteresis and the simulated true actuator.
"""

__all__: list[str] = []
