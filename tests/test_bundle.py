"""The package can be bundled into an FMU under a private name (interface.md §2.1).

An FMU imports its copy of dablib_fmi as ``_dablib_fmi_<digest>`` (fmu_src/dablib_fmi_boot.py),
so no module may import the package by its absolute name, and the wheel must list every
subpackage (pyproject.toml names them explicitly, beside the data package of fmu_src/).
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "dablib_fmi"

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def test_no_module_imports_the_package_by_its_absolute_name():
    bad = []
    for path in sorted(PKG.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            bad += [f"{path.relative_to(ROOT)}:{node.lineno}: {n}" for n in names
                    if n == "dablib_fmi" or n.startswith("dablib_fmi.")]
    assert bad == [], "make them relative: python tools/relative_imports.py"


def test_wheel_lists_every_subpackage_and_fmu_src():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"][
        "setuptools"]
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in PKG.rglob("__init__.py")}
    assert set(conf["packages"]) == found | {"dablib_fmi_fmu_src"}
    assert conf["package-dir"] == {"dablib_fmi_fmu_src": "fmu_src"}
    assert "*.c" in conf["package-data"]["dablib_fmi_fmu_src"]


@pytest.mark.requires("pythonfmu")
def test_the_bundled_parts_import_alone(tmp_path):
    """The files an FMU carries import under a private name with no other dablib_fmi."""
    import subprocess

    from dablib_fmi.fmi.build import bundle_files

    pkg = tmp_path / "_dablib_fmi_test"
    for rel, data in bundle_files().items():
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        (pkg / rel).write_bytes(data)
    code = ("import sys; sys.modules['dablib_fmi'] = None; "  # an import of it would fail
            "import _dablib_fmi_test.fmi.slave, _dablib_fmi_test.fmi.plant; "
            "print(sorted({m.split('.')[0] for m, v in sys.modules.items() "
            "if v is not None and 'dablib' in m and not m.startswith('__editable')}))")
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, env={"PATH": "/usr/bin:/bin", "PYTHONNOUSERSITE": "1",
                                          "DABLIB_FMI_JIT": "0"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "['_dablib_fmi_test']"
