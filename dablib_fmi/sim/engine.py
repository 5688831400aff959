"""Simulation engine and results: the Python side of the compiled kernel.

:class:`Engine` owns the state arrays of one block instance and advances them with
:func:`dablib_fmi.model.kernel.advance` (many solver steps per call, one call per simulated
chunk).  Two input modes exist (interface.md §2):

* stage-time sources (DGen sines, step or interpolated tables): evaluated at every
  Runge-Kutta stage, as Simulink does (core-actuator.md §6.7);
* held inputs: constant over each communication step, as an FMI master delivers them.
  :meth:`Engine.set_inputs` / :meth:`Engine.do_step` / :meth:`Engine.outputs` are what the
  FMU slaves call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model import kernel as K
from ..model.backlash import backlash_init
from ..model.faults import N_FAULTS, PROCACT_DISCARDS, PROCACT_FAULTS, FaultSchedule
from ..model.noise import seed_state
from ..model.servomotor import M0, P_ATM
from ..parsers import (
    T_STOP_MAX,
    check_memory,
    check_step,
    parse_channel_seed,
    parse_seed,
    parse_steps,
    parse_time,
)

__all__ = ["SOLVERS", "DEFAULT_SEEDS", "Engine", "Result", "channel_seeds", "check_step"]

SOLVERS = {"ode4": 4, "ode5": 5}
#: Per-channel seeds of Act/ExtAct (blocks.md §3.2, §4.2), in kernel channel order.
DEFAULT_SEEDS = {
    "CV": 435435431, "P1": 123465, "P2": 143534565, "T1": 452543, "X": 43543513,
    "F": 324125, "Pz": 65487986798, "CVI": 647658748, "Ps": 5465462,
}
_CHANNELS = tuple(DEFAULT_SEEDS)
_BLOCKS = {"Act": K.BLOCK_ACT, "ExtAct": K.BLOCK_EXTACT, "ProcAct": K.BLOCK_PROCACT}


def channel_seeds(noise_seed: int = 0, seeds: dict[str, int] | None = None) -> dict[str, int]:
    """The nine channel seeds.

    ``noise_seed = 0`` keeps DABLib's defaults (overridden per channel by ``seeds``); any
    other value derives all nine from ``numpy.random.SeedSequence(noise_seed)`` (its first
    nine 32-bit words, in the order CV, P1, P2, T1, X, F, Pz, CVI, Ps).  ``noise_seed`` is
    an integer 0 ... 2**31 - 1 (interface.md §2.1, :func:`dablib_fmi.parsers.parse_seed`);
    a channel seed any integer, used modulo 2**32.
    """
    noise_seed = parse_seed(noise_seed)
    out = dict(DEFAULT_SEEDS)
    if noise_seed:
        words = np.random.SeedSequence(noise_seed).generate_state(len(out), np.uint32)
        out = {name: int(w) for name, w in zip(_CHANNELS, words)}
    for name, value in (seeds or {}).items():
        if name not in out:
            raise ValueError(f"unknown noise channel {name!r}; allowed: {', '.join(out)}")
        out[name] = parse_channel_seed(value, f"seed_{name}")
    return out


@dataclass
class Result:
    """Simulation result: a numpy structured array with one field per signal.

    ``units`` maps each field to its unit; ``meta`` records the block, solver, step, seeds
    and fault schedule.  :meth:`to_dataframe` converts to pandas (units in ``df.attrs``).
    """

    data: np.ndarray
    units: dict[str, str]
    meta: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.data[name]

    def __len__(self) -> int:
        return len(self.data)

    @property
    def names(self) -> tuple[str, ...]:
        return self.data.dtype.names

    def to_dataframe(self):
        """The result as a pandas DataFrame (``df.attrs['units']`` holds the units)."""
        import pandas as pd

        df = pd.DataFrame({n: self.data[n] for n in self.names})
        df.attrs["units"] = dict(self.units)
        df.attrs.update({k: v for k, v in self.meta.items() if k != "units"})
        return df


def _as_result(rows: np.ndarray, columns: tuple[str, ...], meta: dict) -> Result:
    index = {n: i for i, n in enumerate(K.OUT_NAMES)}
    dtype = np.dtype([(c, np.float64) for c in columns])
    data = np.empty(rows.shape[0], dtype=dtype)
    for c in columns:
        data[c] = rows[:, index[c]]
    units = {c: K.OUT_UNITS[index[c]] for c in columns}
    return Result(data, units, meta)


def _spans(numbers: tuple[int, ...]) -> str:
    """``(1, 2, 3, 5)`` -> ``"1-3 and 5"`` (runs of consecutive integers)."""
    runs: list[list[int]] = []
    for n in numbers:
        if runs and n == runs[-1][-1] + 1:
            runs[-1].append(n)
        else:
            runs.append([n])
    parts = [f"{r[0]}-{r[-1]}" if len(r) > 1 else str(r[0]) for r in runs]
    return ", ".join(parts[:-1]) + " and " + parts[-1] if len(parts) > 1 else parts[0]


class Engine:
    """State and configuration of one block instance (Act, ExtAct, ProcAct; DGen sources).

    Parameters
    ----------
    block : {"Act", "ExtAct", "ProcAct"}
        The DABLib block.  DGen and CorDGen are Act with the DGen sources.
    noise : bool
        Measurement disturbances on (ignored by ProcAct, which has no transducers).
    schedule : FaultSchedule
        The scheduled fault (FGen + FSel), evaluated at every stage time.
    solver : {"ode4", "ode5"}
        Fixed-step solver.
    step_size : float
        Internal solver step h [s], default 0.0025.
    noise_seed, seeds
        Channel seeds, see :func:`channel_seeds`.
    sources : {"held", "dgen", "table"}
        Where the inputs come from.
    """

    def __init__(
        self,
        block: str = "Act",
        *,
        noise: bool = True,
        schedule: FaultSchedule | None = None,
        solver: str = "ode4",
        step_size: float = 0.0025,
        noise_seed: int = 0,
        seeds: dict[str, int] | None = None,
        sources: str = "held",
        table: tuple[np.ndarray, np.ndarray] | None = None,
        interpolation: str = "linear",
    ) -> None:
        if block not in _BLOCKS:
            raise ValueError(f"block must be one of {', '.join(_BLOCKS)}, got {block!r}")
        if solver not in SOLVERS:
            raise ValueError(f"solver must be one of ode4, ode5, got {solver!r}")
        check_step(step_size)
        schedule = schedule or FaultSchedule()
        self.block = block
        self.solver = solver
        self.step_size = float(step_size)
        self.seeds = channel_seeds(noise_seed, seeds)
        self.noise = bool(noise) and block != "ProcAct"
        self.cfg = np.zeros(K.CFG_SIZE, dtype=np.int64)
        self.cfg[K.C_BLOCK] = _BLOCKS[block]
        self.cfg[K.C_SOLVER] = SOLVERS[solver]
        self.cfg[K.C_NOISE] = 1 if self.noise else 0
        src = {"held": K.SRC_HELD, "dgen": K.SRC_DGEN, "table": K.SRC_TABLE}
        if sources not in src:
            raise ValueError(f"sources must be one of held, dgen, table, got {sources!r}")
        self.cfg[K.C_SOURCE] = src[sources]
        if interpolation not in ("linear", "previous"):
            raise ValueError(f"interpolation must be 'linear' or 'previous', got {interpolation!r}")
        self.cfg[K.C_INTERP] = 1 if interpolation == "linear" else 0
        self.par = np.zeros(K.PAR_SIZE, dtype=np.float64)
        self.par[K.P_H] = self.step_size
        self.set_schedule(schedule)
        if table is None:
            self.src_t = np.zeros(1)
            self.src_u = np.zeros((1, 5))
        else:
            self.src_t = np.ascontiguousarray(table[0], dtype=np.float64)
            self.src_u = np.ascontiguousarray(table[1], dtype=np.float64)
            if self.src_u.ndim == 2 and self.src_u.shape[1] == 5:
                self._check_pz(self.src_u[:, 4])
        self.u_held = np.array([0.0, 0.0, 0.0, 0.0, K.PZ_ACT])
        self.f_ext = np.zeros(N_FAULTS)
        self.reset()

    def _check_pz(self, pz: np.ndarray) -> None:
        """Act and ExtAct have no Pz input: their air supply is the constant 600 000 Pa
        (blocks.md §9.1, §10); only ProcAct takes Pz (§15.1)."""
        if self.block != "ProcAct" and np.any(pz != K.PZ_ACT):
            bad = float(pz[pz != K.PZ_ACT][0])
            raise ValueError(
                f"input Pz = {bad!r} Pa: {self.block} has no Pz input, its air supply is the "
                f"constant {K.PZ_ACT:g} Pa (blocks.md §9.1); Pz is an input of ProcAct only "
                "(procact, ProcAct.fmu)")

    def set_schedule(self, schedule: FaultSchedule) -> None:
        """Replace the scheduled fault (FGen + FSel) from the next step on; state is kept."""
        if self.block == "ProcAct" and schedule.fault in PROCACT_DISCARDS:
            raise ValueError(
                f"fault f{schedule.fault} is not modelled by ProcAct (use Proc_f7/Proc_f16/"
                f"Proc_f18/ProcTran); ProcAct accepts faults {_spans(PROCACT_FAULTS)}"
            )
        idx, t_from, t_to, mfs, fds, fsd = schedule.params()
        self.schedule = schedule
        self.cfg[K.C_FAULT] = idx
        self.par[K.P_FROM:K.P_FSD + 1] = (t_from, t_to, mfs, fds, fsd)

    def reset(self) -> None:
        """Return to the initial state (model at rest, t = 0, noise generators reseeded)."""
        self.xc = np.array([0.0, 0.0, P_ATM, M0, 0.0, 0.0])
        self.ds = np.zeros(K.DS_SIZE)
        self.ds[K.BL_SERVO:K.BL_SERVO + len(backlash_init())] = backlash_init()
        self.ds[K.BL_FEEDBACK:K.BL_FEEDBACK + len(backlash_init())] = backlash_init()
        self.ist = np.zeros(K.IST_SIZE, dtype=np.int64)
        for c, name in enumerate(_CHANNELS):
            self.ist[K.GEN + c] = seed_state(self.seeds[name])

    # ---- state access (FMU get/set state) ----
    def get_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """A copy of the complete state (continuous, discrete, counters, held inputs)."""
        return (self.xc.copy(), self.ds.copy(), self.ist.copy(), self.u_held.copy(),
                self.f_ext.copy())

    def set_state(self, state) -> None:
        """Restore a state returned by :meth:`get_state`."""
        xc, ds, ist, u, f = state
        self.xc[:] = xc
        self.ds[:] = ds
        self.ist[:] = ist
        self.u_held[:] = u
        self.f_ext[:] = f

    @property
    def time(self) -> float:
        """Current simulation time t_k = k*h [s]."""
        return int(self.ist[K.I_STEP]) * self.step_size

    @property
    def steps(self) -> int:
        """Solver steps taken so far (k)."""
        return int(self.ist[K.I_STEP])

    # ---- held-input stepping (FMI co-simulation) ----
    def set_inputs(self, CV=None, P1=None, P2=None, T1=None, Pz=None, f=None) -> None:
        """Set held inputs: CV [1], P1, P2 [Pa], T1 [degC], Pz [Pa] (ProcAct only: Act and
        ExtAct refuse any Pz but their constant 600 000 Pa), f (19 fault values)."""
        u = self.u_held
        for j, name, value in ((0, "CV", CV), (1, "P1", P1), (2, "P2", P2), (3, "T1", T1),
                               (4, "Pz", Pz)):
            if value is not None:
                v = float(value)
                if not math.isfinite(v):
                    raise ValueError(f"input {name} must be finite, got {value!r}")
                if j == 4 and self.block != "ProcAct":
                    self._check_pz(np.array([v]))
                u[j] = v
        if f is not None:
            fa = np.asarray(f, dtype=np.float64)
            if fa.shape != (N_FAULTS,):
                raise ValueError(f"input f must be {N_FAULTS} fault values f[1]..f[{N_FAULTS}], "
                                 f"got shape {fa.shape}")
            if not np.isfinite(fa).all():
                bad = np.flatnonzero(~np.isfinite(fa))
                raise ValueError(f"input f[{bad[0] + 1}] must be finite, got "
                                 f"{float(fa[bad[0]])!r}")
            self.f_ext[:] = fa

    def do_step(self, n_steps: int) -> None:
        """Advance ``n_steps`` solver steps (an integer >= 0) with the held inputs."""
        n = n_steps if type(n_steps) is int and n_steps >= 0 else parse_steps(n_steps)
        K.advance(self.xc, self.ds, self.ist, self.cfg, self.par, self.u_held, self.f_ext,
                  self.src_t, self.src_u, n, 0, _NO_ROWS, 0)

    def outputs(self) -> np.ndarray:
        """All output signals (:data:`dablib_fmi.model.kernel.OUT_NAMES`) at the current time."""
        row = np.empty((1, K.N_OUT))
        K.peek(self.xc, self.ds, self.ist, self.cfg, self.par, self.u_held, self.f_ext,
               self.src_t, self.src_u, row, 0)
        return row[0]

    # ---- batch run ----
    def run(self, t_stop: float, output_interval: float = 1.0, *, progress=None,
            chunk_seconds: float = 100.0) -> np.ndarray:
        """Run from the current time to ``t_stop`` [s]; rows at every output_interval, both ends.

        Returns a (rows, N_OUT) float array.  ``progress(t_now, t_stop)`` is called per chunk.
        ``t_stop`` <= :data:`~dablib_fmi.parsers.T_STOP_MAX`; the rows must fit the memory
        limit (:func:`~dablib_fmi.parsers.check_memory`), both checked before any step.
        """
        every = check_step(self.step_size, output_interval)
        t_stop = parse_time(t_stop, "t_stop", maximum=T_STOP_MAX)
        n_total = round(t_stop / self.step_size)
        if abs(n_total * self.step_size - t_stop) > 1e-9 * max(t_stop, 1.0):
            raise ValueError(f"t_stop = {t_stop!r} s is not a multiple of step_size")
        k0 = self.steps
        n_total -= k0
        if n_total < 0:
            raise ValueError(f"t_stop = {t_stop!r} s lies before the current time {self.time} s")
        check_memory(n_total // every + 2, K.N_OUT + K.N_OUT)  # kernel rows + result copy
        out = np.empty((n_total // every + 2, K.N_OUT))
        row = 0
        chunk = max(every, round(chunk_seconds / self.step_size) // every * every)
        done = 0
        while done < n_total:
            n = min(chunk, n_total - done)
            row = K.advance(self.xc, self.ds, self.ist, self.cfg, self.par, self.u_held,
                            self.f_ext, self.src_t, self.src_u, n, every, out, row)
            done += n
            if progress is not None:
                progress(self.time, t_stop)
        if self.steps % every == 0:
            row = K.peek(self.xc, self.ds, self.ist, self.cfg, self.par, self.u_held,
                         self.f_ext, self.src_t, self.src_u, out, row)
        return out[:row]

    def result(self, rows: np.ndarray, columns: tuple[str, ...]) -> Result:
        """Wrap kernel rows as a :class:`Result` with the given columns."""
        meta = {
            "block": self.block, "solver": self.solver, "step_size": self.step_size,
            "noise": self.noise, "seeds": dict(self.seeds),
            "fault_schedule": self.schedule.__dict__.copy(),
        }
        return _as_result(rows, columns, meta)


_NO_ROWS = np.empty((1, K.N_OUT))
