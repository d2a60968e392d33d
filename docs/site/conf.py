"""Sphinx configuration of the flexmodes documentation site.

Build (what CI runs; warnings are errors, no network)::

    python -m sphinx -W --keep-going -j 2 -b html docs/site build/site

The API reference is generated recursively from the docstrings (autosummary into
``api/_generated/``, which is not committed), so modules added or moved appear without edits
here. The format documents of ``docs/`` are included as pages, not copied.
"""

from __future__ import annotations

import os
import sys
import types
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
# the site documents the checkout it sits in, also when flexmodes is installed elsewhere
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).parent / "_ext"))
# the tutorials' figures and any import of matplotlib during autodoc need no display
os.environ.setdefault("MPLBACKEND", "Agg")

project = "flexmodes"
author = "the flexmodes developers"
copyright = "the flexmodes developers"
release = version = __import__("flexmodes").__version__

extensions = [
    "plain_docstrings",
    "myst_parser",
    "numpydoc_cache",  # numpydoc itself, faster (docs/site/_ext/numpydoc_cache.py)
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
]

root_doc = "index"
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
templates_path = ["_templates"]
exclude_patterns = ["_build"]

# MyST: heading anchors so that "#section" links of the included Markdown documents resolve
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence", "deflist"]

# autodoc/autosummary: one page per module, each object documented once, where it is defined
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "ignore-module-all": True, "member-order": "bysource"}
autodoc_typehints = "none"  # numpydoc's Parameters sections state types and shapes

# autosummary imports every module of a package, private ones too; ``python -m flexmodes``
# runs the command line when imported, so a placeholder stands in for it (the command line
# is documented by flexmodes.cli)
for _package in ("flexmodes", "analytic", "fem", "validation"):
    sys.modules.setdefault(f"{_package}.__main__", types.ModuleType(f"{_package}.__main__"))

# numpydoc: class member tables would need their own stub pages; the members are documented
# on the class itself
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "furo"
html_title = f"flexmodes {release}"
html_static_path: list[str] = []
html_show_sourcelink = False
html_copy_source = False  # the sources are in the repository
