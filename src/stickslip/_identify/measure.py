"""Measured frequency responses: read analyzer exports, estimate H1 from time records, write.

A frequency response file is CSV with a header row (comment lines starting with ``#`` and blank
lines are skipped, and so are an analyzer's preamble lines before the header; the delimiter is
``,``, or ``;`` / tab when the header uses it, and then a decimal comma is read as a point) and
the column ``frequency_hz`` plus one of the layouts

- ``magnitude_db,phase_deg`` (the usual analyzer export; 20 log10 |H|),
- ``magnitude,phase_deg`` (linear magnitude |H|),
- ``real,imag``,

optionally with ``coherence`` (in [0, 1]) and ``relative_noise`` (the standard deviation of
the estimate relative to ``|H|``). The phase may be wrapped or unwrapped, in degrees
(``phase_deg``) or radians (``phase_rad``); a column called just ``phase`` needs
``phase_unit``. When several layouts are present, ``real,imag`` wins over ``magnitude_db`` over
``magnitude``. Headers that state their unit, such as ``Freq (Hz)``, ``Mag (dB)``,
``Phase (deg)``, are recognized (:data:`HEADER_ALIASES`). Other headers are mapped to these
names by ``columns``, e.g.
``{"frequency_hz": "Freq (Hz)", "magnitude_db": "Mag (dB)", "phase_deg": "Phase (deg)"}``.

Time records (``time_s,input,output``) of an excitation and the measured response give the H1
estimate ``H1 = S_uy / S_uu`` (Welch averaging) and the coherence
``|S_uy|^2 / (S_uu S_yy)``: :func:`estimate_frequency_response`.
"""

from __future__ import annotations

import csv
import math
import os
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import scipy.signal
from numpy.typing import ArrayLike, NDArray

from .._errors import StickslipError
from .._io import atomic_write_text
from .._summary import summary_repr

PhaseUnit = Literal["deg", "rad"]
Layout = Literal["magnitude_db", "magnitude", "real_imag"]

#: Most lines of a frequency response file (an analyzer exports a few thousand points; a fit
#: takes at most 100 000, see ``stickslip._identify.fit.MAX_FIT_POINTS``).
MAX_RESPONSE_ROWS = 200_000
#: Names a frequency response file's columns may be mapped to.
FREQUENCY_RESPONSE_COLUMNS = (
    "frequency_hz",
    "magnitude_db",
    "magnitude",
    "phase_deg",
    "phase_rad",
    "phase",
    "real",
    "imag",
    "coherence",
    "relative_noise",
)
#: Names a time-record file's columns may be mapped to.
TIME_RECORD_COLUMNS = ("time_s", "input", "output")
ACCEPTED_LAYOUTS = (
    "frequency_hz,magnitude_db,phase_deg",
    "frequency_hz,magnitude,phase_deg",
    "frequency_hz,real,imag",
)
_LAYOUT_HINT = (
    "accepted: "
    + "; ".join(ACCEPTED_LAYOUTS)
    + " (phase_rad for radians, optional coherence), or map other names with columns= / "
    "--columns frequency_hz=...,magnitude_db=...,phase_deg=..."
)


def _frozen(a: ArrayLike, dtype: type) -> NDArray[Any]:
    arr: NDArray[Any] = np.array(a, dtype=dtype)
    arr.setflags(write=False)
    return arr


# ---------------------------------------------------------------------------- data type
@dataclass(frozen=True, eq=False)
class FrequencyResponseData:
    """A measured (or estimated) frequency response, output_unit / input_unit.

    ``frequency_hz`` strictly increasing and positive; ``response`` complex, finite;
    ``coherence`` in [0, 1] or None; ``relative_noise`` the standard deviation of the estimate
    relative to ``|response|`` (e.g. from the period-to-period spread of a multisine) or None.
    Arrays are read-only copies.
    """

    frequency_hz: NDArray[np.float64]
    response: NDArray[np.complex128]
    coherence: NDArray[np.float64] | None = None
    input_unit: str = "V"
    output_unit: str = "um"
    source: str = ""
    relative_noise: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        try:
            f = _frozen(self.frequency_hz, float)
            h = _frozen(self.response, complex)
            c = None if self.coherence is None else _frozen(self.coherence, float)
            rn = None if self.relative_noise is None else _frozen(self.relative_noise, float)
        except (TypeError, ValueError):
            raise StickslipError(
                "frequency response: frequency_hz, response and coherence must be numbers"
            ) from None
        if rn is not None and (rn.shape != f.shape or not np.all(np.isfinite(rn) & (rn >= 0))):
            raise StickslipError(
                "frequency response: relative_noise needs one finite value >= 0 per frequency"
            )
        object.__setattr__(self, "relative_noise", rn)
        where = f" ({self.source})" if self.source else ""
        if f.ndim != 1 or f.size == 0:
            raise StickslipError(f"frequency response{where}: needs a 1-D, non-empty frequency_hz")
        if h.shape != f.shape or (c is not None and c.shape != f.shape):
            raise StickslipError(
                f"frequency response{where}: frequency_hz, response and coherence must have the "
                f"same length, got {f.size}, {h.size}" + ("" if c is None else f", {c.size}")
            )
        if not np.all(np.isfinite(f)) or not np.all(f > 0):
            raise StickslipError(f"frequency response{where}: frequencies must be positive, finite")
        if f.size > 1 and not np.all(np.diff(f) > 0):
            i = int(np.argmin(np.diff(f) > 0)) + 1
            raise StickslipError(
                f"frequency response{where}: frequency_hz must increase strictly; point {i} "
                f"({f[i]:g} Hz) follows {f[i - 1]:g} Hz"
            )
        if not np.all(np.isfinite(h)):
            raise StickslipError(f"frequency response{where}: response values must be finite")
        if c is not None and not np.all((c >= 0) & (c <= 1)):  # also refuses NaN
            raise StickslipError(f"frequency response{where}: coherence must lie in [0, 1]")
        for name in ("input_unit", "output_unit"):
            u = getattr(self, name)
            if not isinstance(u, str) or not u.strip():
                raise StickslipError(f"frequency response: {name} must be a non-empty string")
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "response", h)
        object.__setattr__(self, "coherence", c)

    def __len__(self) -> int:
        return int(self.frequency_hz.size)

    @property
    def magnitude(self) -> NDArray[np.float64]:
        return np.abs(self.response)

    @property
    def magnitude_db(self) -> NDArray[np.float64]:
        with np.errstate(divide="ignore"):
            return np.asarray(20 * np.log10(np.abs(self.response)), dtype=float)

    @property
    def phase_deg(self) -> NDArray[np.float64]:
        """Unwrapped phase in degrees."""
        return np.asarray(np.degrees(np.unwrap(np.angle(self.response))), dtype=float)

    @property
    def unit(self) -> str:
        return f"{self.output_unit}/{self.input_unit}"

    def to_control(self) -> Any:
        """The response as a ``control.FrequencyResponseData`` (``omega`` in rad/s)."""
        from .._optional import import_control

        control = import_control("FrequencyResponseData.to_control()")

        return control.FrequencyResponseData(
            np.array(self.response), 2 * np.pi * np.array(self.frequency_hz)
        )

    @classmethod
    def from_control(
        cls, frd: Any, *, input_unit: str = "V", output_unit: str = "um"
    ) -> FrequencyResponseData:
        """A SISO ``control.FrequencyResponseData`` (``omega`` in rad/s) as measured data.

        Parameters
        ----------
        frd:
            The python-control object; one input, one output, continuous time.
        input_unit, output_unit:
            Units of the response (python-control keeps none).

        Returns
        -------
        FrequencyResponseData
            Frequencies in Hz, sorted; no coherence.
        """
        from .._optional import import_control

        control = import_control("FrequencyResponseData.from_control()")

        if not isinstance(frd, control.FrequencyResponseData):
            raise StickslipError(
                f"expected a control.FrequencyResponseData, got {type(frd).__name__}"
            )
        if frd.ninputs != 1 or frd.noutputs != 1:
            raise StickslipError(
                f"the response has {frd.noutputs} outputs and {frd.ninputs} inputs; give one "
                "input and one output (index it, e.g. frd[0, 0])"
            )
        omega = np.asarray(frd.omega, dtype=float)
        data = getattr(frd, "frdata", None)
        h = np.asarray(data if data is not None else frd.fresp, dtype=complex).reshape(-1)
        order = np.argsort(omega, kind="stable")
        return cls(
            omega[order] / (2 * np.pi),
            h[order],
            None,
            input_unit,
            output_unit,
            source="control.FrequencyResponseData",
        )

    def __repr__(self) -> str:
        return summary_repr(self)


# ---------------------------------------------------------------------------- CSV helpers
def parse_column_map(
    text: str, *, allowed: Iterable[str] = FREQUENCY_RESPONSE_COLUMNS
) -> dict[str, str]:
    """``"frequency_hz=Freq,magnitude_db=Mag"`` -> ``{"frequency_hz": "Freq", ...}``.

    Keys are the names the reader knows (``allowed``); values are the file's header names.
    """
    names = tuple(allowed)
    out: dict[str, str] = {}
    if not isinstance(text, str) or not text.strip():
        raise StickslipError(
            "empty column map; write NAME=HEADER pairs separated by commas, e.g. "
            "frequency_hz=Freq,magnitude_db=Mag,phase_deg=Phase"
        )
    for item in text.split(","):
        key, sep, value = item.partition("=")
        key, value = key.strip(), value.strip()
        if not sep or not key or not value:
            raise StickslipError(
                f"column map entry {item.strip()!r} is not NAME=HEADER; write e.g. "
                "frequency_hz=Freq,magnitude_db=Mag,phase_deg=Phase"
            )
        if key not in names:
            raise StickslipError(
                f"column map names {key!r}, which is not a known column; use one of "
                + ", ".join(names)
            )
        if key in out:
            raise StickslipError(f"column map gives {key!r} twice; give each name once")
        out[key] = value
    return out


#: Delimiters a CSV may use, by name (for ``delimiter=`` / ``--delimiter``).
DELIMITERS = {",": ",", ";": ";", "\t": "\t", "tab": "\t", "comma": ",", "semicolon": ";"}
_NUMBER = re.compile(r"^[+-]?(\d+([.,]\d*)?|[.,]\d+)([eE][+-]?\d+)?$")


def _is_number(field: str) -> bool:
    return bool(_NUMBER.match(field.strip())) or field.strip().lower() in ("nan", "inf", "-inf")


def _split(line: str, delim: str) -> list[str]:
    return next(csv.reader([line], delimiter=delim))


def _rows(
    p: Path,
    kind: str,
    *,
    names: Iterable[str] = (),
    skip_rows: int | None = None,
    delimiter: str | None = None,
    max_rows: int | None = None,
) -> tuple[list[tuple[int, list[str]]], int, list[str]]:
    """(data rows with line numbers, header line, header) of a CSV.

    Comment lines (``#``) and blank lines are skipped. The delimiter is ``delimiter`` or the
    one of ``,`` ``;`` tab that splits the header into the most fields. The header is the row
    after the first ``skip_rows`` lines; without ``skip_rows`` it is the first row naming one of
    ``names`` (case-insensitive), else the row just before the first all-numeric one, so an
    analyzer's preamble lines are passed over. With ``;`` or tab as the delimiter a decimal
    comma (``12,5``) is read as a decimal point.
    """
    if not p.is_file():
        raise StickslipError(f"{kind} file {p} not found; give the path of a CSV file")
    try:
        text = p.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise StickslipError(f"{kind} file {p} is not UTF-8 text; export it as CSV") from None
    if max_rows is not None:  # before the rows are parsed (seconds per million)
        n_lines = text.count("\n")
        if n_lines > max_rows:
            raise StickslipError(
                f"{kind} file {p} has {n_lines} lines, more than the {max_rows} stickslip reads; "
                f"keep every {math.ceil(n_lines / max_rows)}th row, or export a narrower band"
            )
    if skip_rows is not None and (
        isinstance(skip_rows, bool) or not isinstance(skip_rows, int) or skip_rows < 0
    ):
        raise StickslipError(f"skip_rows must be a whole number >= 0, got {skip_rows!r}")
    if delimiter is not None:
        if delimiter not in DELIMITERS:
            raise StickslipError(
                f"unknown delimiter {delimiter!r}; use one of ',', ';', tab (or comma, "
                "semicolon, tab)"
            )
        delimiter = DELIMITERS[delimiter]
    lines = [
        (i + 1, ln)
        for i, ln in enumerate(text.splitlines())
        if i >= (skip_rows or 0) and ln.strip() and not ln.lstrip().startswith("#")
    ]
    if not lines:
        raise StickslipError(f"{kind} file {p} is empty; it needs a header row and data rows")

    def pick(line: str) -> str:
        if delimiter is not None:
            return delimiter
        counts = {d: len(_split(line, d)) for d in (",", ";", "\t")}
        best = max(counts.values())
        return next(d for d in (",", ";", "\t") if counts[d] == best) if best > 1 else ","

    start = 0
    if skip_rows is None:
        wanted = {n.lower() for n in names}
        aliases = {a for v in HEADER_ALIASES.values() for a in v}
        named = next(
            (
                k
                for k, (_, ln) in enumerate(lines[:200])
                if any(
                    c.strip().lower() in wanted or _normalized(c) in aliases
                    for c in _split(ln, pick(ln))
                )
            ),
            None,
        )
        if named is not None:
            start = named
        else:  # the row before the first all-numeric row of two fields or more
            data_delim = pick(lines[-1][1])
            for k, (_, ln) in enumerate(lines[:200]):
                cells = _split(ln, data_delim)
                if k > 0 and len(cells) > 1 and all(_is_number(c) for c in cells):
                    start = k - 1
                    break
    header_line, header_text = lines[start]
    delim = pick(header_text)
    header = [h.strip() for h in _split(header_text, delim)]
    rest = lines[start + 1 :]
    reader = csv.reader((ln for _, ln in rest), delimiter=delim)
    try:
        body = [(n, row) for (n, _), row in zip(rest, reader, strict=True)]
    except (ValueError, csv.Error):
        raise StickslipError(
            f"{kind} file {p}: a quoted field runs over several lines; export one row per line"
        ) from None
    if delim != ",":
        cells = [c for _, row in body[:50] for c in row]
        if any("," in c for c in cells) and not any("." in c for c in cells):
            body = [(n, [c.replace(",", ".") for c in row]) for n, row in body]
    return body, header_line, header


#: Analyzer header names (lower case, letters and digits only) read as the canonical columns:
#: only names that state their unit, so that nothing ambiguous is guessed.
HEADER_ALIASES: dict[str, tuple[str, ...]] = {
    "frequency_hz": ("frequencyhz", "freqhz"),
    "magnitude_db": ("magnitudedb", "magdb", "amplitudedb", "gaindb"),
    "phase_deg": ("phasedeg", "phasedegrees", "phasedegree"),
    "phase_rad": ("phaserad", "phaseradians"),
    "time_s": ("times", "timesec"),
}


def _normalized(header: str) -> str:
    return re.sub(r"[^a-z0-9]", "", header.lower())


def _resolve(
    header: list[str],
    columns: Mapping[str, str] | None,
    allowed: tuple[str, ...],
    p: Path,
    line: int,
    kind: str,
) -> dict[str, int]:
    """Canonical name -> column index, from the header and the column map."""
    found = ", ".join(repr(h) for h in header)
    ix: dict[str, int] = {}
    lower = [h.lower() for h in header]
    for name in allowed:
        if name in lower:
            ix[name] = lower.index(name)
    norm = [_normalized(h) for h in header]
    for name in allowed:
        if name not in ix and name not in (columns or {}):
            hit = [i for i, h in enumerate(norm) if h in HEADER_ALIASES.get(name, ())]
            if len(hit) == 1:
                ix[name] = hit[0]
    for key, col in (columns or {}).items():
        if key not in allowed:
            raise StickslipError(
                f"column map names {key!r}, which is not a known column; use one of "
                + ", ".join(allowed)
            )
        if col in header:
            ix[key] = header.index(col)
        elif col.strip().lower() in lower:
            ix[key] = lower.index(col.strip().lower())
        else:
            raise StickslipError(
                f"{kind} file {p}, line {line}: no column {col!r} (mapped to {key}); "
                f"the header has {found}"
            )
    return ix


def _number(row: list[str], i: int, name: str, p: Path, line: int, kind: str) -> float:
    try:
        v = float(row[i])
    except IndexError:
        raise StickslipError(
            f"{kind} file {p}, line {line}: the row has {len(row)} fields, no {name}; "
            "fill in the missing values"
        ) from None
    except ValueError:
        raise StickslipError(
            f"{kind} file {p}, line {line}: {name} = {row[i].strip()!r} is not a number"
        ) from None
    if not math.isfinite(v):
        raise StickslipError(
            f"{kind} file {p}, line {line}: {name} = {row[i].strip()!r} is not a finite number"
        )
    return v


# ---------------------------------------------------------------------------- read / write
def read_frequency_response(
    path: str | os.PathLike[str],
    *,
    columns: Mapping[str, str] | None = None,
    phase_unit: PhaseUnit | None = None,
    input_unit: str = "V",
    output_unit: str = "um",
    skip_rows: int | None = None,
    delimiter: str | None = None,
) -> FrequencyResponseData:
    """Read a frequency response CSV (see the module docstring); bad rows name their line.

    Parameters
    ----------
    path:
        The CSV file.
    columns:
        Canonical name -> the file's header name, for other headers.
    phase_unit:
        Unit of a column called just ``phase``.
    input_unit, output_unit:
        Units of the response.
    skip_rows, delimiter:
        Lines to skip before the header (an analyzer's preamble; default: found by itself)
        and the delimiter (``,``, ``;`` or tab; default: found from the header).

    Returns
    -------
    FrequencyResponseData
        The measurement.
    """
    p = Path(path)
    kind = "frequency response"
    names = [*FREQUENCY_RESPONSE_COLUMNS, *(columns or {}).values()]
    body, hline, header = _rows(
        p, kind, names=names, skip_rows=skip_rows, delimiter=delimiter, max_rows=MAX_RESPONSE_ROWS
    )
    ix = _resolve(header, columns, FREQUENCY_RESPONSE_COLUMNS, p, hline, kind)
    if phase_unit not in (None, "deg", "rad"):
        raise StickslipError(f"phase_unit must be 'deg' or 'rad', got {phase_unit!r}")
    missing = f"{kind} file {p}, line {hline}: found columns {', '.join(map(repr, header))}"
    if "frequency_hz" not in ix:
        raise StickslipError(f"{missing}, none is frequency_hz; {_LAYOUT_HINT}")
    phase_col: str | None = None
    unit: PhaseUnit | None = None
    for name, u in (("phase_deg", "deg"), ("phase_rad", "rad"), ("phase", phase_unit)):
        if name in ix:
            phase_col, unit = name, u
            break
    if phase_col is not None and phase_unit is not None and unit != phase_unit:
        raise StickslipError(
            f"column {phase_col} says the phase is in {unit}, but phase_unit={phase_unit!r}; "
            f"drop phase_unit or map the phase column to phase_{phase_unit}"
        )
    if phase_col == "phase" and unit is None:
        raise StickslipError(
            f"{kind} file {p}: the unit of column 'phase' is unknown; pass phase_unit='deg' or "
            "'rad' (or name it phase_deg / phase_rad)"
        )
    if "real" in ix and "imag" in ix:
        layout: Layout = "real_imag"
        value_cols = ["real", "imag"]
    elif "magnitude_db" in ix and phase_col is not None:
        layout, value_cols = "magnitude_db", ["magnitude_db", phase_col]
    elif "magnitude" in ix and phase_col is not None:
        layout, value_cols = "magnitude", ["magnitude", phase_col]
    else:
        raise StickslipError(f"{missing}; no complete layout: {_LAYOUT_HINT}")
    has_coh = "coherence" in ix
    has_noise = "relative_noise" in ix
    f_list: list[float] = []
    h_list: list[complex] = []
    c_list: list[float] = []
    n_list: list[float] = []
    for line, row in body:
        freq = _number(row, ix["frequency_hz"], "frequency_hz", p, line, kind)
        a = _number(row, ix[value_cols[0]], value_cols[0], p, line, kind)
        b = _number(row, ix[value_cols[1]], value_cols[1], p, line, kind)
        if freq <= 0:
            raise StickslipError(
                f"{kind} file {p}, line {line}: frequency_hz = {freq:g} must be positive"
            )
        if f_list and freq == f_list[-1]:
            raise StickslipError(
                f"{kind} file {p}, line {line}: frequency {freq:g} Hz repeats; "
                "keep one row per frequency"
            )
        if f_list and freq < f_list[-1]:
            raise StickslipError(
                f"{kind} file {p}, line {line}: frequency {freq:g} Hz is below the previous "
                f"{f_list[-1]:g} Hz; sort the rows by increasing frequency"
            )
        if layout == "real_imag":
            h = complex(a, b)
        else:
            if layout == "magnitude_db":
                try:
                    mag = 10.0 ** (a / 20.0)
                except OverflowError:
                    mag = math.inf
            else:
                if a < 0:
                    raise StickslipError(
                        f"{kind} file {p}, line {line}: magnitude = {a:g} is negative; a linear "
                        "magnitude is >= 0 (use magnitude_db for dB)"
                    )
                mag = a
            ph = math.radians(b) if unit == "deg" else b
            h = complex(mag * math.cos(ph), mag * math.sin(ph))
            if not (math.isfinite(h.real) and math.isfinite(h.imag)):
                raise StickslipError(
                    f"{kind} file {p}, line {line}: {value_cols[0]} = {a:g} is out of range"
                )
        if has_coh:
            coh = _number(row, ix["coherence"], "coherence", p, line, kind)
            if not 0 <= coh <= 1:
                raise StickslipError(
                    f"{kind} file {p}, line {line}: coherence = {coh:g} must lie in [0, 1]"
                )
            c_list.append(coh)
        if has_noise:
            rn = _number(row, ix["relative_noise"], "relative_noise", p, line, kind)
            if rn < 0:
                raise StickslipError(
                    f"{kind} file {p}, line {line}: relative_noise = {rn:g} must be >= 0"
                )
            n_list.append(rn)
        f_list.append(freq)
        h_list.append(h)
    if not f_list:
        raise StickslipError(f"{kind} file {p} has a header but no data rows")
    return FrequencyResponseData(
        np.array(f_list),
        np.array(h_list),
        np.array(c_list) if has_coh else None,
        input_unit=input_unit,
        output_unit=output_unit,
        source=str(p),
        relative_noise=np.array(n_list) if has_noise else None,
    )


def frequency_response_csv(
    data: FrequencyResponseData, *, layout: Layout = "magnitude_db", phase_unit: PhaseUnit = "deg"
) -> str:
    """CSV text of ``data``: frequency_hz, the layout's two columns (phase unwrapped), coherence."""
    if layout not in ("magnitude_db", "magnitude", "real_imag"):
        raise StickslipError(
            f"layout must be 'magnitude_db', 'magnitude' or 'real_imag', got {layout!r}"
        )
    if phase_unit not in ("deg", "rad"):
        raise StickslipError(f"phase_unit must be 'deg' or 'rad', got {phase_unit!r}")
    h = data.response
    ph = np.unwrap(np.angle(h))
    ph_name = f"phase_{phase_unit}"
    ph_vals = np.degrees(ph) if phase_unit == "deg" else ph
    if layout == "real_imag":
        names, a, b = ["real", "imag"], h.real, h.imag
    elif layout == "magnitude":
        names, a, b = ["magnitude", ph_name], np.abs(h), ph_vals
    else:
        if np.any(h == 0):
            raise StickslipError(
                "a response of exactly 0 has no magnitude in dB; write layout='real_imag' or "
                "'magnitude' (stickslip estimate --layout real-imag)"
            )
        names, a, b = ["magnitude_db", ph_name], 20 * np.log10(np.abs(h)), ph_vals
    cols = ["frequency_hz", *names]
    values = [data.frequency_hz, a, b]
    if data.coherence is not None:
        cols.append("coherence")
        values.append(data.coherence)
    if data.relative_noise is not None:
        cols.append("relative_noise")
        values.append(data.relative_noise)
    out = [
        f"# frequency response in {data.unit}" + (f" from {data.source}" if data.source else ""),
        ",".join(cols),
    ]
    for row in zip(*(v.tolist() for v in values), strict=True):
        out.append(",".join(repr(x) for x in row))  # shortest exact form
    return "\n".join(out) + "\n"


def write_frequency_response(
    data: FrequencyResponseData,
    path: str | os.PathLike[str],
    *,
    force: bool = False,
    layout: Layout = "magnitude_db",
    phase_unit: PhaseUnit = "deg",
) -> None:
    """Write ``frequency_hz,magnitude_db,phase_deg[,coherence]`` (or another layout) atomically."""
    text = frequency_response_csv(data, layout=layout, phase_unit=phase_unit)
    atomic_write_text(path, text, force=force)


# ---------------------------------------------------------------------------- time records
@dataclass(frozen=True, eq=False)
class TimeRecords:
    """Uniformly sampled input and output records (``time_s`` from the file)."""

    t_s: NDArray[np.float64]
    input: NDArray[np.float64]
    output: NDArray[np.float64] | None
    sample_rate_hz: float
    source: str = ""

    def __post_init__(self) -> None:
        for name in ("t_s", "input", "output"):
            if getattr(self, name) is not None:
                object.__setattr__(self, name, _frozen(getattr(self, name), float))

    def __len__(self) -> int:
        return int(self.t_s.size)

    def __repr__(self) -> str:
        return summary_repr(self)


#: Largest deviation of a time step from the mean step, relative to the mean step.
SAMPLING_TOLERANCE = 0.01


def read_time_records(
    path: str | os.PathLike[str],
    *,
    columns: Mapping[str, str] | None = None,
    output: bool = True,
    skip_rows: int | None = None,
    delimiter: str | None = None,
) -> TimeRecords:
    """Read ``time_s,input,output`` (CSV, header row); sampling must be uniform (within 1 %).

    With ``output=False`` only ``time_s,input`` are read (an input signal, e.g. from
    ``stickslip excite``) and ``TimeRecords.output`` is None. ``skip_rows`` and ``delimiter``
    as for :func:`read_frequency_response`.
    """
    p = Path(path)
    kind = "time record" if output else "input signal"
    names = [*TIME_RECORD_COLUMNS, *(columns or {}).values()]
    body, hline, header = _rows(p, kind, names=names, skip_rows=skip_rows, delimiter=delimiter)
    wanted = TIME_RECORD_COLUMNS if output else ("time_s", "input")
    ix = _resolve(header, columns, wanted, p, hline, kind)
    for name in wanted:
        if name not in ix:
            raise StickslipError(
                f"{kind} file {p}, line {hline}: found columns {', '.join(map(repr, header))}, "
                f"none is {name}; the header must name {','.join(wanted)} (or map them with "
                "columns=)"
            )
    t, u, y, lines = [], [], [], []
    for line, row in body:
        t.append(_number(row, ix["time_s"], "time_s", p, line, kind))
        u.append(_number(row, ix["input"], "input", p, line, kind))
        if output:
            y.append(_number(row, ix["output"], "output", p, line, kind))
        if len(t) > 1 and not t[-1] > t[-2]:
            raise StickslipError(
                f"{kind} file {p}, line {line}: time_s = {t[-1]:.10g} does not increase "
                f"(previous {t[-2]:.10g}); sort the rows or remove repeated samples"
            )
        lines.append(line)
    if len(t) < 2:
        raise StickslipError(f"{kind} file {p} needs at least two samples, has {len(t)}")
    ta = np.array(t)
    dt = np.diff(ta)
    mean_dt = (ta[-1] - ta[0]) / (ta.size - 1)
    bad = np.flatnonzero(np.abs(dt - mean_dt) > SAMPLING_TOLERANCE * mean_dt)
    if bad.size:
        i = int(bad[0]) + 1
        raise StickslipError(
            f"{kind} file {p}, line {lines[i]}: time step {dt[i - 1]:.6g} s differs from the "
            f"mean step {mean_dt:.6g} s; the sampling must be uniform (a missing or extra "
            "sample?)"
        )
    return TimeRecords(
        ta, np.array(u), np.array(y) if output else None, 1.0 / mean_dt, source=str(p)
    )


# ---------------------------------------------------------------------------- H1 estimate
def welch_segments(n: int, nperseg: int, noverlap: int) -> int:
    """Number of segments Welch averages for ``n`` samples."""
    return 1 + (n - nperseg) // (nperseg - noverlap)


def _records(
    u: ArrayLike, y: ArrayLike, sample_rate_hz: float
) -> tuple[NDArray[np.float64], NDArray[np.float64], float]:
    """The input and output records as finite 1-D float arrays of one length, and the
    sample rate (Hz) as a positive float; refused in one line otherwise."""
    try:
        ua = np.asarray(u, dtype=float)
        ya = np.asarray(y, dtype=float)
    except (TypeError, ValueError):
        raise StickslipError("input and output records must be numbers") from None
    fs = float(sample_rate_hz)
    if not (math.isfinite(fs) and fs > 0):
        raise StickslipError(f"sample_rate_hz must be positive, got {sample_rate_hz!r}")
    if ua.ndim != 1 or ua.shape != ya.shape:
        raise StickslipError(
            f"input and output must be 1-D records of the same length, got shapes "
            f"{ua.shape} and {ya.shape}"
        )
    if not (np.all(np.isfinite(ua)) and np.all(np.isfinite(ya))):
        raise StickslipError("input and output records must be finite (no NaN or inf)")
    return ua, ya, fs


def estimate_frequency_response(
    u: ArrayLike,
    y: ArrayLike,
    sample_rate_hz: float,
    *,
    nperseg: int | None = None,
    window: str | tuple[Any, ...] = "hann",
    overlap: float = 0.5,
    band_hz: tuple[float, float] | None = None,
    detrend: Literal["constant", "linear"] | Literal[False] = "constant",
    input_unit: str = "V",
    output_unit: str = "um",
) -> FrequencyResponseData:
    """H1 = S_uy / S_uu and the coherence |S_uy|^2 / (S_uu S_yy), Welch-averaged.

    ``nperseg`` defaults to the largest power of two within a quarter of the record (7 to 15
    averages at 50 % overlap); its frequency resolution ``sample_rate_hz / nperseg`` should be
    well below a resonance's half-power bandwidth ``2 zeta f`` (else the estimate is biased and
    the coherence dips at the resonance, although no noise is there). For a
    multisine use ``nperseg`` = the period's samples, ``window="boxcar"``, ``overlap=0`` and
    records of whole periods (transient period dropped). The result keeps the bins inside
    ``band_hz`` (inclusive; default all but 0 Hz) where the input has power (S_uu above 1e-12
    of its largest value); ``source`` says how many segments were averaged.
    """
    ua, ya, fs = _records(u, y, sample_rate_hz)
    n = ua.size
    if n < 16:
        raise StickslipError(f"records of {n} samples are too short; record at least 16")
    if nperseg is None:
        seg = 1 << max(3, math.floor(math.log2(max(n / 4, 8))))
        seg = min(seg, n)
    else:
        if isinstance(nperseg, bool) or not isinstance(nperseg, int | np.integer):
            raise StickslipError(f"nperseg must be a whole number, got {nperseg!r}")
        seg = int(nperseg)
        if not 8 <= seg <= n:
            raise StickslipError(
                f"nperseg = {seg} must lie in 8..{n} (the record length); shorten the segments"
            )
    ov = float(overlap)
    if not (math.isfinite(ov) and 0 <= ov < 1):
        raise StickslipError(f"overlap must be a fraction in [0, 1), got {overlap!r}")
    noverlap = min(round(ov * seg), seg - 1)
    kw: dict[str, Any] = dict(fs=fs, window=window, nperseg=seg, noverlap=noverlap, detrend=detrend)
    try:
        f, s_uy = scipy.signal.csd(ua, ya, **kw)
        _, s_uu = scipy.signal.welch(ua, **kw)
        _, s_yy = scipy.signal.welch(ya, **kw)
    except ValueError as exc:
        raise StickslipError(f"cannot estimate spectra: {exc}; check window and detrend") from None
    s_uu = np.real(s_uu)
    s_yy = np.real(s_yy)
    keep = (f > 0) & (s_uu > 1e-12 * float(np.max(s_uu)))
    if band_hz is not None:
        lo, hi = (float(v) for v in band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise StickslipError(
                f"band_hz must be (f_lo, f_hi) with 0 <= f_lo < f_hi, got {band_hz}"
            )
        keep &= (f >= lo) & (f <= hi)
    if not np.any(keep):
        raise StickslipError(
            "no excited frequency bin in the band; widen band_hz, lengthen nperseg (resolution "
            f"{fs / seg:g} Hz) or check that the input is not constant"
        )
    f, s_uy, s_uu, s_yy = f[keep], s_uy[keep], s_uu[keep], s_yy[keep]
    h1 = s_uy / s_uu
    den = s_uu * s_yy
    with np.errstate(divide="ignore", invalid="ignore"):
        coh = np.where(den > 0, np.abs(s_uy) ** 2 / den, 0.0)
    coh = np.clip(coh, 0.0, 1.0)
    n_avg = welch_segments(n, seg, noverlap)
    source = (
        f"H1 estimate: {n_avg} segments of {seg} samples, {window} window, "
        f"{noverlap} overlap, {fs:g} Hz"
    )
    return FrequencyResponseData(f, h1, coh, input_unit, output_unit, source)


# ---------------------------------------------------------------------------- periodic / sized
def estimate_periodic_response(
    u: ArrayLike,
    y: ArrayLike,
    sample_rate_hz: float,
    *,
    period_samples: int,
    lines_hz: Iterable[float] | None = None,
    band_hz: tuple[float, float] | None = None,
    transient_periods: int | None = None,
    input_unit: str = "V",
    output_unit: str = "um",
) -> FrequencyResponseData:
    """The response to a periodic excitation (a multisine), from whole periods.

    The records are cut into periods of ``period_samples`` (a rectangular window over whole
    periods: no leakage). The first periods are dropped as the start-up transient:
    ``transient_periods`` of them, or by default one and then more while the next period's
    response still differs from the mean of the later ones by more than three times their
    spread (at least two periods are kept when there are three or more). The spectra of the
    kept periods are averaged and ``H = mean(Y) / mean(U)`` at the excited lines; the
    period-to-period spread gives ``relative_noise`` (the standard deviation of ``H`` relative
    to ``|H|``) and the coherence over the periods.

    Parameters
    ----------
    u, y:
        Input and output records, sampled at ``sample_rate_hz`` and holding whole periods
        (samples past the last whole period are ignored).
    sample_rate_hz:
        The sample rate (Hz).
    period_samples:
        Samples per period.
    lines_hz:
        The excited lines (default: every bin where the input has power).
    band_hz:
        Keep the lines in ``(low, high)`` (inclusive).
    transient_periods:
        Periods to drop at the start (default: found as above).
    input_unit, output_unit:
        Units of the response.

    Returns
    -------
    FrequencyResponseData
        One point per excited line; ``source`` says how many periods were used and dropped.
    """
    ua, ya, fs = _records(u, y, sample_rate_hz)
    if isinstance(period_samples, bool) or not isinstance(period_samples, int | np.integer):
        raise StickslipError(f"period_samples must be a whole number, got {period_samples!r}")
    per = int(period_samples)
    k_all = ua.size // per if per >= 8 else 0
    if k_all < 1:
        raise StickslipError(
            f"the records hold {ua.size} samples, less than one period of {per}; record at "
            "least two periods (one is dropped as the transient)"
        )
    uk = np.fft.rfft(ua[: k_all * per].reshape(k_all, per), axis=1)
    yk = np.fft.rfft(ya[: k_all * per].reshape(k_all, per), axis=1)
    df = fs / per
    if lines_hz is not None:
        bins = np.unique(np.round(np.asarray(list(lines_hz), dtype=float) / df).astype(int))
        bins = bins[(bins > 0) & (bins <= per // 2)]
    else:
        power = np.mean(np.abs(uk) ** 2, axis=0)
        bins = np.flatnonzero(power > 1e-12 * float(np.max(power)))
        bins = bins[bins > 0]
    f = bins * df
    if band_hz is not None:
        lo, hi = (float(v) for v in band_hz)
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
            raise StickslipError(
                f"band_hz must be (f_lo, f_hi) with 0 <= f_lo < f_hi, got {band_hz}"
            )
        inside = (f >= lo - 1e-9 * df) & (f <= hi + 1e-9 * df)
        bins, f = bins[inside], f[inside]
    if bins.size == 0:
        raise StickslipError(
            "no excited line in the band; widen --band-hz or check the excitation's lines"
        )
    uk, yk = uk[:, bins], yk[:, bins]
    if np.any(np.abs(np.mean(uk, axis=0)) == 0):
        raise StickslipError("the input has no power at an excited line; check the records")
    hk = yk / uk
    if transient_periods is not None:
        drop = int(transient_periods)
        if not 0 <= drop < k_all:
            raise StickslipError(
                f"transient_periods = {drop} must leave at least one of the {k_all} periods"
            )
    else:
        drop = 1 if k_all >= 2 else 0
        while k_all - drop >= 3:
            later = hk[drop + 1 :]
            mean = np.mean(later, axis=0)
            spread = float(np.median(np.abs(later / mean - 1.0)))
            dev = float(np.median(np.abs(hk[drop] / mean - 1.0)))
            if dev <= 3.0 * spread + 1e-12:
                break
            drop += 1
    keep = k_all - drop
    uk, yk = uk[drop:], yk[drop:]
    u_mean, y_mean = np.mean(uk, axis=0), np.mean(yk, axis=0)
    h = y_mean / u_mean
    noise: NDArray[np.float64] | None = None
    coh: NDArray[np.float64] | None = None
    if keep >= 2:
        var_y = np.sum(np.abs(yk - y_mean) ** 2, axis=0) / (keep - 1) / keep
        var_u = np.sum(np.abs(uk - u_mean) ** 2, axis=0) / (keep - 1) / keep
        noise = np.sqrt(var_y / np.abs(y_mean) ** 2 + var_u / np.abs(u_mean) ** 2)
        s_uy = np.sum(np.conj(uk) * yk, axis=0)
        den = np.sum(np.abs(uk) ** 2, axis=0) * np.sum(np.abs(yk) ** 2, axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            coh = np.clip(np.where(den > 0, np.abs(s_uy) ** 2 / den, 0.0), 0.0, 1.0)
    source = (
        f"periodic estimate: {keep} of {k_all} periods of {per} samples averaged "
        f"({drop} dropped as transient), rectangular window, {bins.size} lines, {fs:g} Hz"
    )
    return FrequencyResponseData(
        np.asarray(f, dtype=float), h, coh, input_unit, output_unit, source, noise
    )


def welch_segment_for_band(f_lo_hz: float, sample_rate_hz: float, n_samples: int) -> int:
    """Welch segment length for a band starting at ``f_lo_hz``: the power of two whose
    resolution is at most a quarter of ``f_lo_hz``, but no more than half the record (so that
    at least three segments are averaged at 50 % overlap). ``f_lo_hz = 0`` gives the default
    of :func:`estimate_frequency_response` (a quarter of the record)."""
    n = int(n_samples)
    cap = 1 << max(3, math.floor(math.log2(max(n / 2, 8))))
    if not (math.isfinite(f_lo_hz) and f_lo_hz > 0):
        return min(1 << max(3, math.floor(math.log2(max(n / 4, 8)))), n)
    want = 1 << max(3, math.ceil(math.log2(4.0 * sample_rate_hz / f_lo_hz)))
    return min(want, cap, n)


__all__ = [
    "ACCEPTED_LAYOUTS",
    "DELIMITERS",
    "FREQUENCY_RESPONSE_COLUMNS",
    "HEADER_ALIASES",
    "SAMPLING_TOLERANCE",
    "TIME_RECORD_COLUMNS",
    "FrequencyResponseData",
    "Layout",
    "PhaseUnit",
    "TimeRecords",
    "estimate_frequency_response",
    "estimate_periodic_response",
    "frequency_response_csv",
    "parse_column_map",
    "read_frequency_response",
    "read_time_records",
    "welch_segment_for_band",
    "welch_segments",
    "write_frequency_response",
]
