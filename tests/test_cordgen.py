"""CorDGen (blocks.md §14): documented behaviour and the as-wired compatibility option."""

from __future__ import annotations

import gzip

import numpy as np
import pytest
from conftest import DATA

from dablib_fmi import FaultSchedule, cordgen, dgen, scenario

MEAS = ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas")


def test_documented_routes_strength_to_selected_fault():
    # With DGen's own FGen profile, CorDGen is DGen (same sources, Act, ZOH and seeds).
    sched = scenario(19, "abrupt-large").schedule
    a = cordgen(sched, 905.0)
    b = dgen(19, "abrupt-large", t_stop=905.0)
    assert a.data.tobytes() == b.data.tobytes()
    assert a["F_meas"][903] != dgen(None, "abrupt-small", t_stop=905.0)["F_meas"][903]


def test_as_wired_ignores_the_selector():
    # As wired, the actuator receives the zero fault vector: outputs 1-6 are NO FAULT's.
    sched = FaultSchedule(fault=19, strength=0.75, start=900.0, direction=-1)
    a = cordgen(sched, 905.0, as_wired=True)
    none = dgen(None, "abrupt-small", t_stop=905.0)
    for name in MEAS:
        assert np.array_equal(a[name], none[name]), name
    assert a["f"][901] == -0.75 and a["f"][900] == 0.0


# --------------------------------------------------------------------------------------------
# Against blocks.md §14 with data independent of this package's DGen: the DGen reference
# outputs of ../shared/data/dgen-reference/ (an implementation written only from the spec,
# ode4, noise on, seeds of DABLib; exact values).  CorDGen has "the same sources, the same Act
# (noise on), the same ZOH 1 s and the same output order as DGen outputs 1-6", so:
# documented routing f = FSel-vector(f(i))  -> outputs 1-6 equal the reference of that fault;
# as wired (the inner FSel is NO FAULT)    -> outputs 1-6 equal the NO FAULT reference.
# Schedules are written out from performance-indexes.md §5 Step I (start 900 s; abrupt: MFS
# 0.25 / 0.5 / 0.75, development 0; f13 incipient: MFS 1 over 900 s; direction -1 for f19).
# --------------------------------------------------------------------------------------------

STEP1_SCHEDULES = {
    "f07-abrupt-large": FaultSchedule(fault=7, strength=0.75, start=900.0),
    "f13-incipient": FaultSchedule(fault=13, strength=1.0, start=900.0, development_time=900.0),
    "f16-abrupt-medium": FaultSchedule(fault=16, strength=0.5, start=900.0),
    "f19-abrupt-large": FaultSchedule(fault=19, strength=0.75, start=900.0, direction=-1),
}


def reference(name: str) -> np.ndarray:
    """A DGen reference file (t = 0..1000 s, one row per second), values read exactly."""
    path = DATA / "dgen-reference" / f"{name}-ode4-1000s.csv.gz"
    if not path.exists():
        pytest.fail(f"shared data file {path} is missing (set DABLIB_SHARED_DATA)")
    with gzip.open(path, "rt") as fh:
        return np.genfromtxt(fh, delimiter=",", names=True)


@pytest.fixture(scope="module")
def no_fault_reference() -> np.ndarray:
    return reference("none-abrupt-small")


def _bits(a: np.ndarray) -> bytes:
    return np.ascontiguousarray(a, dtype=np.float64).tobytes()


@pytest.mark.parametrize("name", sorted(STEP1_SCHEDULES))
def test_documented_routing_equals_reference_of_selected_fault(name, no_fault_reference):
    ref = reference(name)
    got = cordgen(STEP1_SCHEDULES[name], 1000.0)
    assert np.array_equal(got["t"], ref["t"])
    for col in MEAS:
        assert _bits(got[col]) == _bits(ref[col]), col
    assert _bits(got["f"]) == _bits(ref["f"])
    # and the fault is seen: F' after the onset differs from NO FAULT's
    assert not np.array_equal(got["F_meas"][901:], no_fault_reference["F_meas"][901:])


def test_documented_selector_decides_the_fault():
    """One strength profile (0.75 from 900 s), two selectors, two different references."""
    for fault, name in ((7, "f07-abrupt-large"), (19, "f19-abrupt-large")):
        sched = FaultSchedule(fault=fault, strength=0.75, start=900.0,
                              direction=-1 if fault == 19 else 1)
        got = cordgen(sched, 1000.0)
        assert _bits(got["F_meas"]) == _bits(reference(name)["F_meas"]), name


@pytest.mark.parametrize("name", ["f16-abrupt-medium", "f19-abrupt-large"])
def test_as_wired_equals_no_fault_reference(name, no_fault_reference):
    got = cordgen(STEP1_SCHEDULES[name], 1000.0, as_wired=True)
    for col in MEAS:
        assert _bits(got[col]) == _bits(no_fault_reference[col]), col
    sched = STEP1_SCHEDULES[name]
    s = sched.direction * sched.strength  # abrupt: the full signed strength after From
    assert got["f"][900] == 0.0 and np.all(got["f"][901:] == s)
