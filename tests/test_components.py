"""Verification of the static components against the specification.

Sources of the expected numbers (none of them is computed with dablib_fmi):

* core-actuator.md §7.1 (static sub-functions, valve table, other valve cases);
* blocks.md §3.3 (generator test vectors), §13.5 (scenario table), §17.1 (FGen), §17.2-17.3
  (DGen sources and noisy outputs), §17.4 (Tranducer), §17.5 (external-fault blocks), §17.6
  (ByVal), §17.7 (noise statistics), §17.8 (mask logic);
* hand derivations from the formulas, written out next to the assertion.

Tolerances follow the printed precision: ``spec("29.4875")`` accepts the printed value plus or
minus one unit of its last printed digit, which covers the rounding of a correct value.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import STROKE, spec

from dablib_fmi.model import faults, noise, positioner, servomotor, valve
from dablib_fmi.model.faults import FaultSchedule
from dablib_fmi.model.kernel import OUT_NAMES
from dablib_fmi.model.transducer import tranducer
from dablib_fmi.sim import scenarios
from dablib_fmi.sim.blocks import Inputs, act, dgen, extact
from dablib_fmi.sim.engine import Engine

SIGMA = math.sqrt(5e-9 / 0.0025)  # blocks.md §3.1: 1.414214e-3


# ------------------------------------------------------------------------------------------
# core-actuator.md §7.1: static sub-functions
# ------------------------------------------------------------------------------------------

def test_initial_air_mass_m0():
    assert servomotor.M0 == spec("6.6271955e-3")


@pytest.mark.parametrize("T1, pv", [(20.0, "2589.833"), (43.0, "8802.34"), (90.0, "66231.5"),
                                    (250.0, "4209044")])
def test_vapour_pressure(T1, pv):
    # 20 °C: core-actuator.md §7.1; 43 and 90 °C: blocks.md §17.6; 250 °C: §7.1 other cases.
    assert valve.vapour_pressure(T1) == spec(pv)


@pytest.mark.parametrize("P1, T1, rc", [(3.5e6, 43.0, "0.8392390"), (1e6, 90.0, "0.899391")])
def test_critical_pressure_ratio_table(P1, T1, rc):
    # §7.1 rc(3.5 MPa) = 0.8392390 (by hand: 0.84 + (3.5e6 - 3447527)*(0.79 - 0.84)/
    # (6895055 - 3447527)) and blocks.md §17.6 rc(1 MPa) = 0.899391.  Read through the public
    # ByVal function: fully open (Xb = 0, Km = 0.45, Kv = 19.75) and choked (P2 = 0), so
    # Fv3 = 19.75*sqrt(dPc/1e5) with dPc = 0.45*(P1 - rc*pv)  (blocks.md §6).
    fv3 = valve.bypass_valve(0.0, P1, 0.0, T1)
    dpc = (fv3 / 19.75) ** 2 * 1e5
    assert dpc < P1  # choked
    assert (P1 - dpc / 0.45) / valve.vapour_pressure(T1) == spec(rc)


@pytest.mark.parametrize("T1, P, rho", [(20.0, 0.0, "998.23353"), (20.0, 3.5e6, "999.91689"),
                                        (110.0, 0.0, "950.96903"), (50.0, 3.5e6, "989.7038")])
def test_water_density(T1, P, rho):
    assert valve.water_density(T1, P) == spec(rho)


def test_ep_transducer_table():
    # §7.1: L(0) = 0.0016 and the zero of the table at I = -0.04; §4.6 breakpoints, bit for
    # bit (§6.8 rule 6: at u = -0.54 < 0 the segment [-0.54, 0.46) gives -0.02 exactly; the
    # left segment would give -0.020000000000000018, inside any abs=1e-15).  L(0) is not a
    # breakpoint: rule 6 gives -0.02 + 0.04*0.54 = 0.0016000000000000007.
    assert positioner.ep_transducer(0.0, 0.0) == -0.02 + (0.04 / 1.0) * (0.0 + 0.54)
    assert positioner.ep_transducer(0.0, 0.0) == pytest.approx(0.0016, abs=1e-15)
    assert positioner.ep_transducer(-0.04, 0.0) == 0.0
    assert positioner.ep_transducer(1.0, 0.0) == 1.0
    assert positioner.ep_transducer(0.86, 0.0) == 1.0
    assert positioner.ep_transducer(-1.0, 0.0) == -0.55
    assert positioner.ep_transducer(-0.54, 0.0) == -0.02
    assert positioner.ep_transducer(0.46, 0.0) == 0.02
    # f12: the factor (1 - f12) multiplies the table output (§4.6, §5 DIFF).
    assert positioner.ep_transducer(0.66, 0.5) == pytest.approx(0.5 * (0.02 + 0.2 * 2.45),
                                                                abs=1e-14)
    assert positioner.ep_transducer(0.66, 1.0) == 0.0
    assert positioner.ep_transducer(0.66, -0.5) == pytest.approx(1.5 * 0.51, abs=1e-14)
    assert positioner.ep_transducer(0.66, -1.0) == 1.0  # 2*0.51 clipped to 1


def _valve(Xrel, P1=3.5e6, P2=2.6e6, T1=20.0, f2=0.0, f3=0.0, f5=0.0, f6=0.0):
    return valve.control_valve(Xrel * STROKE, P1, P2, T1, f2, f3, f5, f6)


@pytest.mark.parametrize("Xrel, kvr0", [(0.1, "0.6065307"), (0.5, "0.0820850"),
                                        (0.9, "0.0111090"), (0.975, "0.0076351"),
                                        (0.98, "0.0061081"), (0.99, "0.0030540")])
def test_kvr0_characteristic(Xrel, kvr0):
    # Without choking the flow is proportional to Kvr0 (Km enters only dpal), so
    # Fv(X)/Fv(0) = Kvr0(X) (core-actuator.md §4.8, §7.1).
    _, fv0 = _valve(0.0)
    _, fv = _valve(Xrel)
    assert fv / fv0 == spec(kvr0)


# §7.1 valve table at the operating point: X, Fvc [N], Q [m3/h], Fv [t/h].
VALVE_TABLE = [
    (0.0, "1767.146", "360.01496", "359.98504"),
    (0.25, "2019.595", "103.14601", "103.13744"),
    (0.5, "2437.443", "29.55183", "29.54937"),
    (0.75, "3033.727", "8.46674", "8.46604"),
    (0.98, "3879.101", "2.19900", "2.19882"),
    (1.0, "4417.865", "0", "0"),
]


@pytest.mark.parametrize("Xrel, fvc, q, fv", VALVE_TABLE)
def test_valve_table_operating_point(Xrel, fvc, q, fv):
    Fvc, Fv = _valve(Xrel)
    assert Fvc == spec(fvc)
    # Q = Fv/(rho/1000) with rho(20 °C, 3.5 MPa) = 999.91689 kg/m3 (§7.1).
    Q = Fv / (999.91689 / 1000.0)
    if Xrel < 1.0:
        assert Fv == spec(fv)
        assert Q == spec(q)
    else:  # Kv = 0: the flow is 0 up to rounding (Kvr0 of order 1e-17 at X*(1/0.0381))
        assert Fv == pytest.approx(0.0, abs=1e-12)
        assert Q == pytest.approx(0.0, abs=1e-12)


def test_valve_kv_and_km_from_table():
    # Kv = 120*Kvr0 and Km via Fvc = (dp/Km)*pi*0.05^2/4 (§7.1 table, columns Kv and Km).
    plug = math.pi * 0.05 ** 2 / 4.0
    assert plug == spec("1.963495e-3")
    _, fv0 = _valve(0.0)
    for Xrel, kv, km in [(0.25, "34.380576", "0.875"), (0.5, "9.850200", "0.725"),
                         (0.75, "2.822130", "0.5825"), (0.98, "0.732969", "0.45556"),
                         (1.0, "0", "0.40")]:
        Fvc, Fv = _valve(Xrel)
        if Xrel < 1.0:
            assert 120.0 * Fv / fv0 == spec(kv)
        assert 0.9e6 * plug / Fvc == spec(km)


def test_kvr0_at_closed_valve_is_not_clamped():
    # §4.8: Kvr0 is 0 at X = 1 up to rounding (-8.7e-19 for Xv = 1 exactly; at the bound
    # X = 0.0381 m, Xv = 0.0381*(1/0.0381) = 1 - 1.1e-16), so Fv is 0 up to ~1e-14 t/h.
    _, fv = valve.control_valve(STROKE, 3.5e6, 2.6e6, 20.0, 0.0, 0.0, 0.0, 0.0)
    assert abs(fv) < 1e-12


def test_valve_other_cases():
    # §7.1 "Other valve cases".
    _, fv = _valve(0.5, T1=50.0)
    assert fv == spec("29.39808")
    _, fv = _valve(0.5, P2=0.0)  # choked
    assert fv == spec("49.60154")
    fvc, fv = _valve(0.5, T1=250.0)  # pv > P1: P1e = pv, choked
    assert fv == spec("21.96584")
    assert fvc == spec("4357.7")
    fvc, fv = _valve(0.5, P1=2.6e6, P2=3.5e6)  # reverse pressure drop
    assert fv == spec("29.54297")
    assert fvc == spec("-2437.443")


def test_valve_at_steady_state_position():
    # §7.2 (H): X = 19.06596 mm gives Fvc = 2438.22 N and Fv = 29.4875 t/h.
    fvc, fv = valve.control_valve(0.01906596, 3.5e6, 2.6e6, 20.0, 0.0, 0.0, 0.0, 0.0)
    assert fvc == spec("2438.22")
    assert fv == spec("29.4875")


def test_valve_fault_h_checks():
    # §7.6 H column at X' = 0.500419 (steady state): f2 = 1 -> 8.6783, f3 = 1 -> 53.4784,
    # f5 = 1 -> x0.95 (28.0132), f6 = 1 -> 65.486 (additive Kvr fault), f6 = 0.5 -> 47.4868.
    x = 0.5004189
    assert _valve(x, f2=1.0)[1] == spec("8.6783")
    assert _valve(x, f3=1.0)[1] == spec("53.4784")
    assert _valve(x, f5=1.0)[1] == spec("28.0132")
    assert _valve(x, f6=1.0)[1] == spec("65.486")
    assert _valve(x, f6=0.5)[1] == spec("47.4868")
    # f6 on a closed valve still passes Kv = 12: ~36 t/h at dp = 0.9 MPa (§5).
    assert _valve(1.0, f6=1.0)[1] == pytest.approx(36.0, abs=0.05)


# ------------------------------------------------------------------------------------------
# blocks.md §17.4 Tranducer (EN = 0) and the EN = 1 formula
# ------------------------------------------------------------------------------------------

TRANDUCER_TABLE = [
    (10.0, 40.0, [(0, 0.25), (-0.25, 0.3125), (-0.5, 0.375), (-1, 0.5), (0.5, 0.125), (1, 0)]),
    (20.0, 40.0, [(0, 0.5), (-0.5, 0.75), (-1, 1), (0.5, 0.25)]),
    (30.0, 40.0, [(0, 0.75), (-0.25, 0.9375), (-0.5, 1), (0.5, 0.375)]),
    (45.0, 40.0, [(0, 1), (-1, 1), (0.5, 0.5), (1, 0)]),
    (3.5e6, 4e6, [(0, 0.875)]),
    (4.4e6, 4e6, [(0, 1)]),
    (43.0, 200.0, [(0, 0.215)]),
    (243.0, 200.0, [(0, 1)]),
    (-0.1, 1.0, [(0, 0), (0.5, 0), (-1, 0), (1, 0)]),
]


@pytest.mark.parametrize("x, span, cases", TRANDUCER_TABLE)
def test_tranducer_table(x, span, cases):
    for fs, out in cases:
        assert tranducer(x, 1.0 / span, float(fs), False, 0.0, 0.0) == pytest.approx(out, abs=1e-15)


def test_tranducer_with_disturbances():
    # §17.4: y = clamp((v + s) + n, 0, 1).
    assert tranducer(20.0, 1 / 40.0, 0.0, True, 0.0025, 0.001) == pytest.approx(0.5035, abs=1e-15)
    assert tranducer(40.0, 1 / 40.0, 0.0, True, 0.0025, 0.001) == 1.0
    assert tranducer(40.0, 1 / 40.0, 0.0, True, -0.0025, 0.001) == pytest.approx(0.9985, abs=1e-15)
    assert tranducer(0.0, 1.0, 0.0, True, -0.0025, 0.001) == 0.0
    # the noise is added after the fault: fs = 1 gives the noise alone.
    assert tranducer(20.0, 1 / 40.0, 1.0, True, 0.0, 0.002) == pytest.approx(0.002, abs=1e-15)


# ------------------------------------------------------------------------------------------
# blocks.md §17.5 external-fault blocks
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("T, f7, out", [(43.0, 0.0, 43.0), (43.0, 0.001, 243.1),
                                        (43.0, 0.25, 268.0), (43.0, 0.5, 293.0),
                                        (43.0, 0.57, 300.0), (43.0, 0.75, 300.0),
                                        (43.0, 1.0, 300.0), (250.0, 0.0, 200.0)])
def test_f7_block(T, f7, out):
    assert faults.evaporation_f7(T, f7) == pytest.approx(out, abs=1e-9)


@pytest.mark.parametrize("f16, pzf, pzm", [(0.25, 450000.0, 0.45), (0.5, 300000.0, 0.30),
                                           (0.75, 150000.0, 0.15), (1.0, 0.0, 0.0),
                                           (1.5, 0.0, 0.0), (-0.2, 600000.0, 0.6)])
def test_f16_block(f16, pzf, pzm):
    out = faults.supply_drop_f16(600000.0, f16)
    assert out == pytest.approx(pzf, abs=1e-9)
    assert servomotor.supply_measurement(out) == pytest.approx(pzm, abs=1e-15)


@pytest.mark.parametrize("f17, p1f, p2f", [(-1.0, 0.0, 2.6e6), (-0.75, 875000.0, 2.6e6),
                                           (-0.5, 1.75e6, 2.6e6), (0.0, 3.5e6, 2.6e6),
                                           (0.25, 3.5e6, 1.95e6), (0.5, 3.5e6, 1.3e6),
                                           (0.75, 3.5e6, 650000.0), (1.0, 3.5e6, 0.0)])
def test_f17_block(f17, p1f, p2f):
    a, b = faults.pressure_change_f17(3.5e6, 2.6e6, f17)
    assert a == pytest.approx(p1f, abs=1e-6)
    assert b == pytest.approx(p2f, abs=1e-6)


def test_f17_block_limits_pressure():
    assert faults.pressure_change_f17(4.4e6, 2.6e6, 0.0)[0] == 4e6


@pytest.mark.parametrize("f18, xb", [(0.0, 1.0), (0.25, 0.75), (0.5, 0.5), (0.75, 0.25),
                                     (1.0, 0.0)])
def test_f18_block(f18, xb):
    assert faults.bypass_opening_f18(f18) == xb  # 1 - f18, exact for these quarters


# ------------------------------------------------------------------------------------------
# blocks.md §17.6 ByVal
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("f18, fv3", [(0.0, "0"), (0.25, "14.8125"), (0.5, "29.625"),
                                      (0.75, "44.4375"), (1.0, "59.25")])
def test_byval_table(f18, fv3):
    xb = faults.bypass_opening_f18(f18)
    assert valve.bypass_valve(xb, 3.5e6, 2.6e6, 43.0) == spec(fv3)


def test_byval_closed_is_exactly_zero():
    assert valve.bypass_valve(1.0, 3.5e6, 2.6e6, 43.0) == 0.0


def test_byval_choked_and_reverse():
    assert valve.bypass_valve(0.0, 3.5e6, 0.0, 43.0) == spec("78.2976")
    assert valve.bypass_valve(0.0, 1e6, 0.0, 90.0) == spec("40.6291")
    assert valve.bypass_valve(0.0, 3.5e6, 3.6e6, 43.0) == spec("19.75")
    # DGen range with f18 = 0.25 (Xb = 0.75)
    assert valve.bypass_valve(0.75, 3.325e6, 2.626e6, 43.0) == spec("13.054")
    assert valve.bypass_valve(0.75, 3.675e6, 2.574e6, 43.0) == spec("16.383")


# ------------------------------------------------------------------------------------------
# blocks.md §17.1 FGen
# ------------------------------------------------------------------------------------------

FGEN_TIMES = [0, 899, 900, 900.0025, 901, 1200, 1350, 1800, 2400, 4500, 44100, 85500, 87300]
FGEN_ROWS = [
    (0.25, 0, ["0", "0", "0", "0.25", "0.25", "0.25", "0.25", "0.25", "0.25", "0.25", "0.25",
               "0.25", "0.25"]),
    (0.5, 0, ["0", "0", "0"] + ["0.5"] * 10),
    (0.75, 0, ["0", "0", "0"] + ["0.75"] * 10),
    (1, 900, ["0", "0", "0", "2.78e-6", "1.1111e-3", "0.333333", "0.5", "1", "1", "1", "1", "1",
              "1"]),
    (1, 3600, ["0", "0", "0", "6.94e-7", "2.7778e-4", "0.083333", "0.125", "0.25", "0.416667",
               "1", "1", "1", "1"]),
    (1, 86400, ["0", "0", "0", "2.9e-8", "1.1574e-5", "0.003472", "0.005208", "0.010417",
                "0.017361", "0.041667", "0.5", "0.979167", "1"]),
]


@pytest.mark.parametrize("mfs, fdt, values", FGEN_ROWS)
def test_fgen_dgen_table(mfs, fdt, values):
    sched = FaultSchedule(13, mfs, 900.0, development_time=float(fdt))
    for t, v in zip(FGEN_TIMES, values):
        expected = spec(v) if v not in ("0", "1") else pytest.approx(float(v), abs=1e-12)
        assert sched.value(float(t)) == expected, t
    # negative direction (f12, f14, f19): the values are the negatives
    neg = FaultSchedule(12, mfs, 900.0, development_time=float(fdt), direction=-1)
    for t, v in zip(FGEN_TIMES, values):
        expected = spec("-" + v) if v not in ("0", "1") else pytest.approx(-float(v), abs=1e-12)
        assert neg.value(float(t)) == expected, t


def test_fgen_generic():
    # From 15, To 40, MFS 1, FDT 0, FSD -1
    s = FaultSchedule(2, 1.0, 15.0, 40.0, 0.0, -1)
    assert s.value(14.9975) == 0.0
    assert s.value(15.0) == 0.0
    assert s.value(15.0025) == -1.0
    assert s.value(39.9975) == -1.0
    assert s.value(40.0) == 0.0
    # the raw FGen law with the mask's 1e26 slope
    assert faults.fgen(15.0025, 15.0, 40.0, 1.0, 1e26, -1.0) == -1.0
    assert faults.fgen(15.0, 15.0, 40.0, 1.0, 1e26, -1.0) == 0.0


def test_fgen_example_iii_column():
    # §17.1: column 8 of the Example III file equals clamp((t - 900)/900, 0, 1).
    s = scenarios.scenario(13, "incipient").schedule
    assert s.value(901.0) == pytest.approx(0.001111111111, abs=1e-12)
    assert s.value(1724.0) == pytest.approx(0.915555555556, abs=1e-12)
    for t in (0.0, 900.0, 1350.0, 1800.0, 2400.0):
        assert s.value(t) == pytest.approx(min(max((t - 900.0) / 900.0, 0.0), 1.0), abs=1.2e-16)


# ------------------------------------------------------------------------------------------
# blocks.md §3.3 generator test vectors
# ------------------------------------------------------------------------------------------

GEN_VECTORS = [
    (435435431, 933698036, "-1.620270310999", "-1.578655668448", "-0.750355142004",
     "1.489475940949"),
    (43543513, 1809384088, "1.124608372245", "0.145791951799", "1.224702449728", "-1.730559185171"),
    (324125, 1914535940, "1.405958938665", "1.533746785938", "0.093371284585", "0.623937090025"),
    (123465, 1648984065, "1.300896032297", "0.041689408196", "-0.494529362806", "-0.044083868181"),
    (143534565, 702875790, "0.588200488385", "0.487862022442", "0.780125853687", "0.086775798143"),
    (452543, 1740603398, "-0.315814166445", "0.810233397136", "-0.786793928549", "0.068132168127"),
    (647658748, 2096899738, "-1.005085776604", "-1.142261543315", "1.737883729237",
     "0.420908253471"),
    (5465462, 1702232147, "-1.882507419577", "0.330247606705", "-0.333504645895", "0.639230053865"),
    (65487986798, 1617837923, "0.653480040204", "-1.339908817910", "-1.717022123650",
     "-0.326860931800"),
    (546547567568, 198197446, "-0.981982178709", "1.580013755419", "0.758829846655",
     "0.836483046194"),
    (3525342532, 1967444512, "0.581303875772", "-0.052099032788", "-2.694794259178",
     "-0.624674588044"),
]


@pytest.mark.parametrize("seed, state1, z0, z1, z2, z400", GEN_VECTORS)
def test_generator_vectors(seed, state1, z0, z1, z2, z400):
    st = noise.seed_state(seed)
    assert st == state1
    zs = []
    for _ in range(401):
        z, st = noise.draw_normal(st)
        zs.append(z)
    assert zs[0] == spec(z0)
    assert zs[1] == spec(z1)
    assert zs[2] == spec(z2)
    assert zs[400] == spec(z400)  # z400 = the 401st draw, used at t = 1 s


def test_seed_worked_example():
    # §3.3 worked example for 123465 = 0x0001E249: hi = 1, lo = 57929, b = 32768.
    assert ((57929 + 32768) * 65536) % 2 ** 32 + 32768 + 1 == 1648984065
    assert noise.seed_state(123465) == 1648984065


def test_seed_clamping_rules():
    # §3.3 step 1 by hand: hi = s >> 16, lo = s & 0xFFFF, b = s & 0x8000,
    # state = ((lo + b)*2^16 + b + hi) mod 2^32, then the two clamps.
    assert noise.seed_state(0) == 1144108930  # state 0 < 1
    assert noise.seed_state(0x7FFF0000) == 0x7FFF  # hi = 0x7FFF only
    assert noise.seed_state(0x7FFF) == 0x7FFF0000  # lo = 0x7FFF, b = 0
    # lo = 0xFFFF, b = 0x8000: (0x17FFF << 16) mod 2^32 + 0x8000 = 0x7FFF8000
    assert noise.seed_state(0xFFFF) == 0x7FFF8000
    # hi = 0xFFFF, lo = b = 0x8000: (0x10000 << 16) mod 2^32 = 0, + 0x8000 + 0xFFFF = 0x17FFF
    assert noise.seed_state(0xFFFF8000) == 0x17FFF
    # hi = 0xFFFF, lo = 0x7FFF, b = 0: 0x7FFFFFFF > 2147483646 -> clamped to 2147483646
    assert noise.seed_state(0xFFFF7FFF) == 2147483646
    # -1 wraps to 0xFFFFFFFF: 0x7FFF0000 + 0x8000 + 0xFFFF = 0x80007FFF > 2147483646 -> clamp
    assert noise.seed_state(-1) == 2147483646


def test_generator_statistics_seed_123465():
    # §17.7: seed 123465 over 200 000 draws: mean 0.00173, variance 1.0017.
    st = noise.seed_state(123465)
    zs = np.empty(200000)
    for i in range(zs.size):
        zs[i], st = noise.draw_normal(st)
    assert zs.mean() == spec("0.00173")
    assert zs.var() == spec("1.0017")
    assert zs.var(ddof=1) == spec("1.0017")


def test_noise_gain():
    assert noise.NOISE_GAIN == spec("1.414214e-3")


# ------------------------------------------------------------------------------------------
# blocks.md §17.8 / §13.5 mask logic
# ------------------------------------------------------------------------------------------

# fault -> (abrupt MFS allowed among small/medium/large, incipient FDT or None, direction)
SCENARIO_TABLE = {
    1: ("SML", None, 1), 2: ("L", 86400.0, 1), 3: ("", 86400.0, 1), 4: ("", 3600.0, 1),
    5: ("", 86400.0, 1), 6: ("", 86400.0, 1), 7: ("SML", None, 1), 8: ("SML", None, 1),
    9: ("", 86400.0, 1), 10: ("SML", None, 1), 11: ("L", 86400.0, 1), 12: ("SML", None, -1),
    13: ("SML", 900.0, 1), 14: ("SML", None, -1), 15: ("L", None, 1), 16: ("SML", None, 1),
    17: ("L", 3600.0, 1), 18: ("SML", 86400.0, 1), 19: ("SML", None, -1),
}
MODE_LETTER = {"abrupt-small": "S", "abrupt-medium": "M", "abrupt-large": "L"}
MFS = {"abrupt-small": 0.25, "abrupt-medium": 0.5, "abrupt-large": 0.75}
HORIZON_INCIPIENT = {900.0: 2400.0, 3600.0: 5100.0, 86400.0: 85500.0}


def _allowed(fault: int) -> list[str]:
    abrupt, fdt, _ = SCENARIO_TABLE[fault]
    out = [m for m, letter in MODE_LETTER.items() if letter in abrupt]
    if fdt is not None:
        out.append("incipient")
    return out


def test_exactly_44_scenarios():
    valid = [(f, m) for f in range(1, 20) for m in scenarios.MODES if m in _allowed(f)]
    assert len(valid) == 44
    assert sum(1 for _, m in valid if m != "incipient") == 34
    got = [(s.fault, s.mode) for s in scenarios.all_scenarios()]
    assert len(got) == 44
    assert sorted(got) == sorted(valid)


@pytest.mark.parametrize("fault", range(1, 20))
def test_scenario_table_cell_by_cell(fault):
    abrupt, fdt, direction = SCENARIO_TABLE[fault]
    assert set(scenarios.valid_modes(fault)) == set(_allowed(fault))
    for mode in scenarios.MODES:
        if mode in _allowed(fault):
            sc = scenarios.scenario(fault, mode)
            s = sc.schedule
            assert s.fault == fault
            assert s.start == 900.0
            assert math.isinf(s.end) or s.end >= 1e26
            assert s.direction == direction
            if mode == "incipient":
                assert s.strength == 1.0
                assert s.development_time == fdt
                assert sc.horizon == HORIZON_INCIPIENT[fdt]
            else:
                assert s.strength == MFS[mode]
                assert s.development_time == 0.0
                assert sc.horizon == 1500.0
        else:
            with pytest.raises(ValueError) as exc:
                scenarios.scenario(fault, mode)
            msg = str(exc.value)
            for allowed in _allowed(fault):
                assert allowed in msg


@pytest.mark.parametrize("fault, mode", [(1, "incipient"), (3, "abrupt-large"),
                                         (2, "abrupt-small"), (15, "incipient"),
                                         (4, "abrupt-medium"), (11, "abrupt-small"),
                                         (17, "abrupt-medium"), (9, "abrupt-large")])
def test_refused_pairs_name_allowed_modes(fault, mode):
    with pytest.raises(ValueError) as exc:
        scenarios.scenario(f"f{fault}", mode)
    for allowed in _allowed(fault):
        assert allowed in str(exc.value)
    with pytest.raises(ValueError):
        dgen(fault, mode, 1.0)


def test_no_fault_runs_with_all_modes():
    assert set(scenarios.valid_modes(0)) == set(scenarios.MODES)
    for mode in scenarios.MODES:
        sc = scenarios.scenario("none", mode)
        assert sc.schedule.fault == 0
        assert sc.schedule.value(1000.0) == 0.0


# ------------------------------------------------------------------------------------------
# blocks.md §17.2 / §17.3 DGen sources and noisy outputs (independent of the actuator)
# ------------------------------------------------------------------------------------------

DGEN_NOISY = {  # t: (CV, P1', P2', T1')
    0: ("0.500000000", "0.876839745", "0.650831841", "0.214553371"),
    1: ("0.515697630", "0.900653261", "0.656033153", "0.215096353"),
    2: ("0.531333308", "0.915667577", "0.645011731", "0.214276120"),
    3: ("0.546845329", "0.917535401", "0.650341198", "0.214058242"),
    4: ("0.562172472", "0.900864792", "0.657511808", "0.215985468"),
    5: ("0.577254249", "0.874447524", "0.646725718", "0.213195483"),
    10: ("0.646946313", "0.876512405", "0.657570885", "0.215128336"),
    100: ("0.500000000", "0.872890639", "0.645108362", "0.212623396"),
    900: ("0.500000000", "0.873819764", "0.651269488", "0.215475394"),
    1000: ("0.500000000", "0.872964028", "0.658140448", "0.216577985"),
    1500: ("0.500000000", "0.871605038", "0.652918533", "0.215046591"),
}


@pytest.fixture(scope="module")
def dgen_f13():
    return dgen("f13", "incipient", 1724.0)


def test_dgen_noisy_channels(dgen_f13):
    r = dgen_f13
    assert list(r["t"][:3]) == [0.0, 1.0, 2.0]
    for t, (cv, p1, p2, t1) in DGEN_NOISY.items():
        assert r["t"][t] == t
        assert r["CV"][t] == spec(cv)
        assert r["P1_meas"][t] == spec(p1)
        assert r["P2_meas"][t] == spec(p2)
        assert r["T1_meas"][t] == spec(t1)


def test_dgen_start_up_and_fault_column(dgen_f13):
    r = dgen_f13
    # §17.3: X'(0) = sigma*z0(43543513) = 0.001590436412; F'(0) = F'(1) = F'(3) = 1 and
    # F'(2) = 1 + sigma*z800(324125) = 0.999757607578.
    assert r["X_meas"][0] == pytest.approx(0.001590436412, abs=1e-12)
    assert r["X_meas"][0] == pytest.approx(SIGMA * 1.124608372245, abs=1e-12)
    assert r["F_meas"][0] == 1.0 and r["F_meas"][1] == 1.0 and r["F_meas"][3] == 1.0
    assert r["F_meas"][2] == pytest.approx(0.999757607578, abs=1e-12)
    # §17.1: the f column equals clamp((t - 900)/900, 0, 1), not held.
    assert r["f"][901] == pytest.approx(0.001111111111, abs=1e-12)
    assert r["f"][1724] == pytest.approx(0.915555555556, abs=1e-12)
    assert r["f"][900] == 0.0


def test_dgen_sources_noise_free():
    # §17.2: P1, P2 at the listed times (physical), via Act with DGen sources and noise off.
    eng = Engine("Act", noise=False, sources="dgen")
    rows = eng.run(1234.5, 0.5)
    idx = {n: i for i, n in enumerate(OUT_NAMES)}
    table = {0: ("0.5", "3500000", "2600000"), 1: ("0.515697630", "3602862.419", "2623641.733"),
             2: ("0.531333308", "3666434.890", "2580323.135"),
             3: ("0.546845329", "3666434.890", "2592735.197"),
             5: ("0.577254249", "3500000", "2585855.451"), 25: ("0.75", "3500000", "2593178.254"),
             75: ("0.25", "3500000", "2581413.213"),
             1234.5: ("0.706770144", "3554077.974", "2592519.768")}
    for t, (cv, p1, p2) in table.items():
        row = rows[int(round(t / 0.5))]
        assert row[idx["t"]] == t
        # CV printed to 9 decimals (or exact), pressures to 3 decimals (or exact)
        assert row[idx["CV"]] == pytest.approx(float(cv), abs=1e-9)
        assert row[idx["P1"]] == pytest.approx(float(p1), abs=1e-3)
        assert row[idx["P2"]] == pytest.approx(float(p2), abs=1e-3)
        # normalised (noise off): P1/4e6, P2/4e6; T1 = 43 °C -> 0.215
        assert row[idx["P1_meas"]] == pytest.approx(float(p1) / 4e6, abs=1e-9)
        assert row[idx["T1_meas"]] == pytest.approx(0.215, abs=1e-15)


# ------------------------------------------------------------------------------------------
# Act / ExtAct noise channels (blocks.md §3.3 vectors with the §17.4 EN = 1 formula) and
# §17.8 Act / ExtAct noise switches
# ------------------------------------------------------------------------------------------

def test_act_noise_channels_use_the_seeds():
    # Constant inputs CV 0.5, P1 3.5 MPa, P2 2.6 MPa, T1 20 °C.  At t = 0 and 1 s the sine is
    # (numerically) 0, so y = clamp(v + sigma*z_k), k = 0 and 400 (§3.1, §3.3).
    r = extact(Inputs(t=[0.0], CV=0.5), 1.0, noise=True, output_interval=1.0)
    z = {name: (float(z0.replace("−", "-")), float(z400.replace("−", "-")))
         for name, (_, _, z0, _, _, z400) in zip(
             ["CV", "X", "F", "P1", "P2", "T1", "CVI", "Ps", "Pz"], GEN_VECTORS)}
    assert r["P1_meas"][0] == pytest.approx(0.875 + SIGMA * z["P1"][0], abs=1e-9)
    assert r["P1_meas"][1] == pytest.approx(0.875 + SIGMA * z["P1"][1], abs=1e-9)
    assert r["P2_meas"][0] == pytest.approx(0.65 + SIGMA * z["P2"][0], abs=1e-9)
    assert r["P2_meas"][1] == pytest.approx(0.65 + SIGMA * z["P2"][1], abs=1e-9)
    assert r["T1_meas"][0] == pytest.approx(0.1 + SIGMA * z["T1"][0], abs=1e-9)
    assert r["T1_meas"][1] == pytest.approx(0.1 + SIGMA * z["T1"][1], abs=1e-9)
    # X' = 0 at rest: pure noise, clipped at 0 (z400 of seed 43543513 is negative)
    assert r["X_meas"][0] == pytest.approx(SIGMA * z["X"][0], abs=1e-9)
    assert r["X_meas"][1] == 0.0
    # F = 359.985 t/h > 40: F' = min(1, 1 + noise)
    assert r["F_meas"][0] == 1.0
    # ExtAct: Pz' = 0.6 + noise; CVI'(0) = 0.5*(8.5e-7 + 1) + noise (core-actuator.md §7.4);
    # Ps'(0) = clamp(0 + noise) = 0; Ps'(1) = 27238 Pa/1e6 + noise (§7.4)
    assert r["Pz_meas"][0] == pytest.approx(0.6 + SIGMA * z["Pz"][0], abs=1e-9)
    assert r["Pz_meas"][1] == pytest.approx(0.6 + SIGMA * z["Pz"][1], abs=1e-9)
    assert r["CVI_meas"][0] == pytest.approx(0.500000425 + SIGMA * z["CVI"][0], abs=5e-9)
    assert r["CVI_meas"][1] == 1.0  # CVI = +1 (saturated) from 0.07 s; 1 + noise clipped
    assert r["Ps_meas"][0] == 0.0
    assert r["Ps_meas"][1] == pytest.approx(0.027238 + SIGMA * z["Ps"][1], abs=1e-6)


@pytest.fixture(scope="module")
def act_noisy_100s():
    return act(Inputs(t=[0.0], CV=0.5), 100.0, noise=True, output_interval=0.0025)


def test_noise_statistics_all_steps(act_noisy_100s):
    # §17.7: sigma of y - v over all solver steps 2.2638e-3 (white 1.414e-3 and the 50 Hz sine);
    # 40 000 samples give a relative standard error of 0.35 %, so allow 1.5 %.
    d = act_noisy_100s["P1_meas"] - 0.875
    assert abs(d.mean()) < 3 * SIGMA / math.sqrt(d.size)
    assert d.std() == pytest.approx(2.2638e-3, rel=0.015)
    # the deterministic sine has period 8 steps with values 0.0025*sin(k*pi/4)
    k = np.arange(d.size)
    for j in range(8):
        assert d[k % 8 == j].mean() == pytest.approx(0.0025 * math.sin(j * math.pi / 4),
                                                     abs=5 * SIGMA / math.sqrt(d.size / 8))


def test_noise_statistics_integer_seconds():
    # §17.7: at integer seconds only the white noise remains, sigma = 1.4142e-3.
    r = act(Inputs(t=[0.0], CV=0.5), 3000.0, noise=True, output_interval=1.0)
    d = r["P1_meas"] - 0.875
    assert d.std() == pytest.approx(1.4142e-3, rel=0.05)  # 3001 samples: SE 1.3 %


def test_act_noise_disabled_and_cv_clamped():
    # §17.8: Act with "Disable noise" on gives noise-free outputs, CV still clamped to [0, 1].
    inp_hi = Inputs(t=[0.0], CV=1.3)
    inp_one = Inputs(t=[0.0], CV=1.0)
    a = act(inp_hi, 20.0, noise=False, output_interval=0.1)
    b = act(inp_one, 20.0, noise=False, output_interval=0.1)
    assert np.array_equal(a["X_meas"], b["X_meas"])
    assert np.array_equal(a["F"], b["F"])
    assert np.all(a["P1_meas"] == 0.875)
    assert np.all(a["P2_meas"] == 0.65)
    assert np.all(a["T1_meas"] == 0.1)
    # ExtAct default: noise-free
    e = extact(Inputs(t=[0.0], CV=0.5), 5.0, output_interval=0.1)
    assert np.all(e["Pz_meas"] == 0.6)
    assert np.all(e["P1_meas"] == 0.875)


def test_valve_constants_are_fdlibm_values():
    """valve.LN10 and exp(5) are literals; they must be fdlibm's log(10) and exp(5) bit for bit."""
    from dablib_fmi.model import fdlibm, valve

    assert valve.LN10 == fdlibm.log(10.0)
    assert valve._EXP5 == fdlibm.exp(5.0)
