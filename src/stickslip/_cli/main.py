"""The ``stickslip`` command line: one module per command (its parser and its run).

Every error caused by the user's input is one line on stderr and exit code 2; nothing is written
when a run fails.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
from collections.abc import Iterator, Sequence

from .. import __version__
from .._errors import StickslipError
from . import (
    calibrate,
    compare,
    design,
    estimate,
    excite,
    export,
    fit,
    invert,
    iterate,
    model,
    montecarlo,
    move,
    reproduce,
    simulate,
    sweep,
)
from .common import Parser

#: The commands, in the order ``stickslip --help`` lists them.
COMMANDS = {
    "reproduce": reproduce,
    "invert": invert,
    "export": export,
    "calibrate": calibrate,
    "sweep": sweep,
    "design": design,
    "move": move,
    "excite": excite,
    "simulate": simulate,
    "estimate": estimate,
    "fit": fit,
    "compare": compare,
    "iterate": iterate,
    "montecarlo": montecarlo,
    "model": model,
}


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="stickslip",
        description="Drive piezo stick-slip positioners: models, waveforms, inversion-based "
        "feedforward and simulation (units: input V, output um, frequency Hz, time s).",
    )
    p.add_argument("--version", action="version", version=f"stickslip {__version__}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for command in COMMANDS.values():
        command.add_parser(sub)
    return p


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an exception so that every ``finally`` and cleanup runs (temporary
    files removed, journals closed), as for Ctrl-C."""


def _raise_terminated(signum: int, frame: object) -> None:
    raise Terminated


@contextlib.contextmanager
def sigterm_as_exception() -> Iterator[None]:
    """Turn SIGTERM into :class:`Terminated` while the block runs (main thread only)."""
    try:
        old = signal.signal(signal.SIGTERM, _raise_terminated)
    except ValueError:  # not the main thread: leave the default
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # usage errors (code 2), --help and --version (code 0)
        return int(exc.code) if isinstance(exc.code, int) else 2
    try:
        with sigterm_as_exception():
            return int(COMMANDS[args.command].run(args))
    except StickslipError as exc:
        print(f"stickslip {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Terminated:
        print("stickslip: terminated; nothing was written", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("stickslip: interrupted; nothing was written", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

__all__ = [
    "COMMANDS",
    "Terminated",
    "build_parser",
    "main",
    "sigterm_as_exception",
]
