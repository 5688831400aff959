"""The guard, round 2 (issue 21 item 6): model-level classes of surviving mutants.

Each test asserts a value derived from the spec by hand (the derivation is in the docstring or
the expression of the expected value), never a number copied from this code's output; the
exceptions are the recorded channel seeds of ``noise_seed`` > 0, which *are* the contract
(interface.md §2.1 leaves the mapping to the implementers; docs/validation.md fixes it).
tests/mutation_guard2.py applies the mutants each test kills.

Classes: fault values outside their nominal range (clamps of f5, f11, f13, f14, f16; negative
external fault values), lookup tables at breakpoints (core-actuator.md §6.8 rule 6), the table
source (extrapolation past the last sample, interpolation), ExtAct's Pz' after the f16 drop,
the derived channel seeds, ByVal's Km table at small openings, the default seed of ProcTran,
``Engine.set_inputs`` with a changed Pz, an output interval shorter than the step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dablib_fmi import Engine, FaultSchedule, Inputs, act, extact
from dablib_fmi.model import blockmath, faults, positioner, servomotor, valve
from dablib_fmi.sim.engine import channel_seeds
from dablib_fmi.sim.process import ProcTran

STROKE = 0.0381  # [m] core-actuator.md §4.2
X_SS = 0.01906596  # [m] servo output X of the CV = 0.5 steady state (§7.2)
P1, P2, T1 = 3.5e6, 2.6e6, 20.0  # the §7 operating point


# ---- fault values outside their nominal range ----------------------------------------------

def test_f5_is_clipped_to_0_1():
    """§4.9: Fv = Fv0*(1 - 0.05*clip(f5, 0, 1)); at X' = 0.5, Fv0 = 29.54937 t/h (§7.1).

    f5 < 0 is clipped to 0 (no leak, not a gain), f5 > 1 to 1 (x0.95, not x0.9)."""
    X = 0.5 * STROKE
    fv0 = valve.control_valve(X, P1, P2, T1, 0.0, 0.0, 0.0, 0.0)[1]
    assert fv0 == pytest.approx(29.54937, abs=1e-5)
    fv1 = valve.control_valve(X, P1, P2, T1, 0.0, 0.0, 1.0, 0.0)[1]
    assert fv1 == fv0 * (1.0 - 0.05 * 1.0)
    assert valve.control_valve(X, P1, P2, T1, 0.0, 0.0, -1.0, 0.0)[1] == fv0
    assert valve.control_valve(X, P1, P2, T1, 0.0, 0.0, 2.0, 0.0)[1] == fv1
    assert valve.control_valve(X, P1, P2, T1, 0.0, 0.0, 0.5, 0.0)[1] == fv0 * (1.0 - 0.05 * 0.5)


def _fd(Ps, Aef, Fvc, X_mem, v, f11c):
    """§4.12 'Sum3' left to right with Fs = 60892*(X_mem + 0.009525)*(1 - 1.0*f11c)."""
    Fs = 60892.0 * (X_mem + 0.009525) * (1.0 - 1.0 * f11c)
    return 2.0 * 9.81 + Ps * Aef - Fvc - Fs - 1500.0 * v


@pytest.mark.parametrize("f11, f11c", [(-1.0, 0.0), (-0.25, 0.0), (0.5, 0.5), (1.0, 1.0),
                                       (2.0, 1.0)])
def test_f11_is_clipped_to_0_1(f11, f11c):
    """§4.12: the spring force uses f11c = clip(f11, 0, 1) (§4 'Symbols')."""
    args = (143433.0, 0.029, 2438.22, X_SS, 1e-4)
    assert servomotor.net_force(*args, f11, 0.0, 0.0) == _fd(*args, f11c)


@pytest.mark.parametrize("f13, f13c", [(-2.0, -1.0), (-1.0, -1.0), (-0.5, -0.5), (0.5, 0.5),
                                       (2.0, 1.0)])
def test_f13_is_clipped_to_minus1_1(f13, f13c):
    """§4.3: Xf = Xs*(1 + 1.25*clip(f13, -1, 1)); X' = clip(Xf, 0, 0.0381)*(1/0.0381),
    Xfb = clip(Xf, -0.25*0.0381, 1.25*0.0381).  f13 = -0.5 acts (X' x 0.375, §7.6)."""
    xf = X_SS * (1.0 + 1.25 * f13c)
    xm, xfb = positioner.rod_sensor(X_SS, f13)
    assert xm == min(max(xf, 0.0), STROKE) * (1.0 / STROKE)
    assert xfb == min(max(xf, -0.25 * STROKE), 1.25 * STROKE)


@pytest.mark.parametrize("f14, f14c", [(-2.0, -1.0), (-1.0, -1.0), (-0.5, -0.5), (1.0, 1.0),
                                       (2.0, 1.0)])
def test_f14_is_clipped_to_minus1_1(f14, f14c):
    """§4.13: Ps' = clip(clip(Ps*(1/1e6), 0, 1)*(1 - 1.0*clip(f14, -1, 1)), 0, 1); at
    Ps = 143433 Pa, f14 = -1 gives 0.28687 (§7.6) and f14 <= -1 no more."""
    ps = 143433.0 * (1.0 / 1000000.0)
    want = min(max(ps * (1.0 - 1.0 * f14c), 0.0), 1.0)
    assert servomotor.chamber_measurement(143433.0, f14) == want
    if f14c == -1.0:
        assert want == pytest.approx(0.28687, abs=1e-5)


@pytest.mark.parametrize("f16, pzf", [(-1.0, 600000.0), (-0.2, 600000.0), (0.5, 300000.0),
                                      (1.5, 0.0), (3.0, 0.0)])
def test_f16_is_clipped_to_0_1(f16, pzf):
    """blocks.md §17.5: f16 = 1.5 -> 0 Pa, f16 = -0.2 -> 600 000 Pa (Pz = 600 kPa); exact."""
    assert faults.supply_drop_f16(600000.0, f16) == pzf


def _held(block: str, f: np.ndarray, n: int = 400, **inputs) -> np.ndarray:
    eng = Engine(block, noise=False)
    eng.set_inputs(CV=0.5, P1=P1, P2=P2, T1=T1, f=f, **inputs)
    eng.do_step(n)
    return eng.outputs()


def test_negative_external_faults_are_clipped_away():
    """A negative external f5, f11, f16 (nominal range 0..1, clip(f, 0, 1)) acts as 0: ExtAct
    with f = -0.5 for each of them equals ExtAct without faults in every output, bit for bit.
    And f14 = -0.5 (range -1..1) does act: Ps' x 1.5 (§4.13)."""
    base = _held("ExtAct", np.zeros(19))
    for i in (5, 11, 16):
        f = np.zeros(19)
        f[i - 1] = -0.5
        out = _held("ExtAct", f)
        np.testing.assert_array_equal(out, base, err_msg=f"f{i} = -0.5")
    f = np.zeros(19)
    f[13] = -0.5
    from dablib_fmi.model.kernel import OUT_NAMES
    ps = base[OUT_NAMES.index("Ps")]
    out = _held("ExtAct", f)
    assert out[OUT_NAMES.index("Ps_meas")] == min(
        max(ps * (1.0 / 1000000.0), 0.0), 1.0) * (1.0 - 1.0 * -0.5)


# ---- lookup tables (§6.8 rule 6) --------------------------------------------------------------

EP_X = [-1.00, -0.94, -0.54, 0.46, 0.86, 1.00]  # §4.6
EP_Y = [-0.55, -0.55, -0.02, 0.02, 1.00, 1.00]


def _rule6(u, xs, ys):
    """core-actuator.md §6.8 rule 6, written from the spec."""
    n = len(xs)
    if u >= 0.0:
        i = next((j for j in range(n - 1) if xs[j] < u <= xs[j + 1]), 0 if u <= xs[0] else n - 2)
    else:
        i = next((j for j in range(n - 1) if xs[j] <= u < xs[j + 1]), 0 if u < xs[0] else n - 2)
    m = (ys[i + 1] - ys[i]) / (xs[i + 1] - xs[i])
    return ys[i] + m * (u - xs[i])


def test_ep_table_breakpoints_are_exact():
    """§4.6 E/P table at its breakpoints, bit for bit (rule 6: at u = -0.54 < 0 the segment
    [-0.54, 0.46) gives -0.02 exactly; the left segment would give -0.020000000000000018)."""
    for u in EP_X:
        assert positioner.ep_transducer(u, 0.0) == _rule6(u, EP_X, EP_Y)
    assert positioner.ep_transducer(-0.54, 0.0) == -0.02
    assert positioner.ep_transducer(0.46, 0.0) == 0.02
    assert positioner.ep_transducer(-0.94, 0.0) == -0.55


@pytest.mark.parametrize("u", [-0.7, -0.3, 0.0, 0.5, 0.6, 0.7])
def test_ep_table_interpolation_form(u):
    """Rule 6: y = y_i + m*(u - x_i), m = (y_{i+1} - y_i)/(x_{i+1} - x_i), bit for bit.
    (At u = 0.5 the form y_i + (u - x_i)*dy/dx gives 0.11799999999999995, not ...97.)"""
    assert positioner.ep_transducer(u, 0.0) == _rule6(u, EP_X, EP_Y)


GEN_X = [-1.0, -0.3, 0.3, 0.7, 1.1]
GEN_Y = [0.1, 0.45, -0.2, 0.9, 0.35]


@pytest.mark.parametrize("u", [-1.5, -1.0, -0.3, 0.3, 0.7, 1.1, 1.5, 0.5, -0.6])
def test_lookup_segment_choice_and_extrapolation(u):
    """blockmath.lookup on a table where the segment choice at a breakpoint changes the bits
    (u = -0.3: 0.45 by rule 6, 0.44999999999999996 from the left; u = 0.7: 0.9000000000000001
    by rule 6, 0.9 from the right), and linear extrapolation from the end segments."""
    got = blockmath.lookup(u, blockmath.table(GEN_X, GEN_Y))
    assert got == _rule6(u, GEN_X, GEN_Y)


ZERO_X = [-0.7, 0.0, 0.9]
ZERO_Y = [0.7, 0.2, 0.5]


def test_lookup_at_a_zero_breakpoint_takes_the_left_segment():
    """u = 0 counts as u >= 0 (rule 6): segment x_i < 0 <= x_{i+1}, i.e. [-0.7, 0]:
    0.7 + m*(0 + 0.7) = 0.19999999999999996, not the right segment's 0.2."""
    got = blockmath.lookup(0.0, blockmath.table(ZERO_X, ZERO_Y))
    assert got == _rule6(0.0, ZERO_X, ZERO_Y) == 0.19999999999999996


def test_lookup_rule6_differs_at_these_breakpoints():
    """The test above is meaningful: the other segment gives other bits at -0.3 and 0.7."""
    m = [(GEN_Y[i + 1] - GEN_Y[i]) / (GEN_X[i + 1] - GEN_X[i]) for i in range(4)]
    assert GEN_Y[0] + m[0] * (-0.3 - GEN_X[0]) != _rule6(-0.3, GEN_X, GEN_Y)
    assert GEN_Y[3] + m[3] * (0.7 - GEN_X[3]) != _rule6(0.7, GEN_X, GEN_Y)


# ---- ByVal Km at small openings (blocks.md §6) ------------------------------------------------

BV_KM = [0.45, 0.5, 0.555, 0.61, 0.67, 0.725, 0.785, 0.85, 0.90, 0.95, 1.00]
PV43, RC35 = 8802.34, 0.839239  # blocks.md §17.6


@pytest.mark.parametrize("xb", [0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.45, 0.6, 0.75, 0.9])
def test_bypass_km_table_when_choked(xb):
    """ByVal choked (P2 = 0, T1 = 43 degC): Fv3 = 19.75*(1 - Xb)*sqrt(Km*(P1 - rc*pv)/1e5),
    with Km interpolated in the §6 table over 100*Xb.  Only a choked bypass shows Km, so this
    pins every entry (Xb = 0: 78.2976 m3/h, §17.6)."""
    km = float(np.interp(100.0 * xb, np.arange(0.0, 101.0, 10.0), BV_KM))
    want = 19.75 * (1.0 - xb) * math.sqrt(km * (P1 - RC35 * PV43) / 1e5)
    assert valve.bypass_valve(xb, P1, 0.0, 43.0) == pytest.approx(want, rel=2e-7)
    if xb == 0.0:
        assert want == pytest.approx(78.2976, abs=1e-4)


# ---- the table source: extrapolation past the last sample, interpolation ----------------------

def test_table_source_interpolates_and_extrapolates_linearly():
    """Inputs(interpolation="linear") is Simulink From File: linear between samples, linear
    extrapolation from the last two samples after the last one (Inputs docstring, examples.md §2).
    Samples t = (-2, 2, 6) s, CV = (0.25, 0.375, 0.125): exact binary fractions, so every value
    below is exact: CV(0) = 0.3125, CV(4) = 0.25, CV(7) = 0.0625, CV(8) = 0 (then clamped by
    the CV transducer, but the CV column is the input)."""
    inputs = Inputs(t=[-2.0, 2.0, 6.0], CV=[0.25, 0.375, 0.125], P1=P1, P2=P2, T1=T1,
                    interpolation="linear")
    res = act(inputs, 8.0, noise=False, output_interval=1.0)
    want = {0: 0.3125, 1: 0.34375, 2: 0.375, 3: 0.3125, 4: 0.25, 6: 0.125, 7: 0.0625, 8: 0.0}
    for t, cv in want.items():
        assert res["CV"][t] == cv, t


def test_table_source_interpolation_form():
    """The documented form (docs/model-notes.md "Sources"): u_i + lam*(u_{i+1} - u_i), lam =
    (t - t_i)/(t_{i+1} - t_i), bit for bit, on values where (1 - lam)*u_i + lam*u_{i+1}
    gives other bits; and past the last sample the last segment continues (lam > 1)."""
    ts, cv = [0.0, 3.0, 10.0], [0.1, 0.7, 0.3]
    res = act(Inputs(t=ts, CV=cv, P1=P1, P2=P2, T1=T1, interpolation="linear"), 12.0,
              noise=False)
    differs = 0
    for t in range(13):
        i = 0 if t < 3 else 1
        lam = (t - ts[i]) / (ts[i + 1] - ts[i])
        assert res["CV"][t] == cv[i] + lam * (cv[i + 1] - cv[i]), t
        differs += res["CV"][t] != (1.0 - lam) * cv[i] + lam * cv[i + 1]
    assert differs  # the points tell the two forms apart


def test_table_source_previous_holds():
    """interpolation="previous" holds each sample (Simulink Step/ZOH table)."""
    inputs = Inputs(t=[0.0, 2.0], CV=[0.25, 0.375], interpolation="previous")
    res = act(inputs, 4.0, noise=False)
    assert list(res["CV"]) == [0.25, 0.25, 0.375, 0.375, 0.375]


# ---- ExtAct: Pz' after the f16 supply drop (blocks.md §8 step 3, §10) ------------------------

def test_extact_pz_meas_is_after_the_f16_drop():
    """ExtAct out 7 Pz' = Tranducer(CoreAct out 3) and CoreAct's input 4 is Pzf = Pz*(1 - f16c):
    f16 = 0.5 gives Pz' = 300000*(1/1e6) = 0.30 (blocks.md §17.5), not 0.6."""
    from dablib_fmi.model.kernel import OUT_NAMES
    f = np.zeros(19)
    f[15] = 0.5
    out = _held("ExtAct", f, n=4)
    assert out[OUT_NAMES.index("Pz_meas")] == 300000.0 * (1.0 / 1000000.0)
    res = extact(Inputs(CV=0.5), 2.0, FaultSchedule(16, 0.25, 0.5))
    assert res["Pz_meas"][0] == 0.6
    assert res["Pz_meas"][2] == 450000.0 * (1.0 / 1000000.0)  # §17.5: 0.45


# ---- the derived channel seeds (interface.md §2.1; docs/validation.md "noise_seed") ---------

#: Recorded 2026-12-22 (numpy 2.x SeedSequence(n).generate_state(9, uint32)); part of the
#: public contract: changing them changes every user's data for noise_seed > 0.
RECORDED_SEEDS = {
    1: (1835504127, 1731038949, 1320224556, 2330041505, 321059914, 1226144109, 2879408573,
        3503041500, 1849724536),
    42: (3444837047, 2669555309, 2046530742, 3581440988, 1691623607, 2099784219, 1184028159,
         862288241, 1333843299),
    2**31 - 1: (1926950122, 74134439, 1344265220, 3645969039, 2888808175, 339082345,
                525564200, 3736525400, 3537881423),
}


@pytest.mark.parametrize("n", sorted(RECORDED_SEEDS))
def test_derived_channel_seeds_are_pinned(n):
    got = channel_seeds(n)
    assert tuple(got) == ("CV", "P1", "P2", "T1", "X", "F", "Pz", "CVI", "Ps")
    assert tuple(got.values()) == RECORDED_SEEDS[n]


def _z0(seed: int) -> float:
    """First normal draw of a seed, blocks.md §3.3 steps 1-3 written from the spec (math.log
    instead of fdlibm's: at most an ulp apart, far below the tolerances below)."""
    s = int(math.floor(seed)) % 2**32
    st = (((s & 0xFFFF) + (s & 32768)) * 65536 + (s & 32768) + (s >> 16)) % 2**32
    st = 1144108930 if st < 1 else min(st, 2147483646)
    while True:
        st = 16807 * st % 2147483647
        v1 = 2.0 * (st * 4.6566128752457969e-10) - 1.0
        st = 16807 * st % 2147483647
        v2 = 2.0 * (st * 4.6566128752457969e-10) - 1.0
        w = v1 * v1 + v2 * v2
        if w <= 1.0:
            return v1 * math.sqrt(-2.0 * math.log(w) / w)


SIGMA = math.sqrt(0.0025 * 2 / 1e6) / math.sqrt(0.0025)  # blocks.md §2, §3.3 step 4


def test_spec_generator_helper_matches_the_spec_table():
    """The helper reproduces blocks.md §3.3's z0 column."""
    for seed, z0 in ((123465, 1.300896032297), (43543513, 1.124608372245),
                     (65487986798, 0.653480040204), (5465462, -1.882507419577)):
        assert _z0(seed) == pytest.approx(z0, abs=1e-12)


def test_derived_seeds_drive_their_channels():
    """noise_seed = 1: each transducer draws from its own derived seed (the recorded ones).
    At t = 0 the 50 Hz sine is 0 and the sources are known (blocks.md §17.2, §17.3): P1' =
    0.875 + sigma*z0(seed_P1), P2' = 0.65 + ..., T1' = 0.215 + ..., X' = 0 + sigma*z0(seed_X)
    (the rod is at X = 0); ExtAct's Pz' = 0.6 + sigma*z0(seed_Pz), Ps' = clip(sigma*z0, 0, 1)
    (Ps = 0 at rest).  A channel given another channel's seed is off by ~1e-3."""
    seeds = dict(zip(("CV", "P1", "P2", "T1", "X", "F", "Pz", "CVI", "Ps"), RECORDED_SEEDS[1]))
    from dablib_fmi import dgen
    row = dgen(None, "abrupt-small", 1.0, noise_seed=1).data[0]
    for name, x in (("P1", 0.875), ("P2", 0.65), ("T1", 0.215), ("X", 0.0)):
        assert row[f"{name}_meas"] == pytest.approx(
            min(max(x + SIGMA * _z0(seeds[name]), 0.0), 1.0), abs=1e-12), name
    ext = extact(Inputs(CV=0.5), 1.0, noise=True, noise_seed=1).data[0]
    assert ext["Pz_meas"] == pytest.approx(0.6 + SIGMA * _z0(seeds["Pz"]), abs=1e-12)
    assert ext["Ps_meas"] == pytest.approx(min(max(SIGMA * _z0(seeds["Ps"]), 0.0), 1.0),
                                           abs=1e-12)


def test_noise_seed_zero_keeps_dablibs_seeds():
    """blocks.md §3.2 seeds for noise_seed = 0."""
    assert tuple(channel_seeds(0).values()) == (435435431, 123465, 143534565, 452543, 43543513,
                                                324125, 65487986798, 647658748, 5465462)


# ---- defaults and inputs nobody checked ---------------------------------------------------

def test_proctran_default_seed_is_the_mask_default():
    """ProcTran's default seed is 546547567568 (blocks.md §3.2, §15.3): its first draw is
    z0 = -0.981982178709 (blocks.md §3.3 table), so with x = 0.5, ScFact 1 at t = 0 (sine 0)
    the output is 0.5 + sqrt(5e-9)/sqrt(0.0025)*z0."""
    out = ProcTran().measure(0.0, 0.5)
    sigma = math.sqrt(0.0025 * 2 / 1e6) / math.sqrt(0.0025)
    assert out == pytest.approx(0.5 + sigma * -0.981982178709, abs=1e-14)


def test_set_inputs_takes_a_changed_pz():
    """ProcAct takes Pz as input 5 (blocks.md §15.1); Pz' = clip(Pz*(1/1e6), 0, 1) (§4.13)
    follows every change made through Engine.set_inputs."""
    from dablib_fmi.model.kernel import OUT_NAMES
    eng = Engine("ProcAct", noise=False)
    eng.set_inputs(CV=0.5, P1=P1, P2=P2, T1=T1, Pz=600000.0)
    eng.do_step(4)
    assert eng.outputs()[OUT_NAMES.index("Pz_meas")] == 0.6
    eng.set_inputs(Pz=300000.0)
    eng.do_step(4)
    assert eng.outputs()[OUT_NAMES.index("Pz_meas")] == 300000.0 * (1.0 / 1000000.0)
    eng.set_inputs(CV=0.4)  # other inputs leave Pz alone
    eng.do_step(4)
    assert eng.outputs()[OUT_NAMES.index("Pz_meas")] == 300000.0 * (1.0 / 1000000.0)


@pytest.mark.parametrize("interval", [0.001, 0.00125, 0.0024])
def test_output_interval_shorter_than_the_step_is_refused(interval):
    """An output interval below the 0.0025 s step is no whole multiple of it: refused by
    name, before any step (parsers.check_step)."""
    with pytest.raises(ValueError, match="output_interval"):
        act(Inputs(CV=0.5), 0.06, noise=False, output_interval=interval)  # 0.06 = 24 steps
    eng = Engine("Act", noise=False)
    with pytest.raises(ValueError, match="output_interval"):
        eng.run(0.06, interval)
    assert eng.steps == 0


def test_output_interval_equal_to_the_step_gives_every_step():
    res = act(Inputs(CV=0.5), 0.01, noise=False, output_interval=0.0025)
    assert len(res) == 5
    assert list(res["t"]) == [k * 0.0025 for k in range(5)]
