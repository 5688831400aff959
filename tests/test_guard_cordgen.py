"""The guard, round 2 (issue 21 item 6): CorDGen with several faults (blocks.md §14).

* The FGen profile is switched to the next fault only on a solver-grid time at or after the
  end of the previous fault (both profiles are 0 there), never before it ends;
* the f column is the signed profile value of the fault active at t (FGen, blocks.md §11),
  also when CorDGen is run as wired (zero fault vector to the actuator, §14), where the other
  columns are those of a run without any fault.
"""

from __future__ import annotations

import numpy as np
import pytest

from dablib_fmi import FaultSchedule, dgen
from dablib_fmi.sim.blocks import run_cordgen, segment_boundary

H = 0.0025
A = FaultSchedule(16, 0.5, 2.0, 6.0013)  # ends between grid points 6.0000 and 6.0025
B = FaultSchedule(18, 0.75, 8.0, 11.0, direction=1)


def test_segment_boundary_is_at_or_after_the_end():
    """The first grid point k*h >= end: 6.0013 s -> 6.0025 s; an end on the grid is kept;
    no grid point in [end, next start] -> None."""
    assert segment_boundary(A, B, H) == 2401 * H
    assert segment_boundary(FaultSchedule(16, 0.5, 2.0, 6.0), B, H) == 6.0
    assert segment_boundary(FaultSchedule(16, 0.5, 2.0, 8.0), B, H) == 8.0  # end = start
    assert segment_boundary(FaultSchedule(16, 0.5, 2.0, 7.999), B, H) == 8.0
    assert segment_boundary(FaultSchedule(16, 0.5, 2.0, 8.001), B, H) is None


def test_f_column_follows_each_profile_until_its_end():
    """f(t) = FGen(t) of A plus FGen(t) of B (disjoint): at t = 6 s, A is still on
    (6 < 6.0013): f = 0.5; B from its next grid point after 8 s: f(9) = 0.75, gone at 11 s."""
    data, labels = run_cordgen([A, B], 12.0)
    t = data["t"]
    want = [A.value(x) + B.value(x) for x in t]
    assert list(data["f"]) == want
    assert data["f"][6] == 0.5 and data["f"][7] == 0.0 and data["f"][9] == 0.75
    assert data["f"][11] == 0.0
    assert list(labels[:7]) == [16] * 7


def test_as_wired_f_column_is_every_profile_and_the_actuator_sees_no_fault():
    """§14 as wired: the actuator gets the zero vector, so CV ... T1' equal DGen's NO FAULT run
    bit for bit; the f column still is the profiles' value (A, then B)."""
    data, _ = run_cordgen([A, B], 12.0, as_wired=True)
    ref = dgen(None, "abrupt-small", 12.0).data
    for name in ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas"):
        np.testing.assert_array_equal(data[name], ref[name], err_msg=name)
    assert list(data["f"]) == [A.value(x) + B.value(x) for x in data["t"]]
    assert data["f"][3] == 0.5 and data["f"][9] == 0.75


def test_overlapping_faults_are_refused():
    with pytest.raises(ValueError, match="overlap"):
        run_cordgen([FaultSchedule(16, 0.5, 2.0, 9.0), B], 12.0)
