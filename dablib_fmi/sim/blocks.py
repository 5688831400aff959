"""The DABLib blocks as Python functions: Act, ExtAct, ProcAct, DGen, CorDGen.

Each function builds an :class:`~dablib_fmi.sim.engine.Engine`, runs it and returns a
:class:`~dablib_fmi.sim.engine.Result` sampled every ``output_interval`` seconds.
Spec: blocks.md §9 (Act), §10 (ExtAct), §15.1 (ProcAct), §13 (DGen), §14 (CorDGen).
:func:`run_cordgen` runs CorDGen with several faults one after another (the workbench's
custom and hidden scenarios).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..model.faults import FaultSchedule
from ..model.kernel import PZ_ACT
from ..parsers import parse_t_stop
from .engine import Engine, Result
from .scenarios import Scenario, scenario

__all__ = ["Inputs", "act", "extact", "procact", "dgen", "cordgen", "run_cordgen",
           "segment_boundary", "DGEN_COLUMNS",
           "ACT_COLUMNS", "EXTACT_COLUMNS", "PROCACT_COLUMNS"]

#: DGen outputs 1-7 (blocks.md §13.1) with the time column, as written by ``dablib-fmi dgen``.
DGEN_COLUMNS = ("t", "CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f")
#: Act outputs (blocks.md §9): F [t/h] and the five normalised measurements, plus CV.
ACT_COLUMNS = ("t", "CV", "F", "P1_meas", "P2_meas", "T1_meas", "X_meas", "F_meas", "f")
EXTACT_COLUMNS = ACT_COLUMNS + ("Pz_meas", "CVI_meas", "Ps_meas")
#: ProcAct outputs (blocks.md §15.1): Fv [t/h], Pz', CVI', Ps', X'.
PROCACT_COLUMNS = ("t", "CV", "Fv", "Pz_meas", "CVI_meas", "Ps_meas", "X_meas", "f")


class Inputs:
    """Input signals of Act/ExtAct/ProcAct as time series.

    Parameters
    ----------
    t : array_like
        Sample times [s], strictly increasing, starting at or before 0.
    CV : array_like or float
        Controller output [1].
    P1, P2 : array_like or float
        Valve inlet / outlet pressure [Pa].
    T1 : array_like or float
        Medium temperature [degC].
    Pz : array_like or float
        Positioner supply pressure [Pa], an input of ProcAct only (blocks.md §15.1).  Act and
        ExtAct have no Pz input (their air supply is the constant 600 kPa, §9.1, §10):
        :func:`act` and :func:`extact` refuse any other value, as the ACT and ExtAct FMUs
        have no Pz variable.
    interpolation : {"linear", "previous"}
        Between samples: linear interpolation (Simulink From File; linear extrapolation
        after the last sample) or the previous value (Simulink Step blocks).

    Scalars are constant inputs.  The inputs are evaluated at every solver stage time.
    """

    def __init__(self, t=(0.0,), CV=0.0, P1=3.5e6, P2=2.6e6, T1=20.0, Pz=PZ_ACT,
                 interpolation: str = "previous") -> None:
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if tt.ndim != 1 or tt.size == 0 or not np.all(np.isfinite(tt)):
            raise ValueError("inputs t must be a non-empty 1-D array of finite times [s]")
        if np.any(np.diff(tt) <= 0):
            raise ValueError("inputs t must be strictly increasing")
        if tt[0] > 0.0:
            raise ValueError(f"inputs t must start at or before 0 s, got t[0] = {tt[0]!r}")
        cols = []
        for name, v in (("CV", CV), ("P1", P1), ("P2", P2), ("T1", T1), ("Pz", Pz)):
            a = np.asarray(v, dtype=np.float64)
            a = np.full(tt.shape, float(a)) if a.ndim == 0 else a
            if a.shape != tt.shape:
                raise ValueError(
                    f"input {name} must be a scalar or have the length of t ({tt.size})"
                )
            if not np.all(np.isfinite(a)):
                raise ValueError(f"input {name} contains NaN or inf")
            cols.append(a)
        self.t = tt
        self.u = np.column_stack(cols)
        self.interpolation = interpolation


def _schedule(schedule: FaultSchedule | None) -> FaultSchedule:
    return schedule if schedule is not None else FaultSchedule()


def _run_table(block: str, inputs: Inputs, t_stop: float, schedule, columns, *, noise: bool,
               solver: str, step_size: float, output_interval: float, noise_seed: int,
               seeds, progress) -> Result:
    t_stop = parse_t_stop(t_stop, interval=output_interval)
    eng = Engine(block, noise=noise, schedule=_schedule(schedule), solver=solver,
                 step_size=step_size, noise_seed=noise_seed, seeds=seeds, sources="table",
                 table=(inputs.t, inputs.u), interpolation=inputs.interpolation)
    rows = eng.run(t_stop, output_interval, progress=progress)
    return eng.result(rows, columns)


def act(inputs: Inputs, t_stop: float, schedule: FaultSchedule | None = None, *,
        noise: bool = True, solver: str = "ode4", step_size: float = 0.0025,
        output_interval: float = 1.0, noise_seed: int = 0, seeds=None, progress=None) -> Result:
    """Simulate the Act block (blocks.md §9) with time-series inputs and a scheduled fault.

    ``t_stop`` [s]: 0 ... 1e6 s and a whole number of ``output_interval`` [s] (rows at t = 0,
    output_interval, ..., t_stop); see :mod:`dablib_fmi.parsers` for every limit.
    Returns columns t [s], CV [1], F [t/h] and P1', P2', T1', X', F' [1], f [1] (the signed
    scheduled fault value).  ``noise`` is Act's inverted "Disable noise" (default on).
    """
    return _run_table("Act", inputs, t_stop, schedule, ACT_COLUMNS, noise=noise, solver=solver,
                      step_size=step_size, output_interval=output_interval,
                      noise_seed=noise_seed, seeds=seeds, progress=progress)


def extact(inputs: Inputs, t_stop: float, schedule: FaultSchedule | None = None, *,
           noise: bool = False, solver: str = "ode4", step_size: float = 0.0025,
           output_interval: float = 1.0, noise_seed: int = 0, seeds=None,
           progress=None) -> Result:
    """Simulate ExtAct (blocks.md §10): Act plus Pz', CVI', Ps' (noise off by default)."""
    return _run_table("ExtAct", inputs, t_stop, schedule, EXTACT_COLUMNS, noise=noise,
                      solver=solver, step_size=step_size, output_interval=output_interval,
                      noise_seed=noise_seed, seeds=seeds, progress=progress)


def procact(inputs: Inputs, t_stop: float, schedule: FaultSchedule | None = None, *,
            solver: str = "ode4", step_size: float = 0.0025, output_interval: float = 1.0,
            progress=None) -> Result:
    """Simulate ProcAct (blocks.md §15.1): CoreAct only, no noise; a scheduled fault it
    discards (:data:`~dablib_fmi.model.faults.PROCACT_DISCARDS`) is refused."""
    return _run_table("ProcAct", inputs, t_stop, schedule, PROCACT_COLUMNS, noise=False,
                      solver=solver, step_size=step_size, output_interval=output_interval,
                      noise_seed=0, seeds=None, progress=progress)


def _dgen_run(sc_schedule: FaultSchedule, t_stop: float, solver: str, step_size: float,
              noise_seed: int, progress, meta: dict) -> Result:
    t_stop = parse_t_stop(t_stop)
    eng = Engine("Act", noise=True, schedule=sc_schedule, solver=solver, step_size=step_size,
                 noise_seed=noise_seed, sources="dgen")
    rows = eng.run(t_stop, 1.0, progress=progress)
    res = eng.result(rows, DGEN_COLUMNS)
    res.meta.update(meta)
    return res


def dgen(fault: int | str | None, mode: int | str, t_stop: float | None = None, *,
         solver: str = "ode4", step_size: float = 0.0025, noise_seed: int = 0,
         progress=None) -> Result:
    """Run the DGen benchmark data generator (blocks.md §13) for one Step I scenario.

    Returns one row per second, t = 0..t_stop: t [s], CV, P1', P2', X', F', T1' [1] (held
    at 1 s) and f [1], the signed fault value.  ``t_stop`` defaults to the scenario's
    benchmark horizon (1500 / 2400 / 5100 / 85500 s); otherwise it is a whole number of
    seconds in 0 ... 1e6 s (numpy scalars accepted, bool refused).  ``noise_seed``: 0 ...
    2**31 - 1 (interface.md §2.1).  Invalid (fault, mode) pairs raise ``ValueError`` naming
    the allowed modes.
    """
    sc: Scenario = scenario(fault, mode)
    t_stop = sc.horizon if t_stop is None else parse_t_stop(t_stop)
    return _dgen_run(sc.schedule, t_stop, solver, step_size, noise_seed, progress,
                     {"scenario": sc.name, "horizon": sc.horizon})


def cordgen(schedule: FaultSchedule, t_stop: float, *, as_wired: bool = False,
            solver: str = "ode4", step_size: float = 0.0025, noise_seed: int = 0,
            progress=None) -> Result:
    """CorDGen (blocks.md §14): DGen's sources and Act with an externally given fault.

    Documented behaviour (default): the fault selector routes the strength profile of
    ``schedule`` to its fault.  ``as_wired=True`` reproduces DABLib v1.22 as wired, where
    the selector is ignored and the actuator always receives the zero fault vector.
    The f column is the profile's value in both cases.
    """
    eff = FaultSchedule() if as_wired else schedule
    res = _dgen_run(eff, t_stop, solver, step_size, noise_seed, progress,
                    {"as_wired": as_wired})
    if as_wired:
        res.data["f"] = [schedule.value(t) for t in res.data["t"]]
    return res


def segment_boundary(a: FaultSchedule, b: FaultSchedule, h: float) -> float | None:
    """A solver-grid time in [a.end, b.start] (both profiles are 0 there), or None."""
    k = math.ceil(a.end / h - 1e-9)
    t = k * h
    return t if t <= b.start + 1e-9 * max(b.start, 1.0) else None


def run_cordgen(faults: Sequence[FaultSchedule], t_stop: float, *, as_wired: bool = False,
                solver: str = "ode4", step_size: float = 0.0025, noise_seed: int = 0,
                progress=None) -> tuple[np.ndarray, np.ndarray]:
    """CorDGen (blocks.md §14) with faults one after another; rows at t = 0, 1, ... t_stop.

    Returns the DGen-column structured array (t [s], CV, P1', P2', X', F', T1', f [1]) and
    the per-row fault label (the fault whose FGen segment the row belongs to; 0 if none).
    With one fault this equals :func:`cordgen` bit for bit.
    ``as_wired=True``: the actuator gets the zero vector (DABLib v1.22 as wired); ``f`` is
    still the profile.
    """
    t_stop = parse_t_stop(t_stop)  # whole seconds: the last row is t_stop
    faults = sorted(faults, key=lambda s: s.start)
    for a, b in zip(faults, faults[1:]):
        if math.isinf(a.end) or segment_boundary(a, b, step_size) is None:
            raise ValueError(f"faults f{a.fault} and f{b.fault} overlap; CorDGen drives one "
                             "fault at a time")
    segments = [(0.0, faults[0] if faults else FaultSchedule())]
    for a, b in zip(faults, faults[1:]):
        segments.append((segment_boundary(a, b, step_size), b))
    eng = Engine("Act", noise=True, schedule=FaultSchedule() if as_wired else segments[0][1],
                 solver=solver, step_size=step_size, noise_seed=noise_seed, sources="dgen")
    parts, labels = [], []
    for i, (_, sched) in enumerate(segments):
        t_end = segments[i + 1][0] if i + 1 < len(segments) else float(t_stop)
        t_end = min(t_end, float(t_stop))
        if t_end <= eng.time and i:
            continue
        if i and not as_wired:  # switch the FGen profile for the next fault
            eng.set_schedule(sched)
        rows = eng.run(t_end, 1.0, progress=progress)
        if parts and len(rows) and len(parts[-1]) and rows[0, 0] == parts[-1][-1, 0]:
            parts[-1] = parts[-1][:-1]  # the boundary row: keep the continuing run's sample
            labels[-1] = labels[-1][:-1]
        parts.append(rows)
        labels.append(np.full(len(rows), sched.fault, dtype=np.int64))
        if t_end >= t_stop:
            break
    res = eng.result(np.concatenate(parts), DGEN_COLUMNS)
    data = res.data
    if as_wired:
        data["f"] = [sum(s.value(t) for s in faults) for t in data["t"]]
    return data, np.concatenate(labels)
