"""Sphinx configuration of the symquad documentation site (docs/).

Build (strict: a warning fails, as in CI's .ci/run):

    sphinx-build -W --keep-going docs docs/_build/html
"""
from __future__ import annotations

import symquad

project = "symquad"
author = "the symquad developers"
copyright = "2026, the symquad developers"
release = version = symquad.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc"]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]

myst_heading_anchors = 3                 # `#section-title` links within and between pages
myst_enable_extensions = ["colon_fence"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}

html_theme = "furo"
html_title = f"symquad {release}"


def _literal_bars(app, what, name, obj, options, lines):
    """The docstrings are written for ``help()`` with the math notation of the thesis: ``|x|``
    is an absolute value, never an RST substitution.  Escape each bar outside ``literals``
    (no docstring of the package uses an RST grid table)."""
    for i, line in enumerate(lines):
        parts = line.split("``")
        lines[i] = "``".join(p.replace("|", "\\|") if k % 2 == 0 else p for k, p in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", _literal_bars)
