"""One wiring test per fault f1 ... f19 through the Act block (issue 9, item 2).

Each test drives the public ``act`` block (``Inputs`` + ``FaultSchedule``; ``extact`` where the
spec says the effect is visible only in ExtAct's extra outputs, ``Engine`` where a second fault is
held) and asserts a value that is known without this code: a spec value (core-actuator.md §7.6,
§7.2, §7.1; blocks.md §4, §5, §9.3, §17), or a hand derivation from the spec's equations written
out next to the assertion.  Each test fails when its fault's input is wired to 0 in the kernel;
tests/mutation_check.py proves that for every entry of every fault (tests/mutation-results.md).

Set-up unless stated (the §7.6 one): Act, noise off (``noise=False`` = Act's "Disable noise"),
CV = 0.5, P1 = 3.5 MPa, P2 = 2.6 MPa, T1 = 20 °C, Pz = 600 kPa (Act's constant), ode4,
h = 0.0025 s, the fault abrupt at full strength from t = 30 s, values at t = 120 s.

Tolerance ``spec("29.4875")``: +-1 unit in the last printed digit of the spec value, unless a
coarser tolerance is stated by the spec (quasi-steady leaks, §7.6) or the derivation says why.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dablib_fmi import Engine, FaultSchedule, Inputs, act, extact

STROKE = 0.0381  # [m] nominal higher bump (core-actuator.md §4.2)
P1, P2, T1 = 3.5e6, 2.6e6, 20.0  # [Pa], [Pa], [degC] the §7 operating point


def spec(text: str, units: float = 1.0):
    """``pytest.approx`` for a printed spec number: +-``units`` in its last printed digit."""
    t = text.replace(" ", "")
    decimals = len(t.split(".")[1]) if "." in t else 0
    return pytest.approx(float(t), abs=units * 10.0 ** -decimals)


def run(fault: int = 0, strength: float = 0.0, direction: int = 1, *, start: float = 30.0,
        t=(0.0,), CV=0.5, T1_in=T1, t_stop: float = 120.0, dt: float = 1.0, block=act):
    """Act (or ExtAct) with noise off and one abrupt scheduled fault; rows every ``dt`` s."""
    sched = FaultSchedule(fault, strength, start, direction=direction) if fault else None
    inputs = Inputs(t=t, CV=CV, P1=P1, P2=P2, T1=T1_in, interpolation="previous")
    return block(inputs, t_stop, sched, noise=False, output_interval=dt)


def at(res, name: str, t: float, dt: float = 1.0) -> float:
    i = int(round(t / dt))
    assert res["t"][i] == pytest.approx(t, abs=1e-9)
    return float(res[name][i])


# ---- hand-derivation helpers: the valve of core-actuator.md §4.8 at the §7 operating point ----
PV20 = 2589.833  # [Pa] pv(20 degC), core-actuator.md §7.1
RC35 = 0.8392390  # rc(P1e = 3.5 MPa), §7.1
RHO20_35 = 999.91689  # [kg/m3] rho(20 degC, P = 3.5 MPa), §7.1
_KM_X = [0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 99, 100]
_KM_Y = [1.00, 0.95, 0.90, 0.85, 0.785, 0.725, 0.67, 0.61, 0.555, 0.5, 0.45, 0.40]


def valve_flow(xv: float, p2: float) -> float:
    """Fv [t/h] of §4.8 for relative position xv <= 0.975, P1 = 3.5 MPa, T1 = 20 degC, no fault."""
    kv = 120.0 * math.exp(-5.0 * xv)  # Kvr0 = exp(-5 X) up to X = 0.975
    km = float(np.interp(100.0 * xv, _KM_X, _KM_Y))
    dpal = max(0.0, km * (P1 - RC35 * PV20))  # P1e = P1 (pv << P1)
    dpe = min(P1 - p2, dpal)  # choked-flow limit
    q = kv * 100.0 * math.sqrt(abs(dpe * 1e-6 / RHO20_35))
    return q * RHO20_35 / 1000.0


# X' of the CV = 0.5 steady state: 19.06596 mm / 0.0381 m (core-actuator.md §7.2)
XV_SS = 0.5004189


def test_hand_valve_helper_matches_the_spec_table():
    """The helper reproduces §7.1's valve table (X = 0.5: 29.54937 t/h; X = 0.25: 103.13744)."""
    assert valve_flow(0.5, P2) == spec("29.54937")
    assert valve_flow(0.25, P2) == spec("103.13744")
    assert valve_flow(0.5, 0.0) == spec("49.60154")  # §7.1 "X = 0.5, P2 = 0: choked"


# ------------------------------------------------------------------------------------------

def test_f1_clogging():
    """f1 = 1: Hb = 0, rod held at X = 0, valve fully open (§7.6: F 359.985, X' 0)."""
    r = run(1, 1.0)
    assert at(r, "F", 120) == spec("359.985")
    assert at(r, "X_meas", 120) == 0.0
    r = run(1, 0.5)  # §7.6 f1 = 0.5: rod at Hb = X' 0.5, F = Fv(0.5) = 29.5494
    assert at(r, "F", 120) == spec("29.5494")


def test_f2_sedimentation_valve_and_travel_bound():
    """f2 = 1 in the valve (§7.6: F 29.4876 -> 8.6783) and in the travel bound.

    Travel bound (§4.2, hand): Hb = 0.0381*(1 - 0.2*1) so at CV = 1 (which would drive the rod to
    the nominal bound) the rod stops at X' = 0.8 (§5 "rod limited to X' <= 0.8").
    """
    assert at(run(2, 1.0), "F", 120) == spec("8.6783")
    r = run(2, 1.0, CV=1.0)
    assert at(r, "X_meas", 120) == pytest.approx(0.8, abs=1e-12)


def test_f3_erosion_valve_and_travel_bound():
    """f3 = 1 in the valve (§7.6: F 53.4784) and f3 = -1 in the travel bound.

    Travel bound (§4.2, hand): the servo clips f3 to [-1, 1], the valve to [0, 1]; f3 = -1 gives
    Hb = 0.0381*(1 - 0.1) and no valve effect, so at CV = 1 the rod stops at X' = 0.9 and
    F = Fv(0.9) of §4.8: Kv = 120*exp(-4.5), Km = L(90) = 0.5, not choked.
    """
    assert at(run(3, 1.0), "F", 120) == spec("53.4784")
    r = run(3, 1.0, -1, CV=1.0)
    assert at(r, "X_meas", 120) == pytest.approx(0.9, abs=1e-12)
    assert at(r, "F", 120) == pytest.approx(valve_flow(0.9, P2), abs=1e-5)  # 3.99907 t/h


def test_f4_friction_travel_limit():
    """f4 = 1: reachable X' >= 0.45 (§7.6 travel limits: "f4 = 1 gives 0.4500...0.7500").

    Hand (§4.2): Db = clip(0.0381*(0.01 + 1), 0, 0.0381) = 0.0381 acts on x >= -0.001905 m, so
    X >= Db/2 - 0.001905 = 0.017145 m, X' = 0.45.  CV 0.5, fault from 10 s, CV = 0 from 30 s.
    """
    r = run(4, 1.0, start=10.0, t=(0.0, 30.0), CV=[0.5, 0.0], t_stop=90.0)
    assert at(r, "X_meas", 90) == pytest.approx((0.0381 / 2 - 0.001905) / STROKE, abs=1e-9)


def test_f5_external_leakage():
    """f5 = 1: F x 0.95 (§7.6: 29.488 -> 28.0132)."""
    assert at(run(5, 1.0), "F", 120) == spec("28.0132")


def test_f6_internal_leakage():
    """f6 = 1 (additive Kvr + 0.1): F = 65.4861; f6 = 0.5: 47.4868 (§7.6)."""
    assert at(run(6, 1.0), "F", 120) == spec("65.4861")
    assert at(run(6, 0.5), "F", 120) == spec("47.4868")


def test_f7_evaporation():
    """f7 through T1: T1 = 0 degC, f7 = 0.2 -> T1f = 0 + 200 + 100*0.2 = 220 degC (blocks.md §5.1).

    §7.6 "f7-like temperatures": T1 = 220 degC gives F = 28.779 (not choked).  T1' = T1f/200
    clipped: exactly 1 with noise off for any f7 > 0 (blocks.md §9.3).
    """
    r = run(7, 0.2, T1_in=0.0)
    assert at(r, "F", 120) == spec("28.779")
    assert at(r, "T1_meas", 120) == 1.0
    assert at(r, "T1_meas", 29) == 0.0  # before the fault T1 = 0 degC


def test_f8_twisted_rod_widens_the_travel_limit():
    """f8 = 1 with f4 = 0.6 held: the lower travel limit X' 0.255 (f4 alone, §7.6) rises.

    Hand (§4.2): Db = 0.0381*0.61; Dbf = Db*(1 + 0.5*f8*(1 - X/0.0381)) with X from the Memory;
    at the lower limit x = -0.001905 m and X = x + Dbf/2, a fixed point:
    X = (0.75*Db - 0.001905)/(1 + Db/0.1524) = 0.013471 m, X' = 0.353579.  The backlash keeps the
    lowest output reached while Dbf grows on the way down, so X' settles just below (3e-6):
    tolerance 1e-5.  Without f8 the limit is 0.255 (§7.6).  Act, Engine with held inputs
    (f4 is the held fault-vector input, f8 the scheduled fault from 10 s; CV = 0 from 30 s).
    """
    eng = Engine("Act", noise=False, sources="held", schedule=FaultSchedule(8, 1.0, 10.0))
    f = np.zeros(19)
    f[3] = 0.6
    eng.set_inputs(CV=0.5, P1=P1, P2=P2, T1=T1, Pz=600000.0, f=f)
    eng.run(30.0, 1.0)
    eng.set_inputs(CV=0.0)
    r = eng.result(eng.run(90.0, 1.0), ("t", "X_meas", "F"))
    assert r["t"][-1] == 90.0
    db = 0.0381 * 0.61
    x_hand = (0.75 * db - 0.001905) / (1.0 + db / 0.1524)
    assert r["X_meas"][-1] == pytest.approx(x_hand / STROKE, abs=1e-5)


def test_f9_housing_leak():
    """f9 = 1: quasi-steady X' 0.49508, F 30.2853 (§7.6; its tolerances 2e-5 and 0.003)."""
    r = run(9, 1.0)
    assert at(r, "X_meas", 120) == pytest.approx(0.49508, abs=2e-5)
    assert at(r, "F", 120) == pytest.approx(30.2853, abs=0.003)


def test_f10_diaphragm_area_and_leak():
    """f10 = 1: Aef = 0, valve open, F 359.985; f10 = 0.5: X' 0.49511, F 30.2813 (§7.6).

    The second case sees the leak (without it X' stays 0.50042) and the area (with the full area
    the leak alone is f9 = 0.5's: X' 0.49517, F 30.2710); quasi-steady tolerances of §7.6.
    """
    r = run(10, 1.0)
    assert at(r, "F", 120) == spec("359.985")
    assert at(r, "X_meas", 120) == 0.0
    r = run(10, 0.5)
    assert at(r, "X_meas", 120) == pytest.approx(0.49511, abs=2e-5)
    assert at(r, "F", 120) == pytest.approx(30.2813, abs=0.003)


def test_f11_spring():
    """f11 = 1: Ps = (2438.22 - 19.62)/0.029 = 83400 Pa (§7.6), so Ps' = 0.0834.

    The positioner compensates (X', F unchanged), so only ExtAct's Ps' shows it (blocks.md §10).
    """
    r = run(11, 1.0, block=extact)
    assert at(r, "Ps_meas", 120) == spec("0.0834")
    assert at(r, "X_meas", 120) == spec("0.50042")


def test_f12_freezes_a_moving_valve():
    """f12 = 1 (CVP = 0, sealed chamber) applied at 4 s, while the rod is rising.

    §7.4: from rest at CV = 0.5 X' passes 0.25 at 4.34 s and 0.45 at 5.78 s (nominal here:
    0.3475 at 5 s).  §7.6: "f12 = 1: frozen at the value when applied".  X' stays within 0.005 of
    its value at 4 s (the gas spring settles in < 0.5 s) and is constant from 5 s to 120 s.
    """
    r = run(12, 1.0, start=4.0, dt=0.5)
    x_applied = at(r, "X_meas", 4.0, 0.5)
    assert 0.1 < x_applied < 0.25  # the rod is moving (§7.4)
    tail = r["X_meas"][10:]  # t = 5 ... 120 s
    assert tail.max() - tail.min() <= 1e-9
    assert abs(tail[0] - x_applied) <= 0.005
    assert at(r, "F", 120.0, 0.5) > 100.0  # far from the nominal 29.4876 t/h


def test_f13_rod_sensor():
    """f13 = 1: F 118.3943, measured X' 0.50042 (true 0.2224) (§7.6)."""
    r = run(13, 1.0)
    assert at(r, "F", 120) == spec("118.3943")
    assert at(r, "X_meas", 120) == spec("0.50042")


def test_f14_pressure_sensor():
    """f14 acts on Ps' only, discarded by Act (blocks.md §9.3): ExtAct Ps' = (1 - fs)*0.143433.

    §7.6: f14 = 1 -> Ps' 0; f14 = -1 -> 0.28687.
    """
    assert at(run(14, 1.0, block=extact), "Ps_meas", 120) == 0.0
    assert at(run(14, 1.0, -1, block=extact), "Ps_meas", 120) == spec("0.28687")


def test_f15_positioner_feedback():
    """f15 = 0.1 from 10 s; CV 0.5 / 0.7 from 30 s / 0.3 from 60 s / 0.5 from 90 s.

    §7.6 dynamic effects: X'(59.9 s) = 0.7583 (nominal 0.7083: settles Df/2 beyond the target).
    """
    r = run(15, 0.1, start=10.0, t=(0.0, 30.0, 60.0, 90.0), CV=[0.5, 0.7, 0.3, 0.5],
            t_stop=60.0, dt=0.1)
    assert at(r, "X_meas", 59.9, 0.1) == spec("0.7583")


def test_f16_supply_pressure_drop():
    """f16 = 1 from 10 s: Pzf = 0 < 120 kPa, the supply is cut (core-actuator.md §4.10).

    At constant CV the sealed chamber holds (no static effect); the CV step 0.5 -> 0.6 at 30 s
    asks for inflow, the chamber vents and the valve opens fully: X' = 0, F = 359.985 (§7.6
    "Supply pressure": Pz = 119 kPa with a CV step to 0.6; §7.1 Fv(X = 0) = 359.98504).
    """
    r = run(16, 1.0, start=10.0, t=(0.0, 30.0), CV=[0.5, 0.6])
    assert at(r, "X_meas", 120) == 0.0
    assert at(r, "F", 120) == spec("359.98504")
    # Pz = 600 kPa*(1 - f16) = 130 kPa: the chamber settles at 130 kPa, X' = 0.4075 (§7.6)
    r = run(16, 1.0 - 130000.0 / 600000.0, start=10.0, t=(0.0, 30.0), CV=[0.5, 0.6])
    assert at(r, "X_meas", 120) == spec("0.4075")


def test_f17_pressure_change():
    """f17 through P1/P2 (blocks.md §5.4, §17.5).

    f17 = 1: P2f = 0, so P2' = 0 exactly; the valve chokes.  Hand (§4.8) at the unchanged steady
    position X' = 0.5004189 (§7.2; the positioner holds it): dpal = Km*(P1 - rc*pv) < dp = P1,
    F = Fv(X', P2 = 0) = 49.497 t/h (tolerance 5e-4 t/h for the 1e-6 in X').
    f17 = -0.5: P1f = P1*(1 - 0.5) = 1.75 MPa, P1' = 1.75e6/4e6 = 0.4375 exactly.
    """
    r = run(17, 1.0)
    assert at(r, "P2_meas", 120) == 0.0
    assert at(r, "P1_meas", 120) == 0.875
    assert at(r, "F", 120) == pytest.approx(valve_flow(XV_SS, 0.0), abs=5e-4)
    r = run(17, 0.5, -1)
    assert at(r, "P1_meas", 120) == 0.4375
    assert at(r, "P2_meas", 120) == 0.65


def test_f18_bypass():
    """f18 = 0.5: F = Fv + Fv3 = 29.4876 + 29.625 = 59.1126 t/h directly in F.

    §7.6 nominal F 29.4876 (the bypass does not act on the actuator); blocks.md §17.6 ByVal at
    f18 = 0.5: Xb 0.5, Kv 9.875, Fv3 = 9.875*sqrt(9e5/1e5) = 29.625 (not choked; T1 only enters
    through pv, far from choking).  F' = min(1, 59.11/40) = 1.
    """
    r = run(18, 0.5)
    assert at(r, "F", 120) == spec("59.1126")
    assert at(r, "F", 29) == spec("29.4876")
    assert at(r, "F_meas", 120) == 1.0


@pytest.mark.parametrize("f19", [0.5, -0.25, -0.75])
def test_f19_flow_sensor(f19):
    """F' = clamp(clamp(F*(1/40), 0, 1)*(1 - 1.00*f19), 0, 1) exactly (blocks.md §4 steps 1-4).

    Noise off, so every sample from the fault on satisfies this bit for bit (Gain 1/40, then the
    Fcn).  DGen's f19 has direction -1: abrupt-large f19 = -0.75 gives F' = min(1, F/40*1.75)
    (with F/40 clipped to 1 first).  Values: min(1, 29.4875/40*(1 - f19)) with the nominal
    F = 29.4875 t/h (§7.2): 0.36859, 0.92148, 1 (tolerance 1e-5 for the spec's 1e-4 t/h).
    """
    r = run(19, abs(f19), 1 if f19 > 0 else -1)
    F = r["F"][31:]
    want = np.clip(np.clip(F * (1.0 / 40.0), 0.0, 1.0) * (1.0 - 1.00 * f19), 0.0, 1.0)
    got = r["F_meas"][31:]
    assert np.array_equal(got.view(np.uint64), want.view(np.uint64))
    assert at(r, "F_meas", 120) == pytest.approx(min(1.0, 29.4875 / 40 * (1 - f19)), abs=1e-5)
    assert at(r, "F_meas", 29) == pytest.approx(29.4875 / 40, abs=1e-5)  # before the fault
