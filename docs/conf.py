"""Sphinx configuration of the micromacro documentation (``make docs``)."""

import os
import re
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
# numpydoc's validator on the public API (``micromacro.__all__``, issue 29): a summary line
# (SS01-SS03, SS05), every parameter documented (PR01) and none unknown (PR02), no unknown
# section (GL06), the sections in order (GL07), an Examples section (EX01), a docstring
# at all (GL08); a violation is a warning, an error under ``-W``. The rest of the API
# (methods, module pages, private names) is not validated yet: the exclusion below
# matches every name but the top-level public ones. tests/test_api_docs.py checks the same.
PUBLIC_API = frozenset(n for n in micromacro.__all__ if n != "__version__")
numpydoc_validation_checks = {
    "GL06", "GL07", "GL08", "SS01", "SS02", "SS03", "SS05", "PR01", "PR02", "EX01",
}  # fmt: skip
numpydoc_validation_exclude = {r"^(?!micromacro\.(?:" + "|".join(sorted(PUBLIC_API)) + r")$)"}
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


# --- docstrings that are not valid reST --------------------------------------------------
# Some docstrings list fields as "name : text" paragraphs or write |x| for a norm, which
# reST reads as definition lists and substitutions. Rather than fail the build on them,
# the paragraph with the syntax error is shown verbatim (a literal block) and named in the
# build log; fix the docstring to get it formatted.

SYNTAX_ERRORS = (
    "Unexpected indentation",
    "ends without a blank line",
    "Undefined substitution",
    "start-string without end-string",
)
DIRECTIVE = re.compile(r"\s*\.\. [\w:-]+::")
SUBSTITUTION = re.compile(r'Undefined substitution referenced: "(.*)"')
ROLE = re.compile(r":[\w:.+-]+:`[^`]*`")


def _plain(lines: list[str]) -> str:
    """``lines`` without directives and roles (same line numbers), for plain docutils."""
    out, skip = [], None
    for s in lines:
        indent = len(s) - len(s.lstrip())
        if skip is not None and (not s.strip() or indent > skip):
            out.append("")
            continue
        skip = indent if DIRECTIVE.match(s) else None
        out.append("" if skip is not None else ROLE.sub("x", s))
    return "\n".join(out)


def _syntax_errors(lines: list[str]) -> tuple[list[int], set[str]]:
    """Lines (0-based) with reST syntax errors in ``lines``, and undefined |substitutions|."""
    from docutils.core import publish_doctree
    from docutils.nodes import system_message

    settings = {"report_level": 2, "halt_level": 5, "warning_stream": False}
    tree = publish_doctree(_plain(lines), settings_overrides=settings)
    bad, names = [], set()
    for msg in [*tree.findall(system_message), *tree.transform_messages]:
        text = msg.astext()
        if msg["level"] < 2 or not any(s in text for s in SYNTAX_ERRORS):
            continue
        if m := SUBSTITUTION.search(text):
            names.add(m.group(1))
        else:
            bad.append(max(int(msg.get("line") or 1) - 1, 0))
    return bad, names


def _block(lines: list[str], i: int) -> tuple[int, int]:
    """The blank-line delimited paragraph around line ``i``: (first, end)."""
    i = min(i, len(lines) - 1)
    start, end = i, i + 1
    while start > 0 and lines[start - 1].strip():
        start -= 1
    while end < len(lines) and lines[end].strip():
        end += 1
    return start, end


def _verbatim(lines: list[str], bad: list[int]) -> list[str]:
    """``lines`` with the paragraphs holding the lines ``bad`` as literal blocks."""
    spans = sorted({_block(lines, i) for i in bad})
    out, pos = [], 0
    for start, end in spans:
        if start < pos:
            continue
        indent = min(len(s) - len(s.lstrip()) for s in lines[start:end] if s.strip())
        out += lines[pos:start] + [" " * indent + "::", ""]
        out += ["    " + s for s in lines[start:end]] + [""]
        pos = end
    return out + lines[pos:]


def _check_docstring(app, what, name, obj, options, lines):
    from sphinx.util import logging

    for _ in range(5):
        bad, names = _syntax_errors(lines)
        if not bad and not names:
            return
        logging.getLogger(__name__).info("docstring not valid reST, adjusted: %s", name)
        for sub in names:  # |x| meant as a norm or absolute value, not a substitution
            lines[:] = [s.replace(f"|{sub}|", rf"\|{sub}\|") for s in lines]
        if bad:
            lines[:] = _verbatim(lines, bad)


# --- "name : description" parameter lines ------------------------------------------------
# Many docstrings write a parameter as "name : what it is" on one line, which numpydoc
# reads as a name and a *type*. Such lines become "name" + an indented description, a
# paragraph after the list that is no parameter starts a Notes section, and a function
# docstring that lists its own parameters without a header gets "Parameters".

LIST_SECTIONS = {"Parameters", "Other Parameters", "Attributes", "Returns", "Yields", "Raises"}
TYPE_WORDS = {
    "int", "float", "str", "bool", "dict", "list", "tuple", "set", "bytes", "complex",
    "array", "ndarray", "array_like", "array-like", "sequence", "iterable", "mapping",
    "callable", "object", "any", "path", "pathlike", "np.ndarray", "numpy.ndarray",
}  # fmt: skip
PARAM = re.compile(r"^([\w*][\w*.]*(?:\s*,\s*[\w*][\w*.]*)*)(?:\s+:\s*(.*))?$")


def _is_type(rest: str) -> bool:
    """Whether the text after "name :" is a type ("int, optional") or a description."""
    words = re.findall(r"[A-Za-z_][\w.-]*", rest)
    if not words or len(rest) > 50:
        return False
    if words[0].lower() in TYPE_WORDS:
        return True
    small = {"or", "of", "optional", "None", "default"}
    return words[0][0].isupper() and all(w in small or w[0].isupper() for w in words)


def _is_header(lines: list[str], i: int) -> bool:
    nxt = lines[i + 1].strip() if i + 1 < len(lines) else ""
    return bool(lines[i].strip()) and len(nxt) >= 3 and set(nxt) == {"-"}


def _split_params(lines: list[str], has_notes: bool) -> list[str]:
    """Rewrite the list sections of a raw numpydoc docstring (see above)."""
    out: list[str] = []
    section, blank = None, False
    for i, s in enumerate(lines):
        if _is_header(lines, i):
            section = s.strip()
        elif section in LIST_SECTIONS and s.strip() and not s[0].isspace():
            m = PARAM.match(s.strip())
            if blank and not m and not has_notes:
                out += ["Notes", "-----"]
                section, has_notes = "Notes", True
            elif m and m.group(2) and (section == "Raises" or not _is_type(m.group(2))):
                out += [m.group(1), "    " + m.group(2)]
                blank = False
                continue
        blank = not s.strip()
        out.append(s)
    return out


def _add_parameters_header(lines: list[str], obj) -> list[str]:
    """Put "Parameters" before the first paragraph that starts with one of obj's params."""
    import inspect

    if any(_is_header(lines, i) for i in range(len(lines))):
        return lines
    try:
        names = set(inspect.signature(obj).parameters)
    except (TypeError, ValueError):
        return lines
    for i in range(1, len(lines)):
        m = PARAM.match(lines[i].strip()) if not lines[i - 1].strip() else None
        if m and m.group(2) and set(re.split(r"\s*,\s*", m.group(1))) <= names:
            return lines[:i] + ["Parameters", "----------"] + lines[i:]
    return lines


def _numpydoc_params(app, what, name, obj, options, lines):
    if name.removeprefix("micromacro.") in PUBLIC_API:  # numpydoc form, validated as is
        return
    if what in ("function", "method"):
        lines[:] = _add_parameters_header(lines, obj)
    has_notes = any(_is_header(lines, i) and s.strip() == "Notes" for i, s in enumerate(lines))
    lines[:] = _split_params(lines, has_notes)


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
    app.connect("autodoc-process-docstring", _numpydoc_params, priority=100)
    app.connect("autodoc-process-docstring", _check_docstring, priority=900)
    app.connect("builder-inited", _pack_options_table)
