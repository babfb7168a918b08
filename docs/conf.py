"""Sphinx configuration of the sqpglide documentation site.

Build it with ``python -m sphinx -W -b html docs docs/_build/html`` (warnings are errors).  The
pages are MyST markdown; the notebooks (percent-format scripts in ``notebooks/``) are executed
at build time by myst-nb, in the fast mode the tests use (``SQPGLIDE_FAST=1``), so every figure
on the site comes from the code as it is.
"""
import os

os.environ.setdefault("SQPGLIDE_FAST", "1")

project = "sqpglide"
author = "the sqpglide developers"
copyright = "2026, the sqpglide developers"

extensions = [
    "myst_nb",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "sphinx-mathjax-offline",      # MathJax served from the site itself: it renders without a network
]

# the notebooks are jupytext percent-format scripts
nb_custom_formats = {".py": ["jupytext.reads", {"fmt": "py:percent"}]}
nb_execution_mode = "force"
nb_execution_timeout = 600
nb_execution_raise_on_error = True
nb_execution_in_temp = True
nb_merge_streams = True

myst_enable_extensions = ["dollarmath", "amsmath"]
myst_heading_anchors = 3

exclude_patterns = ["_build", "conf.py", "**/.ipynb_checkpoints", "**/nb_out", "**/results"]

autodoc_member_order = "bysource"
autodoc_typehints = "none"
autodoc_default_options = {"members": True, "undoc-members": False}
napoleon_numpy_docstring = True
napoleon_google_docstring = False
# the settings tables of minimize, solve_cvp and solve_collocation (generated from their classes)
napoleon_custom_sections = ["Options", "Settings"]
# Attributes as a field list: autodoc documents a dataclass's fields too, and two descriptions of
# one attribute would collide
napoleon_use_ivar = True

html_theme = "pydata_sphinx_theme"
html_context = {"default_mode": "light"}
html_static_path = ["_static"]
html_favicon = "_static/favicon.png"
html_title = "sqpglide"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}
suppress_warnings = ["myst.header"]
