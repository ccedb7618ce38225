"""Sphinx configuration of conmech's documentation (``sphinx-build -W -b html docs docs/_build/html``)."""

import os
import sys

sys.path.insert(0, os.path.abspath("../src"))

project = "conmech"
author = "conmech developers"
copyright = "2026, conmech developers"  # noqa: A001
from conmech import __version__ as release  # noqa: E402

version = release
extensions = ["sphinx.ext.autodoc", "sphinx.ext.mathjax", "sphinx.ext.viewcode", "numpydoc", "myst_parser"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "replays/table.md", "sweeps/*/summary.md", "make_replays.py", "make_figures.py",
                    "tutorials/*.py", "tutorials/*.toml"]
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_mock_imports = []
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
numpydoc_xref_param_type = False
html_theme = "alabaster"
html_static_path = []
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]
