"""Sphinx configuration of the torchrl-goexplore documentation."""

from __future__ import annotations

import torchrl_goexplore

project = "torchrl-goexplore"
author = "torchrl-goexplore contributors"
copyright = "torchrl-goexplore contributors"
release = torchrl_goexplore.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.viewcode",
]

# -- autodoc ------------------------------------------------------------------------------
# The package is installed in the venv, so nothing is mocked. Modules are documented one by
# one in api.rst (not the packages that re-export them), so every object is described once.
autodoc_default_options = {
    "members": True,
    "undoc-members": False,
    "show-inheritance": True,
}
# Sphinx treats every *key* of autodoc_default_options as a flag given to the directive:
# ``"undoc-members": False`` would switch undocumented members ON (its ``bool_option``
# ignores the value). Drop the False entries so that they mean what they say; otherwise
# undocumented dataclass fields are listed next to the napoleon "Attributes:" entries of
# the same names (duplicate object descriptions).
autodoc_default_options = {k: v for k, v in autodoc_default_options.items() if v is not False}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_class_signature = "separated"

# -- napoleon (Google style docstrings) ---------------------------------------------------
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_include_init_with_doc = False
napoleon_use_rtype = False

# -- general ------------------------------------------------------------------------------
templates_path: list[str] = []
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "results.inc"]
root_doc = "index"
default_role = "code"

# -- HTML ---------------------------------------------------------------------------------
html_theme = "alabaster"
html_theme_options = {
    "description": "Go-Explore (First return, then explore) as TorchRL parts",
    "fixed_sidebar": True,
}
html_static_path: list[str] = []


# -- docstring work-arounds ---------------------------------------------------------------
# Known docstring problems in the package, patched here for rendering only (the package is
# not edited from the docs). Each entry: object name -> (text as written, text rendered).
#
# * torchrl_goexplore/cells/downscale.py, ``downscale_objective`` (line 99): the summary
#   line writes ``sqrt(|n - T| / T + 1)`` as plain text, and docutils reads ``|n - T|`` as
#   a substitution reference ("ERROR: Undefined substitution referenced: "n - T"").
#   Shown as inline code, as the module docstring already does. Once the docstring is fixed
#   the pattern no longer matches and this entry does nothing.
_DOCSTRING_FIXES = {
    "torchrl_goexplore.cells.downscale.downscale_objective": (
        "sqrt(|n - T| / T + 1)",
        "``sqrt(|n - T| / T + 1)``",
    ),
}


def _fix_docstrings(app, what, name, obj, options, lines):
    fix = _DOCSTRING_FIXES.get(name)
    if fix is None:
        return
    old, new = fix
    lines[:] = [line.replace(old, new) if "``" + old not in line else line for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", _fix_docstrings)
