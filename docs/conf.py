"""Sphinx configuration of the micromacro documentation (``make docs``)."""

import os
import re
import sys
from pathlib import Path

import micromacro

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

HERE = Path(__file__).parent

project = "micromacro"
author = "micromacro contributors"
copyright = "micromacro contributors, MIT licence"
release = micromacro.__version__
version = release

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_parser",
    "sphinx_gallery.gen_gallery",
]

source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "_generated", "**/README.md"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3

# API reference: autosummary pages of the public API, numpydoc docstrings
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "inherited-members": False}
autodoc_typehints = "none"
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
# numpydoc's validator on the public API (issue 29; docs/public_api.py lists it from the
# ``__all__`` of every package): a docstring at all (GL08), a summary line (SS01-SS03,
# SS05), every parameter documented (PR01) and none unknown (PR02), no unknown section
# (GL06), the sections in order (GL07), an Examples section (EX01). A violation is a
# warning, an error under ``-W`` (``make docs``). Every other docstring (module members
# shown on a module page, properties) is excluded: the expression below matches every
# name but the public ones. tests/test_api_docs.py checks the same and more.
sys.path.insert(0, str(HERE))
from public_api import public_objects  # noqa: E402

VALIDATED = sorted(
    {name for p in public_objects() if p.kind != "property" for name in p.names}
)
numpydoc_validation_checks = {
    "GL06", "GL07", "GL08", "SS01", "SS02", "SS03", "SS05", "PR01", "PR02", "EX01",
}  # fmt: skip
numpydoc_validation_exclude = {r"^(?!(?:" + "|".join(re.escape(n) for n in VALIDATED) + r")$)"}
numpydoc_xref_param_type = False
nitpicky = False

# executed examples: a failing example fails the build
sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "remove_config_comments": True,
    "download_all_examples": False,
    "within_subsection_order": "FileNameSortKey",
    "matplotlib_animations": False,
}

html_theme = "pydata_sphinx_theme"
html_title = f"micromacro {release}"
html_theme_options = {
    "navigation_with_keys": False,
    "show_toc_level": 2,
    "header_links_before_dropdown": 8,
}
html_static_path: list[str] = []
html_show_sourcelink = False


# --- tables generated from the code -------------------------------------------------------


def _pack_options_table(app) -> None:
    """``_generated/pack-options.md``: the fields of PackOptions with defaults and comments."""
    from sphinx.pycode import ModuleAnalyzer

    from micromacro.generate.options import PackOptions

    notes = ModuleAnalyzer.for_module("micromacro.generate.options").find_attr_docs()
    rows = ["| option | default | meaning |", "| --- | --- | --- |"]
    for name, field in PackOptions.model_fields.items():
        note = " ".join(notes.get(("PackOptions", name), [])).strip()
        note = note.replace("|", "\\|") or "see {class}`~micromacro.generate.options.PackOptions`"
        rows.append(f"| `{name}` | `{field.default!r}` | {note} |")
    out = HERE / "_generated" / "pack-options.md"
    out.parent.mkdir(exist_ok=True)
    text = "\n".join(rows) + "\n"
    if not out.exists() or out.read_text() != text:
        out.write_text(text)


def setup(app):
    app.connect("builder-inited", _pack_options_table)
