"""Which sources decide what: the import closure, and the model digest over it.

One rule derives all three lists of sources (docs/architecture.md, "Three digests"): the
**import closure** of a few entry modules, read from the sources with ``ast``
(:func:`import_closure`; every relative import, function-local ones included, and the
``__init__.py`` of every package on the way, which an import runs):

* the **model digest** (:func:`model_digest`) covers the closure of :data:`MODEL_ROOTS`, every
  module that decides the numbers of a run: the FMU slaves, the FMU host and the workbench's
  run plans, worker runs and hidden scenarios, with all they import (model, simulation,
  parsers, FMU tables, ...).  It decides whether a data set may be resumed and is recorded in
  every manifest and FMU;
* an FMU carries the closure of :data:`FMU_ROOTS` (:func:`dablib_fmi.fmi.build.bundle_files`);
* the numba cache key (:mod:`dablib_fmi.model._jit`) covers the closure of
  :data:`KERNEL_ROOTS` without the package ``__init__`` files (compiled code can only use
  what its modules import), so that changed sources never reuse stale machine code.

Code that no entry module imports (the CLI, plots, scoring) is in none of them.
Standard library only: every layer may import it.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import os
import re
from collections.abc import Iterable
from pathlib import Path

__all__ = ["FMU_ROOTS", "KERNEL_ROOTS", "MODEL_ROOTS", "import_closure", "model_digest",
           "model_sources"]

#: The modules an FMU runs: those whose slave classes fmu_src/dablib_fmi_boot.py binds
#: (its ``_KINDS`` and ``_KINDS3``), relative to the package folder.
FMU_ROOTS = ("fmi/slave.py", "fmi/slave3.py", "fmi/plant.py")
#: The entry points of every run whose numbers a digest must vouch for: the FMUs, the FMU
#: host (the workbench's ``--engine fmu``) and the workbench's plans, worker runs and hidden
#: scenarios.  A new entry point that produces results belongs here (docs/architecture.md).
MODEL_ROOTS = FMU_ROOTS + ("fmi/host.py", "workbench/plans.py", "workbench/runs.py",
                           "workbench/hidden.py")
#: The compiled code: every module of the model package (a trailing ``/`` = the folder).
KERNEL_ROOTS = ("model/",)
_PKG = Path(__file__).resolve().parent


def _module_file(base: Path, parts: list[str]) -> str | None:
    """The file of the package module ``parts`` below ``base`` (relative, ``/``), or None."""
    rel = "/".join(parts)
    if parts and (base / f"{rel}.py").is_file():
        return f"{rel}.py"
    init = f"{rel}/__init__.py" if parts else "__init__.py"
    return init if (base / init).is_file() else None


#: Where a relative import statement can start: at the start of a line or after ``;`` or
#: ``:`` (``try: from . import x``), then ``from .``.
_FROM_DOT = re.compile(rb"(?:^|[;:])[ \t]*(from[ \t]+\.)", re.MULTILINE)


def _statement(source: bytes, start: int) -> bytes:
    """The simple statement that starts at ``start``: up to a newline outside parentheses
    that no backslash continues, or a ``;`` outside them (an import holds no strings)."""
    depth, i, n = 0, start, len(source)
    while i < n:
        c = source[i]
        if c == 0x28:  # (
            depth += 1
        elif c == 0x29:  # )
            depth -= 1
        elif c == 0x23:  # '#': a comment runs to the end of its line
            i = source.find(b"\n", i)
            if i < 0:
                return source[start:]
            continue
        elif c == 0x5C and source[i + 1:i + 2] in (b"\n", b"\r"):  # backslash continuation
            i += 2
            continue
        elif c in (0x0A, 0x0D, 0x3B) and depth <= 0:  # newline or ';'
            break
        i += 1
    return source[start:i]


@functools.lru_cache(maxsize=1024)
def _relative_imports(source: bytes, rel: str) -> tuple[tuple[int, str, tuple[str, ...]], ...]:
    """(level, module, names) of every relative import in a source text (cached by text).

    Only the statements that can be one are parsed (a regular expression finds ``from .``
    where a statement can start; each is parsed with ``ast`` alone), not the whole module:
    about 1/50 of the time of ``ast.walk`` over the parsed module, which every process that
    imports the model pays once (the numba cache key).  The same imports as that walk,
    except that text inside a string which reads as a relative import statement on a line of
    its own counts too (more sources, never fewer); tests/test_import_scan.py checks that both
    agree on every source of the package and of the FMU, and on generated layouts."""
    found: list[tuple[int, str, tuple[str, ...]]] = []
    for m in _FROM_DOT.finditer(source):
        line = source[source.rfind(b"\n", 0, m.start(1)) + 1:m.start(1)]
        if b"#" in line:
            continue  # inside a comment
        try:
            tree = ast.parse(_statement(source, m.start(1)), rel)
        except SyntaxError:
            continue  # not a statement of its own (text inside a string)
        found += [(node.level, node.module or "", tuple(a.name for a in node.names))
                  for node in tree.body if isinstance(node, ast.ImportFrom) and node.level]
    return tuple(found)


def _imports(base: Path, rel: str) -> set[str]:
    """The package files that the relative imports of the module ``rel`` load (absolute
    imports are third-party: the package imports itself relatively)."""
    package = rel[:-3].split("/")[:-1]  # the package a module (or __init__) is in
    out: set[str] = set()
    for level, module, names in _relative_imports((base / rel).read_bytes(), rel):
        if level - 1 > len(package):
            continue
        mod = package[:len(package) - level + 1] + (module.split(".") if module else [])
        target = _module_file(base, mod)
        for name in names:  # ``from . import fdlibm`` loads a submodule
            sub = _module_file(base, mod + [name])
            if sub is not None and sub != target:
                out.add(sub)
            elif target is not None:
                out.add(target)
    return out


def import_closure(roots: Iterable[str], root: str | os.PathLike | None = None, *,
                   packages: bool = True) -> list[str]:
    """The package files that importing ``roots`` loads, sorted, relative to ``root`` (default:
    this package) with ``/`` separators.

    ``roots`` are files relative to ``root`` (``"fmi/slave.py"``; a trailing ``/`` means every
    module below that folder); a root missing below ``root`` is skipped.  Every relative
    import counts (function-local ones too, whether or not they run); with ``packages`` the
    ``__init__.py`` of each package a module is in counts as well (importing the module runs
    it).
    """
    base = Path(root) if root is not None else _PKG
    todo: list[str] = []
    for r in roots:
        if r.endswith("/"):
            todo += sorted(p.relative_to(base).as_posix() for p in (base / r).rglob("*.py")
                           if "__pycache__" not in p.parts)
        elif (base / r).is_file():
            todo.append(r)
    seen: set[str] = set()
    while todo:
        rel = todo.pop()
        if rel in seen:
            continue
        seen.add(rel)
        nxt = _imports(base, rel)
        if packages:
            parts = rel.split("/")[:-1]
            nxt |= {"/".join(parts[:i] + ["__init__.py"]) for i in range(len(parts) + 1)}
        todo += sorted(n for n in nxt if n not in seen and (base / n).is_file())
    return sorted(seen)


def model_sources(root: str | os.PathLike | None = None) -> list[str]:
    """The sources of the model digest: :func:`import_closure` of :data:`MODEL_ROOTS` below
    ``root`` (default: this package)."""
    return import_closure(MODEL_ROOTS, root)


def _digest(base: Path) -> str:
    h = hashlib.sha256()
    for rel in model_sources(base):
        h.update(rel.encode() + b"\0" + (base / rel).read_bytes() + b"\0")
    return h.hexdigest()[:20]


@functools.cache
def _installed_digest() -> str:
    return _digest(_PKG)


def model_digest(root: str | os.PathLike | None = None) -> str:
    """20 hex digits of SHA-256 over :func:`model_sources` (names and contents) of ``root``
    (default: the installed package, computed once per process)."""
    return _installed_digest() if root is None else _digest(Path(root))
