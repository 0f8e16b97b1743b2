"""``python -m stickslip``: the command line, as the ``stickslip`` script runs it."""

from ._cli import console

console()
