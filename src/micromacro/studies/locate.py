"""Error messages that name the file, line and key of a study file (TOML).

:func:`key_lines` maps key paths such as ``("sweep", 1, "ks_kn")`` to the line that
sets them; :func:`where` gives the ``FILE:LINE:`` prefix of the nearest known key;
:func:`format_validation` turns a pydantic :class:`~pydantic.ValidationError` into one
line with a "did you mean" suggestion for unknown keys.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Callable, Iterable, Sequence

from pydantic import ValidationError

from micromacro.util import with_value

__all__ = ["key_lines", "where", "loc_str", "suggest", "format_validation"]

_TABLE_RE = re.compile(r"^\s*(\[\[?)\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY_RE = re.compile(r"^\s*([A-Za-z0-9_\-\"'. ]+?)\s*=")

#: pydantic's tags of the two branches of the ks_kn grid (left out of key paths)
_BRANCH_TAGS = {"list", "range"}

KeyLines = dict[tuple, int]


def _parts(dotted: str) -> tuple[str, ...]:
    return tuple(p.strip().strip("\"'") for p in dotted.split("."))


def key_lines(text: str) -> KeyLines:
    """Map key paths, e.g. ``('sweep', 1, 'ks_kn')``, to their 1-based line numbers."""
    out: KeyLines = {}
    counters: dict[tuple, int] = {}
    table: tuple = ()
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0] if '"' not in raw and "'" not in raw else raw
        m = _TABLE_RE.match(line)
        if m:
            parts = _parts(m.group(2))
            if m.group(1) == "[[":
                idx = counters.get(parts, -1) + 1
                counters[parts] = idx
                table = parts + (idx,)
            elif parts[:1] in counters:  # [sweep.packing] belongs to the last [[sweep]]
                table = parts[:1] + (counters[parts[:1]],) + parts[1:]
            else:
                table = parts
            out.setdefault(table, lineno)
            continue
        m = _KEY_RE.match(line)
        if m:
            out.setdefault(table + _parts(m.group(1)), lineno)
    return out


def where(source: str, lines: KeyLines, loc: Iterable) -> str:
    """``"FILE:LINE: "`` of the key ``loc`` (or of its nearest enclosing table)."""
    path = tuple(loc)
    while path:
        if path in lines:
            return f"{source}:{lines[path]}: "
        path = path[:-1]
    return f"{source}: "


def loc_str(loc: Iterable) -> str:
    """``sweep[1].ks_kn.stop`` for the key path ``('sweep', 1, 'ks_kn', 'stop')``."""
    out = ""
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            out += ("." if out else "") + str(p)
    return out


def suggest(key: str, known: Sequence[str]) -> str:
    """``"; did you mean 'x'?"`` (difflib), else the list of known keys."""
    close = difflib.get_close_matches(str(key), list(known), n=1)
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; known keys: {', '.join(known)}" if known else ""


def _one_line(err: dict, known_keys: Callable[[tuple], Sequence[str]]) -> tuple[tuple, str]:
    loc = tuple(p for p in err["loc"] if not (isinstance(p, str) and p in _BRANCH_TAGS))
    etype, msg = err["type"], err["msg"]
    if etype == "extra_forbidden":
        msg = f"unknown key {loc[-1]!r}" + suggest(str(loc[-1]), known_keys(loc[:-1]))
    elif etype == "missing":
        msg = "required key is missing"
    elif msg.startswith("Value error, "):
        msg = msg[len("Value error, ") :]
    inp = err.get("input")
    if etype not in ("extra_forbidden", "missing") and not isinstance(inp, (dict, list)):
        msg = with_value(msg, inp)
    return loc, msg


def format_validation(
    exc: ValidationError,
    text: str,
    source: str,
    known_keys: Callable[[tuple], Sequence[str]],
) -> str:
    """One line: the first problem with file, line and key, then a count of the others.

    ``known_keys(parent)`` lists the keys allowed in the table at key path ``parent``
    (for the "did you mean" suggestion of an unknown key).
    """
    lines = key_lines(text)
    msgs = []
    for err in exc.errors():
        loc, msg = _one_line(dict(err), known_keys)
        msgs.append(f"{where(source, lines, loc)}{loc_str(loc)}: {msg}")
    first = msgs[0]
    if len(msgs) > 1:
        first += (
            f" (and {len(msgs) - 1} more problem{'s' if len(msgs) > 2 else ''}: "
            + "; ".join(m.split(": ", 1)[-1] for m in msgs[1:4])
            + (" ..." if len(msgs) > 4 else "")
            + ")"
        )
    return first
