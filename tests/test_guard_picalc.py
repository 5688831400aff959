"""The guard, round 2 (issue 21 item 6): PICalc formulas pinned by hand-derived cases.

One scenario H exercises all twelve indexes of performance-indexes.md §4 with values that the
spec's worked examples (§6) do not reach: a fault that ends inside the benchmark zone, false
alarms before and after it, a recovery of both decisions, CID high at the final sample, and an
indicated fault vector for dacc.  Every expected value is derived by hand below from the
sampled algorithm of §3 (§3.4 steps 1-6, §3.5, §3.6); none comes from this code.  A second
case pins t_to's capture to the benchmark zone (§3.2).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dablib_fmi.workbench.picalc import INDEX_NAMES, picalc_trace

K = np.arange(31)  # h = 1 s, t = 0 ... 30 s
T_ON, T_HOR = 2.0, 28.0  # benchmark "Other": BZ = {2 <= t < 28}, last BZ sample k = 27


def _between(a: int, b: int) -> np.ndarray:
    """1.0 for a <= k < b."""
    return ((a <= K) & (K < b)).astype(float)


def scenario_h():
    fs = np.zeros(K.size)
    fs[7:11] = [0.1, 0.2, 0.3, 0.4]  # ramp from k = 7 ...
    fs[11:20] = 0.4  # ... held, and gone from k = 20: t_from = 7, t_to = 20 (§3.2)
    dd = _between(4, 6) + _between(9, 22) + _between(25, 26)
    pid = _between(3, 5) + _between(12, 24)
    cid = 2.0 * _between(14, 16) + 1.0 * (K >= 26)
    ffid = (K <= 8).astype(float)
    f = np.zeros((K.size, 19))
    f[K >= 29, 2] = 1.0  # f3 indicated from k = 29
    f[K >= 29, 6] = 0.5  # f7 indicated (>= 0.5) from k = 29
    f[:, 11] = 0.4  # below the threshold: never counted
    f[:, 12] = -1.0  # negative indications are not counted (§1.1)
    return picalc_trace(K * 1.0, fs, dd, pid, cid, ffid, f, benchmark="Other", t_on=T_ON,
                        t_hor=T_HOR)


@pytest.fixture(scope="module")
def h():
    return scenario_h()


def test_h_measured_fault_times(h):
    """t_from = first BZ sample with fs != 0 (k = 7); t_to = the falling edge at k = 20."""
    assert (h.t_from[-1], h.t_to[-1]) == (7.0, 20.0)


# Hand derivation of the final values (held from k = 27, the last sample with t < t_hor):
#   Detection (X = DD >= 0.5, E = BZ).  Rising edges at k = 4, 9, 25; only k = 9 lies in BZF
#   (fs[9] = 0.3 != 0): t_dt = 9 - 7 = 2, fs_d = fs[9] = 0.3.  Falling edges at k = 6
#   (t_to unknown -> -1), 22 (22 - 20 = 2) and 26 (26 - 20 = 6): t_drt = 6.
#   I_T (samples j < 27 with BZF, DD, t_dt >= 0.5; T is set at k = 9 before the integral):
#   j = 9..19 -> 11 s; C = elapsed(t_to, t_from) = 20 - 7 = 13 s: r_td = 11/13.
#   I_F (BZFF = {2..6, 20..27} with DD, j < 27): j = 4, 5, 20, 21, 25 -> 5 s;
#   D = (27 - t_to) + (t_from - t_on) = 7 + 5 = 12 s: r_fd = 5/12.
#   Isolation (X = PID, E = BZ and t_dt >= 0).  Rising edge k = 3 is in BZFF (ignored), k = 12
#   in BZF: t_it = 12 - 7 = 5, fs_i = fs[12] = 0.4.  Falling edge k = 5 ignored (t_dt = -1
#   then, E off); k = 24: t_irt = 24 - 20 = 4.  I_T: j = 12..19 -> 8 s: r_ti = 8/13.
#   I_F: j = 3, 4 (integrals run whatever E is) and 20..23 -> 6 s: r_fi = 6/12.
#   Mismatch: at k = 27, I_C (samples j < 27 in BZ) = 2 + 2 (k = 14, 15) + 1 (k = 26) = 5;
#   r_mi = 5/(27 - t_on) = 5/25 (ratio before the integral advances, §3.5, §3.6).
#   dacc at the last sample k = 30: f3 and f7 indicated, FFID = 0: 1/2.
FINAL_H = {"t_dt": 2.0, "t_drt": 6.0, "r_fd": 5 / 12, "r_td": 11 / 13, "fs_d": 0.3,
           "t_it": 5.0, "t_irt": 4.0, "r_fi": 6 / 12, "r_ti": 8 / 13, "r_mi": 5 / 25,
           "fs_i": 0.4, "dacc": 1 / 2}


@pytest.mark.parametrize("name", INDEX_NAMES)
def test_h_final_value(h, name):
    assert h.final.as_dict()[name] == pytest.approx(FINAL_H[name], rel=1e-12)


def test_h_final_is_frozen_from_the_last_zone_sample(h):
    """§3.7: the eleven zone-gated indexes hold from k = 27; dacc is instantaneous."""
    for k in (27, 28, 29):
        got = h.at(k).as_dict()
        for name in INDEX_NAMES[:11]:
            assert got[name] == pytest.approx(FINAL_H[name], rel=1e-12), (k, name)
    assert h.at(28).dacc == math.inf  # nothing indicated at k = 28 (FFID = 0, f below 0.5)


RUNNING_H = {
    # k: {index: hand value}
    8: {"t_dt": -1.0, "r_fd": -1.0, "t_it": -1.0, "dacc": 1.0},  # nothing detected yet
    9: {"t_dt": 2.0, "fs_d": 0.3, "r_td": 0 / 2, "r_fd": 2 / 5, "t_drt": -1.0},
    #   k = 9: I_T = 0 (j < 9), C = 9 - 7 = 2; I_F = 2 (j = 4, 5), D = 7 - 2 = 5
    10: {"r_td": 1 / 3, "dacc": math.inf},
    12: {"t_it": 5.0, "fs_i": 0.4, "r_ti": 0 / 5, "r_fi": 2 / 5, "r_mi": 0 / 10},
    #   k = 12: iso I_F = 2 (j = 3, 4), D = 5; I_C = 0
    15: {"r_mi": 2 / 13, "r_ti": 3 / 8},
    #   k = 15: I_C = 2 (k = 14 only: the ratio comes before the integral, §3.5) / (15 - 2);
    #   iso I_T = 3 (j = 12, 13, 14), C = 8
    16: {"r_mi": 4 / 14},
    22: {"t_drt": 2.0, "r_td": 11 / 13, "r_fd": 4 / 7},
    #   k = 22: C = 13 (t_to known); I_F = 2 + 2 (j = 20, 21), D = (22 - 20) + 5 = 7
    24: {"t_irt": 4.0, "r_fi": 6 / 9},
    26: {"t_drt": 6.0, "r_mi": 4 / 24},
}


@pytest.mark.parametrize("k", sorted(RUNNING_H))
def test_h_running_values(h, k):
    got = h.at(k).as_dict()
    for name, want in RUNNING_H[k].items():
        assert got[name] == pytest.approx(want, rel=1e-12, abs=1e-15), (k, name)


def _edge_case(fs, dd, t_on=5.0, t_hor=20.0, n=25):
    k = np.arange(n)
    zeros = np.zeros(n)
    return picalc_trace(k * 1.0, fs, dd, zeros, zeros, np.ones(n), np.zeros((n, 19)),
                        benchmark="Other", t_on=t_on, t_hor=t_hor)


def test_t_to_is_captured_only_inside_the_zone():
    """§3.2: t_to is captured at a falling edge of FP *inside* BZ.  BZ = {5 <= t < 20}.

    A fault that ends before t_on (fs = 0.5 for 1 <= k < 3) leaves t_to = -1; the later fault
    (fs = 0.5 for 8 <= k < 22) ends after t_hor, so t_to stays -1 to the end.  Hence with DD
    high for k >= 10: t_from = 8, t_dt = 2, r_td = I_T/C with C = now - t_from:
    at k = 19, I_T = 9 (j = 10..18) and C = 11: 9/11 (a t_to = 3 from outside the zone would
    make C = 0 and r_td = -1; a t_to = 22 is never reached inside the zone)."""
    k = np.arange(25)
    fs = np.where(((1 <= k) & (k < 3)) | ((8 <= k) & (k < 22)), 0.5, 0.0)
    tr = _edge_case(fs, (k >= 10).astype(float))
    assert tr.t_to.tolist() == [-1.0] * 25
    assert tr.t_from[-1] == 8.0
    assert tr.final.t_dt == 2.0
    assert tr.final.r_td == pytest.approx(9 / 11, rel=1e-12)
    assert tr.final.r_fd == pytest.approx(0 / 3, abs=0.0)  # D = t_from - t_on = 3, no false DD
