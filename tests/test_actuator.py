"""Verification of the whole actuator (CoreAct inside Act/ExtAct/ProcAct) against the spec.

Expected numbers come from core-actuator.md §7.2 (steady state, static characteristic), §7.3
(Example I trajectory: the noise-free S columns and the recorded R columns), §7.4 (start-up),
§7.5 (step responses), §7.6 (fault effects, travel limits, supply pressure, f7-like
temperatures) and examples.md §1 (Example I pass criteria), or are derived by hand from the
formulas (written out next to the assertion).  None is computed with dablib_fmi.

Operating point unless stated: P1 = 3.5 MPa, P2 = 2.6 MPa, T1 = 20 °C, Pz = 600 kPa, ode4,
h = 0.0025 s, noise off.

Tolerances: ``spec("29.4875")`` accepts +-1 unit of the last printed digit.  Where the spec
states a coarser tolerance (quasi-steady leak faults, §7.6) that tolerance is used and named.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STROKE, spec

from dablib_fmi.model.faults import FaultSchedule
from dablib_fmi.model.kernel import OUT_NAMES
from dablib_fmi.sim.blocks import Inputs, act, procact
from dablib_fmi.sim.engine import Engine

H = 0.0025
IDX = {n: i for i, n in enumerate(OUT_NAMES)}


class Run:
    """All kernel outputs of one noise-free run, sampled every ``dt`` seconds."""

    def __init__(self, t_stop, *, t=(0.0,), CV=0.5, P1=3.5e6, P2=2.6e6, T1=20.0, Pz=600000.0,
                 schedule=None, block="ExtAct", dt=H, noise=False):
        tt = np.asarray(t, dtype=float)
        cols = []
        for v in (CV, P1, P2, T1, Pz):
            a = np.asarray(v, dtype=float)
            cols.append(np.full(tt.shape, float(a)) if a.ndim == 0 else a)
        eng = Engine(block, noise=noise, schedule=schedule or FaultSchedule(), sources="table",
                     table=(tt, np.column_stack(cols)), interpolation="previous")
        self.rows = eng.run(t_stop, dt)
        self.dt = dt

    def __getitem__(self, name):
        return self.rows[:, IDX[name]]

    def at(self, name, t):
        i = int(round(t / self.dt))
        assert abs(self.rows[i, IDX["t"]] - t) < 1e-9
        return self.rows[i, IDX[name]]

    def window(self, name, a, b):
        t = self["t"]
        return self[name][(t >= a - 1e-9) & (t <= b + 1e-9)]


def first_time(t, x, level, start=0.0, rising=True):
    """First time >= start at which x reaches level, linearly interpolated between samples."""
    i0 = int(np.searchsorted(t, start - 1e-9))
    d = (x[i0:] - level) * (1.0 if rising else -1.0)
    j = int(np.argmax(d >= 0.0))
    assert d[j] >= 0.0, "level never reached"
    if j == 0:
        return t[i0]
    a, b = d[j - 1], d[j]
    return t[i0 + j - 1] + (-a) / (b - a) * (t[i0 + j] - t[i0 + j - 1])


def held_engine(**inputs):
    eng = Engine("ExtAct", noise=False, sources="held", schedule=inputs.pop("schedule", None))
    eng.set_inputs(CV=inputs.get("CV", 0.5), P1=3.5e6, P2=2.6e6, T1=20.0, Pz=600000.0,
                   f=np.zeros(19))
    return eng


# ------------------------------------------------------------------------------------------
# §7.2 steady state at CV = 0.5
# ------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def nominal():
    return Run(120.0)


@pytest.mark.parametrize("t", [30.0, 60.0, 120.0])
def test_steady_state_cv05(nominal, t):
    r = nominal
    # S column (t >= 30 s) and H column
    assert r.at("X_meas", t) == spec("0.500419")
    assert r.at("X_meas", t) == spec("0.5004189", 3)  # H (7 decimals, 3 units)
    assert r.at("X", t) * 1000.0 == spec("19.06596")
    assert r.at("F", t) == spec("29.48755")
    assert r.at("Fv", t) == spec("29.48755")
    assert r.at("Ps", t) == spec("143433.0")
    assert r.at("Ps_meas", t) == spec("0.143433")
    assert r.at("CVI_meas", t) == spec("0.48000")
    assert r.at("Pz_meas", t) == pytest.approx(0.6, abs=1e-15)
    # F' = F/40 = 0.7372 in Act
    assert r.at("F_meas", t) == spec("0.7372")


def test_steady_state_internal_states():
    eng = held_engine(CV=0.5)
    eng.do_step(48000)
    xc = eng.get_state()[0]
    z1, z2, p, m, v, x = xc
    assert x * 1000.0 == spec("19.25646")  # moving up: X + Db/2
    assert x - eng.outputs()[IDX["X"]] == pytest.approx(0.01 * STROKE / 2, abs=1e-9)
    assert m * 1000.0 == spec("17.635")  # S (drift from the isothermal 17.618 g, §8 item 6)
    assert p - 101325.0 == spec("143433.0")
    assert eng.outputs()[IDX["CVI_meas"]] == spec("0.48000")
    # CVI = -0.04 (CVP = 0), SP = CV
    assert 2 * eng.outputs()[IDX["CVI_meas"]] - 1 == spec("-0.04000")
    assert z2 / 0.30 == pytest.approx(0.5, abs=1e-12)
    assert abs(v) < 1e-9


# Static characteristic (H; S confirms 0.3, 0.4, 0.6, 0.7).  Reached from the CV = 0.5 steady
# state (step at 30 s, value at 120 s); X' does not depend on the approach direction.
STATIC = [(0.0, "0.000363", "359.333"), (0.1, "0.093646", "225.390"), (0.2, "0.191381", "138.263"),
          (0.3, "0.292498", "83.394"), (0.4, "0.395888", "49.731"), (0.5, "0.500419", "29.488"),
          (0.6, "0.604945", "17.485"), (0.7, "0.708321", "10.428"), (0.8, "0.809415", "6.290"),
          (0.9, "0.907119", "3.859")]


@pytest.mark.parametrize("cv, xm, f", STATIC)
def test_static_characteristic(cv, xm, f):
    r = Run(120.0, t=[0.0, 30.0], CV=[0.5, cv], dt=0.5)
    assert r.at("X_meas", 120.0) == spec(xm)
    assert r.at("F", 120.0) == spec(f)
    # the H formula X' = 0.5 + sin((CV + 0.0004 - 0.5)*60*3.1415926/180)
    h = 0.5 + math.sin((cv + 0.0004 - 0.5) * 60.0 * 3.1415926 / 180.0)
    assert r.at("X_meas", 120.0) == pytest.approx(h, abs=2e-6)


def test_static_characteristic_cv1_at_bound():
    r = Run(120.0, t=[0.0, 30.0], CV=[0.5, 1.0], dt=0.5)
    assert r.at("X_meas", 120.0) == pytest.approx(1.0, abs=1e-12)
    assert r.at("F", 120.0) == pytest.approx(0.0, abs=1e-9)


# ------------------------------------------------------------------------------------------
# §7.3 Example I trajectory and §7.4 start-up
# ------------------------------------------------------------------------------------------

EXAMPLE_I = dict(t=[0.0, 25.0], CV=[0.5, 1.0], P1=3.5e6, P2=2.6e6, T1=20.0,
                 interpolation="previous")
EXAMPLE_I_FAULT = FaultSchedule(2, 1.0, 15.0)  # FGen From 15, To inf, MFS 1, FDT 0, FSD 1

# t, F(R), F(S), X'(R, noisy), X'(S), Ps(S)
TRAJ = [
    (0, "359.98504", "359.98504", "0.00159", "0", "0"),
    (1, "359.98504", "359.98504", "0.00000", "0", "27238"),
    (2, "359.98504", "359.98504", "0.00002", "0", "55803"),
    (3, "326.50356", "326.50370", "0.01835", "0.01952", "82732"),
    (4, "136.04391", "136.04396", "0.19293", "0.19462", "102674"),
    (5, "63.33602", "63.33604", "0.34876", "0.34752", "121746"),
    (6, "33.02561", "33.02562", "0.47900", "0.47776", "140281"),
    (7, "29.88217", "29.90032", "0.49903", "0.49764", "143022"),
    (8, "29.72990", "29.74546", "0.49997", "0.49868", "143176"),
    (10, "29.57765", "29.58860", "0.50010", "0.49973", "143334"),
    (12, "29.52592", "29.52669", "0.50006", "0.50015", "143395"),
    (15, "29.49585", "29.49678", "0.49929", "0.50036", "143424"),
    (16, "8.87208", "8.86687", "0.49550", "0.49612", "158531"),
    (20, "8.71835", "8.71782", "0.49949", "0.49951", "159131"),
    (25, "8.68487", "8.68373", "0.50098", "0.50029", "159268"),
    (26, "5.49315", "5.49128", "0.59347", "0.59195", "175760"),
    (27, "3.55891", "3.55785", "0.67755", "0.67875", "192848"),
    (28, "2.43438", "2.43375", "0.75581", "0.75470", "209576"),
    (29, "0.38645", "0.38576", "0.79723", "0.79561", "227412"),
    (30, "0", "0", "0.79876", "0.80000", "246685"),
]


@pytest.fixture(scope="module")
def example_i_clean():
    """Example I, noise off, ExtAct (Act's outputs plus Pz', CVI', Ps'), every solver step."""
    return Run(50.0, t=EXAMPLE_I["t"], CV=EXAMPLE_I["CV"], schedule=EXAMPLE_I_FAULT)


@pytest.fixture(scope="module")
def example_i_act_clean():
    return act(Inputs(**EXAMPLE_I), 50.0, EXAMPLE_I_FAULT, noise=False, output_interval=H)


@pytest.fixture(scope="module")
def example_i_act_noisy():
    return act(Inputs(**EXAMPLE_I), 50.0, EXAMPLE_I_FAULT, noise=True, output_interval=H)


@pytest.mark.parametrize("t, fr, fs, xr, xs, ps", TRAJ)
def test_example_i_noise_free_trajectory(example_i_clean, t, fr, fs, xr, xs, ps):
    # S columns: deterministic (noise-free) implementation of the spec.
    r = example_i_clean
    if fs == "0":
        assert r.at("F", t) == pytest.approx(0.0, abs=1e-9)
    else:
        assert r.at("F", t) == spec(fs)
    if xs == "0":
        assert r.at("X_meas", t) == 0.0
    else:
        assert r.at("X_meas", t) == spec(xs)
    assert r.at("Ps", t) == (pytest.approx(0.0, abs=1e-6) if ps == "0" else spec(ps))


@pytest.mark.parametrize("t, fr, fs, xr, xs, ps", TRAJ)
def test_example_i_recorded_run(example_i_act_noisy, t, fr, fs, xr, xs, ps):
    # R columns (prueba1.mat): reproduced with the §3.3 noise generator (§7.3, §7.7).
    r = example_i_act_noisy
    i = int(round(t / H))
    assert r["t"][i] == t
    assert r["F"][i] == (pytest.approx(0.0, abs=1e-9) if fr == "0" else spec(fr))
    assert r["X_meas"][i] == spec(xr)


def test_example_i_act_matches_extact(example_i_act_clean, example_i_clean):
    # Act and ExtAct share outputs 1-6 (blocks.md §10).
    for name in ("F", "X_meas", "F_meas", "P1_meas", "P2_meas", "T1_meas"):
        assert np.array_equal(example_i_act_clean[name], example_i_clean[name])


def test_start_up_controller(example_i_clean):
    r = example_i_clean
    # CVI = 8.5e-7 at t = 0 and 0.31494 at 0.035 s; saturated at +1 from 0.070 s (§7.4)
    cvi = 2 * r["CVI_meas"] - 1
    assert cvi[0] == spec("8.5e-7")
    assert cvi[int(round(0.035 / H))] == spec("0.31494")
    assert np.all(cvi[1:14] == cvi[0])  # ZOH holds for 14 steps
    i70 = int(round(0.070 / H))
    assert cvi[i70 - 1] < 1.0
    assert np.all(cvi[i70:int(round(6.0 / H))] == 1.0)


def test_start_up_pressure_and_motion(example_i_clean):
    r = example_i_clean
    assert r.at("Ps", 1.0) == spec("27238")
    assert r.at("Ps", 2.0) == spec("55803")
    assert r.at("Ps", 2.8775) == spec("80267")
    # The rod starts to move (Fd > 0) at the major step t = 2.8775 s.  By hand with X = 0,
    # X_mem = 0, v = 0: Fd = 2*9.81 + 0.029*Ps - Fvc(0) - 60892*0.009525, Fvc(0) = 1767.146 N
    # (§7.1), i.e. Fd = 0 at Ps = 80259 Pa (§7.4 H).
    def fd(ps):
        return 19.62 + 0.029 * ps - 1767.146 - 60892.0 * 0.009525

    assert fd(r.at("Ps", 2.875)) < 0.0 < fd(r.at("Ps", 2.8775))
    assert (60892 * 0.009525 + 1767.146 - 19.62) / 0.029 == spec("80259")
    # X' becomes > 0 at t = 2.9075 s (x has crossed half the dead band)
    x = r["X_meas"]
    i = int(np.argmax(x > 0.0))
    assert r["t"][i] == pytest.approx(2.9075, abs=1e-9)
    assert np.all(x[:i] == 0.0)


def test_start_up_rod_integrator():
    eng = held_engine(CV=0.5)
    eng.do_step(int(round(2.8775 / H)))
    assert eng.get_state()[0][5] == 0.0  # x still at 0 at t = 2.8775 s
    eng.do_step(1)
    assert eng.get_state()[0][5] > 0.0  # moving after the step that starts at 2.8775 s


@pytest.mark.parametrize("level, t_cross", [(0.25, "4.34"), (0.45, "5.78"), (0.49, "6.10")])
def test_start_up_crossing_times(example_i_clean, level, t_cross):
    r = example_i_clean
    # printed with 2 decimals; sampled every 2.5 ms -> 1.5 units of the last digit
    assert first_time(r["t"], r["X_meas"], level) == spec(t_cross, 1.5)


# ------------------------------------------------------------------------------------------
# §7.5 step responses from the CV = 0.5 steady state
# ------------------------------------------------------------------------------------------

# CV step: X' end, t2 %, t10 %, t50 %, t63 %, t90 %, t98 %
STEPS = [
    (0.6, "0.60495", "0.170", "0.242", "0.590", "0.742", "1.452", "4.63"),
    (0.4, "0.39589", "0.273", "0.498", "1.608", "1.970", "2.705", "6.50"),
    (0.55, "0.55275", "0.220", "0.282", "0.640", "0.812", "2.185", "5.72"),
    (0.45, "0.44808", "0.320", "0.422", "0.980", "1.165", "2.383", "8.47"),
    (0.51, "0.51089", "0.370", "0.640", "1.595", "2.258", "4.993", "8.37"),
    (0.49, "0.48995", "0.768", "0.788", "1.823", "3.010", "7.995", "14.15"),
    (1.0, "0.99987", "0.155", "0.485", "2.410", "3.145", "4.888", "5.49"),
    (0.0, "0.00036", "0.403", "1.468", "6.633", "8.230", "11.49", "12.47"),
]
STEP_AT = 30.0
# The spec's "t63" column is the 1 - 1/e = 63.21 % time: with 63.0 % the 0.0 and 1.0 rows
# come out 0.025 s and 0.012 s early, with 63.21 % every row agrees to the printed digits.
T63 = 1.0 - math.exp(-1.0)


def _timing_tol(text: str) -> float:
    # the spec's instants are interpolated between solver steps; allow the printed resolution
    # plus one solver step and the ZOH phase (35 ms grid) effects: 3.5 ms for 3 decimals,
    # 7.5 ms for 2 decimals.  t98 lies on the flat tail, where 1e-6 in the end value moves the
    # instant by several ms, so 2-decimal t98 values get 10 ms.
    return 0.0035 if len(text.split(".")[1]) == 3 else 0.0075


@pytest.mark.parametrize("cv, x_end, t2, t10, t50, t63, t90, t98", STEPS)
def test_step_response(cv, x_end, t2, t10, t50, t63, t90, t98):
    r = Run(STEP_AT + 60.0, t=[0.0, STEP_AT], CV=[0.5, cv])
    t, x = r["t"], r["X_meas"]
    x0 = r.at("X_meas", STEP_AT)
    assert x0 == spec("0.500419")
    xe = x[-1]  # 60 s after the step
    assert xe == spec(x_end)
    up = xe > x0
    for frac, text in [(0.02, t2), (0.10, t10), (0.50, t50), (T63, t63), (0.90, t90)]:
        got = first_time(t, x, x0 + frac * (xe - x0), STEP_AT, up) - STEP_AT
        assert got == pytest.approx(float(text), abs=_timing_tol(text)), frac
    got = first_time(t, x, x0 + 0.98 * (xe - x0), STEP_AT, up) - STEP_AT
    assert got == pytest.approx(float(t98), abs=0.0035 if len(t98.split(".")[1]) == 3 else 0.01)
    # no overshoot
    after = x[t >= STEP_AT]
    assert (after.max() - xe if up else xe - after.min()) <= 1e-6


# ------------------------------------------------------------------------------------------
# §7.6 fault effects at full strength (fault abruptly at 30 s, CV = 0.5, values at 120 s)
# ------------------------------------------------------------------------------------------

CVI_048 = pytest.approx(0.48, abs=1e-5)  # H: no leak -> CVP = 0 -> CVI = -0.04 (§7.2)
ZERO = pytest.approx(0.0, abs=1e-9)
ONE = pytest.approx(1.0, abs=1e-12)
# quasi-steady leak faults: "F by < 0.003 t/h", "X' varies by < 2e-5", "a tolerance of
# about 1e-3 on CVI'" (§7.6)
LEAK_F, LEAK_X, LEAK_CVI = 0.003, 2e-5, 1e-3

FAULT_TABLE = {
    "f1=1": ((1, 1.0, 1), dict(F=spec("359.985"), X_meas=ZERO, Ps=spec("598675"),
                               Ps_meas=spec("0.59867"), CVI_meas=ONE)),
    "f1=0.5": ((1, 0.5, 1), dict(F=spec("29.5494"), X_meas=spec("0.50000"), Ps=spec("146802"),
                                 Ps_meas=spec("0.1468"), CVI_meas=pytest.approx(0.5, abs=1e-5))),
    "f2=1": ((2, 1.0, 1), dict(F=spec("8.6783"), X_meas=spec("0.50042"), Ps=spec("159290"),
                               Ps_meas=spec("0.15929"), CVI_meas=CVI_048)),
    "f2=0.5": ((2, 0.5, 1), dict(F=spec("16.0966"), X_meas=spec("0.50042"), Ps=spec("150340"),
                                 CVI_meas=CVI_048)),
    "f3=1": ((3, 1.0, 1), dict(F=spec("53.4784"), X_meas=spec("0.50042"), Ps=spec("137007"),
                               CVI_meas=CVI_048)),
    "f5=1": ((5, 1.0, 1), dict(F=spec("28.0132"), X_meas=spec("0.50042"), Ps=spec("143433"),
                               CVI_meas=CVI_048)),
    "f6=1": ((6, 1.0, 1), dict(F=spec("65.4861"), X_meas=spec("0.50042"), Ps=spec("143433"),
                               CVI_meas=CVI_048)),
    "f6=0.5": ((6, 0.5, 1), dict(F=spec("47.4868"))),
    "f9=1": ((9, 1.0, 1), dict(F=pytest.approx(30.2853, abs=LEAK_F),
                               X_meas=pytest.approx(0.49508, abs=LEAK_X), Ps=spec("142638"),
                               Ps_meas=spec("0.14264"),
                               CVI_meas=pytest.approx(0.7349, abs=LEAK_CVI))),
    "f9=0.5": ((9, 0.5, 1), dict(F=pytest.approx(30.2710, abs=LEAK_F),
                                 X_meas=pytest.approx(0.49517, abs=LEAK_X), Ps=spec("142652"),
                                 CVI_meas=pytest.approx(0.73041, abs=LEAK_CVI))),
    "f10=1": ((10, 1.0, 1), dict(F=spec("359.985"), X_meas=ZERO, Ps=spec("596184"),
                                 CVI_meas=ONE)),
    "f10=0.5": ((10, 0.5, 1), dict(F=pytest.approx(30.2813, abs=LEAK_F),
                                   X_meas=pytest.approx(0.49511, abs=LEAK_X),
                                   Ps=spec("285284"), Ps_meas=spec("0.28528"),
                                   CVI_meas=pytest.approx(0.73366, abs=LEAK_CVI))),
    "f11=1": ((11, 1.0, 1), dict(F=spec("29.4875"), X_meas=spec("0.50042"), Ps=spec("83400"),
                                 Ps_meas=spec("0.0834"), CVI_meas=CVI_048)),
    "f11=0.5": ((11, 0.5, 1), dict(F=spec("29.4875"), X_meas=spec("0.50042"),
                                   Ps=spec("113416"), CVI_meas=CVI_048)),
    "f13=1": ((13, 1.0, 1), dict(F=spec("118.3943"), X_meas=spec("0.50042"), Ps=spec("105676"),
                                 CVI_meas=CVI_048)),
    "f13=0.5": ((13, 0.5, 1), dict(F=spec("77.1933"), X_meas=spec("0.50042"),
                                   Ps=spec("116087"), CVI_meas=CVI_048)),
    "f13=-1": ((13, 1.0, -1), dict(F=ZERO, X_meas=ZERO, Ps=spec("598675"), CVI_meas=ONE)),
    # X' = 0.375 by hand: true X at the bound 0.0381, measured 0.0381*(1 - 1.25*0.5)
    "f13=-0.5": ((13, 0.5, -1), dict(F=ZERO, X_meas=pytest.approx(0.375, abs=1e-9),
                                     Ps=spec("598675"), CVI_meas=ONE)),
    # f14 acts on Ps' only: (1 - fs)*0.143433
    "f14=1": ((14, 1.0, 1), dict(F=spec("29.4875"), X_meas=spec("0.50042"), Ps=spec("143433"),
                                 Ps_meas=ZERO, CVI_meas=CVI_048)),
    "f14=-1": ((14, 1.0, -1), dict(F=spec("29.4875"), X_meas=spec("0.50042"),
                                   Ps=spec("143433"), Ps_meas=spec("0.28687"),
                                   CVI_meas=CVI_048)),
    "f14=0.5": ((14, 0.5, 1), dict(F=spec("29.4875"), X_meas=spec("0.50042"),
                                   Ps=spec("143433"), Ps_meas=spec("0.07172"),
                                   CVI_meas=CVI_048)),
}


def _fault_run(fault, strength, direction, t_stop=120.0, dt=0.1):
    return Run(t_stop, schedule=FaultSchedule(fault, strength, 30.0, direction=direction),
               dt=dt)


@pytest.mark.parametrize("case", list(FAULT_TABLE))
def test_fault_effect_full_strength(case):
    (fault, strength, direction), expected = FAULT_TABLE[case]
    r = _fault_run(fault, strength, direction)
    for name, value in expected.items():
        assert r.at(name, 120.0) == value, name


def test_fault_f13_true_position():
    r = _fault_run(13, 1.0, 1)
    assert r.at("X", 120.0) / STROKE == spec("0.2224")  # measured 0.50042, true 0.2224


# "f4 = ±1, f8 = 1, f12 = ±0.5, f12 = −1, f15 = any": no static effect at constant CV.  The
# row lumps several faults and repeats the nominal F = 29.4876 with 4 decimals; the brief's
# tolerance for that precision (5e-4 t/h) is used for F.
NO_STATIC_EFFECT = [(4, 1.0, 1), (4, 1.0, -1), (8, 1.0, 1), (12, 0.5, 1), (12, 0.5, -1),
                    (12, 1.0, -1), (15, 0.1, 1), (15, 0.5, 1), (15, 1.0, 1)]


@pytest.mark.parametrize("fault, strength, direction", NO_STATIC_EFFECT)
def test_fault_without_static_effect(fault, strength, direction):
    r = _fault_run(fault, strength, direction)
    assert r.at("F", 120.0) == spec("29.4876", 5)
    assert r.at("X_meas", 120.0) == spec("0.50042")
    assert r.at("Ps", 120.0) == spec("143433")
    assert r.at("CVI_meas", 120.0) == CVI_048


def test_fault_f12_full_freezes_the_valve():
    # f12 = 1: CVP = 0, the chamber is sealed and the valve freezes at its state when applied.
    r = _fault_run(12, 1.0, 1)
    for name, tol in [("F", 1e-4), ("X_meas", 1e-6), ("Ps", 1.0)]:
        assert r.at(name, 120.0) == pytest.approx(r.at(name, 29.9), abs=tol)
    assert r.at("F", 120.0) == spec("29.4876")


@pytest.mark.parametrize("fault, strength, cvi_lo, cvi_hi", [(9, 1.0, 0.7343, 0.7352)])
def test_fault_leak_quasi_steady(fault, strength, cvi_lo, cvi_hi):
    # f9 = 1: CVI' 0.7343...0.7352 over 40-400 s, compared with the stated ~1e-3 tolerance;
    # X' varies by < 2e-5 and stays near 0.49508 (H 0.495077).
    r = _fault_run(fault, strength, 1, t_stop=400.0, dt=0.01)
    cvi = r.window("CVI_meas", 40.0, 400.0)
    assert cvi.min() >= cvi_lo - LEAK_CVI
    assert cvi.max() <= cvi_hi + LEAK_CVI
    xm = r.window("X_meas", 40.0, 400.0)
    assert np.all(np.abs(xm - 0.49508) <= LEAK_X)
    f = r.window("F", 40.0, 400.0)
    assert np.all(np.abs(f - 30.2853) <= LEAK_F)


# Dynamic effects: CV 0.5 until 30 s, 0.7 until 60 s, 0.3 until 90 s, then 0.5; fault from
# 10 s; X' at 59.9 / 89.9 / 119.9 s; t63 after the 0.5 -> 0.7 (up) and 0.7 -> 0.3 (down) steps.
DYNAMIC = [
    (None, "0.7083", "0.2925", "0.5004", "1.25", "7.34"),
    ((4, 0.2, 1), "0.7083", "0.2925", "0.5004", "1.41", "8.48"),
    ((4, 1.0, 1), "0.7083", "0.4500", "0.5004", "2.29", "10.64"),
    ((12, 0.5, 1), "0.7083", "0.2943", "0.5004", "2.39", "14.53"),
    ((12, 1.0, -1), "0.7083", "0.2925", "0.5004", "1.25", "4.07"),
    ((15, 0.02, 1), "0.7183", "0.2825", "0.5104", "1.28", "7.69"),
    ((15, 0.1, 1), "0.7583", "0.2425", "0.5504", "1.53", "9.13"),
    ((15, 0.5, 1), "0.9583", "0.0438", "0.7504", "2.86", "16.83"),
]


@pytest.mark.parametrize("fault, x60, x90, x120, t63_up, t63_down", DYNAMIC)
def test_fault_dynamic_effects(fault, x60, x90, x120, t63_up, t63_down):
    sched = FaultSchedule(fault[0], fault[1], 10.0, direction=fault[2]) if fault else None
    r = Run(120.0, t=[0.0, 30.0, 60.0, 90.0], CV=[0.5, 0.7, 0.3, 0.5], schedule=sched)
    assert r.at("X_meas", 59.9) == spec(x60)
    assert r.at("X_meas", 89.9) == spec(x90)
    assert r.at("X_meas", 119.9) == spec(x120)
    t, x = r["t"], r["X_meas"]
    for (ts, te, text) in [(30.0, 59.9, t63_up), (60.0, 89.9, t63_down)]:
        x0, xe = r.at("X_meas", ts), r.at("X_meas", te)
        got = first_time(t, x, x0 + T63 * (xe - x0), ts, xe > x0) - ts
        assert got == pytest.approx(float(text), abs=_timing_tol(text)), (ts, text)


@pytest.mark.parametrize("f4, lo, hi", [(0.2, "0.0550", None), (0.6, "0.2550", "0.9450"),
                                        (1.0, "0.4500", "0.7500")])
def test_f4_travel_limits(f4, lo, hi):
    # From the CV = 0.5 steady state (fault from 10 s): CV = 0 held 60 s, then CV = 1 held 60 s.
    r = Run(150.0, t=[0.0, 30.0, 90.0], CV=[0.5, 0.0, 1.0],
            schedule=FaultSchedule(4, f4, 10.0), dt=0.01)
    xm = r.window("X_meas", 30.0, 150.0)
    # by hand: the backlash on x (limited to [-0.001905, 0.047625] m) of width
    # Db = 0.0381*(0.01 + f4) reaches X in [Db/2 - 0.001905, 0.047625 - Db/2], capped at Hb
    db = min(0.0381 * (0.01 + f4), 0.0381)
    lo_h = (db / 2 - 0.001905) / STROKE
    hi_h = min((0.047625 - db / 2) / STROKE, 1.0)
    assert xm.min() == spec(lo)
    assert xm.min() == pytest.approx(lo_h, abs=1e-9)
    assert r.at("X_meas", 90.0) == pytest.approx(lo_h, abs=1e-9)
    assert xm.max() == pytest.approx(hi_h, abs=1e-9)
    if hi is not None:
        assert xm.max() == spec(hi)


@pytest.mark.parametrize("pz, x_end, f_end, ps_end", [(119000.0, 0.0, "359.985", None),
                                                      (130000.0, "0.4075", None, "130")])
def test_supply_pressure(pz, x_end, f_end, ps_end):
    # ProcAct (Pz is its input): CV 0.5 at 600 kPa, then at 30 s Pz drops and CV steps to 0.6.
    inp = Inputs(t=[0.0, 30.0], CV=[0.5, 0.6], P1=3.5e6, P2=2.6e6, T1=20.0,
                 Pz=[600000.0, pz], interpolation="previous")
    r = procact(inp, 120.0, output_interval=1.0)
    assert r["t"][120] == 120.0
    assert r["Pz_meas"][120] == pytest.approx(pz / 1e6, abs=1e-15)
    if isinstance(x_end, str):
        assert r["X_meas"][120] == spec(x_end)
    else:  # below 120 kPa the source is cut, the chamber vents, the valve opens fully
        assert r["X_meas"][120] == 0.0
        assert r["Ps_meas"][120] == pytest.approx(0.0, abs=1e-6)
    if f_end is not None:
        assert r["Fv"][120] == spec(f_end)
    if ps_end is not None:  # the chamber settles at Pz: 130 kPa
        assert r["Ps_meas"][120] * 1000.0 == spec(ps_end)


@pytest.mark.parametrize("T1, f_end, x_end, ps_kpa", [(220.0, "28.779", "0.500419", "143.4"),
                                                      (270.0, "27.9424", "0.500419", "372.8"),
                                                      (320.0, "656.13", 0.0, None)])
def test_f7_like_temperatures(T1, f_end, x_end, ps_kpa):
    # ProcAct (no f7 block limiting T1): T1 step from 20 °C at 30 s, CV = 0.5, settled values.
    # 220 °C: F = 28.779, not choked; 320 °C: F = 656.13, X' = 0 (§7.6).  270 °C: choked, Ps
    # rises to 372.8 kPa (§7.6); the spec prints F = 27.944, but the settled flow is 27.9424 by
    # hand: pv = 5.95496e6 Pa > P1 -> P1e = pv, rc(P1e) = 0.803634, Km = 0.72477,
    # dpal = 847 497 Pa < dp (choked), rho = 950.969/(1 - 4.42e-10*pv) = 953.479,
    # Kv = 9.82960, Q = 29.3056 m3/h, Fv = 27.9424 t/h.  (27.944 is the value about 60 s after
    # the step, while X' is still settling; reported as a spec discrepancy.)
    inp = Inputs(t=[0.0, 30.0], CV=0.5, P1=3.5e6, P2=2.6e6, T1=[20.0, T1],
                 interpolation="previous")
    r = procact(inp, 300.0, output_interval=1.0)
    assert r["Fv"][300] == spec(f_end)
    assert r["Fv"][120] == spec(f_end, 3 if T1 == 270.0 else 1)
    if isinstance(x_end, str):
        assert r["X_meas"][300] == spec(x_end)
    else:
        assert r["X_meas"][300] == x_end
    if ps_kpa is not None:
        assert r["Ps_meas"][120] * 1000.0 == spec(ps_kpa)
        assert r["Ps_meas"][300] * 1000.0 == spec(ps_kpa)


# ------------------------------------------------------------------------------------------
# examples.md §1 (Example I) pass criteria, noise off unless stated
# ------------------------------------------------------------------------------------------

def _w(r, name, a, b):
    t = r["t"]
    return r[name][(t >= a - 1e-9) & (t <= b + 1e-9)]


def test_example_i_dead_time(example_i_act_clean):
    assert _w(example_i_act_clean, "X_meas", 0.0, 2.0).max() <= 0.01


def test_example_i_first_ramp_quarter(example_i_act_clean):
    r = example_i_act_clean
    assert 3.8 <= first_time(r["t"], r["X_meas"], 0.25) <= 4.9


def test_example_i_first_plateau_position(example_i_act_clean):
    assert _w(example_i_act_clean, "X_meas", 8.0, 14.9).mean() == pytest.approx(0.50, abs=0.01)


def test_example_i_flow_saturation(example_i_act_clean):
    assert _w(example_i_act_clean, "F_meas", 0.0, 5.0).min() >= 0.99


def test_example_i_fault_drop(example_i_act_clean):
    r = example_i_act_clean
    i15, i155 = int(round(15.0 / H)), int(round(15.5 / H))
    assert r["F_meas"][i15] - r["F_meas"][i155] >= 0.3


def test_example_i_second_transient_monotone(example_i_act_clean):
    assert np.all(np.diff(_w(example_i_act_clean, "X_meas", 25.0, 32.0)) >= 0.0)


def test_example_i_final_state(example_i_act_clean):
    r = example_i_act_clean
    assert _w(r, "X_meas", 34.0, 50.0).mean() == pytest.approx(0.80, abs=0.01)
    cv_x = _w(r, "CV", 34.0, 50.0) - _w(r, "X_meas", 34.0, 50.0)
    assert cv_x.mean() == pytest.approx(0.20, abs=0.01)
    assert _w(r, "F_meas", 34.0, 50.0).max() <= 0.01
    # f2 travel limit 0.8 = 1 - 0.2*f2 (hand)
    assert _w(r, "X_meas", 34.0, 50.0).min() == pytest.approx(0.8, abs=1e-9)


def test_example_i_pressures(example_i_act_clean):
    r = example_i_act_clean
    assert (r["P1_meas"] - r["P2_meas"]).mean() == pytest.approx(0.225, abs=0.001)


def test_example_i_cv_input(example_i_act_clean):
    r = example_i_act_clean
    t = r["t"]
    assert np.all(r["CV"][t < 25.0] == 0.5) and np.all(r["CV"][t >= 25.0] == 1.0)


def test_example_i_noise_run(example_i_act_noisy):
    r = example_i_act_noisy
    d = _w(r, "P1_meas", 8.0, 14.9)
    d = d - d.mean()
    assert 0.0015 <= d.std() <= 0.0030  # every solver step (sine + white)
    assert 0.0010 <= d[::4].std() <= 0.0020  # 0.01 s grid (white part only)
    for name in ("P1_meas", "P2_meas", "T1_meas", "X_meas", "F_meas"):
        assert r[name].min() >= 0.0 and r[name].max() <= 1.0
