"""Build the documentation site into ``docs/_build/html`` (``make docs``).

The sources are copied to ``docs/_build/src`` first and built from there, so that nothing the
build makes (the executed tutorials' pages, their figures, Sphinx's caches) lands in the source
tree. Warnings are errors (``-W --keep-going``: every warning is listed, then the build fails).

    python docs/build.py            # the site, tutorials executed
    python docs/build.py --no-run   # without executing the tutorials (a quick look at the text)
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import time
from pathlib import Path

DOCS = Path(__file__).resolve().parent
BUILD = DOCS / "_build"
STAGE = BUILD / "src"
HTML = BUILD / "html"

__all__ = ["main"]


def stage_sources() -> Path:
    """A fresh copy of ``docs/`` (without ``_build`` and caches) in ``docs/_build/src``."""
    if STAGE.exists():
        shutil.rmtree(STAGE)
    shutil.copytree(
        DOCS,
        STAGE,
        ignore=shutil.ignore_patterns("_build", "__pycache__", "*.pyc", ".ipynb_checkpoints"),
    )
    return STAGE


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--no-run", action="store_true", help="do not execute the tutorials")
    args = p.parse_args(argv)
    from sphinx.cmd.build import build_main

    os.environ.setdefault("MPLBACKEND", "Agg")
    if args.no_run:
        os.environ["STICKSLIP_DOCS_NO_RUN"] = "1"
    start = time.perf_counter()
    src = stage_sources()
    if HTML.exists():
        shutil.rmtree(HTML)
    code = build_main(
        [
            "-W",
            "--keep-going",
            "-q",
            "-b",
            "html",
            "-d",
            str(BUILD / "doctrees"),
            str(src),
            str(HTML),
        ]
    )
    elapsed = time.perf_counter() - start
    if code == 0:
        print(f"docs: built {HTML / 'index.html'} in {elapsed:.0f} s")
    else:
        print(f"docs: the build failed (exit {code}) after {elapsed:.0f} s", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
