"""Identification: excitations, frequency-response estimation, model fits, model uncertainty, the
Fig. 3 workflow.
"""

__all__: list[str] = []
