"""Example IV: the tank level-control loop with DABLib's process components (examples.md §4).

The single-process ("core") version of the loop.  Every part is a small class or function
that the plant FMUs (:mod:`dablib_fmi.fmi.plant`) wrap unchanged, so the FMU system and this
loop run the same arithmetic:

* :class:`Tank` - 20 m² tank, gravity outflow 0.0013·√(2·9.81·h) m³/s, h limited to [0, 2] m,
  h(0) = 0.9 m; inflow F/3600 m³/s with 1 t of water = 1 m³;
* :func:`pipes` - constant-pressure pump P0 = 3.5 MPa and the two "installations":
  P1 = P0 − 1000·F, P2 = 2.2 MPa + 10 000·(h + 5) + 100·F [Pa] (F in t/h);
* :class:`PController` - e = PV' − SP (reverse acting, as wired), lag 1/(0.5 s + 1), gain 100,
  output limited to [0, 1];
* DABLib's ``ProcAct`` (:class:`dablib_fmi.sim.engine.Engine`), ``ProcBV``, ``Proc_f7``,
  ``Proc_f16``, ``Proc_f18`` and ``ProcTran`` (:mod:`dablib_fmi.sim.process`), all fed with the
  whole fault vector (all zero in Example IV: "NO FAULT").

Transducers (``ProcTran``) use the Example IV seeds and spans (examples.md §4 table): CV (span 1,
435435431) before ProcAct; X' (1, 43543513); F' (40 t/h, 324125, sensor fault f19); PV' = h
(2 m, 568478435); Pz', CVI', Ps' (span 1; 65487986798, 647658748, 5465462).  P1', P2' and T1'
**mirror the original's quirk**: span 1 on values in Pa and °C (seeds 123465, 143534565,
452543), so they saturate at 1.0 (they only feed the FDI bus, never the loop).

Time stepping and the algebraic loop
------------------------------------
Fixed step h = 0.0025 s (the DABLib step).  The pressures depend on the flow and the flow on
the pressures; the original breaks this loop with a Memory block (one-step delay, initial
output 0) between the total flow F and the two installations, and so does this loop:
P1(t_k), P2(t_k) use F(t_{k−1}) (0 at t = 0).  At each t_k the algebraic parts are evaluated
in causal order (pipes → ProcAct outputs → ProcBV → F → transducers → controller), then every
dynamic part advances one step with its inputs held over [t_k, t_k+1): ProcAct by its own
ode4 (Engine, held inputs), the tank and the controller lag by classical RK4 with F and PV'
held.  Holding F over a step, rather than re-evaluating it at the RK4 stages as Simulink's
monolithic ode4 does, changes the level by O(h²·dF/dt/area), far below the figure's reading
accuracy.  Every transducer is sampled once per step at t_k, as the Simulink blocks are.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model import kernel as K
from ..model._jit import direct
from ..model.faults import N_FAULTS, FaultSchedule
from ..model.noise import mains_sine
from .engine import Engine, Result, check_step
from .process import ProcTran, fsel, nfsel, proc_bv, proc_f7, proc_f16, proc_f18

__all__ = ["STEP", "TRANSDUCERS", "COLUMNS", "Tank", "pipes", "PController", "transducers",
           "run_example4", "checks"]

#: The fixed step of Example IV [s].
STEP = 0.0025
G = 9.81
#: ProcTran settings of Example IV: name -> (span, seed, sensor-fault element 0 = none).
TRANSDUCERS: dict[str, tuple[float, int, int]] = {
    "CV": (1.0, 435435431, 0),
    "X": (1.0, 43543513, 0),
    "F": (40.0, 324125, 19),
    "PV": (2.0, 568478435, 0),
    "P1": (1.0, 123465, 0),  # span 1 on Pa: the original's quirk, saturates at 1
    "P2": (1.0, 143534565, 0),  # idem
    "T1": (1.0, 452543, 0),  # span 1 on degC: idem
    "Pz": (1.0, 65487986798, 0),
    "CVI": (1.0, 647658748, 0),
    "Ps": (1.0, 5465462, 0),
}
#: Result fields and units.
COLUMNS: dict[str, str] = {
    "t": "s", "SP": "1", "CV": "1", "CV_noisy": "1", "X_meas": "1", "F_meas": "1",
    "PV_meas": "1", "P1_meas": "1", "P2_meas": "1", "T1_meas": "1", "Pz_meas": "1",
    "CVI_meas": "1", "Ps_meas": "1", "h": "m", "F": "t/h", "Fv": "t/h", "Fv3": "m3/h",
    "P1": "Pa", "P2": "Pa", "T1": "degC", "Pz": "Pa", "control_error": "%",
}


def _rk4(f, y: float, dt: float) -> float:
    k1 = f(y)
    k2 = f(y + 0.5 * dt * k1)
    k3 = f(y + 0.5 * dt * k2)
    k4 = f(y + dt * k3)
    return y + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


@dataclass
class Tank:
    """Water tank: level h [m] in [0, h_max], area [m²], outflow c·√(2 g h) [m³/s]."""

    area: float = 20.0
    h0: float = 0.9
    outflow_coefficient: float = 0.0013
    h_max: float = 2.0

    def __post_init__(self) -> None:
        for name in ("area", "outflow_coefficient", "h_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"Tank {name} must be a finite number > 0, got {v!r}")
        if not (math.isfinite(self.h0) and 0.0 <= self.h0 <= self.h_max):
            raise ValueError(f"Tank h0 must be in [0, {self.h_max}] m, got {self.h0!r}")
        self.h = float(self.h0)

    def outflow(self, h: float) -> float:
        """Gravity outflow [m³/s] at level h [m]."""
        return self.outflow_coefficient * math.sqrt(2.0 * G * max(h, 0.0))

    def step(self, F: float, dt: float) -> float:
        """Advance dt [s] with inflow F [t/h] held (RK4, then the [0, h_max] limit); new h."""
        q_in = F / 3600.0
        self.h = min(max(_rk4(lambda h: (q_in - self.outflow(h)) / self.area, self.h, dt),
                         0.0), self.h_max)
        return self.h


def pipes(F: float, h: float, P0: float = 3.5e6) -> tuple[float, float]:
    """Pump and installations: (P1, P2) [Pa] for flow F [t/h] and tank level h [m]."""
    return P0 - 1000.0 * F, 2.2e6 + 10000.0 * (h + 5.0) + 100.0 * F


@dataclass
class PController:
    """P level controller: CV = clip(gain·y, 0, 1), τ·dy/dt = (PV' − SP) − y, y(0) = 0."""

    sp: float = 0.5
    gain: float = 100.0
    time_constant: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.time_constant) and self.time_constant > 0.0):
            raise ValueError(f"time_constant must be > 0 s, got {self.time_constant!r}")
        self.y = 0.0

    def output(self) -> float:
        """Controller output CV in [0, 1]."""
        return min(max(self.gain * self.y, 0.0), 1.0)

    def step(self, pv: float, dt: float) -> float:
        """Advance dt [s] with the measurement PV' held (RK4); new CV."""
        e = pv - self.sp
        self.y = _rk4(lambda y: (e - y) / self.time_constant, self.y, dt)
        return self.output()


def transducers(noise: bool = True) -> dict[str, ProcTran]:
    """The ten ProcTran blocks of Example IV (:data:`TRANSDUCERS`), disturbances on/off."""
    return {n: ProcTran(scale, seed, noise, fault)
            for n, (scale, seed, fault) in TRANSDUCERS.items()}


def run_example4(t_stop: float = 150.0, *, noise: bool = True, f=None,
                 output_interval: float = STEP, sp: float = 0.5, h0: float = 0.9,
                 schedule: FaultSchedule | None = None) -> Result:
    """Run the Example IV loop from 0 to ``t_stop`` [s] with the fixed step 0.0025 s.

    ``noise`` enables the ProcTran disturbances; ``f`` is the 19-element fault vector (held,
    default all zero = NO FAULT); ``schedule`` adds a scheduled fault (FGen + FSel, blocks.md
    §11-12) to it, evaluated at every step t_k and held over the step, as the FGen FMU of the
    SSP system does at its communication points.  Rows every ``output_interval`` [s] (a
    multiple of 0.0025 s), fields :data:`COLUMNS`; ``control_error`` = 100·(SP − PV') [%] as
    the model's Display.
    """
    every = check_step(STEP, output_interval)
    n_total = round(float(t_stop) / STEP)
    if not (math.isfinite(float(t_stop)) and t_stop >= 0.0) or abs(n_total * STEP - t_stop) > 1e-9:
        raise ValueError(f"t_stop must be a multiple of {STEP} s >= 0, got {t_stop!r}")
    fv = np.zeros(N_FAULTS) if f is None else np.asarray(f, dtype=np.float64)
    if fv.shape != (N_FAULTS,):
        raise ValueError(f"f must have 19 elements f1..f19, got shape {fv.shape}")
    f0 = fv
    act = Engine("ProcAct", sources="held")
    tank, ctl, tr = Tank(h0=h0), PController(sp=sp), transducers(noise)
    T1 = proc_f7(43.0, fv)
    Pz = proc_f16(600000.0, fv)
    Xb = proc_f18(fv)
    act.set_inputs(f=fv)  # held; set again at every step under a schedule
    # the transducers in the order of COLUMNS' *_meas fields, with their selected faults
    order = ("CV", "X", "F", "PV", "P1", "P2", "T1", "Pz", "CVI", "Ps")
    cv_t, x_t, f_t, pv_t, p1_t, p2_t, t1_t, pz_t, cvi_t, ps_t = (tr[n] for n in order)
    fs = [nfsel(fv, tr[n].fault) for n in order]
    sine_at = direct(mains_sine)  # one 50 Hz value per step for all ten (ProcTran.sample_sine)
    rows = []
    F_mem = 0.0  # the Memory block: F of the previous step, 0 at t = 0
    for k in range(n_total + 1):
        t = k * STEP
        if schedule is not None:
            fv = f0 + fsel(schedule.value(t), schedule.fault)
            T1, Pz, Xb = proc_f7(43.0, fv), proc_f16(600000.0, fv), proc_f18(fv)
            act.set_inputs(f=fv)
            fs = [nfsel(fv, tr[n].fault) for n in order]
        sine = sine_at(float(t)) if noise else 0.0
        P1, P2 = pipes(F_mem, tank.h)
        cv = ctl.output()
        cv_noisy = cv_t.sample_sine(sine, cv, fs[0])
        act.set_inputs(CV=cv_noisy, P1=P1, P2=P2, T1=T1, Pz=Pz)
        y = act.outputs()
        Fv = float(y[K.O_FV])
        Fv3 = proc_bv(Xb, P1, P2, T1)
        F = Fv + Fv3
        pv = pv_t.sample_sine(sine, tank.h, fs[3])
        m = (x_t.sample_sine(sine, y[K.O_XM], fs[1]), f_t.sample_sine(sine, F, fs[2]), pv,
             p1_t.sample_sine(sine, P1, fs[4]), p2_t.sample_sine(sine, P2, fs[5]),
             t1_t.sample_sine(sine, T1, fs[6]), pz_t.sample_sine(sine, y[K.O_PZM], fs[7]),
             cvi_t.sample_sine(sine, y[K.O_CVIM], fs[8]),
             ps_t.sample_sine(sine, y[K.O_PSM], fs[9]))
        if k % every == 0:
            rows.append((t, sp, cv, cv_noisy, *m, tank.h, F, Fv, Fv3, P1, P2, T1, Pz,
                         100.0 * (sp - pv)))
        if k == n_total:
            break
        act.do_step(1)
        tank.step(F, STEP)
        ctl.step(pv, STEP)
        F_mem = F
    out = np.array(rows, dtype=[(c, np.float64) for c in COLUMNS])
    meta = {"example": "IV", "step_size": STEP, "noise": bool(noise), "t_stop": float(t_stop),
            "schedule": None if schedule is None else schedule.record(),
            "transducers": dict(TRANSDUCERS), "algebraic_loop": "Memory: P1, P2 use F(t-h)"}
    return Result(out, dict(COLUMNS), meta)


def checks(data: np.ndarray) -> dict[str, float]:
    """The examples.md §4 figures of a run (fields t, CV, X_meas, F_meas, PV_meas, h, F)."""
    t = data["t"]

    def mean(name: str, a: float, b: float) -> float:
        sel = (t >= a) & (t <= b)
        return float(np.mean(data[name][sel]))

    def at(name: str, when: float) -> float:
        return float(np.interp(when, t, data[name]))

    crossing = t[np.argmax(data["PV_meas"] >= 0.5)] if np.any(data["PV_meas"] >= 0.5) else math.nan
    out = {"PV_0": float(data["PV_meas"][0]), "PV_cross_0.5_s": float(crossing),
           "CV_max_0_20": float(np.max(data["CV"][t <= 20.0]))}
    if t[-1] >= 45.0:
        out.update({
            "CV_min_30_42": float(np.min(data["CV"][(t >= 30) & (t <= 42)])),
            "X_max_34_41": float(np.max(data["X_meas"][(t >= 34) & (t <= 41)])),
            "F_max_38_45": float(np.max(data["F_meas"][(t >= 38) & (t <= 45)])),
        })
    if t[-1] >= 80.0:
        out["F_80"] = at("F_meas", 80.0)
    if t[-1] >= 150.0:
        h_end, F_end = float(data["h"][-1]), float(data["F"][-1])
        out.update({
            "CV_end": mean("CV", 140, 150), "X_end": mean("X_meas", 140, 150),
            "F_end": mean("F_meas", 140, 150), "PV_end": mean("PV_meas", 140, 150),
            "control_error_end_%": 100.0 * (0.5 - mean("PV_meas", 140, 150)),
            "equilibrium_gap": abs(F_end - 3600 * 0.0013 * math.sqrt(2 * G * h_end)) / 40.0,
        })
    return out
