"""Shared fixtures: the data directory ../shared/data beside the repository (never copied)."""

from __future__ import annotations

import os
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
