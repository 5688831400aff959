"""CorDGen (blocks.md §14): documented behaviour and the as-wired compatibility option."""

from __future__ import annotations

import numpy as np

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
