"""Driving waveforms: one-cycle shapes, smoothing and trajectories with exact derivatives
(waveform), their Fourier series (spectral).
"""

__all__: list[str] = []
