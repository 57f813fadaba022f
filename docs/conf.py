"""Sphinx configuration of spheremap's documentation site.

Build it with ``python -m sphinx -W --keep-going -b html docs docs/_build/html``
(``scripts/docs.sh`` does that and checks the result). Everything the pages
load is served from the built site: MathJax comes from the
sphinx-mathjax-offline package, the theme bundles its own fonts and scripts.
"""

from __future__ import annotations

import sys
from pathlib import Path

import spheremap

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

project = "spheremap"
author = "the spheremap developers"
copyright = "the spheremap developers"
# One version, defined in Cargo.toml; the installed package reports it.
release = spheremap.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
    "sphinx-mathjax-offline",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5", "make_*.py"]
root_doc = "index"

# MyST: $...$ and $$...$$ math, as GitHub renders it in the same files.
myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3
suppress_warnings = ["myst.header"]

autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": True,
    "remove_config_comments": True,
    "within_subsection_order": "_gallery_order.ReadingOrder",
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "show_memory": False,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "min_reported_time": 1000,
    "capture_repr": ("_repr_html_",),  # not the reprs of matplotlib calls
    "promote_jupyter_magic": False,
    # The timing table's page loads jQuery and DataTables from a CDN.
    "write_computation_times": False,
}

html_theme = "pydata_sphinx_theme"
html_title = f"spheremap {release}"
html_static_path = ["_static"]
# The built-in scene at 64x64, rendered by spheremap (a page without an icon
# makes the browser ask for /favicon.ico, which is not there).
html_favicon = "_static/favicon.png"
# A mode set here, so that the theme's script has one on a first visit.
html_context = {"default_mode": "light"}
html_theme_options = {
    "navigation_with_keys": False,
    "show_prev_next": True,
    # No icons or analytics fetched from elsewhere.
    "icon_links": [],
    "use_edit_page_button": False,
}
html_show_sourcelink = False
html_copy_source = False
html_last_updated_fmt = None
# Pages outside a section have no section navigation to show.
html_sidebars = {page: [] for page in ("index", "getting-started", "accuracy", "rendering", "refinement", "speed",
                                        "changelog")}

# Offline: the build reaches no intersphinx inventory.
intersphinx_mapping: dict[str, tuple[str, None]] = {}
nitpicky = False



def setup(app):
    # The API pages are written when a build starts, not when this file is
    # read (tests read it for the version).
    import _api

    _api.generate()
