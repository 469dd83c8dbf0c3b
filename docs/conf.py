"""Sphinx configuration of the exactmap documentation site (MyST Markdown, the Furo theme).

Build it from the repository's root with ``sphinx-build -W -b html docs docs/_build/html``.
"""

from __future__ import annotations

import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path.insert(0, str(ROOT))  # the packages of this checkout, whatever is installed
sys.path.insert(0, str(DOCS / "_ext"))

project = "exactmap"
author = "exactmap developers"
copyright = "exactmap developers, MIT licence"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "exactmap_docs",  # docs/_ext/exactmap_docs.py: the pages generated from the registry and EnvConfig
]

source_suffix = {".md": "markdown"}
root_doc = "index"
# docs/results, docs/logs and docs/paper hold the generated reports (included or linked, not pages).
# _generated/fragments holds the generated tables that pages include.
exclude_patterns = ["_build", "results", "logs", "paper", "examples", "sweeps", "_generated/fragments"]

myst_enable_extensions = ["colon_fence", "deflist"]
myst_heading_anchors = 3

autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "description"
autodoc_preserve_defaults = True

html_theme = "furo"
html_title = "exactmap"
html_static_path = ["_static"]
html_css_files = ["exactmap.css"]  # wider pages for the wide examples and tables
