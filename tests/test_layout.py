"""The package layout (docs/architecture.md): layers, import cycles, private names, digests.

Read from the sources with ``ast`` (every import, function-local ones included); nothing of
the package is imported except :mod:`dablib_fmi.digest`.
"""

from __future__ import annotations

import ast
import shutil
import sys
from pathlib import Path

import pytest

from dablib_fmi.digest import model_digest

PKG = Path(__file__).resolve().parent.parent / "dablib_fmi"

#: Layer of each top-level module or subpackage; a module may import its own layer and lower.
LAYERS = {
    "version": 0, "digest": 0, "io": 0, "parsers": 0, "lifecycle": 0,
    "model": 1, "feedback": 1,
    "sim": 2,
    "fmi": 3,
    "workbench": 4,
    "cli": 5, "console": 5, "__main__": 5, "__init__": 5,
}
#: Third-party packages the model may use (it runs with numpy + numba alone).
MODEL_THIRD_PARTY = {"numpy", "numba", "llvmlite"}


def _module_name(path: Path) -> str:
    rel = path.relative_to(PKG.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


MODULES = {_module_name(p): p for p in sorted(PKG.rglob("*.py")) if "__pycache__" not in p.parts}


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) for every import in the file; relative
    imports (every import inside the package is one, tests/test_bundle.py) as absolute names."""
    out = []
    here = _module_name(path).split(".")
    package = here if path.name == "__init__.py" else here[:-1]
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out += [(a.name, [], node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and (node.level or node.module):
            base = package[: len(package) - node.level + 1] if node.level else []
            mod = ".".join(base + ([node.module] if node.module else []))
            out.append((mod, [a.name for a in node.names], node.lineno))
    return out


def test_relative_imports_are_resolved():
    """The checks below see the package's (relative) imports: e.g. the kernel's of _jit."""
    got = {(m, tuple(n)) for m, n, _ in _imports(PKG / "model" / "kernel.py")}
    assert any(m == "dablib_fmi.model._jit" and "njit" in n for m, n in got)
    assert any(m == "dablib_fmi.model" and "fdlibm" in n for m, n in got)


def _targets(module: str, names: list[str]) -> list[str]:
    """The package modules an import statement loads (a submodule if a name is one)."""
    if not module.startswith("dablib_fmi"):
        return []
    subs = [f"{module}.{n}" for n in names if f"{module}.{n}" in MODULES]
    return subs + ([module] if len(subs) < len(names) or not names else [])


def _layer(module: str) -> int:
    parts = module.split(".")
    key = parts[1] if len(parts) > 1 else "__init__"
    return LAYERS[key]


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {m: set() for m in MODULES}
    for m, path in MODULES.items():
        for mod, names, _ in _imports(path):
            for t in _targets(mod, names):
                if t != m and t in MODULES:
                    g[m].add(t)
    return g


def test_every_module_has_a_layer():
    for m in MODULES:
        _layer(m)  # KeyError names a module outside the known layers


def test_no_upward_imports():
    """Lower layers never import upper ones (nor the public API in dablib_fmi/__init__.py)."""
    bad = []
    for m, path in MODULES.items():
        for mod, names, line in _imports(path):
            for t in _targets(mod, names):
                if t in MODULES and _layer(t) > _layer(m):
                    bad.append(f"{path.relative_to(PKG.parent)}:{line}: {m} imports {t}")
    assert not bad, "upward imports:\n" + "\n".join(bad)


def test_model_runs_with_numpy_and_numba_alone():
    """dablib_fmi.model imports only itself, the shared value parsers (dablib_fmi.parsers, the
    one validation layer: standard library and numpy only), dablib_fmi.digest (the import
    closure behind the numba cache key; standard library only), the standard library, numpy
    and numba."""
    bad = []
    for m, path in MODULES.items():
        if not m.startswith("dablib_fmi.model") and m not in ("dablib_fmi.parsers",
                                                              "dablib_fmi.digest"):
            continue
        for mod, _, line in _imports(path):
            top = mod.split(".")[0]
            ok = (mod.startswith("dablib_fmi.model") or top in MODEL_THIRD_PARTY
                  or top in sys.stdlib_module_names)
            if m.startswith("dablib_fmi.model"):
                ok = ok or mod in ("dablib_fmi.parsers", "dablib_fmi.digest")
            if not ok:
                bad.append(f"{path.relative_to(PKG.parent)}:{line}: imports {mod}")
    assert not bad, "\n".join(bad)


def test_no_import_cycles():
    """No cycle in the import graph of the package (function-local imports count too)."""
    g = _graph()
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    cycles: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(g[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    for v in sorted(g):
        if v not in index:
            visit(v)
    assert not cycles, f"import cycles: {cycles}"


def test_no_private_name_imported_across_modules():
    """``from dablib_fmi.x import _name`` only for a private submodule of the same subpackage."""
    bad = []
    for m, path in MODULES.items():
        for mod, names, line in _imports(path):
            if not mod.startswith("dablib_fmi"):
                continue
            for n in names:
                if not n.startswith("_") or n == "__version__":
                    continue
                sub = f"{mod}.{n}"
                if sub in MODULES and m.startswith(mod + "."):
                    continue  # e.g. dablib_fmi.model.kernel importing dablib_fmi.model._jit
                bad.append(f"{path.relative_to(PKG.parent)}:{line}: {n} from {mod}")
    assert not bad, "\n".join(bad)


def _copy(tmp_path: Path, name: str) -> Path:
    dst = tmp_path / name / "dablib_fmi"
    shutil.copytree(PKG, dst, ignore=shutil.ignore_patterns("__pycache__"))
    return dst


@pytest.mark.parametrize("rel, old, new", [
    # a noise seed of the Act transducers (blocks.md §3.2)
    ("sim/engine.py", '"CV": 435435431', '"CV": 435435432'),
    # a benchmark horizon of Step I (blocks.md §13.6)
    ("sim/scenarios.py", "HORIZON_ABRUPT = 1500.0", "HORIZON_ABRUPT = 1501.0"),
    # the Example IV tank FMU
    ("fmi/plant.py", "class _Tank(PlantModel):", "class _Tank(PlantModel):  # edited"),
])
def test_model_digest_sees_every_source_of_results(tmp_path, rel, old, new):
    """Changing a seed, a horizon or a plant model in a copy changes the model digest, so an
    FMU built before refuses the package and a data set made before is not resumed."""
    a = _copy(tmp_path, "a")
    b = _copy(tmp_path, "b")
    src = (b / rel).read_text()
    assert src.count(old) >= 1, f"{rel} no longer contains {old!r}: update this test"
    (b / rel).write_text(src.replace(old, new, 1))
    assert model_digest(a) == model_digest(PKG)
    assert model_digest(b) != model_digest(a)


def test_model_digest_ignores_presentation_code(tmp_path):
    """The CLI and the plots do not affect results: editing them keeps the digest (so that
    a data set can be resumed after such a change)."""
    a = _copy(tmp_path, "a")
    (a / "cli.py").write_text((a / "cli.py").read_text() + "\n# edited\n")
    (a / "workbench" / "plots.py").write_text((a / "workbench" / "plots.py").read_text() + "\n")
    assert model_digest(a) == model_digest(PKG)
