"""The dependency range is the range tested (issue 21 item 4, issue 18 item 7).

``model/_jit.py`` uses numba's private cache API, so numba has an upper bound: a new minor
release is admitted only once it is tested.  The FMUs' ``resources/requirements.txt``
(``dablib_fmi.fmi.build.REQUIREMENTS``) states the same range as pyproject.toml's
dependencies.  Its floor is true: the lowest numpy and numba it admits, installed into a fresh
venv, reproduce a DGen reference file bit for bit (``test_lowest_admitted_versions_...``).
The top of the range is what this environment runs (``test_this_environment_...``); issue 18's
Windows tests run numpy 1.26.4, the floor.
"""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, make_venv, require, uv_binary
from packaging.requirements import Requirement
from packaging.version import Version

#: the packages a host Python needs (interface.md §2.1), in requirements.txt's order
HOST = ("numpy", "numba")


def _pyproject() -> dict:
    tomllib = require("tomllib" if sys.version_info >= (3, 11) else "tomli")
    return tomllib.loads((REPO / "pyproject.toml").read_text(encoding="utf-8"))


def _ranges(lines) -> dict[str, str]:
    reqs = [Requirement(x) for x in lines if x.strip()]
    return {r.name: str(r.specifier) for r in reqs}


def _floor(spec: str) -> str:
    """The lowest version a specifier such as ``>=0.68,<0.69`` admits: its ``>=`` bound."""
    (low,) = [s.version for s in Requirement(f"x{spec}").specifier if s.operator == ">="]
    return low


def test_fmu_requirements_state_the_package_range():
    from dablib_fmi.fmi.build import REQUIREMENTS

    deps = _ranges(_pyproject()["project"]["dependencies"])
    fmu = _ranges(REQUIREMENTS.splitlines())
    assert list(fmu) == list(HOST)
    assert fmu == {n: deps[n] for n in HOST}


def test_numba_has_an_upper_bound():
    spec = Requirement("numba" + _ranges(_pyproject()["project"]["dependencies"])["numba"])
    assert any(s.operator == "<" for s in spec.specifier), spec
    assert Version(_floor(str(spec.specifier))) >= Version("0.68")  # 0.59 never finished


def test_numpy_floor_admits_the_windows_tests():
    """Issue 18's Wine tests need numpy 1.26.4 (numpy 2 aborts at import under Wine 8.0)."""
    spec = _ranges(_pyproject()["project"]["dependencies"])["numpy"]
    assert Requirement(f"numpy{spec}").specifier.contains("1.26.4")


def test_this_environment_runs_inside_the_range():
    deps = _ranges(_pyproject()["project"]["dependencies"])
    for name in HOST:
        assert Requirement(name + deps[name]).specifier.contains(version(name)), (
            name, version(name), deps[name])


_CHILD = """
import sys
import numba, numpy as np
from dablib_fmi import dgen
res = dgen(2, "abrupt-large", 1000.0)
np.save(sys.argv[1], np.stack([res[c] for c in sys.argv[2].split(",")]))
print(np.__version__, numba.__version__)
"""


def _uv_compile(uv: str, requirements: list[str], tmp: Path, lowest: bool) -> tuple[dict, str]:
    """({name: version} that uv resolves for this Python from wheels only, why not or "")."""
    proc = subprocess.run([uv, "pip", "compile", "-", "-q", "--no-build", "--no-header",
                           "--no-annotate", "--python", sys.executable,
                           *(["--resolution", "lowest-direct"] if lowest else [])],
                          input="\n".join(requirements) + "\n", capture_output=True, text=True,
                          timeout=600, cwd=tmp)
    if proc.returncode != 0:
        return {}, proc.stderr.strip()
    pins = [Requirement(x) for x in proc.stdout.splitlines() if "==" in x]
    return {r.name: next(iter(r.specifier)).version for r in pins}, ""


def _lowest_pins(ranges: dict[str, str], tmp: Path) -> list[str]:
    """The lowest admitted numpy and numba that have a wheel for this Python: the floors, except
    where a floor has none here (numpy 1.26.4 has none for CPython 3.13, whose lowest is 2.1.0:
    forced, it was built from source for minutes).  Checked: a package off its floor is off it
    only because uv finds no wheel of the floor for this Python."""
    floors = {n: _floor(s) for n, s in ranges.items()}
    uv = uv_binary()
    if uv is None:  # pip has no lowest resolution: the floors
        return [f"{n}=={v}" for n, v in floors.items()]
    lowest, why = _uv_compile(uv, [n + s for n, s in ranges.items()], tmp, lowest=True)
    assert not why, why
    for name, floor in floors.items():
        if Version(lowest[name]) != Version(floor):
            _, why = _uv_compile(uv, [f"{name}=={floor}"], tmp, lowest=False)
            assert "has no usable wheels" in why, (name, lowest[name], floor, why)
    return [f"{n}=={lowest[n]}" for n in floors]


@pytest.mark.integration
@pytest.mark.slow
def test_lowest_admitted_versions_reproduce_the_reference(tmp_path):
    """A fresh venv with the floor of requirements.txt (numpy, numba from the registry; where a
    floor has no wheel for this Python, the lowest admitted version that has one), the checkout
    on PYTHONPATH and an empty numba cache: the kernels compile, and DGen f2 abrupt-large (ode4,
    0 ... 1000 s) equals its reference file in every bit."""
    from test_dgen_reference import HEADER, REF_DIR, _name, assert_bits_equal, read_reference

    from dablib_fmi.fmi.build import REQUIREMENTS

    pins = _lowest_pins(_ranges(REQUIREMENTS.splitlines()), tmp_path)
    py = make_venv(tmp_path / "venv", *pins)
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("PYTHON", "NUMBA", "DABLIB_FMI_JIT"))}
    env.update(PYTHONPATH=str(REPO), NUMBA_CACHE_DIR=str(tmp_path / "numba-cache"))
    out = tmp_path / "dgen.npy"
    proc = subprocess.run([str(py), "-c", _CHILD, str(out), ",".join(HEADER)], env=env,
                          cwd=tmp_path, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    got_versions = [Version(v) for v in proc.stdout.split()]
    assert got_versions == [Version(p.split("==")[1]) for p in pins]  # numpy, numba as pinned
    assert any((tmp_path / "numba-cache").rglob("*.nbi"))  # compiled, not interpreted
    got = np.load(out)
    ref = read_reference(REF_DIR / _name(2, "abrupt-large", "ode4"))
    assert_bits_equal(dict(zip(HEADER, got)), ref, 1001, "lowest numpy/numba: f2 abrupt-large")


def test_floor_is_the_lower_bound():
    assert Version(_floor(">=0.68,<0.69")) == Version("0.68.0")
    assert _floor("<2,>=1.26.4") == "1.26.4"
