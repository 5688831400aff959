"""The import scan of dablib_fmi.digest against ``ast.walk``, the definition it stands for.

``digest._relative_imports`` parses only the statements a regular expression finds (every
process that imports the model pays it for the numba cache key).  It must find every
relative import the parsed module holds: on every source of the package and the FMU it
finds exactly those, and on generated sources (imports in every form Python allows, between
comments, strings and compound statements) never one fewer, and none more unless a string
holds a line that reads as a relative import.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from conftest import require

from dablib_fmi import digest

require("hypothesis")
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

REPO = Path(__file__).resolve().parent.parent


def _walk(source: bytes) -> list[tuple[int, str, tuple[str, ...]]]:
    """The definition: every relative ``ImportFrom`` node of the parsed module."""
    return sorted((n.level, n.module or "", tuple(a.name for a in n.names))
                  for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ImportFrom)
                  and n.level)


def _scan(source: bytes) -> list[tuple[int, str, tuple[str, ...]]]:
    return sorted(digest._relative_imports.__wrapped__(source, "<generated>"))


SOURCES = sorted(p for d in ("dablib_fmi", "fmu_src") for p in (REPO / d).rglob("*.py")
                 if "__pycache__" not in p.parts)


def test_every_source_of_the_package_and_the_fmu():
    """Exactly the imports of ``ast.walk`` in each of the package's and the FMU's sources."""
    assert len(SOURCES) > 40
    total = 0
    for path in SOURCES:
        source = path.read_bytes()
        assert _scan(source) == _walk(source), path
        total += len(_walk(source))
    assert total > 150  # the package imports itself relatively (tests/test_bundle.py)


def test_named_forms():
    """Hand-written forms: each line's imports as Python reads them."""
    source = b"\n".join([
        b"from . import a",
        b"from .b import (c,  # a comment with ( and )",
        b"    d as e,",
        b")",
        b"def f():",
        b"    from ..g.h import i \\",
        b"        , j",
        b"x = 1; from .k import l; from . import m",
        b"try: from .n import o",
        b"except ImportError: from .p import q",
        b"if x:from ...r import s",
        b"# from .comment import nothing",
        b"x = 2  # see: from .comment import nothing",
        b"y = 'from .string import nothing'",
        b"z = 'a: from .string import nothing'",
        b"import os.path",
        b"from os import sep",
    ]) + b"\n"
    assert _scan(source) == _walk(source) == sorted([
        (1, "", ("a",)), (1, "b", ("c", "d")), (2, "g.h", ("i", "j")), (1, "k", ("l",)),
        (1, "", ("m",)), (1, "n", ("o",)), (1, "p", ("q",)), (3, "r", ("s",))])


def test_a_docstring_line_that_reads_as_an_import_counts_too():
    """The one difference from ``ast.walk``: more sources, never fewer."""
    source = b'"""Example:\n\n    from .x import y\n"""\nfrom . import z\n'
    assert _walk(source) == [(1, "", ("z",))]
    assert _scan(source) == sorted([(1, "", ("z",)), (1, "x", ("y",))])


_NAME = st.sampled_from(["a", "b_1", "kernel", "fdlibm", "_jit", "x9"])
_MODULE = st.lists(_NAME, min_size=0, max_size=3).map(".".join)


@st.composite
def _import(draw) -> str:
    """One relative import statement in one of Python's spellings."""
    dots = "." * draw(st.integers(1, 3))
    names = draw(st.lists(_NAME, min_size=1, max_size=4, unique=True))
    names = [n + (" as " + draw(_NAME) if draw(st.booleans()) else "") for n in names]
    form = draw(st.sampled_from(["plain", "parens", "parens-lines", "backslash"]))
    head = f"from {dots}{draw(_MODULE)} import "
    if form == "plain":
        return head + ", ".join(names)
    if form == "parens":
        return head + "(" + ", ".join(names) + (",)" if draw(st.booleans()) else ")")
    if form == "parens-lines":
        return head + "(\n" + "".join(f"    {n},  # ({n}\n" for n in names) + ")"
    return head + ", \\\n    ".join(names)


@st.composite
def _line(draw) -> tuple[str, bool]:
    """A statement or line of text, and whether it may read as an import inside a string."""
    imp = draw(_import())
    kind = draw(st.sampled_from(["import", "indented", "semicolon", "try", "if-colon",
                                 "comment", "string", "code", "absolute", "docstring"]))
    if kind == "import":
        return imp, False
    if kind == "indented":
        return "def f():\n" + "\n".join("    " + t for t in imp.split("\n")), False
    if kind == "semicolon":
        return "x = 1; " + imp.replace("\n", "\n    ") + "; y = 2", False
    if kind == "try":
        return "try: " + imp + "\nexcept ImportError: pass", False
    if kind == "if-colon":
        return "if x:" + imp, False
    if kind == "comment":
        lead = draw(st.sampled_from(["# ", "#: ", "x = 1  # note: ", "# a; "]))
        return lead + imp.split("\n")[0], False
    if kind == "string":
        return f"s = {imp.split(chr(10))[0]!r}", False
    if kind == "code":
        return draw(st.sampled_from(["x = {'a': 1}", "def g(a: int) -> int:\n    return a",
                                     "print('from', 'x')", "lambda: 0"])), False
    if kind == "absolute":
        return draw(st.sampled_from(["import os", "from os import path",
                                     "from numpy import (\n    sin,\n)"])), False
    return '"""Text.\n\n' + imp + '\n"""', True


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(_line(), min_size=1, max_size=12))
def test_generated_sources(lines):
    """Never one import fewer than ``ast.walk``; more only where a string holds one."""
    source = ("\n".join(text for text, _ in lines) + "\n").encode()
    want, got = _walk(source), _scan(source)
    in_strings = any(doc for _, doc in lines)
    if in_strings:
        missing = list(want)
        for item in got:
            if item in missing:
                missing.remove(item)
        assert not missing, (source.decode(), want, got)
    else:
        assert got == want, source.decode()


@pytest.mark.parametrize("roots", [digest.KERNEL_ROOTS, digest.MODEL_ROOTS, digest.FMU_ROOTS])
def test_closures_name_real_modules(roots):
    """The closures over the scan are the package's files and include their roots."""
    files = digest.import_closure(roots)
    pkg = REPO / "dablib_fmi"
    assert all((pkg / f).is_file() for f in files)
    for r in roots:
        assert r.endswith("/") or r in files
    if roots == digest.KERNEL_ROOTS:
        assert "model/kernel.py" in files and "parsers.py" in files
