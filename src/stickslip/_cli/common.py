"""What the commands share: argument types, option groups, the model, the input limits, the
sweep engine settings and the output folder."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

from .._errors import StickslipError

__all__ = [
    "NOT_GIVEN",
    "Parser",
    "axis_option",
    "cycles",
    "device_and_drive",
    "device_options",
    "duty",
    "engine_from",
    "engine_options",
    "input_range",
    "limit_options",
    "limits_from",
    "load_model_arg",
    "method_options",
    "method_settings",
    "parse_band",
    "positive",
    "prepare_out",
    "whole",
]


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors say where to look, and that takes values starting with
    a minus and a digit as values: argparse treats ``-94.248,-94.248`` or ``-150:150`` (a
    list or a range, not a plain number) as an unknown option, so ``--fixed-zeros
    -94.248,-94.248`` failed with "expected one argument"."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        # no option of ours starts with a minus and a digit, so such a word is always a value
        self._negative_number_matcher = re.compile(r"^-\.?\d")

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def positive(name: str) -> Any:
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not math.isfinite(v) or v <= 0:
            raise argparse.ArgumentTypeError(f"{name} must be positive and finite, got {text!r}")
        return v

    return parse


def whole(text: str) -> int:
    """A whole number >= 0 (e.g. ``--zeros``)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return v


def duty(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"duty must be a number, got {text!r}") from None
    if not (math.isfinite(v) and 0 < v <= 1):
        raise argparse.ArgumentTypeError(f"duty must be in (0, 1], got {text!r}")
    return v


def cycles(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"cycles must be a whole number, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"cycles must be at least 1, got {text!r}")
    return v


def input_range(text: str) -> tuple[float, float] | None:
    if text.lower() == "none":
        return None
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"input range must be LOW:HIGH (e.g. -150:150) or none, got {text!r}"
        ) from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise argparse.ArgumentTypeError(f"input range needs LOW < HIGH, got {text!r}")
    return lo, hi


def limit_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--input-range",
        type=input_range,
        default=(-150.0, 150.0),
        help="amplifier range LOW:HIGH in the input unit (default -150:150), or none",
    )
    p.add_argument(
        "--slew-rate",
        type=positive("slew rate"),
        help="amplifier slew-rate limit, input unit per s",
    )


def method_options(p: argparse.ArgumentParser, *, skip: tuple[str, ...] = ()) -> None:
    """The feedforward methods' settings (from the method registry) as options, each once;
    ``skip`` leaves out settings a command gives its own way."""
    from .._feedforward.registry import METHOD_ENTRIES

    seen = set(skip)
    for entry in METHOD_ENTRIES:
        for o in entry.options:
            if o.name not in seen:
                seen.add(o.name)
                shared = all(o in e.options for e in METHOD_ENTRIES)
                p.add_argument(
                    o.flag,
                    type=o.type,
                    metavar=o.metavar,
                    help=o.help if shared else f"{entry.name}: {o.help}",
                )


def method_settings(args: argparse.Namespace) -> dict[str, Any]:
    """The methods' settings given on the command line, by option name."""
    from .._feedforward.registry import METHOD_ENTRIES

    names = {o.name for e in METHOD_ENTRIES for o in e.options}
    return {k: getattr(args, k) for k in sorted(names) if getattr(args, k, None) is not None}


def axis_option(axis: str) -> str:
    """CLI name of a sweep axis (plural where the CLI lists values)."""
    return {"amplitude": "amplitudes", "cutoff_hz": "cutoffs_hz"}.get(axis, axis)


def device_options(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--device", type=Path, help="device file (TOML); default: the calibrated paper device"
    )
    p.add_argument("--model", type=Path, help="actuator model file; default: the paper's model")
    limit_options(p)


def engine_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786")
    p.add_argument("--workers", type=cycles, help="local worker processes (default: all cores)")
    p.add_argument("--serial", action="store_true", help="run in this process, one by one")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def load_model_arg(path: Path | None, lower: bool = False) -> Any:
    from .._model.modelfile import load_model
    from .._model.paper import paper_lower_order_model, paper_model

    if path is None:
        return paper_lower_order_model() if lower else paper_model()
    if lower:
        raise StickslipError("--lower-order applies to the built-in paper model only")
    return load_model(path)


def limits_from(args: argparse.Namespace, *, clip: bool = False) -> Any:
    from .._feedforward.limits import InputLimits

    if args.input_range is None and args.slew_rate is None:
        return None
    lo, hi = args.input_range if args.input_range is not None else (-math.inf, math.inf)
    return InputLimits(lo, hi, args.slew_rate, clip)


def engine_from(args: argparse.Namespace) -> Any:
    """The :class:`~stickslip._sweep.engine.EngineSettings` of the engine options."""
    from .._sweep.engine import EngineSettings

    if args.serial and args.scheduler:
        raise StickslipError("--serial and --scheduler exclude each other; choose one")
    return EngineSettings(
        executor="serial" if args.serial else ("dask" if args.scheduler else "processes"),
        scheduler=args.scheduler,
        workers=args.workers,
        progress=not args.no_progress,
    )


def device_and_drive(args: argparse.Namespace) -> tuple[Any, Any, Any]:
    from .._motor.devicefile import load_device, paper_device_path
    from .._motor.motor import Drive

    device, drive = load_device(args.device or paper_device_path())
    return device, (Drive() if drive is None else drive), load_model_arg(args.model)


#: Marks an option left out on the command line (its value then comes from a resumed folder's
#: request record, or is the documented default).
NOT_GIVEN: Any = type("NotGiven", (), {"__repr__": lambda self: "NOT_GIVEN"})()


@contextlib.contextmanager
def prepare_out(
    out: Path, *, force: bool, resume: bool, outputs: Sequence[str], resume_hint: str | None = None
) -> Iterator[Path]:
    """Hold the sweep folder ``out`` for this command: call it once every option is checked.

    The folder is created if missing and locked (a folder another run holds is refused naming
    its pid). A new run refuses a folder holding results (a journal with results, one of
    ``outputs``, or files stickslip did not write) unless ``force``, which removes stickslip's
    files there (journal, request record, ``outputs``) and leaves the others. ``resume`` needs
    the folder's journal. A refused or failed run leaves no folder it created behind. The
    folder's manifest lists what stickslip writes there. ``resume_hint`` says how to resume
    (default ``--resume DIR``).
    """
    from .._io import MANIFEST, TMP_PREFIX
    from .._sweep.engine import JOURNAL_NAME, LOCK_NAME, REQUEST_NAME, sweep_folder

    own = {JOURNAL_NAME, REQUEST_NAME, LOCK_NAME, MANIFEST, *outputs}
    if not resume and not force and out.is_dir():  # read only: a refusal creates nothing
        foreign = sorted(
            p.name for p in out.iterdir() if p.name not in own and not p.name.startswith(TMP_PREFIX)
        )
        if foreign:
            raise StickslipError(
                f"{out} already holds files stickslip did not write ({', '.join(foreign[:3])}"
                f"{', ...' if len(foreign) > 3 else ''}); choose another --out, or pass --force to "
                "write there anyway (those files stay)"
            )
    from .._sweep.engine import SweepInterrupted

    with sweep_folder(
        out, resume=resume, force=force, outputs=outputs, resume_hint=resume_hint
    ) as folder:
        try:
            yield folder
        except (KeyboardInterrupt, SweepInterrupted):
            _write_manifest(folder, [JOURNAL_NAME, REQUEST_NAME, *outputs])
            raise
        _write_manifest(folder, [JOURNAL_NAME, REQUEST_NAME, *outputs])


def _write_manifest(folder: Path, files: list[str]) -> None:
    """List the files stickslip writes in ``folder`` (see :data:`stickslip._io.MANIFEST`), so
    that a later ``--force`` of any command replaces them and only them."""
    from .._io import MANIFEST, atomic_write_text

    atomic_write_text(folder / MANIFEST, json.dumps({"files": files}, indent=1) + "\n", force=True)


def parse_band(text: str | None) -> tuple[float, float] | None:
    if text is None:
        return None
    try:
        lo, hi = (float(x) for x in text.split(":"))
    except ValueError:
        raise StickslipError(f"band must be LOW:HIGH in Hz (e.g. 10:1000), got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo < hi):
        raise StickslipError(f"band needs 0 <= LOW < HIGH, got {text!r}")
    return lo, hi
