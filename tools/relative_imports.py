"""Rewrite every absolute ``dablib_fmi`` import inside the package into a relative one.

The FMUs import their bundled copy of the package under a private name
(``_dablib_fmi_<digest>``, see ``fmu_src/dablib_fmi_boot.py``), so no module of the package may
name ``dablib_fmi`` in an import.  ``python tools/relative_imports.py`` rewrites them in place
(idempotent); ``tests/test_bundle.py`` checks that none is left.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PKG = "dablib_fmi"


def relative(package: list[str], target: list[str]) -> str:
    """The relative module name of ``target`` seen from inside ``package``."""
    c = 0
    while c < min(len(package), len(target)) and package[c] == target[c]:
        c += 1
    return "." * (len(package) - c + 1) + ".".join(target[c:])


def rewrite(path: Path) -> bool:
    """Rewrite the imports of one module; True if it changed."""
    rel = path.relative_to(ROOT).with_suffix("").parts
    package = list(rel[:-1]) if rel[-1] != "__init__" else list(rel[:-1])
    text = path.read_text(encoding="utf-8")
    lines = text.splitlines(keepends=True)
    changed = False
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.Import) and any(
                a.name == PKG or a.name.startswith(PKG + ".") for a in node.names):
            raise SystemExit(f"{path}:{node.lineno}: plain 'import {PKG}...' cannot be made "
                             "relative; use 'from ... import ...'")
        if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and (
                node.module == PKG or node.module.startswith(PKG + ".")):
            i = node.lineno - 1
            new = relative(package, node.module.split("."))
            pat = re.compile(r"\bfrom\s+" + re.escape(node.module) + r"\s+import\b")
            lines[i], n = pat.subn(f"from {new} import", lines[i], count=1)
            if n != 1:
                raise SystemExit(f"{path}:{node.lineno}: cannot rewrite {node.module}")
            changed = True
    if changed:
        path.write_text("".join(lines), encoding="utf-8")
    return changed


def main() -> int:
    for path in sorted((ROOT / PKG).rglob("*.py")):
        if rewrite(path):
            print(path.relative_to(ROOT))
    return 0


if __name__ == "__main__":
    sys.exit(main())
