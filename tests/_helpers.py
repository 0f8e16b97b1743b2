"""Shared test helpers (importable: pytest puts tests/ on sys.path)."""

from __future__ import annotations

from typing import Any

from stickslip._cli.main import main


def run(args: list[str], capsys: Any) -> tuple[int, str, str]:
    """Run the CLI in-process: (exit code, stdout, stderr)."""
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err
