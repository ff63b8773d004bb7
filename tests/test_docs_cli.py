"""docs/getting-started.md documents every command and option the CLI has (issue 28, item 9).

The parsers are walked as argparse builds them (``micromacro.cli.build_parser``): every
subcommand needs a ``### `micromacro NAME``` section, and every option string, positional
argument and choice of it must appear there in backticks; an option documented in a table
that the parser does not have fails too. So the page and the CLI cannot drift apart.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest

from micromacro.cli import build_parser

DOC = Path(__file__).parents[1] / "docs" / "getting-started.md"


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    (sub,) = (a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _section(text: str, name: str) -> str:
    """The text of the ``### `micromacro NAME``` section (up to the next heading)."""
    m = re.search(rf"^### `micromacro {re.escape(name)}`\n(.*?)(?=^#{{2,3}} )", text, re.S | re.M)
    assert m, f"docs/getting-started.md has no section ### `micromacro {name}`"
    return m.group(1)


def _documented(section: str, word: str) -> bool:
    """``word`` in backticks, alone or followed by a value (`--n N`, `sa`, `-o`)."""
    return re.search(rf"`{re.escape(word)}[ `:]", section) is not None


COMMANDS = sorted(_subparsers())


@pytest.mark.parametrize("name", COMMANDS)
def test_every_option_is_documented(name):
    section = _section(DOC.read_text(encoding="utf-8"), name)
    missing = []
    for action in _subparsers()[name]._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        words = list(action.option_strings) or [action.metavar or action.dest.upper()]
        words += [str(c) for c in action.choices or ()]
        missing += [w for w in words if not _documented(section, w)]
    assert not missing, f"micromacro {name}: not in docs/getting-started.md: {missing}"


@pytest.mark.parametrize("name", COMMANDS)
def test_no_documented_option_is_gone(name):
    section = _section(DOC.read_text(encoding="utf-8"), name)
    have = {s for a in _subparsers()[name]._actions for s in a.option_strings}
    rows = re.findall(r"^\| (.*?) \|", section, re.M)
    documented = {w for row in rows for w in re.findall(r"`(--?[a-z][a-z0-9-]*)", row)}
    assert documented <= have, f"micromacro {name}: documented but gone: {documented - have}"


def test_the_quick_list_names_every_command():
    head = DOC.read_text(encoding="utf-8").split("### `micromacro", 1)[0]
    for name in COMMANDS:
        assert f"micromacro {name} " in head, name
