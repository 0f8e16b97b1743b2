"""The ``stickslip`` command line: one module per command (its parser and its run).

Every error caused by the user's input is one line on stderr and exit code 2; nothing is written
when a run fails. The conventions every command follows (``-`` for stdin and stdout,
``--quiet``/``--verbose``, summaries after the files, a broken pipe ending quietly with exit
code 141) are in :mod:`stickslip._cli.common`; this module applies them around each command's
``run``.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import time
from collections.abc import Iterator, Sequence

from .. import __version__
from .._errors import StickslipError
from . import (
    calibrate,
    common,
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
        epilog="Every option goes after the command name, --quiet and --verbose too; "
        "`stickslip COMMAND --help` lists a command's options with their defaults. A file "
        "read may be - (stdin), a file written with -o may be - (stdout: the summary then "
        "goes to stderr and a JSON sidecar is not written).",
    )
    p.add_argument("--version", action="version", version=f"stickslip {__version__}")
    sub = p.add_subparsers(
        dest="command", required=True, parser_class=Parser, metavar="COMMAND", help="one of:"
    )
    for command in COMMANDS.values():
        common.console_options(command.add_parser(sub))
    return p


def command_parsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """Each command's parser, by name (from :func:`build_parser`'s parser)."""
    for a in parser._actions:
        if isinstance(a, argparse._SubParsersAction):
            return dict(a.choices)
    raise AssertionError("no subcommands")  # pragma: no cover


#: Exit code of a command whose reader closed the pipe (128 + SIGPIPE, as a shell reports a
#: command killed by a broken pipe).
EXIT_BROKEN_PIPE = 128 + 13


def _stdout_to_devnull() -> None:
    """After a broken pipe: point stdout at /dev/null, so that the interpreter's final flush
    does not print "Exception ignored ... BrokenPipeError"."""
    with contextlib.suppress(OSError, ValueError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def _given(args: argparse.Namespace) -> str:
    skip = {"command", "quiet", "verbose"}
    return ", ".join(
        f"{k}={common._show(v) if not isinstance(v, list) else ','.join(map(str, v))}"
        for k, v in sorted(vars(args).items())
        if k not in skip and v is not None and v is not False and v is not common.NOT_GIVEN
    )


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


def _misplaced_console_option(argv: Sequence[str]) -> str | None:
    """``--quiet``/``--verbose`` given before the command name (they go after it)."""
    for word in argv:
        if word in COMMANDS:
            return None
        if word in ("-q", "--quiet", "-v", "--verbose"):
            return word
    return None


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    words = list(sys.argv[1:] if argv is None else argv)
    misplaced = _misplaced_console_option(words)
    if misplaced is not None:
        print(
            f"stickslip: error: {misplaced} goes after the command name, e.g. stickslip fit "
            f"FRF.csv ... {misplaced} (see stickslip --help)",
            file=sys.stderr,
        )
        return 2
    try:
        try:
            args = parser.parse_args(words)
        except SystemExit as exc:  # usage errors (code 2), --help and --version (code 0)
            sys.stdout.flush()
            return int(exc.code) if isinstance(exc.code, int) else 2
    except BrokenPipeError:  # `stickslip fit --help | head -3`
        _stdout_to_devnull()
        return EXIT_BROKEN_PIPE
    prog = f"stickslip {args.command}"
    common.start_console(prog, quiet=args.quiet, verbose=args.verbose)
    started = time.perf_counter()
    try:
        with sigterm_as_exception():
            common.detail(f"settings: {_given(args) or 'the defaults'}")
            with common.stdin_as_file(command_parsers(parser)[args.command], args):
                code = int(COMMANDS[args.command].run(args))
            common.flush_summary()
            common.detail(f"finished in {time.perf_counter() - started:.2f} s (exit code {code})")
            sys.stdout.flush()
            return code
    except BrokenPipeError:
        _stdout_to_devnull()
        return EXIT_BROKEN_PIPE
    except StickslipError as exc:
        from .._sweep.tasks import SweepInterrupted

        if isinstance(exc, SweepInterrupted):  # Ctrl-C in a sweep a command runs without a
            # journal (design, compare, move, reproduce; sweep and montecarlo keep theirs)
            print(f"{prog}: interrupted; nothing was written", file=sys.stderr)
            return 130
        print(f"{prog}: error: {common.stdin_message(str(exc))}", file=sys.stderr)
        return 2
    except Terminated:
        print("stickslip: terminated; nothing was written", file=sys.stderr)
        return 143
    except KeyboardInterrupt:
        print("stickslip: interrupted; nothing was written", file=sys.stderr)
        return 130


def console() -> None:
    """The ``stickslip`` script and ``python -m stickslip``: :func:`main`, then the exit
    without the interpreter's teardown.

    Everything is written and closed when :func:`main` returns (outputs are staged and
    renamed, pools shut down); what is left is the teardown of every module (numba, scipy,
    matplotlib), a noticeable part of a short command (``benchmarks/bench_grid.py``). The
    streams are flushed and the ``atexit`` functions run (multiprocessing's, Dask's) before
    the process ends.
    """
    code = main()
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _stdout_to_devnull()
        code = EXIT_BROKEN_PIPE
    with contextlib.suppress(OSError, ValueError):
        sys.stderr.flush()
    import atexit

    run_exit_functions = getattr(atexit, "_run_exitfuncs", None)
    if run_exit_functions is None:  # another interpreter: the usual exit
        sys.exit(code)
    run_exit_functions()
    os._exit(code)


if __name__ == "__main__":  # pragma: no cover
    console()

__all__ = [
    "COMMANDS",
    "Terminated",
    "build_parser",
    "console",
    "main",
    "sigterm_as_exception",
]
