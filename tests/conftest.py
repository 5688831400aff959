"""Shared fixtures: the data directory ../shared/data beside the repository (never copied),
and the FMUs, built once per session."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data"))


def _read(name: str) -> np.ndarray:
    path = DATA / name
    if not path.exists():
        pytest.fail(f"shared data file {path} is missing (set DABLIB_SHARED_DATA)")
    return np.genfromtxt(path, delimiter=",", names=True)


@pytest.fixture(scope="session")
def example1_record() -> np.ndarray:
    """The recorded DABLib Example I run (MATLAB R2016b, ode4, noise on), 51 rows."""
    return _read("dablib-example1-recorded.csv")


@pytest.fixture(scope="session")
def lublin() -> np.ndarray:
    """One hour of Actuator 3 plant data, 2001-10-11 (3600 rows)."""
    return _read("lublin-actuator3-2001-10-11.csv")


@pytest.fixture(scope="session")
def fmus(tmp_path_factory) -> dict[str, Path]:
    """All FMUs, built once per session by ``build_fmu.py`` in a subprocess (as a user would)."""
    out = tmp_path_factory.mktemp("dist")
    proc = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--out", str(out)],
                          capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    return {p.stem: p for p in out.glob("*.fmu")}
