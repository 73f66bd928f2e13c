"""Sphinx configuration of the her-cosim documentation site (``make docs`` -> build/docs/html).

The user guide is the Markdown pages of docs/ (MyST); the FMU reference is generated from the built
FMUs' modelDescription.xml and the API reference from the docstrings (autosummary, numpydoc) when
the build starts (:mod:`tools.docs_generate`, into docs/_generated/, not committed).
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tools"))

import docs_generate  # noqa: E402

docs_generate.generate()  # before html_extra_path is checked

project = "her-cosim"
author = "her-cosim maintainers"
copyright = "her-cosim maintainers"
extensions = [
    "myst_parser",
    "numpydoc",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "conf.py"]
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]
autosummary_generate = True
# Each function and class on the page of the module that defines it (not again where a package
# re-exports it).
autodoc_default_options = {"members": True, "ignore-module-all": True}
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
html_theme = "alabaster"
html_title = "her-cosim"
html_static_path: list[str] = []
html_extra_path = [str(docs_generate.EXTRA)]


# Ambiguous short names in signatures (a class its package re-exports): Sphinx links one.
suppress_warnings = ["ref.python"]


def setup(app):
    # before numpydoc (priority 500): |x| in docstrings is an absolute value, not a substitution
    app.connect("autodoc-process-docstring", docs_generate.escape_bars, priority=100)
