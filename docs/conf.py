"""Sphinx configuration of the stickslip documentation (built by ``make docs``)."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import stickslip

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "_ext"))

project = "stickslip"
author = "the stickslip developers"
copyright = "the stickslip developers"
version = release = stickslip.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",  # MathJax shipped into _static: the pages read without a network
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "stickslip_docs",
]

exclude_patterns = ["_build", "tutorials/README.rst", "**/sg_execution_times.rst"]
templates_path: list[str] = []
root_doc = "index"
default_role = "py:obj"
nitpicky = False

# API reference: autodoc + numpydoc; signatures wrap one parameter a line when long.
autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "undoc-members": False}
python_maximum_signature_line_length = 88
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
numpydoc_validation_checks: set[str] = set()

# Tutorials: plain Python scripts, executed at build time, their figures rendered.
sphinx_gallery_conf = {
    "examples_dirs": ["tutorials"],
    "gallery_dirs": ["generated/tutorials"],
    "filename_pattern": r"/plot_",
    "plot_gallery": "False" if os.environ.get("STICKSLIP_DOCS_NO_RUN") else "True",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "matplotlib_animations": False,
    "image_scrapers": ("matplotlib",),
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "write_computation_times": False,
}

html_theme = "pydata_sphinx_theme"
html_title = f"stickslip {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": [],
}
html_static_path: list[str] = []
html_show_sourcelink = False
