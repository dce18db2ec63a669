"""Sphinx configuration of the torchrl-goexplore documentation."""

from __future__ import annotations

import inspect

from sphinx.util.inspect import stringify_signature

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

# -- napoleon (Google style docstrings) ---------------------------------------------------
napoleon_google_docstring = True
napoleon_numpy_docstring = False
napoleon_include_init_with_doc = False
napoleon_use_rtype = False

# -- general ------------------------------------------------------------------------------
templates_path: list[str] = []
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store"]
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


# -- cross-references to re-exported names -------------------------------------------------
# Docstrings refer to objects through the packages that re-export them
# (``torchrl_goexplore.envs.BatchedGymEnv``) or by bare name (``DownscaleCells``), while the
# API page describes each object once, under its defining module. Resolve such references
# to that description. Only references that Sphinx could not resolve reach this handler,
# and a target that matches no object, or several, stays unresolved.
_PACKAGE = "torchrl_goexplore"


def _resolve_reexport(app, env, node, contnode):
    if node.get("refdomain") != "py":
        return None
    target = node.get("reftarget", "")
    domain = env.get_domain("py")
    last = target.rsplit(".", 1)[-1]
    if target.startswith(_PACKAGE + "."):
        # package.Name -> package.module.Name (one module level deeper, same name)
        prefix = target.rsplit(".", 1)[0] + "."
        depth = target.count(".") + 1
        matches = [
            n
            for n in domain.objects
            if n.startswith(prefix) and n.endswith("." + last) and n.count(".") == depth
        ]
    elif "." not in target:
        # a bare name must name a module-level object of the package (not a member)
        matches = [
            n
            for n, obj in domain.objects.items()
            if n.startswith(_PACKAGE + ".")
            and n.endswith("." + last)
            and obj.objtype in ("class", "function", "data", "exception")
        ]
    else:
        return None
    if len(matches) != 1:
        return None
    return domain.resolve_xref(
        env, node["refdoc"], app.builder, node["reftype"], matches[0], node, contnode
    )


# -- signatures hidden by metaclasses -----------------------------------------------------
# TorchRL's ``EnvBase`` and tensordict's ``TensorDictModuleBase`` have metaclasses whose
# ``__call__(*args, **kwargs)`` autodoc reports as the class signature. For the package's
# classes, show the signature of their own ``__init__`` instead.
def _init_signature(app, what, name, obj, options, signature, return_annotation):
    if what != "class" or signature != "(*args, **kwargs)":
        return None
    init = obj.__dict__.get("__init__")
    if init is None or not getattr(obj, "__module__", "").startswith(_PACKAGE + "."):
        return None
    sig = inspect.signature(init)
    params = list(sig.parameters.values())[1:]  # drop self
    text = stringify_signature(sig.replace(parameters=params), show_annotation=False)
    return text, return_annotation


def setup(app):
    app.connect("autodoc-process-docstring", _fix_docstrings)
    app.connect("autodoc-process-signature", _init_signature)
    app.connect("missing-reference", _resolve_reexport)
