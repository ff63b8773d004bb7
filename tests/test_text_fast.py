"""The vectorised ``x y z r`` reader (issue 16) against the line-by-line reference.

Wherever :func:`_parse_fast` gives a result it must be the reference's header and
bit-identical rows; wherever the reference refuses a file, :func:`read_text` must say
exactly what the reference says, with the same ``file:line``, on both paths.
"""

import io
import math
import random
import re
import struct
from decimal import Decimal, localcontext

import numpy as np
import pytest

import micromacro as mm
from micromacro.errors import InputError
from micromacro.io import text as tio

HEAD = "# micromacro packing: x y z r\n# cell 10\n"
BODY = "1 2 3 0.5\n4 5 6 0.5\n"


def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float64).view(np.int64)


def _reference(tmp_path, text):
    header, rows = tio._parse_lines(tmp_path / "p.txt", text)
    return header, np.asarray(rows, dtype=np.float64).reshape(-1, 4)


def _assert_same(got, want):
    (h, rows), (h0, rows0) = got, want
    assert rows.shape == rows0.shape and np.array_equal(_bits(rows), _bits(rows0))
    assert (h.cell, h.cell_line, h.meta) == (h0.cell, h0.cell_line, h0.meta)


# inputs the fast path reads itself (it must not fall back on any of them)
FAST_GOOD = {
    "one space": HEAD + BODY,
    "tabs": HEAD + BODY.replace(" ", "\t"),
    "aligned columns": HEAD + "   1.000    2.000\t 3.0   0.5  \n\t4\t\t5 6 0.5\n",
    "exponents": HEAD + "1e-3 2.5E+00 3.0e0 5e-1\n4E1 5.e0 .6e+1 1e-0003\n",
    "leading plus and dots": HEAD + "+1 +2.0 +3e0 +.5\n.5 1. -0 -0.0\n",
    "17 digits": HEAD
    + "0.10000000000000001 9.8765432109876543 3.1415926535897931 0.49999999999999994\n",
    "tiny and huge": HEAD + "4.9e-324 2.2250738585072009e-308 1e300 1.7976931348623157e308\n",
    "trailing comments": HEAD
    + "1 2 3 0.5 # first\n4 5 6 0.5\t# second # more\n7 8 9 0.5#x\n1 1 1 1 #\n",
    "blank lines": "\n\n" + HEAD + "\n1 2 3 0.5\n   \n\t\n\n4 5 6 0.5\n\n\n",
    "CRLF": (HEAD + "\n" + BODY + "# end\n").replace("\n", "\r\n"),
    "CRLF no final newline": (HEAD + BODY).replace("\n", "\r\n").rstrip(),
    "no final newline": HEAD + BODY.rstrip(),
    "comments between and after": "1 2 3 0.5\n# cell: 10 10 10\n  # an indented note\n"
    "4 5 6 0.5\n# n: 2\n# seed: 3\n\t# last",
    "non-ascii comments": "# unit: µm ≈ 1\n# cell 10\n1 2 3 0.5 # r ≈ d/2\n4 5 6 0.5\n",
    "no-break space before a comment": HEAD + "1 2 3 0.5\u00a0# c\n\u00a0# note\n",
    "comment starting with cell": "# cell list built with skin 0.3 R\n# cell 8\n" + BODY,
}

# inputs that only the reference reads (float() accepts them, or str.splitlines or
# str.split see breaks and spaces the fast path does not): the fast path must decline
SLOW_GOOD = {
    "underscores": HEAD + "1_0 2 3 0.5\n",
    "arabic-indic digits": HEAD + "\u0661 2 3 0.5\n",
    "ideographic space": HEAD + "1\u30002 3 0.5\n",
    "lone CR": (HEAD + BODY).replace("\n", "\r"),
    "form feed": HEAD + "1 2 3 0.5\x0c4 5 6 0.5\n",
    "unit separator": HEAD + "1\x1f2 3 0.5\n",
    "line separator in a comment": HEAD + "# note\u20284 5 6 0.5\n",
}


@pytest.mark.parametrize("name", FAST_GOOD)
def test_fast_path_reads_what_the_reference_reads(tmp_path, name):
    text = FAST_GOOD[name]
    fast = tio._parse_fast(tmp_path / "p.txt", text)
    assert fast is not None
    _assert_same(fast, _reference(tmp_path, text))


@pytest.mark.parametrize("name", SLOW_GOOD)
def test_unusual_text_is_left_to_the_reference(tmp_path, monkeypatch, name):
    text = SLOW_GOOD[name]
    assert tio._parse_fast(tmp_path / "p.txt", text) is None
    monkeypatch.setattr(tio, "_FAST_MIN_CHARS", 0)
    want = _reference(tmp_path, text)
    assert want[1].shape[0] >= 1
    _assert_same(tio._parse(tmp_path / "p.txt", text), want)


def test_both_arrow_readers_agree_with_float():
    """CSV reader (one space or tab) and whitespace split, on awkward decimal strings."""
    rng = random.Random(16)
    words = []
    for _ in range(4000):
        x = struct.unpack("d", struct.pack("Q", rng.getrandbits(64)))[0]
        if math.isfinite(x):
            words.append(rng.choice(["%.17g", "%.15g", "%.25e", "%r"]) % x)
    with localcontext() as ctx:  # halfway between neighbouring doubles, and just off it
        ctx.prec = 60
        for _ in range(2000):
            x = rng.uniform(0, 100)
            mid = (Decimal(x) + Decimal(float(np.nextafter(x, 200)))) / 2
            words += [str(mid), format(mid, ".40e"), str(mid + Decimal("1e-45"))]
    words = words[: len(words) // 4 * 4]
    want = np.array([float(w) for w in words]).reshape(-1, 4)
    lines = [" ".join(words[i : i + 4]) for i in range(0, len(words), 4)]
    data = "\n".join(lines) + "\n"
    for got in (tio._csv_rows(data), tio._csv_rows(data.replace(" ", "\t")), tio._split_rows(data)):
        assert np.array_equal(_bits(got), _bits(want))


def test_a_big_file_goes_the_fast_way_and_reads_the_same(tmp_path, monkeypatch):
    rng = np.random.default_rng(3)
    x = rng.uniform(0, 10, (20000, 4))
    x[:, 3] *= 1e-5  # radii small enough for random centres not to overlap
    lines = [HEAD, "# n: 20000\n"]
    for i, row in enumerate(x):
        sep = "\t" if i % 7 == 0 else " "
        lines.append(sep.join(f"{v:.17g}" for v in row) + (" # c\n" if i % 5 == 0 else "\n"))
    path = tmp_path / "big.txt"
    path.write_text("".join(lines))
    text = path.read_text()
    assert len(text) > tio._FAST_MIN_CHARS and tio._parse_fast(path, text) is not None
    fast = tio.read_text(path)
    monkeypatch.setattr(tio, "_FAST_MIN_CHARS", math.inf)
    ref = tio.read_text(path)
    assert np.array_equal(_bits(fast.positions), _bits(ref.positions))
    assert np.array_equal(_bits(fast.radii), _bits(ref.radii))
    assert fast.meta == ref.meta and fast.cell == ref.cell == 10.0
    assert np.array_equal(_bits(fast.radii), _bits(x[:, 3]))


# damaged files: (text, the message read_text must give); line numbers counted by hand
BAD = [
    (
        HEAD + "1 2 3 0.5\n4 5 6\n",
        r"p.txt:4: expected 'x y z r' (or YADE's 'x y z r clumpId'), got 3 value(s)",
    ),
    (
        HEAD + "1 2 3 0.5\n4 5 6 7 8.5\n",
        "p.txt:4: expected 'x y z r' (or YADE's 'x y z r clumpId'): the fifth value '8.5' is not an integer clump id",
    ),
    (
        HEAD + "1 2 3 0.5\n4 5 x 0.5\n",
        "p.txt:4: expected 'x y z r' (or YADE's 'x y z r clumpId'), got '4 5 x 0.5'",
    ),
    (
        HEAD + "1 2 3 0.5\n4 5 1e 0.5\n",
        "p.txt:4: expected 'x y z r' (or YADE's 'x y z r clumpId'), got '4 5 1e 0.5'",
    ),
    (
        HEAD + "1,2,3,0.5\n",
        "p.txt:3: expected 'x y z r' (or YADE's 'x y z r clumpId'), got '1,2,3,0.5'",
    ),
    (
        HEAD + "1 2 3 nan(1)\n",
        "p.txt:3: expected 'x y z r' (or YADE's 'x y z r clumpId'), got '1 2 3 nan(1)'",
    ),
    (HEAD + "1 2 3 0.5\n4 5 nan 0.5\n", "p.txt:4: NaN or inf in '4 5 nan 0.5'"),
    (HEAD + "1 2 3 0.5\n4 5 -Infinity 0.5\n", "p.txt:4: NaN or inf in '4 5 -Infinity 0.5'"),
    (HEAD + "1 2 3 0.5\n4 5 1e999 0.5 # big\n", "p.txt:4: NaN or inf in '4 5 1e999 0.5 # big'"),
    (
        HEAD + "1 2 3 0.5\n4 5 6 # 0.5\n",
        "p.txt:4: expected 'x y z r' (or YADE's 'x y z r clumpId'), got 3 value(s)",
    ),
    (
        (HEAD + "\n1 2 3 0.5\n\n4 5 6\n").replace("\n", "\r\n"),
        "p.txt:6: expected 'x y z r' (or YADE's 'x y z r clumpId'), got 3 value(s)",
    ),
    (
        HEAD + "  1.0   2.0  3.0  0.5\n\n  4.0   5.0  6.0\n",
        "p.txt:5: expected 'x y z r' (or YADE's 'x y z r clumpId'), got 3 value(s)",
    ),
    (
        "1 2 3\n# cell abc\n",
        "p.txt:1: expected 'x y z r' (or YADE's 'x y z r clumpId'), got 3 value(s)",
    ),
    ("# cell 8\n1 2 3 0.5\n# cell 9\n", "p.txt:3: a second '# cell' line (the first is line 1)"),
    ("# cell abc\n" + BODY, "p.txt:1: the cell 'abc' is not a number"),
    (
        HEAD + "# n: 3\n" + BODY,
        "p.txt: the header says n: 3 but the file has 2 sphere line(s) (truncated or edited?)",
    ),
    (HEAD + "# n: two\n" + BODY, "p.txt: '# n: two' is not a whole number"),
    (HEAD + "\n# nothing here\n", "p.txt: no particles"),
    (BODY, "p.txt: no '# cell' line"),
]


@pytest.mark.parametrize("text,message", BAD)
def test_damaged_files_give_the_reference_message(tmp_path, monkeypatch, text, message):
    path = tmp_path / "p.txt"
    path.write_bytes(text.encode())
    said = []
    for threshold in (0, math.inf):  # the fast path first, then the reference alone
        monkeypatch.setattr(tio, "_FAST_MIN_CHARS", threshold)
        with pytest.raises(InputError) as err:
            tio.read_text(path)
        said.append(str(err.value))
    assert said[0] == said[1]
    assert said[0].startswith(str(tmp_path) + "/") and message in said[0]


def test_chunked_writer_is_savetxt_byte_for_byte(monkeypatch):
    values = [0.0, -0.0, 0.1, 1 / 3, 1e-320, 1e300, 2.5, 10.0, 86.6728546110072, 5e-324]
    body = np.array([values[(3 * i + j) % len(values)] for i in range(30) for j in range(4)])
    body = body.reshape(30, 4)
    monkeypatch.setattr(tio, "_WRITE_ROWS", 7)  # chunks of 7, 7, 7, 7 and 2 rows
    got, want = io.StringIO(), io.StringIO()
    tio._write_rows(got, body)
    np.savetxt(want, body, fmt="%.17g")
    assert got.getvalue() == want.getvalue()
    assert got.getvalue().count("\n") == 30


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("", "p.txt: the file is empty"),
        ("\n  \n", "p.txt: the file is empty"),
        ("# cell 10 0 0 0 10 x 0 0 10\n1 1 1 0.5\n", "'x' is not a number"),
        ("# cell 10, 0, 0, 0, 10, 0, 0, 0, l0\n1 1 1 0.5\n", "'l0' is not a number"),
    ],
)
def test_empty_files_and_a_typo_in_a_cell_line_are_named(tmp_path, text, message):
    """Before, both said "no '# cell' line" (the typo made the line a comment)."""
    path = tmp_path / "p.txt"
    path.write_text(text)
    with pytest.raises(InputError, match=re.escape(message)):
        mm.read_packing(path)


def test_a_cell_word_in_a_comment_is_still_a_comment(tmp_path):
    path = tmp_path / "p.txt"
    path.write_text("# cell of sample B, see the notes\n# cell 10\n1 1 1 0.5\n5 5 5 0.5\n")
    assert mm.read_packing(path).cell.edge == 10.0
