"""The ``stickslip`` command line."""

from __future__ import annotations

__all__ = ["console"]


def console() -> None:
    """The ``stickslip`` script and ``python -m stickslip``.

    Ctrl-C while the command-line modules load (a fraction of a second) ends the process with the
    same one line and exit code 130 as Ctrl-C during a command, not with a traceback; then
    :func:`stickslip._cli.main.console` runs the command.
    """
    import os
    import signal
    import sys

    def interrupted(signum: int, frame: object) -> None:
        sys.stderr.write("stickslip: interrupted; nothing was written\n")
        sys.stderr.flush()
        os._exit(130)

    previous = signal.signal(signal.SIGINT, interrupted)
    from .main import console as run

    signal.signal(signal.SIGINT, previous)
    run()
