"""Sphinx directives that read stickslip itself, so the pages cannot drift from the code.

``.. stickslip-api:: TOPIC``
    The public names of ``stickslip.__all__`` whose implementation lives in the topic's private
    modules: a summary table, then each documented by autodoc (numpydoc docstrings). Every name
    of ``__all__`` belongs to exactly one topic; one that belongs to none is a build warning
    (an error under ``-W``), so a new public name cannot be left out of the reference.

``.. stickslip-cli::``
    ``stickslip --help`` and every command's ``--help`` as the parser prints them.

``.. stickslip-methods::``
    The feedforward family from its registry: each method's name, class, what it does and what
    it declares it needs (derivatives, minimum phase, rest before/after a finite move, hold),
    evaluated on the paper's model.
"""

from __future__ import annotations

import argparse
import inspect
import os
import re
from typing import Any

from docutils import nodes
from docutils.statemachine import StringList
from sphinx.application import Sphinx
from sphinx.pycode import ModuleAnalyzer
from sphinx.util import logging
from sphinx.util.docutils import SphinxDirective
from sphinx.util.nodes import nested_parse_with_titles

import stickslip

__all__ = ["TOPICS", "escape_bars", "escape_text", "names_by_topic", "setup", "unassigned_names"]

logger = logging.getLogger(__name__)

#: Topic slug -> (title, module prefixes of ``stickslip._EXPORTS``), in the pipeline's order.
TOPICS: dict[str, tuple[str, tuple[str, ...]]] = {
    "models": ("Models and model files", ("._model.",)),
    "waveforms": ("Driving waveforms and trajectories", ("._waveform.",)),
    "feedforward": ("Feedforward methods", ("._feedforward.",)),
    "actuator": ("Actuator simulation", ("._actuator.",)),
    "device": ("Friction and the device", ("._device.",)),
    "motor": ("The motor: drives, tips, speed, device files", ("._motor.",)),
    "output": ("Output to a DAC or generator", ("._output.",)),
    "identification": ("Identification", ("._identify.",)),
    "studies": ("Sweeps, calibration, design, comparisons", ("._sweep.", "._studies.")),
    "control": ("Iterative control and closed-loop positioning", ("._control.",)),
    "report": ("The paper's reproduction", ("._report.",)),
    "errors": ("Errors and warnings", ("._errors",)),
}


def _topic_of(module: str) -> str | None:
    for slug, (_, prefixes) in TOPICS.items():
        if any(module.startswith(p) or module == p.rstrip(".") for p in prefixes):
            return slug
    return None


def _source_order(name: str) -> tuple[str, int]:
    """(module, line of the definition): a page lists its names as the modules define them."""
    module = stickslip._EXPORTS.get(name, "")
    try:
        line = inspect.getsourcelines(getattr(stickslip, name))[1]
    except (TypeError, OSError):
        line = 0  # a constant
    return module, line


def names_by_topic() -> dict[str, list[str]]:
    """The names of ``stickslip.__all__`` by topic, module by module in definition order."""
    out: dict[str, list[str]] = {slug: [] for slug in TOPICS}
    for name in sorted(stickslip.__all__, key=_source_order):
        slug = _topic_of(stickslip._EXPORTS.get(name, ""))
        if slug is not None:
            out[slug].append(name)
    return out


def unassigned_names() -> list[str]:
    """Public names that no topic takes (should be none)."""
    return [n for n in stickslip.__all__ if _topic_of(stickslip._EXPORTS.get(n, "")) is None]


def _first_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    line = doc.strip().split("\n\n")[0].replace("\n", " ").strip()
    out = [line]
    escape_bars(out)
    return out[0] or "(no summary)"


def _data_doc(name: str) -> list[str]:
    """The ``#:`` comment above a public constant in its private module."""
    module = stickslip._EXPORTS[name].lstrip(".")
    docs = ModuleAnalyzer.for_module(f"stickslip.{module}").find_attr_docs()
    lines = list(docs.get(("", name), []))
    return [ln for ln in lines if ln.strip()] or ["(no summary)"]


_LITERAL = re.compile(r"(``.+?``|:[a-z:]+:`[^`]+`|`[^`]+`_?)")


def escape_bars(lines: list[str]) -> None:
    """Docstrings are written for ``help()``, where ``|G(j w)|`` reads as a magnitude: escape a
    ``|`` outside literals and roles so that reST does not take it for a substitution."""
    for i, line in enumerate(lines):
        if "|" not in line or line.lstrip().startswith(("+-", "+=")):  # a grid table
            continue
        parts = _LITERAL.split(line)
        lines[i] = "".join(
            part if k % 2 else part.replace("|", "\\|") for k, part in enumerate(parts)
        )


def _escape_docstring(
    app: Sphinx, what: str, name: str, obj: Any, options: Any, lines: list[str]
) -> None:
    escape_bars(lines)


def _kind(obj: Any) -> str:
    if inspect.isclass(obj):
        return "exception" if issubclass(obj, BaseException) else "class"
    if callable(obj):
        return "function"
    return "data"


class ApiDirective(SphinxDirective):
    """``.. stickslip-api:: TOPIC``: the topic's public names, summarized and documented."""

    required_arguments = 1

    def run(self) -> list[nodes.Node]:
        slug = self.arguments[0]
        if slug not in TOPICS:
            raise self.error(f"unknown topic {slug!r}; one of {', '.join(TOPICS)}")
        names = names_by_topic()[slug]
        lines = [".. list-table::", "   :widths: 30 70", ""]
        for name in names:
            obj = getattr(stickslip, name)
            summary = _data_doc(name)[0] if _kind(obj) == "data" else _first_line(obj)
            lines += [f"   * - :py:obj:`~stickslip.{name}`", f"     - {summary}"]
        lines.append("")
        for name in names:
            obj = getattr(stickslip, name)
            kind = _kind(obj)
            if kind == "data":
                lines += [f".. py:data:: stickslip.{name}", f"   :value: {obj!r}", ""]
                lines += ["   " + line for line in _data_doc(name)] + [""]
                continue
            directive = {
                "class": "autoclass",
                "exception": "autoexception",
                "function": "autofunction",
                "data": "autodata",
            }[kind]
            lines.append(f".. {directive}:: stickslip.{name}")
            if kind in ("class", "exception"):
                lines.append("   :members:")
            if kind == "data":
                lines.append("   :no-value:")
            lines.append("")
        node = nodes.section()
        node.document = self.state.document
        self.state.nested_parse(StringList(lines, source=f"<stickslip-api {slug}>"), 0, node)
        return node.children


class MethodsDirective(SphinxDirective):
    """``.. stickslip-methods::``: the feedforward registry as a table."""

    def run(self) -> list[nodes.Node]:
        from stickslip._feedforward.registry import METHOD_ENTRIES, method_for

        model = stickslip.paper_model()
        nmp = stickslip.ActuatorModel.from_zpk(
            [0.5], [-1.0, -2.0, -3.0], 3.0, s_unit="rad/ms", name="NMP example"
        )
        lines = [
            ".. list-table::",
            "   :header-rows: 1",
            "   :widths: 11 16 27 8 8 15 15 7",
            "",
            "   * - name",
            "     - class",
            "     - what",
            "     - derivatives (paper model)",
            "     - minimum phase only",
            "     - rest before / after a finite move, paper model",
            "     - rest before / after, zero at +0.5 rad/ms",
            "     - hold",
        ]

        def rest(method: Any, m: Any) -> str:
            r = method.finite_move_rest(m)
            return f"{r.before_s * 1e3:.3g} / {r.after_s * 1e3:.3g} ms"

        for entry in METHOD_ENTRIES:
            cls = entry.load()
            options = {}
            if not entry.standalone:
                options = {"band_hz": (10.0, 1000.0)}  # band-limited needs a band
            method = method_for(entry.name, model, options)
            public = hasattr(stickslip, cls.__name__)
            cls_text = f":py:class:`~stickslip.{cls.__name__}`" if public else f"``{cls.__name__}``"
            flags = ", ".join(o.flag for o in entry.options)
            what = entry.summary.replace("|", "\\|") + (f" (``{flags}``)" if flags else "")
            if cls.minimum_phase_only:
                nmp_rest = "refused"
            else:
                nmp_rest = rest(method_for(entry.name, nmp, options), nmp)
            lines += [
                f"   * - ``{entry.name}``",
                f"     - {cls_text}",
                f"     - {what}",
                f"     - {method.derivatives_needed(model)}",
                f"     - {'yes' if cls.minimum_phase_only else 'no'}",
                f"     - {rest(method, model)}",
                f"     - {nmp_rest}",
                f"     - ``{method.hold}``",
            ]
        lines.append("")
        node = nodes.section()
        node.document = self.state.document
        self.state.nested_parse(StringList(lines, source="<stickslip-methods>"), 0, node)
        return node.children


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return dict(action.choices)
    return {}


class CliDirective(SphinxDirective):
    """``.. stickslip-cli::``: ``stickslip --help`` and each command's ``--help``, as printed
    (read from the parser when the site is built, 100 columns wide)."""

    def run(self) -> list[nodes.Node]:
        from stickslip._cli.main import COMMANDS, build_parser

        old = os.environ.get("COLUMNS")
        os.environ["COLUMNS"] = "100"
        try:
            parser = build_parser()
            commands = _subparsers(parser)
            lines = ["::", ""] + ["   " + ln for ln in parser.format_help().splitlines()] + [""]
            for name in COMMANDS:
                sub = commands[name]
                title = f"stickslip {name}"
                lines += [title, "-" * len(title), ""]
                if sub.description:
                    lines += [escape_text(sub.description), ""]
                lines += ["::", ""] + ["   " + ln for ln in sub.format_help().splitlines()]
                lines.append("")
        finally:
            if old is None:
                os.environ.pop("COLUMNS", None)
            else:
                os.environ["COLUMNS"] = old
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, StringList(lines, source="<stickslip-cli>"), node)
        return node.children


def escape_text(text: str) -> str:
    """Plain text as reST (no markup)."""
    return re.sub(r"([\\`*_|])", r"\\\1", " ".join(text.split()))


def _check_coverage(app: Sphinx) -> None:
    missing = unassigned_names()
    if missing:
        logger.warning(
            "public names in no API topic (add their module to TOPICS in docs/_ext/"
            f"stickslip_docs.py): {', '.join(missing)}"
        )


def setup(app: Sphinx) -> dict[str, Any]:
    app.add_directive("stickslip-api", ApiDirective)
    app.add_directive("stickslip-methods", MethodsDirective)
    app.add_directive("stickslip-cli", CliDirective)
    app.connect("autodoc-process-docstring", _escape_docstring)
    app.connect("builder-inited", _check_coverage)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
