"""The model digest: one SHA-256 over every source that affects simulated results.

Two digests with two jobs:

* the numba cache key (:mod:`dablib_fmi.model._jit`) covers the modules with compiled code,
  so that changed kernel sources never reuse stale machine code;
* the model digest here covers every source that decides the numbers a run produces: the
  model, the simulation (Engine, blocks, scenarios and horizons, DEFAULT_SEEDS, process,
  Example IV), the FMU variables and slave runtime, the FMU host, and the workbench's run
  plans and run encoding.  It decides whether an FMU accepts the installed package
  (:mod:`dablib_fmi.fmi.slave`), whether a data set may be resumed, and it is recorded in
  every manifest (:mod:`dablib_fmi.workbench.manifest`).

Standard library only: every layer may import it.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

__all__ = ["MODEL_SOURCES", "model_digest", "model_sources"]

#: Sources of the model digest, relative to the package folder: a folder means every ``.py``
#: file below it.  A new module that changes results belongs here (docs/architecture.md).
MODEL_SOURCES = (
    "model",
    "sim",
    "fmi/variables.py",
    "fmi/logic.py",
    "fmi/slave.py",
    "fmi/slave3.py",
    "fmi/plant.py",
    "fmi/host.py",
    "workbench/plans.py",
    "workbench/runs.py",
    "workbench/hidden.py",
    "io.py",
    "parsers.py",  # the accepted values and the limits in the FMU tables (min/max)
    "version.py",
)
_PKG = Path(__file__).resolve().parent


def model_sources(root: str | os.PathLike | None = None) -> list[str]:
    """The files of :data:`MODEL_SOURCES` below ``root`` (default: this package), as sorted
    paths relative to ``root`` with ``/`` separators."""
    base = Path(root) if root is not None else _PKG
    out = []
    for entry in MODEL_SOURCES:
        p = base / entry
        files = sorted(p.rglob("*.py")) if p.is_dir() else [p]
        for f in files:
            if f.is_file() and "__pycache__" not in f.parts:
                out.append(f.relative_to(base).as_posix())
    return sorted(set(out))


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
