"""From the computed input to what a DAC or waveform generator plays: DAC codes, looped
segments with ramps, file formats and a streaming source (see the modules)."""

__all__: list[str] = []
