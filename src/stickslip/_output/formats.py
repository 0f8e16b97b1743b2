"""File formats for DAC codes: CSV, NumPy ``.npy``, WAV and raw little-endian binary, and the
JSON sidecar that says how to play them.

- ``csv``: ``time_s,code,input,desired`` (``input``: the amplifier volts the code plays,
  ``desired``: the output it is meant to give);
- ``npy``: the codes (``numpy.load`` gives a 1-D signed integer array);
- ``wav``: one channel at the sample rate (a whole number of Hz), ``int16``, ``int32`` or
  ``float32`` samples (readable by ``scipy.io.wavfile.read``): a code of ``bits`` bits is
  left-justified in an integer sample (``code * 2**(16 - bits)`` or ``2**(32 - bits)``), so
  full scale stays full scale, or divided by ``2**(bits - 1)`` in a float sample (-1..1);
- ``bin``: the codes as little-endian ``int8``/``int16``/``int32`` (``dac.dtype()``), no header.

The sidecar (``FILE.json``, next to ``FILE``) holds what a player needs: the sample rate, the
volts per count, the amplifier's gain, the frequency played, the segments as ``[start, stop)``
sample ranges, the hold, the model and the drive settings.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.io.wavfile
from numpy.typing import NDArray

from .._errors import StickslipError
from .._summary import summary_repr
from .dac import DAC

__all__ = [
    "FORMATS",
    "WAV_SAMPLES",
    "CodeFile",
    "default_wav_sample",
    "encode",
    "sidecar_dict",
    "sidecar_path",
    "wav_samples",
]

Format = Literal["csv", "npy", "wav", "bin"]
WavSample = Literal["int16", "int32", "float32"]

#: The data formats, as ``--format`` spells them.
FORMATS: tuple[str, ...] = ("csv", "npy", "wav", "bin")
#: The WAV sample types.
WAV_SAMPLES: tuple[str, ...] = ("int16", "int32", "float32")


def sidecar_path(path: Path) -> Path:
    """``FILE.json`` beside ``FILE`` (the data file's full name, then ``.json``)."""
    return path.with_name(path.name + ".json")


def default_wav_sample(dac: DAC) -> WavSample:
    """int16 for a DAC of up to 16 bits, else int32."""
    return "int16" if dac.bits <= 16 else "int32"


def wav_samples(codes: NDArray[np.signedinteger], dac: DAC, sample: str) -> NDArray[Any]:
    """The WAV samples of the codes (see the module docstring)."""
    c = np.asarray(codes, dtype=np.int64)
    if sample == "int16":
        if dac.bits > 16:
            raise StickslipError(
                f"a {dac.bits}-bit DAC's codes do not fit int16 WAV samples; use --wav-sample "
                "int32 or float32"
            )
        return np.asarray(c << (16 - dac.bits), dtype=np.int16)
    if sample == "int32":
        return np.asarray(c << (32 - dac.bits), dtype=np.int32)
    if sample == "float32":
        return np.asarray(c / 2.0 ** (dac.bits - 1), dtype=np.float32)
    raise StickslipError(f"unknown WAV sample type {sample!r}; use int16, int32 or float32")


def encode(
    fmt: str,
    *,
    codes: NDArray[np.signedinteger],
    dac: DAC,
    sample_rate_hz: float,
    played: NDArray[np.float64],
    desired: NDArray[np.float64],
    wav_sample: str | None = None,
) -> bytes:
    """The data file's bytes.

    Parameters
    ----------
    fmt
        ``"csv"``, ``"npy"``, ``"wav"`` or ``"bin"``.
    codes
        The DAC codes.
    dac
        The DAC (bits, for WAV and binary).
    sample_rate_hz
        The rate (the WAV header's; CSV's time column).
    played, desired
        The amplifier volts the codes play and the desired output (CSV).
    wav_sample
        WAV sample type (default: int16 up to 16 bits, else int32).

    Returns
    -------
    bytes
        The file.
    """
    codes = np.asarray(codes)
    if fmt == "csv":
        buf = io.StringIO()
        buf.write("time_s,code,input,desired\n")
        t = np.arange(codes.size) / sample_rate_hz
        for row in zip(t, codes, played, desired, strict=True):
            buf.write(f"{row[0]:.10g},{int(row[1])},{row[2]:.10g},{row[3]:.10g}\n")
        return buf.getvalue().encode()
    if fmt == "npy":
        out = io.BytesIO()
        np.save(out, codes.astype(dac.dtype()), allow_pickle=False)
        return out.getvalue()
    if fmt == "bin":
        return codes.astype(dac.dtype().newbyteorder("<")).tobytes()
    if fmt == "wav":
        rate = round(sample_rate_hz)
        if abs(rate - sample_rate_hz) > 1e-9 * sample_rate_hz or rate >= 2**32:
            raise StickslipError(
                f"a WAV file needs a whole number of samples per second, not {sample_rate_hz:g}; "
                "choose another --sample-rate-hz or --format"
            )
        data = wav_samples(codes, dac, wav_sample or default_wav_sample(dac))
        out = io.BytesIO()
        scipy.io.wavfile.write(out, rate, data)
        return out.getvalue()
    raise StickslipError(f"unknown format {fmt!r}; use one of {', '.join(FORMATS)}")


def sidecar_dict(
    *,
    fmt: str,
    dac: DAC,
    sample_rate_hz: float,
    frequency_hz_asked: float,
    frequency_hz_played: float,
    segments: Mapping[str, tuple[int, int]],
    hold: str,
    extra: Mapping[str, Any],
    wav_sample: str | None = None,
) -> dict[str, Any]:
    """The sidecar's fields (the data format's, the DAC's, the segments'), then ``extra``."""
    lo, hi = dac.code_range
    out: dict[str, Any] = {
        "format": fmt,
        "sample_rate_hz": sample_rate_hz,
        "samples": int(max(b for _, b in segments.values())),
        "volts_per_count": dac.volts_per_count,
        "dac_center_v": dac.center_v,
        "dac_range_v": [dac.low_v, dac.high_v],
        "dac_bits": dac.bits,
        "codes": [lo, hi],
        "amplifier_gain": dac.amplifier_gain,
        "input_per_count": dac.input_per_count,
        "playing": "input = amplifier_gain * (dac_center_v + code * volts_per_count)",
        "frequency_hz_asked": frequency_hz_asked,
        "frequency_hz_played": frequency_hz_played,
        "segments": {k: [int(a), int(b)] for k, (a, b) in segments.items()},
        "hold": hold,
    }
    if fmt in ("npy", "bin"):
        out["dtype"] = dac.dtype().newbyteorder("<").str if fmt == "bin" else str(dac.dtype())
    if fmt == "wav":
        s = wav_sample or default_wav_sample(dac)
        out["wav_sample"] = s
        out["wav_code_scale"] = (
            2.0 ** (16 - dac.bits)
            if s == "int16"
            else 2.0 ** (32 - dac.bits)
            if s == "int32"
            else 2.0 ** -(dac.bits - 1)
        )
    out.update(extra)
    return out


@dataclass(frozen=True)
class CodeFile:
    """How an input is written as DAC codes beside its CSV (``iterate``): the data format,
    the DAC (with the amplifier's gain) and, for WAV, the sample type.

    Parameters
    ----------
    format
        ``"csv"``, ``"npy"``, ``"wav"`` or ``"bin"``.
    dac
        The DAC.
    wav_sample
        WAV sample type (None: int16 up to 16 bits, else int32).
    """

    format: str
    dac: DAC
    wav_sample: str | None = None

    def __post_init__(self) -> None:
        if self.format not in FORMATS:
            raise StickslipError(f"unknown format {self.format!r}; use one of {', '.join(FORMATS)}")
        if self.wav_sample is not None and self.wav_sample not in WAV_SAMPLES:
            raise StickslipError(f"unknown WAV sample type {self.wav_sample!r}")
        if self.format == "wav" and self.wav_sample == "int16" and self.dac.bits > 16:
            raise StickslipError(
                f"a {self.dac.bits}-bit DAC's codes do not fit int16 WAV samples; use "
                "--wav-sample int32 or float32"
            )

    @property
    def extension(self) -> str:
        return "." + self.format

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": self.format,
            "dac_range_v": [self.dac.low_v, self.dac.high_v],
            "dac_bits": self.dac.bits,
            "amplifier_gain": self.dac.amplifier_gain,
            "wav_sample": self.wav_sample,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CodeFile:
        lo, hi = d["dac_range_v"]
        dac = DAC(float(lo), float(hi), int(d["dac_bits"]), float(d["amplifier_gain"]))
        return cls(str(d["format"]), dac, d.get("wav_sample"))

    def files(
        self,
        path: Path,
        *,
        codes: NDArray[np.signedinteger],
        played: NDArray[np.float64],
        desired: NDArray[np.float64],
        sample_rate_hz: float,
        frequency_hz: float,
        hold: str,
        extra: Mapping[str, Any],
    ) -> dict[Path, bytes]:
        """The data file ``path`` and its sidecar for one loop of codes (the whole file is the
        loop segment)."""
        data = encode(
            self.format,
            codes=codes,
            dac=self.dac,
            sample_rate_hz=sample_rate_hz,
            played=played,
            desired=desired,
            wav_sample=self.wav_sample,
        )
        meta = sidecar_dict(
            fmt=self.format,
            dac=self.dac,
            sample_rate_hz=sample_rate_hz,
            frequency_hz_asked=frequency_hz,
            frequency_hz_played=frequency_hz,
            segments={"loop": (0, int(codes.size))},
            hold=hold,
            extra=extra,
            wav_sample=self.wav_sample,
        )
        return {path: data, sidecar_path(path): (json.dumps(meta, indent=2) + "\n").encode()}

    def __repr__(self) -> str:
        return summary_repr(self)
