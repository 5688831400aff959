"""Bit-exact reproduction of the recorded DABLib Example I run (core-actuator.md §7.3, §7.7).

Example I (examples.md §1): Act, CV = 0.5 then 1.0 from 25 s, P1 = 3.5 MPa, P2 = 2.6 MPa,
T1 = 20 degC, f2 abrupt with strength 1 from 15 s, noise on, ode4, h = 0.0025 s.
Every value of every column must be equal, not merely close.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from dablib_fmi import FaultSchedule, Inputs, act

COLUMNS = [("CV", "CV"), ("F_t_per_h", "F"), ("P1_meas", "P1_meas"), ("P2_meas", "P2_meas"),
           ("T1_meas", "T1_meas"), ("X_meas", "X_meas"), ("F_meas", "F_meas")]


def example1(t_stop: float = 50.0):
    inputs = Inputs(t=[0.0, 25.0], CV=[0.5, 1.0], P1=3.5e6, P2=2.6e6, T1=20.0,
                    interpolation="previous")
    return act(inputs, t_stop, FaultSchedule(fault=2, strength=1.0, start=15.0))


@pytest.fixture(scope="module")
def run():
    return example1()


def test_time_axis(run, example1_record):
    assert np.array_equal(run["t"], example1_record["t_s"])


@pytest.mark.parametrize("recorded, ours", COLUMNS)
def test_column_bit_exact(run, example1_record, recorded, ours):
    ref = example1_record[recorded]
    got = run[ours]
    diff = np.nonzero(ref.view(np.int64) != got.view(np.int64))[0]
    assert diff.size == 0, (
        f"{ours}: first differing sample t = {diff[0]} s: recorded {ref[diff[0]]!r}, "
        f"ours {got[diff[0]]!r} (|d| = {abs(ref[diff[0]] - got[diff[0]]):.3g})"
    )


def test_fault_onset_instant(run, example1_record):
    # f2 from 15 s: 0 at the major evaluation t = 15 (F unchanged), full strength after it.
    assert run["f"][15] == 0.0 and run["f"][16] == 1.0
    assert run["F"][15] == example1_record["F_t_per_h"][15]


_INTERPRETED = """
import json, sys
sys.path.insert(0, {repo!r})
from tests.test_example1_recorded import example1
r = example1(6.0)
print(json.dumps({{n: r[n].tolist() for n in r.names}}))
"""


def test_interpreted_path_identical_bits(run):
    """The same source without numba (DABLIB_FMI_JIT=0) gives identical bits (0-6 s)."""
    repo = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    env = dict(os.environ, DABLIB_FMI_JIT="0")
    out = subprocess.run([sys.executable, "-c", _INTERPRETED.format(repo=repo)], env=env,
                         capture_output=True, text=True, timeout=900, check=True)
    slow = json.loads(out.stdout)
    for name in run.names:
        assert np.array(slow[name]).tobytes() == run[name][:7].tobytes(), name
