"""Sphinx configuration of the VDR-TCA Explorer documentation site (MyST Markdown, myst-nb).

Build it with ``scripts/build-docs.sh`` (the gallery's notebooks at full size) or, quickly,
``VDR_DOCS_QUICK=1 sphinx-build -W --keep-going -b html docs OUT`` (tiny sizes; what
``tests/docs_tests/test_site.py`` runs). The command line's reference and one page per model are
generated at build time from ``engine.cli`` and ``engine.models.registry.MODELS``
(``docs/_ext/vdr_docs.py``), so they cannot drift from the code.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE / "_ext"))
sys.path.insert(0, str(ROOT))  # the package of this checkout, installed or not
# The notebooks' kernels are other processes: they find the checkout the same way.
os.environ["PYTHONPATH"] = os.pathsep.join([str(ROOT), *filter(None, [os.environ.get("PYTHONPATH")])])
os.environ.setdefault("QT_QPA_PLATFORM", "offscreen")  # result.plot() draws with Qt, without a window
os.environ.setdefault("TQDM_DISABLE", "1")  # built unattended: no progress bars in the pages (tqdm's own switch)

import engine  # noqa: E402

project = "VDR-TCA Explorer"
author = "the VDR-TCA Explorer developers"
copyright = "2026, " + author
release = version = engine.__version__

extensions = [
    "myst_nb",  # Markdown pages (MyST) and the gallery's notebooks, executed at build time
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",  # the docstrings are numpydoc style
    "sphinx.ext.mathjax",
    "vdr_docs",  # the generated pages: the command line, one page per model
]

exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**/.ipynb_checkpoints", "README.md"]

# MyST: GitHub's heading anchors, so that links like conventions.md#randomness work here as on a
# forge; dollar math; tables, definition lists.
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath", "deflist", "colon_fence", "attrs_inline"]

# The gallery's notebooks are MyST Markdown (text, no stored outputs), executed on every build;
# a cell that raises fails the build.
nb_execution_mode = "force"
nb_execution_timeout = int(os.environ.get("VDR_DOCS_TIMEOUT", "1800"))
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
napoleon_numpy_docstring = True
napoleon_google_docstring = False
napoleon_use_rtype = False
napoleon_use_ivar = True  # "Attributes" as fields: no second description of a dataclass field

html_theme = "pydata_sphinx_theme"
html_title = f"VDR-TCA Explorer {release}"
html_logo = str(ROOT / "resources" / "icons" / "vdr-tca-explorer-128.png")
html_favicon = str(ROOT / "resources" / "icons" / "vdr-tca-explorer-64.png")
html_theme_options = {
    "logo": {"text": "VDR-TCA Explorer"},
    "navigation_depth": 3,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_center": ["sphinx-version"],
}
html_show_sourcelink = False
