"""Tests of dablib_fmi.workbench.picalc against spec/performance-indexes.md (PI-spec) §6 and
spec/examples.md §5 (Example V).

Every expected number below is copied from the specification; none was produced with the
implementation under test.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from conftest import EXV_FS, EXV_K, EXV_T, pulse

from dablib_fmi.workbench.picalc import (
    INDEX_NAMES,
    PerformanceIndexes,
    benchmark_zone,
    compute_indexes,
    example_v_signals,
    picalc_trace,
)

NAN = float("nan")
TOL = 1e-6  # the spec prints 6 significant digits


def approx(x: float) -> object:
    return pytest.approx(x, abs=TOL)


def check(result: PerformanceIndexes, expected: dict[str, float]) -> None:
    got = result.as_dict()
    for name, value in expected.items():
        if math.isinf(value):
            assert got[name] == value, name
        else:
            assert got[name] == approx(value), name


# --------------------------------------------------------------------------------------------
# Common inputs of PI-spec §6.1 (ExV configuration, h = 0.1 s, k = 0..1000)
# --------------------------------------------------------------------------------------------

K, T, FS = EXV_K, EXV_T, EXV_FS  # the grid and fault strength of PI-spec §6.1 (conftest.py)


#: PI-spec §6.2: which decision signal drives each isolation element f1..f19
EX_V_F_SOURCE = {**dict.fromkeys((1, 2, 3), "FFID"), **dict.fromkeys((4, 5, 6, 7), "DGN1"),
                 **dict.fromkeys(range(8, 15), "PID"), **dict.fromkeys(range(15, 20), "DGN3")}


def example_i_inputs() -> tuple[np.ndarray, ...]:
    """ExV "Exemplary FDI Decision", built here from PI-spec §6.2 (examples.md §5)."""
    dd = pulse(35, 45) + pulse(50, 80) + pulse(90, 95)
    pid = pulse(45, 50)
    src = {"PID": pid, "DGN1": pulse(25, 35), "DGN3": pulse(30, 40)}
    cid = src["DGN1"] + src["DGN3"]
    src["FFID"] = np.where((pid == 0) & (cid == 0), 1.0, 0.0)
    f = np.empty((K.size, 19))
    for i in range(1, 20):
        f[:, i - 1] = src[EX_V_F_SOURCE[i]]
    return FS, dd, pid, cid, src["FFID"], f


def test_example_v_signals_match_spec():
    """picalc.example_v_signals (the library's ExV inputs) equals PI-spec §6.2 signal by
    signal, the fault vector f column by column."""
    s = example_v_signals()
    fs, dd, pid, cid, ffid, f = example_i_inputs()
    assert np.array_equal(s["t"], T) and np.array_equal(s["fs"], fs)
    for name, want in (("DD", dd), ("PID", pid), ("CID", cid), ("FFID", ffid)):
        assert np.array_equal(s[name], want), name
    assert s["f"].shape == (1001, 19)
    for i in range(19):
        assert np.array_equal(s["f"][:, i], f[:, i]), f"f{i + 1}"


@pytest.mark.parametrize("t,ones", [
    (10.0, (1, 2, 3)),                        # no decision: FFID only
    (27.0, (4, 5, 6, 7)),                     # DGN1 (25-35 s)
    (32.0, (4, 5, 6, 7, 15, 16, 17, 18, 19)),  # DGN1 and DGN3 (30-40 s)
    (37.0, (15, 16, 17, 18, 19)),             # DGN3 only
    (47.0, tuple(range(8, 15))),              # PID (45-50 s)
    (60.0, (1, 2, 3)),
])
def test_example_v_fault_vector_by_hand(t, ones):
    """f at chosen instants, read off PI-spec §6.2 by hand (pulse edges excluded)."""
    f = example_v_signals()["f"][round(t * 10)]
    assert {i + 1 for i in np.flatnonzero(f == 1.0)} == set(ones)
    assert np.all((f == 0.0) | (f == 1.0))


def run_ex(dd, pid, cid, ffid, f):
    return picalc_trace(T, FS, dd, pid, cid, ffid, f, benchmark="Other", t_on=0.0, t_hor=100.0)


@pytest.fixture(scope="module")
def ex1():
    _, dd, pid, cid, ffid, f = example_i_inputs()
    return run_ex(dd, pid, cid, ffid, f)


def idx(t: float) -> int:
    return round(t * 10)


# --------------------------------------------------------------------------------------------
# Example I (PI-spec §6.2, Manual Fig. 26)
# --------------------------------------------------------------------------------------------

EX1_FINAL = {
    "t_dt": 25.0,
    "t_drt": 20.0,
    "r_fd": 9.9 / 50.0,  # 0.198
    "r_td": 34.8 / 49.9,  # 0.697395
    "fs_d": 1.0,
    "t_it": 20.0,
    "t_irt": -1.0,
    "r_fi": 0.0,
    "r_ti": 4.9 / 49.9,  # 0.0981964
    "r_mi": 19.8 / 99.9,  # 0.198198
    "fs_i": 0.804,
    "dacc": 0.25,
}


def test_example_i_final_values(ex1):
    check(ex1.final, EX1_FINAL)
    check(ex1.final, {"r_fd": 0.198, "r_td": 0.697395, "r_ti": 0.0981964, "r_mi": 0.198198})


def test_example_i_final_held_from_99_9(ex1):
    assert ex1.at(idx(99.9)) == ex1.at(idx(100.0)) == ex1.final


def test_example_i_measured_fault_times(ex1):
    assert ex1.t_from[-1] == approx(25.1)
    assert ex1.t_to[-1] == approx(75.0)


def test_compute_indexes_equals_trace_final(ex1):
    fs, dd, pid, cid, ffid, f = example_i_inputs()
    r = compute_indexes(T, fs, dd, pid, cid, ffid, f, t_on=0.0, t_hor=100.0)
    assert r == ex1.final


# Running values, S column of PI-spec §6.2:
# t, t_dt, t_drt, r_fd, r_td, fs_d, t_it, r_ti, r_mi, fs_i, dacc
EX1_RUNNING = [
    (35.1, 10, -1, 0, 0, 0.404, -1, -1, -1, -1, 0.2),
    (40.0, 10, -1, 0, 0.328859, 0.404, -1, -1, -1, -1, 0.25),
    (45.0, 10, -1, 0, 0.497487, 0.404, -1, -1, -1, -1, 0.25),
    (45.1, 10, -1, 0, 0.495, 0.404, 20, 0, 0.439024, 0.804, 0.142857),
    (50.0, 10, -1, 0, 0.39759, 0.404, 20, 0.196787, 0.396, 0.804, 0.25),
    (50.1, 25, -1, 0, 0.396, 1, 20, 0.196, 0.39521, 0.804, 0.25),
    (60.0, 25, -1, 0, 0.567335, 1, 20, 0.140401, 0.33, 0.804, 0.25),
    (75.0, 25, -1, 0, 0.697395, 1, 20, 0.0981964, 0.264, 0.804, 0.25),
    (75.1, 25, -1, 0.00396825, 0.697395, 1, 20, 0.0981964, 0.263648, 0.804, 0.25),
    (80.0, 25, 5, 0.166113, 0.697395, 1, 20, 0.0981964, 0.2475, 0.804, 0.25),
    (90.1, 25, 5, 0.124378, 0.697395, 1, 20, 0.0981964, 0.219756, 0.804, 0.25),
    (95.0, 25, 20, 0.219512, 0.697395, 1, 20, 0.0981964, 0.208421, 0.804, 0.25),
    (99.9, 25, 20, 0.198, 0.697395, 1, 20, 0.0981964, 0.198198, 0.804, 0.25),
    (100.0, 25, 20, 0.198, 0.697395, 1, 20, 0.0981964, 0.198198, 0.804, 0.25),
]
EX1_RUNNING_NAMES = (
    "t_dt", "t_drt", "r_fd", "r_td", "fs_d", "t_it", "r_ti", "r_mi", "fs_i", "dacc",
)  # fmt: skip


@pytest.mark.parametrize("row", EX1_RUNNING, ids=[f"t={r[0]}" for r in EX1_RUNNING])
def test_example_i_running_values(ex1, row):
    t, *values = row
    check(ex1.at(idx(t)), dict(zip(EX1_RUNNING_NAMES, values, strict=True)))


def test_example_i_running_until_35s_all_minus_one(ex1):
    # "0.0 – 35.0: −1" for every index except dacc; t_irt and r_fi −1 before 45.1 s
    block = ex1.values[: idx(35.0) + 1, :11]
    assert np.all(block == -1.0)


def test_example_i_t_irt_and_r_fi(ex1):
    # "t_irt = −1 and r_fi = 0 from 45.1 s on; −1 before."
    k = idx(45.1)
    assert np.all(ex1.series("t_irt") == -1.0)
    assert np.all(ex1.series("r_fi")[:k] == -1.0)
    assert np.all(ex1.series("r_fi")[k:] == 0.0)


def test_example_i_dacc_time_course(ex1):
    # dacc 0.25, 0.111 for 30.1–34.9, 0.2 for 35.0–39.9 (PI-spec §6.2); examples.md §5:
    # 1/9 on 30–35 s, 0.2 on 35–40 s, 1/7 on 45–50 s, 0.25 elsewhere.
    dacc = ex1.series("dacc")
    expected = np.full(K.shape, 0.25)
    expected[idx(30.1) : idx(34.9) + 1] = 1 / 9
    expected[idx(35.0) : idx(39.9) + 1] = 0.2
    expected[idx(45.1) : idx(49.9) + 1] = 1 / 7
    np.testing.assert_allclose(dacc, expected, rtol=0, atol=1e-12)
    assert dacc[idx(32.0)] == pytest.approx(0.111, abs=5e-4)
    assert dacc[idx(47.0)] == pytest.approx(0.142857, abs=TOL)


def test_example_i_scope_narrative(ex1):
    # t_dt −1 → 10 at 35 s → 25 at 50 s; t_drt −1 → 5 at 80 s → 20 at 95 s (PI-spec §6.2)
    t_dt, t_drt = ex1.series("t_dt"), ex1.series("t_drt")
    assert t_dt[idx(35.0)] == -1 and t_dt[idx(35.1)] == approx(10)
    assert t_dt[idx(50.0)] == approx(10) and t_dt[idx(50.1)] == approx(25)
    assert t_drt[idx(79.9)] == -1 and t_drt[idx(80.0)] == approx(5)
    assert t_drt[idx(94.9)] == approx(5) and t_drt[idx(95.0)] == approx(20)


# --------------------------------------------------------------------------------------------
# Example V display (examples.md §5, Manual Fig. 33), with the tolerances of its "Python test"
# --------------------------------------------------------------------------------------------


def test_example_v_input_patterns():
    _, dd, pid, cid, ffid, _ = example_i_inputs()

    def on(sig, value, a, b):  # value on the open interval (a, b) s
        return np.all(sig[idx(a) + 1 : idx(b)] == value)

    assert on(dd, 1, 35, 45) and on(dd, 1, 50, 80) and on(dd, 1, 90, 95)
    assert dd.sum() == 99 + 299 + 49
    assert on(pid, 1, 45, 50) and pid.sum() == 49
    assert on(cid, 1, 25, 30) and on(cid, 2, 30, 35) and on(cid, 1, 35, 40)
    assert cid[idx(25.0)] == 0 and cid[idx(40.0)] == 0 and cid[idx(60.0)] == 0
    assert on(ffid, 1, 0, 25) and on(ffid, 1, 40, 45) and on(ffid, 1, 50, 100)
    assert on(ffid, 0, 25, 40) and on(ffid, 0, 45, 50)


EX5_DISPLAY = {  # name: (displayed value, tolerance)
    "t_dt": (25, 0.1),
    "t_drt": (20, 0.1),
    "r_fd": (0.1989, 0.002),
    "r_td": (0.6984, 0.002),
    "fs_d": (1, 0.0),
    "t_it": (20, 0.1),
    "t_irt": (-1, 0.0),
    "r_fi": (0, 0.0),
    "r_ti": (0.09786, 0.002),
    "r_mi": (0.1993, 0.002),
    "fs_i": (0.804, 0.004),
    "dacc": (0.25, 0.0),
}


@pytest.mark.parametrize("name", INDEX_NAMES)
def test_example_v_display_values(ex1, name):
    value, tol = EX5_DISPLAY[name]
    got = ex1.final.as_dict()[name]
    if tol == 0.0:
        assert got == value
    else:
        assert abs(got - value) <= tol


def test_example_v_left_riemann_values_at_100s():
    # examples.md §5: a left-Riemann sum on the 0.1 s grid evaluated at t = 100 s gives
    # r_fd 0.1976, r_td 0.6974, r_ti 0.0982, r_mi 0.1980. With the zone still open at t = 100 s
    # (End of Benchmark Zone > 100 s, PI-spec §6.2 note / §8-Q2) the sampled rule is that sum.
    fs, dd, pid, cid, ffid, f = example_i_inputs()
    r = compute_indexes(T, fs, dd, pid, cid, ffid, f, t_on=0.0, t_hor=100.05)
    for name, value in {"r_fd": 0.1976, "r_td": 0.6974, "r_ti": 0.0982, "r_mi": 0.1980}.items():
        assert r.as_dict()[name] == pytest.approx(value, abs=5e-5), name


# --------------------------------------------------------------------------------------------
# Example II (PI-spec §6.3, Manual Fig. 27): DD = PID, CID = 0, FFID = 1, f = 0
# --------------------------------------------------------------------------------------------


def run_ex2(decision: np.ndarray):
    z = np.zeros_like(T)
    return run_ex(decision, decision, z, np.ones_like(T), np.zeros((T.size, 19)))


@pytest.mark.parametrize("a, b", [(20, 70), (20, 80)], ids=["case1", "case2"])
def test_example_ii_decision_before_fault(a, b):
    r = run_ex2(pulse(a, b)).final
    values = r.as_dict()
    assert all(values[name] == -1.0 for name in INDEX_NAMES[:11])
    assert r.dacc == 1.0


def test_example_ii_case3_proper_detection():
    tr = run_ex2(pulse(30, 70))
    r_td = 39.9 / 49.9  # 0.799599
    check(
        tr.final,
        {
            "t_dt": 5, "t_drt": -1, "r_fd": 0, "r_td": r_td, "fs_d": 0.204,
            "t_it": 5, "t_irt": -1, "r_fi": 0, "r_ti": r_td, "r_mi": 0, "fs_i": 0.204,
            "dacc": 1,
        },
    )  # fmt: skip
    assert tr.final.r_td == approx(0.799599)
    # Manual display 0.7993 (F); S must stay within the examples.md rate tolerance of it
    assert abs(tr.final.r_td - 0.7993) <= 0.002
    assert np.all(tr.series("dacc") == 1.0)


# --------------------------------------------------------------------------------------------
# Example III (PI-spec §6.4, Manual Fig. 28): continuous decision thresholded at 0.5
# --------------------------------------------------------------------------------------------


def test_example_iii_ramp_decision():
    dd = np.select([K <= 300, K < 400, K < 800], [0.0, (K - 300) / 100, 1.0], 0.0)
    z = np.zeros_like(T)
    r = run_ex(dd, dd, z, np.ones_like(T), np.zeros((T.size, 19))).final
    r_td = 40.0 / 49.9  # 0.801603
    check(
        r,
        {
            "t_dt": 9.9, "t_drt": 5, "r_fd": 5.0 / 50.0, "r_td": r_td, "fs_d": 0.4,
            "t_it": 9.9, "t_irt": 5, "r_fi": 0.1, "r_ti": r_td, "r_mi": 0, "fs_i": 0.4,
            "dacc": 1,
        },
    )  # fmt: skip
    assert r.r_td == approx(0.801603)
    assert r.r_fd == approx(0.1)


# --------------------------------------------------------------------------------------------
# Example IV (PI-spec §6.5): Step I, f16, abrupt-medium, 1 s sampling
# --------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def ex4():
    k = np.arange(1601)
    fs = np.where(k >= 901, 0.5, 0.0)
    dd = (((400 <= k) & (k <= 419)) | (k >= 930)).astype(float)
    pid = (k >= 1000).astype(float)
    cid = ((950 <= k) & (k <= 999)).astype(float)
    ffid = (k < 930).astype(float)
    f = np.zeros((k.size, 19))
    f[:, 15] = pid  # f16
    f[:, 11] = cid  # f12
    return picalc_trace(k * 1.0, fs, dd, pid, cid, ffid, f, benchmark="I", fault=16,
                        mode="abrupt-medium")  # fmt: skip


def test_example_iv_zone_and_fault_times(ex4):
    assert (ex4.t_on, ex4.t_hor) == (300.0, 1500.0)
    assert ex4.t_from[-1] == 901.0
    assert ex4.t_to[-1] == -1.0


def test_example_iv_final_values(ex4):
    check(
        ex4.final,
        {
            "t_dt": 29, "t_drt": -1, "r_fd": 20 / 601, "r_td": 569 / 598, "fs_d": 0.5,
            "t_it": 99, "t_irt": -1, "r_fi": 0, "r_ti": 499 / 598, "r_mi": 50 / 1199,
            "fs_i": 0.5, "dacc": 1,
        },
    )  # fmt: skip
    check(
        ex4.final,
        {"r_fd": 0.0332779, "r_td": 0.951505, "r_ti": 0.834448, "r_mi": 0.0417014},
    )
    # final = value at k = 1499, held
    assert ex4.at(1499) == ex4.final


def test_example_iv_running_checks(ex4):
    r = ex4.at(929)
    assert all(v == -1.0 for v in list(r.as_dict().values())[:11]) and r.dacc == 1.0
    check(ex4.at(930), {"t_dt": 29, "r_fd": 0.0332779, "r_td": 0, "fs_d": 0.5, "dacc": math.inf})
    assert np.all(np.isposinf(ex4.series("dacc")[930:950]))
    check(ex4.at(950), {"r_td": 0.408163, "dacc": 1})
    check(ex4.at(1000), {"t_it": 99, "r_fi": 0, "r_ti": 0, "r_mi": 50 / 700})
    check(ex4.at(1000), {"r_mi": 0.0714286})
    check(ex4.at(1200), {"r_td": 0.90301, "r_ti": 0.668896, "r_mi": 0.0555556})


# --------------------------------------------------------------------------------------------
# Edge cases E1–E9 (PI-spec §6.6): h = 1 s, k = 0..20, t_on = 0, t_hor = 20, finals at t = 19,
# FFID = 1, f = 0, CID = 0, PID = 0 unless stated
# --------------------------------------------------------------------------------------------

KE = np.arange(21)


def edge(fs, dd, pid=None, cid=None, ffid=None, t_on=0.0):
    z = np.zeros(KE.size)
    return picalc_trace(
        KE * 1.0, fs, dd, z if pid is None else pid, z if cid is None else cid,
        np.ones(KE.size) if ffid is None else ffid, np.zeros((KE.size, 19)),
        t_on=t_on, t_hor=20.0,
    )  # fmt: skip


def step(k0: int, value: float = 1.0) -> np.ndarray:
    return np.where(k0 <= KE, value, 0.0)


ISOLATION_MINUS_ONE = {name: -1 for name in ("t_it", "t_irt", "r_fi", "r_ti", "r_mi", "fs_i")}
ALL_MINUS_ONE = {name: -1 for name in INDEX_NAMES[:11]}


def test_e1_detection_at_fault_start_blocks_true_rate():
    tr = edge(step(5, 0.5), step(5))
    check(tr.final, {"t_dt": 0, "r_fd": 0, "r_td": 0, "fs_d": 0.5, **ISOLATION_MINUS_ONE})
    assert tr.at(19) == tr.final


def test_e2_normal_case():
    check(edge(step(5, 0.5), step(6)).final, {"t_dt": 1, "r_td": 13 / 14})
    check(edge(step(5, 0.5), step(6)).final, {"r_td": 0.928571})


def test_e3_fault_free_run():
    dd = ((3 <= KE) & (KE < 6)).astype(float)
    check(edge(np.zeros(KE.size), dd).final, {**ALL_MINUS_ONE, "dacc": 1})


def test_e4_nothing_indicated_gives_infinite_dacc():
    r = edge(step(5, 0.5), step(6), ffid=np.zeros(KE.size)).final
    check(r, {"t_dt": 1, "r_td": 0.928571, "dacc": math.inf})


def test_e5_fault_present_at_t_on():
    tr = edge(np.full(KE.size, 0.5), step(6), t_on=2.0)
    assert tr.t_from[-1] == 2.0
    check(tr.final, {"t_dt": 4, "r_fd": -1, "r_td": 13 / 17})
    check(tr.final, {"r_td": 0.764706})


def test_e6_decision_high_before_fault():
    check(edge(step(5, 0.5), step(3)).final, {**ALL_MINUS_ONE, "dacc": 1})


def test_e7_isolation_without_detection():
    cid = ((10 <= KE) & (KE < 12)).astype(float)
    r = edge(step(5, 0.5), np.zeros(KE.size), pid=step(8), cid=cid).final
    check(
        r,
        {
            "t_it": 3, "fs_i": 0.5, "r_mi": 2 / 19, "r_fi": -1, "r_ti": -1, "t_irt": -1,
            "t_dt": -1, "t_drt": -1, "r_fd": -1, "r_td": -1, "fs_d": -1,
        },
    )  # fmt: skip
    check(r, {"r_mi": 0.105263})


def test_e8_signed_fault_strength():
    r = edge(step(5, -0.5), step(7), pid=step(9)).final
    check(
        r,
        {
            "t_dt": 2, "fs_d": -0.5, "r_td": 0.857143, "t_it": 4, "fs_i": -0.5,
            "r_ti": 0.714286, "r_mi": 0,
        },
    )  # fmt: skip


def test_e9_post_fault_decision_counts_as_false_detection():
    fs = np.where((5 <= KE) & (KE < 12), 1.0, 0.0)
    dd = (((7 <= KE) & (KE < 10)) | (KE >= 14)).astype(float)
    tr = edge(fs, dd)
    assert (tr.t_from[-1], tr.t_to[-1]) == (5.0, 12.0)
    check(tr.final, {"t_dt": 2, "t_drt": -1, "r_fd": 5 / 12, "r_td": 3 / 7})
    check(tr.final, {"r_fd": 0.416667, "r_td": 0.428571})


# --------------------------------------------------------------------------------------------
# Zones from the mask parameters (PI-spec §5.3, §5.4, Manual Table 29)
# --------------------------------------------------------------------------------------------

ABRUPT_SMB = {1, 7, 8, 10, 12, 13, 14, 16, 18, 19}
ABRUPT_B_ONLY = {2, 11, 15, 17}
INCIPIENT_T_HOR = {2: 85500, 3: 85500, 5: 85500, 6: 85500, 9: 85500, 11: 85500, 18: 85500,
                   4: 5100, 17: 5100, 13: 2400}  # fmt: skip
MODES = ("abrupt-small", "abrupt-medium", "abrupt-large", "incipient")


def test_step_i_scenario_table():
    valid = 0
    for fault in range(1, 20):
        for mode in MODES:
            if mode == "incipient":
                expected = INCIPIENT_T_HOR.get(fault)
            elif fault in ABRUPT_SMB or (fault in ABRUPT_B_ONLY and mode == "abrupt-large"):
                expected = 1500
            else:
                expected = None
            if expected is None:
                with pytest.raises(ValueError, match="mode"):
                    benchmark_zone("I", fault, mode)
            else:
                assert benchmark_zone("I", fault, mode) == (300.0, float(expected))
                valid += 1
    assert valid == 44  # 34 abrupt + 10 incipient scenarios (BDef)


def test_step_i_no_fault():
    for mode in MODES[:3]:
        assert benchmark_zone("I", None, mode) == (300.0, 1500.0)
    with pytest.raises(ValueError, match="incipient"):
        benchmark_zone("I", None, "incipient")


def test_other_zone_and_defaults():
    assert benchmark_zone("Other", t_on=0, t_hor=100) == (0.0, 100.0)
    assert benchmark_zone("other", fault=3, mode="incipient", t_on=5, t_hor=6) == (5.0, 6.0)


@pytest.mark.parametrize("benchmark", ["II", "III"])
def test_steps_ii_iii_refused(benchmark):
    with pytest.raises(ValueError, match="benchmark"):
        benchmark_zone(benchmark, 1, "abrupt-small", t_on=0, t_hor=10)


# --------------------------------------------------------------------------------------------
# Result type
# --------------------------------------------------------------------------------------------


def test_performance_indexes_dataclass(ex1):
    r = ex1.final
    assert tuple(r.as_dict()) == INDEX_NAMES
    assert tuple(f.name for f in dataclasses.fields(PerformanceIndexes)) == INDEX_NAMES
    with pytest.raises(dataclasses.FrozenInstanceError):
        r.t_dt = 0.0  # type: ignore[misc]
    assert all(isinstance(v, float) for v in r.as_dict().values())


# --------------------------------------------------------------------------------------------
# Invalid inputs
# --------------------------------------------------------------------------------------------


def good_inputs(n: int = 21) -> dict[str, object]:
    z = np.zeros(n)
    return {
        "t": np.arange(n) * 1.0, "fs": z.copy(), "DD": z.copy(), "PID": z.copy(),
        "CID": z.copy(), "FFID": np.ones(n), "f": np.zeros((n, 19)),
    }  # fmt: skip


def call(**overrides):
    kwargs: dict[str, object] = {"t_on": 0.0, "t_hor": 20.0}
    inputs = good_inputs()
    for key, value in overrides.items():
        (inputs if key in inputs else kwargs)[key] = value
    order = ("t", "fs", "DD", "PID", "CID", "FFID", "f")
    return compute_indexes(*(inputs[k] for k in order), **kwargs)


def test_good_inputs_accepted():
    check(call(), {**ALL_MINUS_ONE, "dacc": 1})


def bad(value: float, n: int = 21) -> np.ndarray:
    a = np.zeros(n)
    a[3] = value
    return a


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"DD": np.zeros(20)}, r"DD must have the same length as t \(21\)"),
        ({"fs": np.zeros(22)}, r"fs must have the same length"),
        ({"CID": np.zeros((21, 1))}, r"CID must be a 1-D array"),
        ({"f": np.zeros((21, 18))}, r"f must have shape \(len\(t\), 19\)"),
        ({"f": np.zeros((19, 21))}, r"f must have shape"),
        ({"t": np.r_[0.0, 2.0, 1.0, np.arange(3, 21.0)]}, r"t must be strictly increasing"),
        ({"t": np.r_[0.0, 0.0, np.arange(2, 21.0)]}, r"t must be strictly increasing"),
        ({"t": np.arange(21.0) - 1.0}, r"t must be >= 0"),
        ({"t": np.r_[np.arange(20.0), NAN]}, r"t must not contain NaN"),
        ({"t": np.array([])}, r"t must be a non-empty"),
        ({"fs": bad(NAN)}, r"fs must not contain NaN"),
        ({"DD": bad(NAN)}, r"DD must not contain NaN"),
        ({"PID": bad(np.inf)}, r"PID must not contain NaN"),
        ({"f": np.full((21, 19), NAN)}, r"f must not contain NaN"),
        ({"fs": bad(1.5)}, r"fs .* must lie in \[-1, 1\]"),
        ({"fs": bad(-1.01)}, r"fs .* must lie in \[-1, 1\]"),
        ({"DD": bad(2.0)}, r"DD .* must lie in \[0, 1\]"),
        ({"DD": bad(-0.1)}, r"DD .* must lie in \[0, 1\]"),
        ({"PID": bad(1.1)}, r"PID .* must lie in \[0, 1\]"),
        ({"FFID": bad(-1.0)}, r"FFID .* must lie in \[0, 1\]"),
        ({"CID": bad(-1.0)}, r"CID .* must lie in \[0, 20\]"),
        ({"CID": bad(21.0)}, r"CID .* must lie in \[0, 20\]"),
        ({"f": np.full((21, 19), 1.5)}, r"f .* must lie in \[-1, 1\]"),
        ({"fault": 0}, r"fault must be an integer 1\.\.19"),
        ({"fault": 20}, r"fault must be an integer 1\.\.19"),
        ({"fault": "f1"}, r"fault must be an integer 1\.\.19"),
        ({"fault": 1.0}, r"fault must be an integer 1\.\.19"),
        ({"fault": True}, r"fault must be an integer 1\.\.19"),
        ({"mode": "abrupt"}, r"mode must be one of"),
        ({"benchmark": "IV"}, r"benchmark must be one of"),
        ({"benchmark": "II"}, r"benchmark='II' is refused"),
        ({"benchmark": "III"}, r"benchmark='III' is refused"),
        ({"t_on": None}, r"t_on is required"),
        ({"t_hor": None}, r"t_hor is required"),
        ({"t_on": -1.0}, r"t_on must be a finite time >= 0"),
        ({"t_hor": NAN}, r"t_hor must be a finite time >= 0"),
        ({"t_hor": math.inf}, r"t_hor must be a finite time >= 0"),
        ({"t_on": 20.0}, r"t_hor must be greater than t_on"),
        ({"t_on": 5.0, "t_hor": 2.0}, r"t_hor must be greater than t_on"),
        ({"benchmark": "I", "fault": 16}, r"t_on and t_hor are fixed"),
        ({"benchmark": "I", "fault": 3, "t_on": None, "t_hor": None}, r"no abrupt"),
    ],
)
def test_invalid_inputs(overrides, match):
    with pytest.raises(ValueError, match=match):
        call(**overrides)
