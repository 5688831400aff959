"""The compiled substep loop: CoreAct and its wrappers under Simulink fixed-step semantics.

Spec: core-actuator.md §6 (major/minor steps, Memory, ZOH, limited and reset integrators,
floating-point order §6.8, ode5 §6.9) and blocks.md §2-§13 (sources, CoreAct+, transducers).

One call of :func:`advance` runs many solver steps in compiled code.  All state lives in
three flat arrays so that a simulation can be paused, copied and resumed exactly:

* ``xc``  float64[6]  continuous states (filter x1, x2; chamber p [Pa], m [kg]; rod v [m/s], x [m])
* ``ds``  float64[DS_SIZE]  discrete states (Memory, ZOH, backlash, held noise values)
* ``ist`` int64[IST_SIZE]   step counter k, noise-generator states, source-table cursor

The model is configured by ``cfg`` (int64) and ``par`` (float64) arrays, see the indices below.

Faults.  ``fv`` is the fault vector of the current stage: the external ``f_ext`` plus the
scheduled FGen fault (:func:`_faults`); ``fv[F13]`` is f13 (:mod:`dablib_fmi.model.faults`).
Where each fault acts (core-actuator.md §4, blocks.md §5, §9):

=====  ===========================================  ==============================================
fault  name                                         applied by
=====  ===========================================  ==============================================
f1     valve clogging                               servomotor.travel_bound
f2     valve plug or seat sedimentation             servomotor.travel_bound, valve.valve_opening
f3     valve plug or seat erosion                   servomotor.travel_bound, valve.valve_opening
f4     increased valve or bushing friction          servomotor.dead_band
f5     external leakage                             valve.valve_flow_rate
f6     internal leakage                             valve.valve_opening
f7     medium evaporation or critical flow          faults.evaporation_f7
f8     twisted servo-motor piston rod               servomotor.dead_band
f9     servo-motor housing or terminals tightness   servomotor.chamber_mass_rate
f10    servo-motor diaphragm perforation            servomotor.diaphragm_area, chamber_mass_rate
f11    servo-motor spring fault                     servomotor.net_force
f12    electro-pneumatic transducer fault           positioner.ep_transducer
f13    rod displacement sensor fault                positioner.rod_sensor
f14    pressure sensor fault                        servomotor.chamber_measurement
f15    positioner feedback fault                    positioner.feedback_backlash_f15
f16    positioner supply pressure drop              faults.supply_drop_f16
f17    unexpected pressure change across the valve  faults.pressure_change_f17
f18    fully or partly opened bypass valves         faults.bypass_opening_f18, valve.bypass_flow
f19    flow rate sensor fault                       transducer.flow_measurement_f19
=====  ===========================================  ==============================================

ProcAct discards the faults :data:`~dablib_fmi.model.faults.PROCACT_DISCARDS` of the
vector: in a process model they act outside the actuator (blocks.md §15.1; the process blocks
are in :mod:`dablib_fmi.sim.process`).  Its branch takes P1, P2, T1 and Pz as they come, adds
no bypass flow and has no transducers.  The controller's
ZOH hits every :data:`~dablib_fmi.model.positioner.ZOH_STEPS` steps.
"""

from __future__ import annotations

import math

import numpy as np

from . import fdlibm
from ._jit import njit, slp_vectorized
from .backlash import (
    BACKLASH_HIST,
    BACKLASH_Q,
    BACKLASH_STATE,
    backlash_major,
    backlash_output,
    backlash_play,
)
from .blockmath import clip, gate, memo_hit, memo_store
from .faults import (
    F1,
    F2,
    F3,
    F4,
    F5,
    F6,
    F7,
    F8,
    F9,
    F10,
    F11,
    F12,
    F13,
    F14,
    F15,
    F16,
    F17,
    F18,
    F19,
    N_FAULTS,
    bypass_opening_f18,
    evaporation_f7,
    fgen,
    pressure_change_f17,
    supply_drop_f16,
)
from .noise import GRID_STEP, NOISE_GAIN, accept_pair, mains_sine, polar_normal
from .positioner import (
    FILTER_A,
    FILTER_C,
    ZOH_STEPS,
    angle_to_pv,
    controller,
    ep_transducer,
    feedback_angle,
    feedback_backlash_f15,
    rod_sensor,
)
from .servomotor import (
    M_HI,
    P_ATM,
    P_HI,
    X_HI,
    X_LO,
    chamber_mass_rate,
    chamber_measurement,
    chamber_pressure_rate,
    dead_band,
    diaphragm_area,
    net_force,
    supply_measurement,
    travel_bound,
)
from .transducer import flow_measurement_f19, tranducer
from .valve import (
    CACHE_SIZE,
    bypass_flow,
    effective_inlet,
    plug_force,
    recovery_coefficient,
    valve_flow_rate,
    valve_inlet,
    valve_opening,
    valve_travel,
    vapour_pressure,
)

# ---- discrete state layout (ds) -----------------------------------------------------------
ZOH = 0  # P-controller ZOH output c (CVI in -1..1)
PS_MEM = 1  # Memory: relative chamber pressure of the previous major step [Pa]
X_MEM = 2  # Memory: servo output X of the previous major step [m]
R_PREV = 3  # velocity-reset signal at the previous major step
PS_NEXT = 4
X_NEXT = 5
BLS_Y_NEXT = 6
BLS_S_NEXT = 7
BLF_Y_NEXT = 8
BLF_S_NEXT = 9
N_CH = 9  # noise channels: CV, P1, P2, T1, X, F, Pz, CVI, Ps
NOISE_V1 = 10  # accepted polar pair of the step: v1 and w, per channel
NOISE_W = NOISE_V1 + N_CH
NOISE_CV = NOISE_W + N_CH  # CV channel: the held noise value n_k itself
BL_SERVO = NOISE_CV + 1
BL_FEEDBACK = BL_SERVO + BACKLASH_STATE
DS_SIZE = BL_FEEDBACK + BACKLASH_STATE
CH_CV, CH_P1, CH_P2, CH_T1, CH_X, CH_F, CH_PZ, CH_CVI, CH_PS = range(N_CH)

# ---- integer state (ist) -------------------------------------------------------------------
I_STEP = 0  # step counter k
GEN = 1  # generator states, N_CH entries
CURSOR = GEN + N_CH  # source-table segment cursor
IST_SIZE = CURSOR + 1

# ---- configuration (cfg, int64) ------------------------------------------------------------
C_BLOCK = 0  # BLOCK_* below
C_SOLVER = 1  # 4 = ode4, 5 = ode5
C_NOISE = 2  # 1 = disturbances on
C_SOURCE = 3  # SRC_* below
C_FAULT = 4  # scheduled fault index 0..18, -1 = none
C_INTERP = 5  # table sources: 0 = step (hold), 1 = linear interpolation
CFG_SIZE = 6
BLOCK_ACT, BLOCK_EXTACT, BLOCK_PROCACT = 0, 1, 2
SRC_HELD, SRC_DGEN, SRC_TABLE = 0, 1, 2

# ---- parameters (par, float64) -------------------------------------------------------------
P_H = 0  # solver step [s]
P_FROM, P_TO, P_MFS, P_FDS, P_FSD = 1, 2, 3, 4, 5  # FGen
PAR_SIZE = 6

# ---- recorded outputs (one row per sample) ------------------------------------------------
OUT_NAMES = (
    "t", "CV", "P1", "P2", "T1", "Pz", "F", "P1_meas", "P2_meas", "T1_meas", "X_meas",
    "F_meas", "Pz_meas", "CVI_meas", "Ps_meas", "f", "Fv", "X", "Ps", "CV_act",
)
OUT_UNITS = (
    "s", "1", "Pa", "Pa", "degC", "Pa", "t/h", "1", "1", "1", "1",
    "1", "1", "1", "1", "1", "t/h", "m", "Pa", "1",
)
N_OUT = len(OUT_NAMES)
(O_T, O_CV, O_P1, O_P2, O_T1, O_PZ, O_F, O_P1M, O_P2M, O_T1M, O_XM, O_FM, O_PZM, O_CVIM,
 O_PSM, O_FV_SCHED, O_FV, O_X, O_PS, O_CVN) = range(N_OUT)

# DGen sources (blocks.md §13.2): A*sin((2*pi*f)*t) + c.
_W_CV = 2.0 * math.pi * 0.01
_W_P1 = 2.0 * math.pi * 0.1
_W_P2 = 2.0 * math.pi * (1.0 / math.pi)
PZ_ACT = 600000.0  # Act/ExtAct constant air supply [Pa]
T1_DGEN = 43.0

# ode5 (Dormand-Prince) tableau, core-actuator.md §6.9.
_C5 = np.array([0.0, 1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0, 1.0])
_A5 = np.array([
    [0.0, 0.0, 0.0, 0.0, 0.0],
    [1.0 / 5.0, 0.0, 0.0, 0.0, 0.0],
    [3.0 / 40.0, 9.0 / 40.0, 0.0, 0.0, 0.0],
    [44.0 / 45.0, -56.0 / 15.0, 32.0 / 9.0, 0.0, 0.0],
    [19372.0 / 6561.0, -25360.0 / 2187.0, 64448.0 / 6561.0, -212.0 / 729.0, 0.0],
    [9017.0 / 3168.0, -355.0 / 33.0, 46732.0 / 5247.0, 49.0 / 176.0, -5103.0 / 18656.0],
])
_B5 = np.array([35.0 / 384.0, 0.0, 500.0 / 1113.0, 125.0 / 192.0, -2187.0 / 6784.0, 11.0 / 84.0])


@njit
def _mains(t: float, en: bool, grid: bool) -> float:
    """The ADist 50 Hz sine at t, or 0 without disturbances (blocks.md §2).

    ``grid``: t is a stage time of the default step size (see :func:`noise.mains_sine`).
    """
    if en:
        return mains_sine(t, grid)
    return 0.0


@njit
def _noise_value(v1: float, w: float) -> float:
    """Band-limited white-noise value n = z*sqrt(Cov)/sqrt(Ts) of an accepted pair."""
    return polar_normal(v1, w) * NOISE_GAIN


@njit(_nrt=False)
def _sources(t, cfg, ist, u_held, src_t, src_u, out5):
    """Block inputs CV [1], P1 [Pa], P2 [Pa], T1 [degC], Pz [Pa] at time t into out5."""
    mode = cfg[C_SOURCE]
    if mode == SRC_DGEN:
        out5[0] = 0.25 * fdlibm.sin(_W_CV * t) + 0.5
        out5[1] = 175000.0 * fdlibm.sin(_W_P1 * t) + 3500000.0
        out5[2] = 26000.0 * fdlibm.sin(_W_P2 * t) + 2600000.0
        out5[3] = T1_DGEN
        out5[4] = PZ_ACT
    elif mode == SRC_HELD:
        for j in range(5):
            out5[j] = u_held[j]
    else:
        n = src_t.shape[0]
        i = ist[CURSOR]
        while i > 0 and t < src_t[i]:
            i -= 1
        while i < n - 1 and t >= src_t[i + 1]:
            i += 1
        ist[CURSOR] = i
        if cfg[C_INTERP] == 0 or n == 1:
            for j in range(5):
                out5[j] = src_u[i, j]
        else:
            if i == n - 1:
                i = n - 2
            lam = (t - src_t[i]) / (src_t[i + 1] - src_t[i])
            for j in range(5):
                out5[j] = src_u[i, j] + lam * (src_u[i + 1, j] - src_u[i, j])


#: Memo slots (exact-argument caches of elementary functions; they change no bit).
MEMO_YP = CACHE_SIZE
MEMO_PV = CACHE_SIZE + 1
MEMO_MDOT = CACHE_SIZE + 2  # key Pzf, CVI, Ps_mem, f9, f10, f12 -> mdot
MEMO_SIZE = MEMO_MDOT + 7


def _new_memo() -> np.ndarray:
    """An empty memo array (every key NaN, so no key matches)."""
    return np.full(MEMO_SIZE, np.nan)


@njit(_nrt=False)
def _faults(t, cfg, par, f_ext, fv):
    """Set the scheduled FGen fault at time t into ``fv`` (which holds ``f_ext``); its value."""
    idx = cfg[C_FAULT]
    if idx < 0:
        return 0.0
    y = fgen(t, par[P_FROM], par[P_TO], par[P_MFS], par[P_FDS], par[P_FSD])
    fv[idx] = f_ext[idx] + y
    return y


# ---- the stage physics, in pieces shared by _evaluate and the lockstep lanes --------------
# Each piece is elementwise on scalars and branch-free where it matters (selects), so that the
# batch's loops over lanes (_minor_lanes) vectorise; _evaluate calls the same pieces.


@njit
def _act_inputs(CV, P1, P2, T1, Pz, f7, f16, f17, en, sine, ncv):
    """CoreAct+ fault entries and the CV transducer (blocks.md §8, §9): P1f, P2f [Pa],
    T1f [degC], Pzf [Pa], CVn [1]; ``ncv`` is the held CV noise value."""
    P1f, P2f = pressure_change_f17(P1, P2, f17)
    T1f = evaporation_f7(T1, f7)
    Pzf = supply_drop_f16(Pz, f16)
    return P1f, P2f, T1f, Pzf, tranducer(CV, 1.0, 0.0, en, sine, ncv)


@njit
def _clamped(p, m, x):
    """The limited integrators' states p [Pa], m [kg], x [m] clamped (core-actuator.md §6.4)."""
    return clip(p, 0.0, P_HI), clip(m, 0.0, M_HI), clip(x, X_LO, X_HI)


@njit
def _rod(ys, Hb, X_mem):
    """Rod position X [m] from the backlash output ys [m] and the travel bound Hb [m], with the
    bound flags hb, lb (§4.2)."""
    Xlim = ys if ys >= 0.0 else 0.0
    hb = 1.0 if Hb <= Xlim else 0.0
    X = Hb if hb == 1.0 else Xlim
    lb = 1.0 if X_mem <= 0.0 else 0.0
    return X, hb, lb


@njit
def _mass_rate(Pzf, CVI, Ps_mem, f9, f10, f12):
    """Chamber air-mass rate [kg/s] through the E/P transducer (CVP used only here)."""
    return chamber_mass_rate(Pzf, ep_transducer(CVI, f12), Ps_mem, f9, f10)


@njit
def _rates(z1, z2, p, m, x, v, CVn, mdot, f10, X, P1e, P2f, Km, X_mem, f11, lb, hb):
    """The six state derivatives (filter, p, m, v, x) and Ps [Pa] (§4.1, §4.7-§4.14)."""
    Aef = diaphragm_area(f10)
    Fvc = plug_force(P1e, P2f, Km)
    v_out = clip(v, -0.02, 0.02)
    dpdt = chamber_pressure_rate(p, m, mdot, Aef, X, v_out)
    Ps = p - P_ATM
    Fnet = net_force(Ps, Aef, Fvc, X_mem, v, f11, lb, hb)
    return (FILTER_A * z1 + clip(CVn, 0.0, 1.024),
            FILTER_A * z2 + clip(FILTER_C * z1, -128.0, 127.0), gate(p, dpdt, 0.0, P_HI),
            gate(m, mdot, 0.0, M_HI), Fnet / 2.0, gate(x, v, X_LO, X_HI), Ps)


@njit
def _feedback_input(X, f13, f15):
    """Rod sensor and positioner feedback input (§4.3, §4.4): X' [1], the feedback backlash's
    input xh [m] and its width Df [m]."""
    Xm, Xfb = rod_sensor(X, f13)
    return Xm, clip(Xfb, -0.01, 0.05), feedback_backlash_f15(f15)


@njit(_nrt=False)
def _draw_noise(ist, ds, nch):
    """The major step's noise draws of ``nch`` channels (accepted polar pairs, blocks.md §3.3)
    and the held CV noise value."""
    for c in range(nch):
        v1, w, st = accept_pair(ist[GEN + c])
        ist[GEN + c] = st
        ds[NOISE_V1 + c] = v1
        ds[NOISE_W + c] = w
    if nch > 0:
        ds[NOISE_CV] = _noise_value(ds[NOISE_V1], ds[NOISE_W])


@njit(_nrt=False)
def _velocity_reset(k, hb, lb, ds):
    """The rod velocity's reset at a major step (§6.4): True when the travel-bound signal
    r = hb or lb changed since the previous major step (not at k = 0); r is held."""
    r = 1.0 if (hb == 1.0 or lb == 1.0) else 0.0
    reset = k > 0 and r != ds[R_PREV]
    ds[R_PREV] = r
    return reset


@njit(_nrt=False)
def _controller_sample(yp, z2, ds, memo):
    """A sample of the controller's 0.035 s ZOH (§4.4, §4.5): SP from the filter state z2, PV
    from the feedback backlash output yp [m] (memoised on yp's exact value)."""
    if yp != memo[MEMO_YP]:
        memo[MEMO_YP] = yp
        memo[MEMO_PV] = angle_to_pv(feedback_angle(yp))
    SP = clip(FILTER_C * z2, -128.0, 127.0)
    ds[ZOH] = controller(SP, memo[MEMO_PV])


@njit(_nrt=False)
def _hold_memories(ds, Ps, X, ys, x, yp, xh):
    """Memory inputs of this major step: visible from the next major step on (§6.2).
    One line per block: the two Memory blocks, then each backlash's (output, input)."""
    ds[PS_NEXT], ds[X_NEXT] = Ps, X
    ds[BLS_Y_NEXT], ds[BLS_S_NEXT] = ys, x
    ds[BLF_Y_NEXT], ds[BLF_S_NEXT] = yp, xh


@njit(_nrt=False, specialise=True)
def _evaluate(major, rec, k, t, xs, ds, ist, cfg, fv, u5, sine, memo, dx, row, y):
    """One evaluation of the block at stage time t (core-actuator.md §6.1).

    ``major`` selects the major-step rules (noise draw, HitCross/flip-flop, velocity reset,
    ZOH).  ``sine`` is the 50 Hz disturbance at t (0 without noise), ``memo`` the memo array.
    ``xs`` is the (stage) state; the limited states are clamped in place.  Writes the
    derivatives to ``dx[row]``; at a major step with ``rec`` also the signals needed for the
    outputs to ``y`` (``y`` is read only for recorded steps, so it is skipped otherwise).
    Compiled without reference counting (see :func:`_steps`).
    """
    block = cfg[C_BLOCK]
    en = cfg[C_NOISE] == 1
    CV = u5[0]
    P1 = u5[1]
    P2 = u5[2]
    T1 = u5[3]
    Pz = u5[4]
    if major and en:
        nch = 9 if block == BLOCK_EXTACT else 6
        if block == BLOCK_PROCACT:
            nch = 0
        _draw_noise(ist, ds, nch)
    # ---- CoreAct+ fault entries and the CV transducer (blocks.md §8, §9) ----
    if block == BLOCK_PROCACT:
        P1f = P1
        P2f = P2
        T1f = T1
        Pzf = Pz
        CVn = CV
    else:
        P1f, P2f, T1f, Pzf, CVn = _act_inputs(CV, P1, P2, T1, Pz, fv[F7], fv[F16], fv[F17], en,
                                              sine, ds[NOISE_CV])
    # ---- limited integrators: clamp the state (§6.4) ----
    p, m, x = _clamped(xs[2], xs[3], xs[5])
    xs[2] = p
    xs[3] = m
    xs[5] = x
    X_mem = ds[X_MEM]
    Ps_mem = ds[PS_MEM]
    # ---- servo-motor part 1 (§4.2) ----
    Hb = travel_bound(fv[F1], fv[F2], fv[F3])
    Dbf = dead_band(fv[F4], fv[F8], X_mem)
    if major:
        backlash_major(ds, BL_SERVO, x)
    ys = backlash_output(ds, BL_SERVO, x, Dbf)
    X, hb, lb = _rod(ys, Hb, X_mem)
    if major and _velocity_reset(k, hb, lb, ds):
        xs[4] = 0.0
    v = xs[4]
    # ---- rod sensor, feedback, controller (§4.3-§4.5) ----
    Xm, xh, Df = _feedback_input(X, fv[F13], fv[F15])
    if major:
        backlash_major(ds, BL_FEEDBACK, xh)
    yp = backlash_output(ds, BL_FEEDBACK, xh, Df)
    z2 = xs[1]
    if major and k % ZOH_STEPS == 0:
        # SP and PV feed only the 0.035 s ZOH of the controller: evaluated when it samples
        _controller_sample(yp, z2, ds, memo)
    CVI = ds[ZOH]
    # ---- E/P transducer, diaphragm, valve, chamber, forces (§4.6-§4.12) ----
    # the plug force enters the dynamics; the flow Fv only the recorded outputs
    Kv, Km = valve_opening(X, fv[F2], fv[F3], fv[F6], memo)
    P1e, pv = valve_inlet(P1f, T1f, memo)
    keys = (Pzf, CVI, Ps_mem, fv[F9], fv[F10], fv[F12])
    if memo_hit(memo, MEMO_MDOT, keys):
        mdot = memo[MEMO_MDOT + 6]
    else:
        mdot = _mass_rate(Pzf, CVI, Ps_mem, fv[F9], fv[F10], fv[F12])
        memo_store(memo, MEMO_MDOT, keys)
        memo[MEMO_MDOT + 6] = mdot
    d0, d1, d2, d3, d4, d5, Ps = _rates(xs[0], z2, p, m, x, v, CVn, mdot, fv[F10], X, P1e, P2f,
                                        Km, X_mem, fv[F11], lb, hb)
    dx[6 * row + 0] = d0
    dx[6 * row + 1] = d1
    dx[6 * row + 2] = d2
    dx[6 * row + 3] = d3
    dx[6 * row + 4] = d4
    dx[6 * row + 5] = d5
    if major:
        _hold_memories(ds, Ps, X, ys, x, yp, xh)
    if major and rec:
        y[O_T] = t
        y[O_CV] = CV
        y[O_P1] = P1f
        y[O_P2] = P2f
        y[O_T1] = T1f
        y[O_PZ] = Pzf
        Fv = valve_flow_rate(P1e, P2f, pv, Kv, Km, fv[F5], memo)
        y[O_FV] = Fv
        y[O_X] = X
        y[O_PS] = Ps
        y[O_CVN] = CVn
        y[O_XM] = Xm
        y[O_PZM] = supply_measurement(Pzf)
        y[O_CVIM] = 0.5 * (CVI + 1.0)
        y[O_PSM] = chamber_measurement(Ps, fv[F14])
        if block == BLOCK_PROCACT:
            y[O_F] = Fv
        else:
            Fv3 = bypass_flow(bypass_opening_f18(fv[F18]), P1f, P2f, T1f, memo)
            y[O_F] = Fv + Fv3


@njit(_nrt=False)
def _noise(ds, c, en):
    """The held white-noise value of channel ``c`` at this step, 0 without disturbances."""
    return _noise_value(ds[NOISE_V1 + c], ds[NOISE_W + c]) if en else 0.0


@njit(_nrt=False)
def _measure(cfg, ds, fv, sine, y):
    """Transducer outputs of a major step (blocks.md §4, §9, §10); only needed when recorded.

    ``sine`` is the 50 Hz disturbance at the step's time (0 without noise)."""
    block = cfg[C_BLOCK]
    if block == BLOCK_PROCACT:
        y[O_P1M] = np.nan
        y[O_P2M] = np.nan
        y[O_T1M] = np.nan
        y[O_FM] = np.nan
        return
    en = cfg[C_NOISE] == 1
    y[O_P1M] = tranducer(y[O_P1], 1.0 / 4000000.0, 0.0, en, sine, _noise(ds, CH_P1, en))
    y[O_P2M] = tranducer(y[O_P2], 1.0 / 4000000.0, 0.0, en, sine, _noise(ds, CH_P2, en))
    y[O_T1M] = tranducer(y[O_T1], 1.0 / 200.0, 0.0, en, sine, _noise(ds, CH_T1, en))
    y[O_XM] = tranducer(y[O_XM], 1.0, 0.0, en, sine, _noise(ds, CH_X, en))
    y[O_FM] = flow_measurement_f19(y[O_F], fv[F19], en, sine, _noise(ds, CH_F, en))
    if block == BLOCK_EXTACT:
        y[O_PZM] = tranducer(y[O_PZM], 1.0, 0.0, en, sine, _noise(ds, CH_PZ, en))
        y[O_CVIM] = tranducer(y[O_CVIM], 1.0, 0.0, en, sine, _noise(ds, CH_CVI, en))
        y[O_PSM] = tranducer(y[O_PSM], 1.0, 0.0, en, sine, _noise(ds, CH_PS, en))


@njit(_nrt=False)
def _commit(ds):
    """Apply the Memory updates of the finished major step (§6.1 ADVANCE)."""
    ds[PS_MEM] = ds[PS_NEXT]
    ds[X_MEM] = ds[X_NEXT]
    ds[BL_SERVO] = ds[BLS_Y_NEXT]
    ds[BL_SERVO + 1] = ds[BLS_S_NEXT]
    ds[BL_FEEDBACK] = ds[BLF_Y_NEXT]
    ds[BL_FEEDBACK + 1] = ds[BLF_S_NEXT]


# Runge-Kutta stages and steps on the 6 states, element j of a quantity at ``a[o + j*s]`` and
# derivative j of stage i at ``f[fo + (6*i + j)*s]``: s = 1 for the scalar kernel's arrays, the
# lane count for the batch's workspace (one lane: offset o + lane).  Inlined into the callers
# (and ode5's stage compiled per constant stage), so that the lanes' loops around them
# vectorise.


@njit(_nrt=False, forceinline=True)
def _ode4_stage(xc, xo, f, fo, xs, so, s, a, st):
    """ode4 stage state xs = xc + a*f[st-1] (a = h/2, h/2, h for st = 1, 2, 3; §6.1)."""
    for j in range(6):
        xs[so + j * s] = xc[xo + j * s] + a * f[fo + (6 * (st - 1) + j) * s]


@njit(_nrt=False, forceinline=True)
def _ode4_update(xc, xo, f, fo, s, h6):
    """ode4 step xc += (h/6)*(f0 + 2 f1 + 2 f2 + f3), in this order (§6.8)."""
    for j in range(6):
        xc[xo + j * s] = xc[xo + j * s] + h6 * (f[fo + j * s] + 2.0 * f[fo + (6 + j) * s]
                                                + 2.0 * f[fo + (12 + j) * s]
                                                + f[fo + (18 + j) * s])


@njit(_nrt=False, forceinline=True, specialise=True)
def _ode5_stage(xc, xo, f, fo, xs, so, s, ha, st):
    """ode5 stage state xs = xc + sum_i (h*a[st, i])*f[i], summed from i = 0 (§6.9);
    ``ha`` = (h*a[st, 0], ..., h*a[st, 4]) (a tuple: values, not loads from an array)."""
    for j in range(6):
        acc = f[fo + j * s] * ha[0]
        for i in range(1, st):
            acc = acc + f[fo + (6 * i + j) * s] * ha[i]
        xs[so + j * s] = xc[xo + j * s] + acc


@njit
def _row5(a, st):
    """Row ``st`` of the (6, 5) ode5 matrix h*A as a tuple."""
    return (a[st, 0], a[st, 1], a[st, 2], a[st, 3], a[st, 4])


@njit
def _row6(b):
    """The six ode5 weights h*b as a tuple."""
    return (b[0], b[1], b[2], b[3], b[4], b[5])


@njit(_nrt=False, forceinline=True)
def _ode5_update(xc, xo, f, fo, s, hb5):
    """ode5 step xc += sum_i (h*b[i])*f[i], summed from i = 0 (§6.9); ``hb5`` = h*b (a
    tuple)."""
    for j in range(6):
        acc = f[fo + j * s] * hb5[0]
        for i in range(1, 6):
            acc = acc + f[fo + (6 * i + j) * s] * hb5[i]
        xc[xo + j * s] = xc[xo + j * s] + acc


def advance(xc, ds, ist, cfg, par, u_held, f_ext, src_t, src_u, n_steps, rec_every, out, row):
    """Run ``n_steps`` solver steps from step ``ist[I_STEP]``.

    The major evaluation of every step k with ``k % rec_every == 0`` (if ``rec_every > 0``) is
    recorded in ``out[row]`` (columns :data:`OUT_NAMES`), ``row`` counting up.  Returns the
    next free row.  Python: it allocates the work arrays of the compiled :func:`_steps` (a
    compiled wrapper would compile the whole kernel once more, ~2 s of a cold start).
    """
    h = par[P_H]
    hb5 = h * _B5  # element by element, the same products as in the step loop
    ha5 = h * _A5
    work = (np.empty(6), np.empty(36), np.empty(N_FAULTS), np.empty(5), np.empty(N_OUT),
            np.empty(N_OUT), _new_memo(), hb5, ha5)
    return int(_steps(xc, ds, ist, cfg, par, u_held, f_ext, src_t, src_u, int(n_steps),
                      int(rec_every), out, int(row), work, False))


@njit(_nrt=False)
def _steps(xc, ds, ist, cfg, par, u_held, f_ext, src_t, src_u, n_steps, rec_every, out, row,
           work, major_only):
    """The step loop of :func:`advance` on the work arrays it allocated; with ``major_only``
    (:func:`peek`, on copies of the state) it stops after the first major evaluation.

    The kernel's one compiled entry point: every helper is linked into it and LLVM optimises
    and emits the whole closure once (docs/model-notes.md "First use").

    Compiled without numba's reference counting (``_nrt=False``; it allocates nothing): the
    atomic increments and decrements of every array handed to a helper cost about 15 % of
    the run time otherwise.  :func:`advance` owns all arrays for the duration of the call.
    """
    xs, f, fv, u5, y, dummy, memo, hb5, ha5 = work
    h = par[P_H]
    solver = cfg[C_SOLVER]
    h2 = 0.5 * h
    h6 = h / 6.0
    en = cfg[C_NOISE] == 1 and cfg[C_BLOCK] != BLOCK_PROCACT
    grid = h == GRID_STEP  # the stage times below are those of the verified sine grid
    for j in range(N_FAULTS):
        fv[j] = f_ext[j]
    # The last stage of step k is at t_{k+1} = (k+1)*h, the time of the next major step:
    # its inputs (fv, u5, sine) are reused there instead of being evaluated twice.
    have_next = False
    fval = 0.0
    sine = 0.0
    # phase = k % rec_every of the current step, counted up instead of divided each step
    phase = ist[I_STEP] % rec_every if rec_every > 0 else 0
    for _ in range(n_steps):
        k = ist[I_STEP]
        tk = k * h
        t_next = (k + 1) * h
        # ---- major evaluation ----
        if not have_next:
            fval = _faults(tk, cfg, par, f_ext, fv)
            _sources(tk, cfg, ist, u_held, src_t, src_u, u5)
            sine = _mains(tk, en, grid)
        rec = rec_every > 0 and phase == 0
        _evaluate(True, rec, k, tk, xc, ds, ist, cfg, fv, u5, sine, memo, f, 0, y)
        if rec:
            y[O_FV_SCHED] = fval
            _measure(cfg, ds, fv, sine, y)
            for j in range(N_OUT):
                out[row, j] = y[j]
            row += 1
        if major_only:
            break
        # ---- minor evaluations ----
        if solver == 4:
            # stages at t+h/2, t+h/2, t+h; one loop so that the stage evaluation is compiled once
            tm = tk + h2
            for st in range(1, 4):
                _ode4_stage(xc, 0, f, 0, xs, 0, 1, h if st == 3 else h2, st)
                if st == 1:
                    _faults(tm, cfg, par, f_ext, fv)
                    _sources(tm, cfg, ist, u_held, src_t, src_u, u5)
                    sine = _mains(tm, en, grid)
                elif st == 3:
                    tm = t_next
                    fval = _faults(t_next, cfg, par, f_ext, fv)
                    _sources(t_next, cfg, ist, u_held, src_t, src_u, u5)
                    sine = _mains(t_next, en, grid)
                _evaluate(False, False, k, tm, xs, ds, ist, cfg, fv, u5, sine, memo, f, st, dummy)
            _ode4_update(xc, 0, f, 0, 1, h6)
        else:
            for st in range(1, 6):
                _ode5_stage(xc, 0, f, 0, xs, 0, 1, _row5(ha5, st), st)
                ts = t_next if st == 5 else tk + h * _C5[st]
                fval = _faults(ts, cfg, par, f_ext, fv)
                _sources(ts, cfg, ist, u_held, src_t, src_u, u5)
                sine = _mains(ts, en, grid)
                _evaluate(False, False, k, ts, xs, ds, ist, cfg, fv, u5, sine, memo, f, st, dummy)
            _ode5_update(xc, 0, f, 0, 1, _row6(hb5))
        _commit(ds)
        ist[I_STEP] = k + 1
        have_next = True
        phase += 1
        if phase == rec_every:
            phase = 0
    return row


def peek(xc, ds, ist, cfg, par, u_held, f_ext, src_t, src_u, out, row):
    """Record the major evaluation of step ``ist[I_STEP]`` without changing the state.

    Python, as :func:`advance`: :func:`_steps` runs on copies of the state and stops after
    the major evaluation (one compiled entry point for both)."""
    h = par[P_H]
    work = (np.empty(6), np.empty(36), np.empty(N_FAULTS), np.empty(5), np.empty(N_OUT),
            np.empty(N_OUT), _new_memo(), h * _B5, h * _A5)
    return int(_steps(xc.copy(), ds.copy(), ist.copy(), cfg, par, u_held, f_ext, src_t, src_u,
                      1, 1, out, int(row), work, True))


# ---- lockstep batches: N DGen lanes stepped together (issue 20) ---------------------------
# The lanes are Act blocks driven by DGen's sources, as ``sim.blocks.dgen`` runs them, sharing
# solver, step size and recording interval.  What the lanes share is computed once per stage
# for all of them: the DGen source sines and the 50 Hz mains sine depend on time only
# (blocks.md §2, §13.2).  Per lane: the fault schedule (``cfg``/``par`` rows), the noise
# generators (``ist`` rows), the state and the horizon ``n_end``.
#
# The major evaluation of a step (noise draws, HitCross/backlash machines, ZOH, recording) runs
# per lane through :func:`_evaluate` on row views of the lanes' arrays.  The minor stages run
# for all lanes at once on one float64 workspace ``W``: quantity q of lane L at
# ``W[q*NL + L]``, q a constant row below, NL the compiled lane count (the length of the tuple
# ``lanes``, a compile-time constant: one compiled kernel per NL).  Their loops over lanes
# call the same stage pieces as :func:`_evaluate` (``_act_inputs`` ... ``_rates``), which are
# branch-free, so that LLVM vectorises them.  docs/model-notes.md "Lane batching".

#: Compiled lane counts: a batch of n lanes runs as the smallest width >= n (the lanes above n
#: idle), larger batches as groups of the largest.
BATCH_WIDTHS = (4, 8)
W_XC = 0  # 6 rows: the states xc
W_XS = 6  # 6 rows: the stage states
W_F = 12  # 36 rows: derivative j of stage i at row W_F + 6*i + j
W_FV = 48  # 19 rows: the fault vector of the stage
W_XMEM = W_FV + N_FAULTS  # held values of the step: X_mem, Ps_mem, servo backlash q and hist,
W_PSMEM = W_XMEM + 1  # the ZOH output CVI and the CV noise value
W_BQ = W_XMEM + 2
W_BH = W_XMEM + 3
W_CVI = W_XMEM + 4
W_NCV = W_XMEM + 5
W_T1F = W_XMEM + 6  # T1f of the stage; the vapour-pressure memo: key T1f and pv
W_T1KEY = W_XMEM + 7
W_PV = W_XMEM + 8
# signals of an evaluation between its parts
(W_P1F, W_P2F, W_PZF, W_CVN, W_HBND, W_DBF, W_YS, W_X, W_HB, W_LB, W_XH, W_DF, W_YP,
 W_PS) = range(W_XMEM + 9, W_XMEM + 23)
W_FGEN = W_XMEM + 23  # 5 rows: each lane's FGen parameters From, To, MFS, FDS, FSD; its value
W_FVAL = W_FGEN + 5
W_ROWS = W_FVAL + 1


def batch_width(n: int) -> int:
    """The compiled lane count a batch of ``n`` lanes runs with (:data:`BATCH_WIDTHS`)."""
    for w in BATCH_WIDTHS:
        if n <= w:
            return w
    return BATCH_WIDTHS[-1]


def advance_batch(xc, ds, ist, cfg, par, f_ext, n_end, k, n_steps, rec_every, out, rows):
    """Run ``n_steps`` lockstep solver steps of all lanes from their common step ``k``.

    Arrays have one row per lane: ``xc`` (N, 6), ``ds`` (N, DS_SIZE), ``ist`` (N, IST_SIZE),
    ``cfg`` (N, CFG_SIZE), ``par`` (N, PAR_SIZE), ``f_ext`` (N, 19); ``n_end`` (N,) int64 is
    each lane's last step (its horizon / h); a lane with ``n_end < k`` has finished.  The major
    evaluation of step k is recorded in ``out[lane, rows[lane]]`` when ``k % rec_every == 0``
    and ``k <= n_end[lane]``; the lane stops after its step ``n_end``'s major evaluation (the
    scalar run's final ``peek``).  ``rows`` (N,) int64 is updated in place.
    Returns the number of lanes still running.  Python, as :func:`kernel.advance`: it allocates
    the work arrays of the compiled :func:`_steps_batch`, per group of at most the largest
    :data:`BATCH_WIDTHS` lanes (groups are independent).
    """
    n = xc.shape[0]
    step = BATCH_WIDTHS[-1]
    alive = 0
    for g in range(0, n, step):
        e = min(n, g + step)
        alive += _advance_group(xc[g:e], ds[g:e], ist[g:e], cfg[g:e], par[g:e], f_ext[g:e],
                                n_end[g:e], k, n_steps, rec_every, out[g:e], rows[g:e])
    return alive


def _advance_group(xc, ds, ist, cfg, par, f_ext, n_end, k, n_steps, rec_every, out, rows):
    """:func:`advance_batch` for one group of lanes (row views, at most the widest width)."""
    n = xc.shape[0]
    width = batch_width(n)
    h = par[0, P_H]
    work = (np.empty((n, 36)), np.empty((n, N_FAULTS)), np.empty(5), np.empty((n, N_OUT)),
            np.full((n, MEMO_SIZE), np.nan), h * _B5, h * _A5, np.zeros(n), np.zeros(1),
            np.zeros((1, 5)), np.full(W_ROWS * width, np.nan))
    if width not in _BATCH_READY:  # compile (or load) it with the SLP vectoriser, 0 steps
        slp_vectorized(lambda: _steps_batch(xc, ds, ist, cfg, par, f_ext, n_end, int(k), 0,
                                            int(rec_every), out, rows, work, (0,) * width))
        _BATCH_READY.add(width)
    return int(_steps_batch(xc, ds, ist, cfg, par, f_ext, n_end, int(k), int(n_steps),
                            int(rec_every), out, rows, work, (0,) * width))


#: The widths whose batch kernel this process has compiled or loaded (:func:`_advance_group`).
_BATCH_READY: set[int] = set()


@njit(_nrt=False)
def _hold(W, lanes, L, ds):
    """Lane L's held values of the step (Memory, servo backlash, ZOH, CV noise) into ``W``."""
    NL = len(lanes)
    W[W_XMEM * NL + L] = ds[X_MEM]
    W[W_PSMEM * NL + L] = ds[PS_MEM]
    W[W_BQ * NL + L] = ds[BL_SERVO + BACKLASH_Q]
    W[W_BH * NL + L] = ds[BL_SERVO + BACKLASH_HIST]
    W[W_CVI * NL + L] = ds[ZOH]
    W[W_NCV * NL + L] = ds[NOISE_CV]


@njit(_nrt=False)
def _lane_state(W, lanes, L, xc, to_w):
    """Copy lane L's states between ``xc`` (its row) and ``W`` (``to_w``: into W)."""
    NL = len(lanes)
    for j in range(6):
        if to_w:
            W[(W_XC + j) * NL + L] = xc[j]
        else:
            xc[j] = W[(W_XC + j) * NL + L]


@njit(_nrt=False)
def _lane_vapour(W, lanes):
    """The vapour pressure of every lane's T1f, memoised per lane (T1f changes only with f7; a
    loop of its own, so that the lanes' other loops stay free of branches)."""
    NL = len(lanes)
    for L in range(NL):
        t1 = W[W_T1F * NL + L]
        if t1 != W[W_T1KEY * NL + L]:
            W[W_T1KEY * NL + L] = t1
            W[W_PV * NL + L] = vapour_pressure(t1)


@njit(_nrt=False, specialise=True)
def _lanes_front(W, lanes, xo0, CV, P1, P2, T1, Pz, sine, en):
    """Every lane's fault entries and CV transducer (the shared inputs CV ... Pz, scalars so
    that the loop reads nothing but ``W``), its limited states (rows from ``xo0``) clamped in
    place, the travel bound and the dead band, into their rows (:func:`_evaluate`'s first
    part)."""
    NL = len(lanes)
    for L in range(NL):
        fo = W_FV * NL + L
        xo = xo0 * NL + L
        P1f, P2f, T1f, Pzf, CVn = _act_inputs(CV, P1, P2, T1, Pz, W[fo + F7 * NL],
                                              W[fo + F16 * NL], W[fo + F17 * NL], en, sine,
                                              W[W_NCV * NL + L])
        p, m, x = _clamped(W[xo + 2 * NL], W[xo + 3 * NL], W[xo + 5 * NL])
        W[xo + 2 * NL] = p
        W[xo + 3 * NL] = m
        W[xo + 5 * NL] = x
        W[W_P1F * NL + L] = P1f
        W[W_P2F * NL + L] = P2f
        W[W_T1F * NL + L] = T1f
        W[W_PZF * NL + L] = Pzf
        W[W_CVN * NL + L] = CVn
        W[W_HBND * NL + L] = travel_bound(W[fo + F1 * NL], W[fo + F2 * NL], W[fo + F3 * NL])
        W[W_DBF * NL + L] = dead_band(W[fo + F4 * NL], W[fo + F8 * NL], W[W_XMEM * NL + L])


@njit(_nrt=False, specialise=True)
def _lanes_rod(W, lanes, xo0):
    """Every lane's servo backlash output, rod position and bound flags, and the feedback
    backlash's input and width, into their rows (rod position x in row ``xo0 + 5``)."""
    NL = len(lanes)
    for L in range(NL):
        fo = W_FV * NL + L
        ys = backlash_play(W[W_BQ * NL + L], W[W_BH * NL + L], W[(xo0 + 5) * NL + L],
                           W[W_DBF * NL + L])
        X, hb, lb = _rod(ys, W[W_HBND * NL + L], W[W_XMEM * NL + L])
        _, xh, Df = _feedback_input(X, W[fo + F13 * NL], W[fo + F15 * NL])
        W[W_YS * NL + L] = ys
        W[W_X * NL + L] = X
        W[W_HB * NL + L] = hb
        W[W_LB * NL + L] = lb
        W[W_XH * NL + L] = xh
        W[W_DF * NL + L] = Df


@njit(_nrt=False, specialise=True)
def _lanes_rates(W, lanes, xo0, st):
    """Every lane's valve, chamber and forces: the six derivatives of stage ``st`` into their
    rows and Ps into its row, from the (clamped) states in rows ``xo0 ...``."""
    NL = len(lanes)
    do0 = W_F + 6 * st
    for L in range(NL):
        fo = W_FV * NL + L
        xo = xo0 * NL + L
        X = W[W_X * NL + L]
        Km = recovery_coefficient(valve_travel(X, W[fo + F2 * NL], W[fo + F3 * NL])[0])
        P1e = effective_inlet(W[W_P1F * NL + L], W[W_PV * NL + L])
        mdot = _mass_rate(W[W_PZF * NL + L], W[W_CVI * NL + L], W[W_PSMEM * NL + L],
                          W[fo + F9 * NL], W[fo + F10 * NL], W[fo + F12 * NL])
        d0, d1, d2, d3, d4, d5, Ps = _rates(
            W[xo], W[xo + NL], W[xo + 2 * NL], W[xo + 3 * NL], W[xo + 5 * NL], W[xo + 4 * NL],
            W[W_CVN * NL + L], mdot, W[fo + F10 * NL], X, P1e, W[W_P2F * NL + L], Km,
            W[W_XMEM * NL + L], W[fo + F11 * NL], W[W_LB * NL + L], W[W_HB * NL + L])
        do = do0 * NL + L
        W[do] = d0
        W[do + NL] = d1
        W[do + 2 * NL] = d2
        W[do + 3 * NL] = d3
        W[do + 4 * NL] = d4
        W[do + 5 * NL] = d5
        W[W_PS * NL + L] = Ps


@njit(_nrt=False)
def _major_lanes(W, lanes, k, n_end, ds, ist, memo, u5, sine, en, zoh):
    """A major evaluation of every lane (not recorded) on ``W``, as :func:`_evaluate` with
    ``major`` does it: the noise draws, the backlash HitCross machines, the velocity reset, the
    controller sample (``zoh``: k % 14 = 0) and the Memory inputs per running lane
    (``k <= n_end``), the signals between them for all lanes at once (``_lanes_*``); the
    derivatives into stage 0's rows."""
    NL = len(lanes)
    nl = ds.shape[0]
    for L in range(nl):
        if k <= n_end[L]:
            if en:
                _draw_noise(ist[L], ds[L], 6)
            _hold(W, lanes, L, ds[L])
    _lanes_front(W, lanes, W_XC, u5[0], u5[1], u5[2], u5[3], u5[4], sine, en)
    for L in range(nl):
        if k <= n_end[L]:
            backlash_major(ds[L], BL_SERVO, W[(W_XC + 5) * NL + L])
            W[W_BQ * NL + L] = ds[L, BL_SERVO + BACKLASH_Q]
    _lanes_rod(W, lanes, W_XC)
    for L in range(nl):
        if k <= n_end[L]:
            dsL = ds[L]
            if _velocity_reset(k, W[W_HB * NL + L], W[W_LB * NL + L], dsL):
                W[(W_XC + 4) * NL + L] = 0.0
            xh = W[W_XH * NL + L]
            backlash_major(dsL, BL_FEEDBACK, xh)
            yp = backlash_output(dsL, BL_FEEDBACK, xh, W[W_DF * NL + L])
            W[W_YP * NL + L] = yp
            if zoh:
                _controller_sample(yp, W[(W_XC + 1) * NL + L], dsL, memo[L])
                W[W_CVI * NL + L] = dsL[ZOH]
    _lane_vapour(W, lanes)
    _lanes_rates(W, lanes, W_XC, 0)
    for L in range(nl):
        if k <= n_end[L]:
            _hold_memories(ds[L], W[W_PS * NL + L], W[W_X * NL + L], W[W_YS * NL + L],
                           W[(W_XC + 5) * NL + L], W[W_YP * NL + L], W[W_XH * NL + L])


@njit(_nrt=False, specialise=True)
def _minor_lanes(W, lanes, solver, st, a, ha5, CV, P1, P2, T1, Pz, sine, en):
    """Stage ``st`` (a constant here: every row offset is) of every lane on ``W``: the stage
    states (``a``: ode4's step fraction, ``ha5``: ode5's h*A) and the minor evaluation's
    derivatives, as :func:`_evaluate` with ``major`` False computes them."""
    NL = len(lanes)
    if solver == 4:
        for L in range(NL):
            _ode4_stage(W, W_XC * NL + L, W, W_F * NL + L, W, W_XS * NL + L, NL, a, st)
    else:
        ha = _row5(ha5, st)
        for L in range(NL):
            _ode5_stage(W, W_XC * NL + L, W, W_F * NL + L, W, W_XS * NL + L, NL, ha, st)
    _lanes_front(W, lanes, W_XS, CV, P1, P2, T1, Pz, sine, en)
    _lane_vapour(W, lanes)
    _lanes_rod(W, lanes, W_XS)
    _lanes_rates(W, lanes, W_XS, st)


@njit(_nrt=False)
def _minor_stage(W, lanes, solver, st, a, ha5, u5, sine, en):
    """:func:`_minor_lanes` of stage ``st`` (1 ... 5), compiled once per stage."""
    CV = u5[0]
    P1 = u5[1]
    P2 = u5[2]
    T1 = u5[3]
    Pz = u5[4]
    if st == 1:
        _minor_lanes(W, lanes, solver, 1, a, ha5, CV, P1, P2, T1, Pz, sine, en)
    elif st == 2:
        _minor_lanes(W, lanes, solver, 2, a, ha5, CV, P1, P2, T1, Pz, sine, en)
    elif st == 3:
        _minor_lanes(W, lanes, solver, 3, a, ha5, CV, P1, P2, T1, Pz, sine, en)
    elif st == 4:
        _minor_lanes(W, lanes, solver, 4, a, ha5, CV, P1, P2, T1, Pz, sine, en)
    else:
        _minor_lanes(W, lanes, solver, 5, a, ha5, CV, P1, P2, T1, Pz, sine, en)


@njit(_nrt=False)
def _lanes_faults(t, W, lanes, kk, n_end, cfg, f_ext, fv, fval):
    """The scheduled FGen fault of every lane at t (:func:`_faults`: ``fv[idx] = f_ext[idx] +
    y``), y computed for all lanes at once, into ``fv``, ``fval`` and the fault rows of ``W``
    for the lanes with ``kk <= n_end``."""
    NL = len(lanes)
    for L in range(NL):
        g = W_FGEN * NL + L
        W[W_FVAL * NL + L] = fgen(t, W[g], W[g + NL], W[g + 2 * NL], W[g + 3 * NL],
                                  W[g + 4 * NL])
    for L in range(cfg.shape[0]):
        idx = cfg[L, C_FAULT]
        if kk <= n_end[L]:
            y = 0.0
            if idx >= 0:
                y = W[W_FVAL * NL + L]
                v = f_ext[L, idx] + y
                fv[L, idx] = v
                W[(W_FV + idx) * NL + L] = v
            fval[L] = y


@njit(_nrt=False)
def _steps_batch(xc, ds, ist, cfg, par, f_ext, n_end, k, n_steps, rec_every, out, rows, work,
                 lanes):
    """The lockstep step loop of :func:`advance_batch` (the batch's one compiled entry point,
    compiled per lane count ``len(lanes)`` >= the number of lanes ``xc.shape[0]``).

    The stage order per lane is that of :func:`kernel._steps`; the shared sources and mains
    sine of a stage are computed once before the lanes.  Compiled without reference counting,
    as ``_steps`` (each lane's row views are borrowed for the duration of the call).
    """
    f, fv, u5, y, memo, hb5, ha5, fval, src_t, src_u, W = work
    NL = len(lanes)
    nl = xc.shape[0]
    h = par[0, P_H]
    solver = cfg[0, C_SOLVER]
    h2 = 0.5 * h
    h6 = h / 6.0
    en = cfg[0, C_NOISE] == 1 and cfg[0, C_BLOCK] != BLOCK_PROCACT
    grid = h == GRID_STEP
    c0 = cfg[0]
    i0 = ist[0]
    for L in range(nl):
        for j in range(N_FAULTS):
            fv[L, j] = f_ext[L, j]
            W[(W_FV + j) * NL + L] = f_ext[L, j]
        for j in range(5):
            W[(W_FGEN + j) * NL + L] = par[L, P_FROM + j]
        if k <= n_end[L]:
            _lane_state(W, lanes, L, xc[L], True)
    have_next = False
    sine = 0.0
    phase = k % rec_every if rec_every > 0 else 0
    alive = 0
    for L in range(nl):
        if k <= n_end[L]:
            alive += 1
    for _ in range(n_steps):
        if alive == 0:
            break
        tk = k * h
        t_next = (k + 1) * h
        # ---- major evaluation (shared sources; per lane, or all lanes on the workspace) ----
        if not have_next:
            _sources(tk, c0, i0, u5, src_t, src_u, u5)
            sine = _mains(tk, en, grid)
            _lanes_faults(tk, W, lanes, k, n_end, cfg, f_ext, fv, fval)
        rec = rec_every > 0 and phase == 0
        if rec:
            for L in range(nl):
                if k > n_end[L]:
                    continue
                xL = xc[L]
                fL = f[L]
                yL = y[L]
                _lane_state(W, lanes, L, xL, False)
                _evaluate(True, True, k, tk, xL, ds[L], ist[L], cfg[L], fv[L], u5, sine,
                          memo[L], fL, 0, yL)
                _lane_state(W, lanes, L, xL, True)
                for j in range(6):
                    W[(W_F + j) * NL + L] = fL[j]
                _hold(W, lanes, L, ds[L])
                yL[O_FV_SCHED] = fval[L]
                _measure(cfg[L], ds[L], fv[L], sine, yL)
                r = rows[L]
                for j in range(N_OUT):
                    out[L, r, j] = yL[j]
                rows[L] = r + 1
        else:
            _major_lanes(W, lanes, k, n_end, ds, ist, memo, u5, sine, en, k % ZOH_STEPS == 0)
        for L in range(nl):
            if k == n_end[L]:
                alive -= 1
                _lane_state(W, lanes, L, xc[L], False)
        if alive == 0:
            break
        # ---- minor evaluations: all lanes on the workspace ----
        if solver == 4:
            tm = tk + h2
            for st in range(1, 4):
                if st == 1:
                    _sources(tm, c0, i0, u5, src_t, src_u, u5)
                    sine = _mains(tm, en, grid)
                elif st == 3:
                    tm = t_next
                    _sources(t_next, c0, i0, u5, src_t, src_u, u5)
                    sine = _mains(t_next, en, grid)
                if st != 2:  # stage 2 has stage 1's time
                    _lanes_faults(tm, W, lanes, k + 1, n_end, cfg, f_ext, fv, fval)
                _minor_stage(W, lanes, 4, st, h if st == 3 else h2, ha5, u5, sine, en)
            for L in range(NL):
                _ode4_update(W, W_XC * NL + L, W, W_F * NL + L, NL, h6)
        else:
            for st in range(1, 6):
                ts = t_next if st == 5 else tk + h * _C5[st]
                _sources(ts, c0, i0, u5, src_t, src_u, u5)
                sine = _mains(ts, en, grid)
                _lanes_faults(ts, W, lanes, k + 1, n_end, cfg, f_ext, fv, fval)
                _minor_stage(W, lanes, 5, st, h, ha5, u5, sine, en)
            hb = _row6(hb5)
            for L in range(NL):
                _ode5_update(W, W_XC * NL + L, W, W_F * NL + L, NL, hb)
        for L in range(nl):
            if k < n_end[L]:
                _commit(ds[L])
                ist[L, I_STEP] = k + 1
        k += 1
        have_next = True
        phase += 1
        if phase == rec_every:
            phase = 0
    for L in range(nl):
        if k <= n_end[L]:
            _lane_state(W, lanes, L, xc[L], False)
    return alive
