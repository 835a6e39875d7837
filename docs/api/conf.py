"""Sphinx configuration of the API reference: every module's numpydoc docstrings (docs/api/).

Build it with ``python -m sphinx -W --keep-going -b html docs/api docs/api/_build`` (the ``docs``
extra: ``pip install -e '.[docs]'``); ``.ci/run`` builds it so, warnings as errors.
"""

from importlib import metadata

project = "omm_coreshell"
author = "omm_coreshell contributors"
release = metadata.version("omm_coreshell")
version = release

extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc"]

# One page per module, generated at build time from the package itself (autosummary, recursive):
# nothing here lists the modules, so a module added or split is in the reference at once.
autosummary_generate = True
autosummary_imported_members = False
templates_path = ["_templates"]
# the compiled plugin's files beside model/ (SWIG's wrapper, the library, the build record): made by
# the build, documented through omm_coreshell.model.plugin
autosummary_context = {"generated_modules": ["libShellForce", "shellforce", "shellforce_build"]}
exclude_patterns = ["_build"]

autodoc_default_options = {"members": True, "member-order": "bysource", "ignore-module-all": True}
autodoc_typehints = "none"  # numpydoc's Parameters sections already give the types
# numpydoc: the docstrings' sections; class members are listed by autodoc, not numpydoc's tables
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

html_theme = "alabaster"
html_static_path = []


def _literal_bars(app, what, name, obj, options, lines):
    """The docstrings write |x| for a magnitude, which reST reads as a substitution: keep the bars
    literal outside ``inline literals``."""
    for k, line in enumerate(lines):
        parts = line.split("``")
        parts[::2] = [p.replace("|", "\\|") for p in parts[::2]]
        lines[k] = "``".join(parts)


def _only_the_package(app, what, name, obj, skip, options):
    """Leave out what a module imported from elsewhere (scipy's cKDTree in energy_map, say)."""
    module = getattr(obj, "__module__", None)
    if what == "module" and isinstance(module, str) and not module.startswith("omm_coreshell"):
        return True
    return None


def setup(app):
    # before numpydoc's own handler (priority 500), on the docstring as written
    app.connect("autodoc-process-docstring", _literal_bars, priority=100)
    app.connect("autodoc-skip-member", _only_the_package)
