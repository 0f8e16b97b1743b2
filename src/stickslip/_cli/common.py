"""What the commands share: argument types, option groups, the model, the input limits, the
sweep engine settings, the output folder, and the conventions of every command's input and
output (the console: summaries, ``--quiet``/``--verbose``, ``-`` for stdin and stdout).

The conventions, for every command:

- Options go after the command name (``stickslip fit FRF.csv --quiet ...``), ``--quiet`` and
  ``--verbose`` too; ``stickslip --help`` lists the commands, ``stickslip COMMAND --help`` every
  option with its default.
- A file the command reads (an argument or option of type :func:`input_file`) may be ``-``:
  standard input, read once before the command starts (one input per run).
- A CSV (or model/device file) the command writes (an option of type :func:`output_file`) may be
  ``-``: it goes to standard output, and nothing else does: the summary then goes to stderr.
  A JSON sidecar that sits next to the file (``invert``, ``excite``, ``export``) is then not
  written; a note on stderr says so (give a file name to have both).
- The summary lines (:func:`info`) are printed once the command has finished, so every file is
  written before anything is printed; ``--quiet`` drops them and the progress, ``--verbose``
  adds the settings and the time taken on stderr (:func:`detail`). Errors and warnings always
  go to stderr.
- A reader that closes the pipe early (``stickslip fit ... | head -3``) ends the command quietly
  with exit code 141 (128 + SIGPIPE, what a shell reports for a command killed by a broken
  pipe); the files are written by then.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import re
import sys
import tempfile
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from .._errors import StickslipError

__all__ = [
    "NOT_GIVEN",
    "STDIO",
    "HelpFormatter",
    "Parser",
    "axis_option",
    "check_outputs",
    "console_options",
    "cycles",
    "detail",
    "device_and_drive",
    "device_options",
    "display_name",
    "duty",
    "engine_from",
    "engine_options",
    "from_stdin",
    "info",
    "input_file",
    "input_range",
    "is_stdout",
    "limit_options",
    "limits_from",
    "load_model_arg",
    "method_options",
    "method_settings",
    "note",
    "output_file",
    "parse_band",
    "positive",
    "prepare_out",
    "quiet",
    "whole",
    "write_output",
]


#: The file name that means standard input (a file read) or standard output (a file written).
STDIO = "-"


def input_file(text: str) -> Path:
    """The type of an argument or option naming a file the command reads; ``-`` is stdin."""
    if text == "":
        raise argparse.ArgumentTypeError("the file name is empty; give a path, or - for stdin")
    return Path(text)


def output_file(text: str) -> Path:
    """The type of an option naming a file the command writes; ``-`` is stdout."""
    if text == "":
        raise argparse.ArgumentTypeError("the file name is empty; give a path, or - for stdout")
    return Path(text)


def is_stdout(path: Path | None) -> bool:
    """Whether an output option is ``-`` (standard output)."""
    return path is not None and str(path) == STDIO


def _show(value: Any) -> str:
    """A default as the command line writes it (``-150:150``, ``0.8``, ``a,b``)."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, tuple) and len(value) == 2 and all(isinstance(v, float) for v in value):
        return f"{value[0]:g}:{value[1]:g}"
    if isinstance(value, (list, tuple)):
        return ",".join(_show(v) for v in value)
    return str(value)


def shown_default(action: argparse.Action) -> str | None:
    """The default the help shows for ``action`` (None: an option that is off, or whose
    absence its help describes in words)."""
    d = action.default
    if d is None or d is False or d is NOT_GIVEN or d == argparse.SUPPRESS:
        return None
    if isinstance(action, (argparse._HelpAction, argparse._VersionAction)):
        return None
    return _show(d)


class HelpFormatter(argparse.HelpFormatter):
    """The help of every command: each option's default shown as ``(default: X)``, and
    ``- for stdin`` / ``- for stdout`` on the files that take it."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if text == argparse.SUPPRESS:
            return text
        if action.type is input_file:
            text += " (- for stdin)"
        elif action.type is output_file:
            text += " (- for stdout)"
        shown = shown_default(action)
        if shown is not None and "%(default)" not in text:
            text += " (default: " + shown.replace("%", "%%") + ")"
        return text


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors say where to look, whose help shows every default
    (:class:`HelpFormatter`), and that takes values starting with a minus and a digit as
    values: argparse treats ``-94.248,-94.248`` or ``-150:150`` (a list or a range, not a
    plain number) as an unknown option, so ``--fixed-zeros -94.248,-94.248`` failed with
    "expected one argument"."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("formatter_class", HelpFormatter)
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


def _whole_at_least(text: str, least: int, what: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{what} must be a whole number, got {text!r}") from None
    if v < least:
        raise argparse.ArgumentTypeError(f"{what} must be at least {least}, got {text!r}")
    return v


def whole(text: str) -> int:
    """A whole number >= 0 (e.g. ``--zeros``)."""
    return _whole_at_least(text, 0, "the number")


def duty(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"duty must be a number, got {text!r}") from None
    if not (math.isfinite(v) and 0 < v <= 1):
        raise argparse.ArgumentTypeError(f"duty must be in (0, 1], got {text!r}")
    return v


def cycles(text: str) -> int:
    """A whole number >= 1 (cycles, periods, poles, evaluations)."""
    return _whole_at_least(text, 1, "cycles")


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
        help="amplifier range LOW:HIGH in the input unit, or none",
    )
    p.add_argument(
        "--slew-rate",
        type=positive("slew rate"),
        help="amplifier slew-rate limit, input unit per s (default: none)",
    )


def resumable_limits(p: argparse.ArgumentParser, default: tuple[float, float]) -> None:
    """Leave ``--input-range`` unset when not given (:data:`NOT_GIVEN`), so that a resume
    takes the recorded one; its help says so."""
    p.set_defaults(input_range=NOT_GIVEN)
    for a in p._actions:
        if a.dest == "input_range":
            a.help = f"{a.help} (default: {_show(default)} for a new run; on a resume, as recorded)"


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
        "--device", type=input_file, help="device file (TOML); default: the calibrated paper device"
    )
    p.add_argument(
        "--model", type=input_file, help="actuator model file; default: the paper's model"
    )
    limit_options(p)


def engine_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--scheduler", help="Dask scheduler address, e.g. tcp://HOST:8786")
    p.add_argument("--workers", type=cycles, help="local worker processes (default: all cores)")
    p.add_argument("--serial", action="store_true", help="run in this process, one by one")
    p.add_argument("--no-progress", action="store_true", help="no progress bar (as --quiet)")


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
        progress=not (args.no_progress or quiet()),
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


# ------------------------------------------------------------------------------- the console
@dataclass
class _Console:
    """What one run of a command prints, and where (set up by ``main`` for each run)."""

    prog: str = "stickslip"
    quiet: bool = False
    verbose: bool = False
    #: standard output carries a file (``-o -``): the summary goes to stderr
    stdout_data: bool = False
    #: summary lines, printed when the command has finished
    lines: list[str] = field(default_factory=list)
    #: the file standard input was copied to (``-`` as an input), and its path as given
    stdin_copy: Path | None = None


_console = _Console()


def console_options(p: argparse.ArgumentParser) -> None:
    """``--quiet`` and ``--verbose``, on every command (after the command name)."""
    g = p.add_argument_group("messages")
    x = g.add_mutually_exclusive_group()
    x.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        help="print no summary and no progress (errors and warnings still go to stderr)",
    )
    x.add_argument(
        "-v",
        "--verbose",
        action="store_true",
        help="also print the settings and the time taken, on stderr",
    )


def start_console(prog: str, *, quiet: bool = False, verbose: bool = False) -> None:
    """A fresh console for one run of a command."""
    global _console
    _console = _Console(prog=prog, quiet=quiet, verbose=verbose)


def quiet() -> bool:
    """Whether ``--quiet`` was given (no summary, no progress)."""
    return _console.quiet


def info(text: str) -> None:
    """A summary line: printed when the command has finished (after its files are written), on
    stdout, or on stderr when stdout carries a file; dropped with ``--quiet``."""
    _console.lines.append(text)


def detail(text: str) -> None:
    """A line only ``--verbose`` prints (settings, timings), on stderr, now."""
    if _console.verbose:
        print(f"{_console.prog}: {text}", file=sys.stderr, flush=True)


def note(text: str) -> None:
    """A notice about the outputs (e.g. a sidecar not written), on stderr, now; dropped with
    ``--quiet``."""
    if not _console.quiet:
        print(f"{_console.prog}: note: {text}", file=sys.stderr, flush=True)


def progress_printer() -> Any:
    """A progress callback printing on stderr, or None with ``--quiet``."""
    if _console.quiet:
        return None
    return lambda msg: print(f"  {msg}", file=sys.stderr, flush=True)


def flush_summary() -> None:
    """Print the summary lines collected by :func:`info` (``main`` calls it at the end)."""
    lines, _console.lines = _console.lines, []
    if _console.quiet or not lines:
        return
    stream = sys.stderr if _console.stdout_data else sys.stdout
    stream.write("\n".join(lines) + "\n")
    stream.flush()


def write_output(path: Path, data: bytes | str, *, force: bool) -> None:
    """Write one output: atomically to a file, or to stdout when ``path`` is ``-``."""
    write_outputs(path, data, force=force)


def check_outputs(path: Path, sidecars: Sequence[Path] = (), *, force: bool) -> None:
    """Refuse outputs that cannot be written (see :func:`stickslip._io.check_new`) before any
    work; ``-`` (stdout) is always writable and then has no sidecars."""
    from .._io import check_new

    check_new([] if is_stdout(path) else [path, *sidecars], force=force)


def write_outputs(
    path: Path,
    data: bytes | str,
    sidecars: Mapping[Path, bytes | str] | None = None,
    *,
    force: bool,
) -> list[Path]:
    """Write a file and its sidecars together (atomically, all or none); with ``path`` ``-``
    the file goes to stdout and the sidecars are not written (a note says so). Returns the
    files written (``-`` for stdout)."""
    from .._io import write_files_atomically

    def raw(d: bytes | str) -> bytes:
        return d.encode("utf-8") if isinstance(d, str) else d

    sidecars = dict(sidecars or {})
    if is_stdout(path):
        if sidecars:
            names = ", ".join(p.suffix.lstrip(".").upper() or p.name for p in sidecars)
            note(
                f"-o - writes the file to stdout only; its {names} sidecar is not written "
                "(give -o FILE to have both)"
            )
        _console.stdout_data = True
        sys.stdout.flush()
        view = memoryview(raw(data))
        while view:  # a write to a pipe may take part of it: the rest, until the pipe breaks
            view = view[sys.stdout.buffer.write(view) :]
        sys.stdout.buffer.flush()
        return [path]
    files = {path: raw(data), **{p: raw(d) for p, d in sidecars.items()}}
    write_files_atomically(files, force=force)
    return list(files)


def written(paths: Sequence[Path]) -> str:
    """The outputs as a summary names them (``stdout`` for ``-``)."""
    return " and ".join("stdout" if is_stdout(p) else str(p) for p in paths)


def from_stdin(path: Path | None) -> bool:
    """Whether an input came from ``-`` (stdin)."""
    c = _console.stdin_copy
    return path is not None and c is not None and Path(path) == c


def display_name(path: Path) -> str:
    """An input's name as a user gave it (``<stdin>`` for ``-``)."""
    return "<stdin>" if from_stdin(path) else path.name


def stdin_inputs(parser: argparse.ArgumentParser, args: argparse.Namespace) -> list[str]:
    """The destinations of ``args`` whose file (type :func:`input_file`) is ``-``."""
    found = []
    for a in parser._actions:
        if a.type is not input_file:
            continue
        value = getattr(args, a.dest, None)
        values = value if isinstance(value, list) else [value]
        found += [a.dest for v in values if v is not None and str(v) == STDIO]
    return found


@contextlib.contextmanager
def stdin_as_file(parser: argparse.ArgumentParser, args: argparse.Namespace) -> Iterator[None]:
    """Copy standard input to a temporary file for the one input given as ``-`` (the readers
    take files) and remove it afterwards; two inputs given as ``-`` are refused.

    The copy sits in the current folder (a device file read from stdin names its model files
    relative to it; a read-only folder falls back to the system's temporary folder), with
    :mod:`stickslip._io`'s temporary prefix, so that a killed run's copy is cleaned up too.
    """
    from .._errors import StickslipError
    from .._io import TMP_PREFIX

    dests = stdin_inputs(parser, args)
    if not dests:
        yield
        return
    if len(dests) > 1:
        names = " and ".join(_flag(parser, d) for d in dests)
        raise StickslipError(
            f"only one input can be read from stdin (-), got - for {names}; give a file name "
            "for all but one"
        )
    from .._budget import budget_bytes
    from .._io import _oserror

    # the inputs read from files are at most a few hundred MB (a response file of 200 000
    # lines, a waveform of a few million rows): stdin is copied in chunks up to the memory
    # budget, and refused above it, not read whole into memory
    cap = int(min(budget_bytes(), 2**31))
    name = f"{TMP_PREFIX}{os.getpid()}.stdin"
    try:
        fd, tmp = tempfile.mkstemp(prefix=name + ".", dir=".")
    except OSError:
        try:
            fd, tmp = tempfile.mkstemp(prefix=name + ".")
        except OSError as exc:
            raise _oserror(Path(f"a copy of stdin in {tempfile.gettempdir()}"), exc) from None
    copy = Path(os.path.relpath(tmp)) if not os.path.isabs(tmp) else Path(tmp)
    try:
        size = 0
        try:
            with os.fdopen(fd, "wb") as fh:
                while chunk := sys.stdin.buffer.read(1 << 20):
                    size += len(chunk)
                    if size > cap:
                        raise StickslipError(
                            f"stdin holds more than {cap / 2**20:.0f} MiB (the memory budget); "
                            "give the input as a file, or raise STICKSLIP_MEMORY_BUDGET"
                        )
                    fh.write(chunk)
        except OSError as exc:  # named for the user, not by the temporary's name
            folder = copy.parent.absolute()
            raise _oserror(Path(f"a copy of stdin in {folder}"), exc) from None
        dest = dests[0]
        value = getattr(args, dest)
        if isinstance(value, list):
            setattr(args, dest, [copy if str(v) == STDIO else v for v in value])
        else:
            setattr(args, dest, copy)
        _console.stdin_copy = copy
        detail(f"read {size} bytes from stdin for {_flag(parser, dest)}")
        yield
    finally:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def stdin_message(message: str) -> str:
    """An error message with the stdin copy's path shown as ``<stdin>``."""
    c = _console.stdin_copy
    if c is None:
        return message
    for form in (str(c.absolute()), str(c), c.name):
        message = message.replace(form, "<stdin>")
    return message


def _flag(parser: argparse.ArgumentParser, dest: str) -> str:
    for a in parser._actions:
        if a.dest == dest:
            return a.option_strings[-1] if a.option_strings else a.dest.upper()
    return dest
