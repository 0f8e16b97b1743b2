"""Feedforward methods: the input that makes the actuator follow a trajectory (DC gain, exact,
periodic, stable, optimal, ZPETC, input shaping).
"""

__all__: list[str] = []
