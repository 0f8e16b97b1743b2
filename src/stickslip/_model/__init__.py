"""Actuator models: zeros/poles/gain with units (model), TOML model files (modelfile), the paper's
Table I and Eq. (5) (paper).
"""

__all__: list[str] = []
