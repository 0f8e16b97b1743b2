"""Studies of a motor: the Fig. 8 speed sweep, calibration, drive design, method comparison, Monte
Carlo.
"""

__all__: list[str] = []
