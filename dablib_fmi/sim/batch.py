"""DGen runs in lockstep lanes: one :class:`Result` per run, each equal bit for bit to :func:`dgen`.

:func:`dgen_batch` groups the runs into batches of up to ``lanes`` runs and steps each batch
with :func:`dablib_fmi.model.kernel.advance_batch`.  The lanes of a batch share the solver and
the step size; each has its own scenario (fault schedule), noise seed and horizon.  A batch
never changes a bit: every lane is computed by the scalar kernel's own stage pieces (vectorised
across the lanes, 4 or 8 compiled lanes per batch kernel: docs/model-notes.md "Lane batching"),
and tests/test_batch.py checks every DGen reference file as a lane.

``DABLIB_FMI_BATCH=0`` in the environment makes :func:`dgen_batch` and :func:`run_lanes` run
every lane alone through the scalar kernel, as :func:`dgen` does (the same results;
docs/workbench.md "Lane batching").
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from ..model import kernel as K
from ..model.faults import FaultSchedule
from ..parsers import check_memory, check_step, parse_seed, parse_t_stop
from .blocks import DGEN_COLUMNS
from .engine import Engine, Result
from .scenarios import scenario

__all__ = ["BatchRun", "dgen_batch", "dgen_seeds", "run_lanes", "batching_enabled",
           "DEFAULT_LANES", "MAX_LANES"]

#: Lanes per batch by default, and the most a batch takes.
DEFAULT_LANES = 8
MAX_LANES = 64


def batching_enabled() -> bool:
    """False when ``DABLIB_FMI_BATCH=0`` (every run then goes through the scalar kernel)."""
    return os.environ.get("DABLIB_FMI_BATCH", "1") != "0"


@dataclass(frozen=True)
class BatchRun:
    """One DGen run of a batch: scenario (fault 0/None = NO FAULT, mode), horizon [s]
    (None: the scenario's Step I horizon) and ``noise_seed`` (0 ... 2**31 - 1)."""

    fault: int | str | None
    mode: int | str
    t_stop: float | None = None
    noise_seed: int = 0


def _as_run(item) -> BatchRun:
    if isinstance(item, BatchRun):
        return item
    if isinstance(item, dict):
        return BatchRun(**item)
    if isinstance(item, (tuple, list)) and 2 <= len(item) <= 4:
        return BatchRun(*item)
    raise ValueError(f"runs: each run must be a BatchRun, a dict or a tuple (fault, mode[, "
                     f"t_stop[, noise_seed]]), got {item!r}")


def _engine(schedule: FaultSchedule, noise_seed: int, solver: str, step_size: float) -> Engine:
    """A DGen lane at rest: Act with DGen's sources and noise on, as :func:`dgen` builds it."""
    return Engine("Act", noise=True, schedule=schedule, solver=solver, step_size=step_size,
                  noise_seed=parse_seed(noise_seed), sources="dgen")


def _lane(run: BatchRun, solver: str, step_size: float):
    """(Engine at rest, t_stop, meta) of one run, every argument checked as :func:`dgen` does."""
    sc = scenario(run.fault, run.mode)
    t_stop = sc.horizon if run.t_stop is None else parse_t_stop(run.t_stop)
    eng = _engine(sc.schedule, run.noise_seed, solver, step_size)
    return eng, t_stop, {"scenario": sc.name, "horizon": sc.horizon}


def run_lanes(lanes: Sequence[tuple[FaultSchedule, float, int]], *, solver: str = "ode4",
              step_size: float = 0.0025,
              progress: Callable[[int, float, float], None] | None = None,
              chunk_seconds: float = 100.0) -> list[Result]:
    """One lockstep batch of DGen lanes ``(schedule, t_stop [s], noise_seed)``: CorDGen with
    one FGen segment (:func:`cordgen`); a Result (DGen columns) per lane, each bit for bit the
    scalar run's.  ``progress(lane, t_now, t_stop)`` per chunk."""
    built = [(_engine(sched, seed, solver, step_size), parse_t_stop(t), {})
             for sched, t, seed in lanes]
    if not batching_enabled():
        return [_scalar(e, t, m, progress, i) for i, (e, t, m) in enumerate(built)]
    return _run_lanes(built, step_size, progress, chunk_seconds)


def _scalar(eng: Engine, t_stop: float, meta: dict, progress, i: int) -> Result:
    """A lane run alone by the scalar kernel (what :func:`dgen` does)."""
    sink = None if progress is None else (lambda t_now, t_end: progress(i, t_now, t_end))
    res = eng.result(eng.run(t_stop, 1.0, progress=sink), DGEN_COLUMNS)
    res.meta.update(meta)
    return res


def _run_lanes(lanes: list, step_size: float, progress, chunk_seconds: float) -> list[Result]:
    """Step one batch of (engine, t_stop, meta) lanes to their horizons; a Result per lane."""
    every = check_step(step_size, 1.0)
    n = len(lanes)
    n_end = np.empty(n, dtype=np.int64)
    for i, (_, t_stop, _) in enumerate(lanes):
        n_total = round(t_stop / step_size)
        if abs(n_total * step_size - t_stop) > 1e-9 * max(t_stop, 1.0):
            raise ValueError(f"t_stop = {t_stop!r} s is not a multiple of step_size")
        n_end[i] = n_total
    n_rows = int(n_end.max()) // every + 2
    check_memory(n * n_rows, K.N_OUT + K.N_OUT)
    xc = np.ascontiguousarray([e.xc for e, _, _ in lanes])
    ds = np.ascontiguousarray([e.ds for e, _, _ in lanes])
    ist = np.ascontiguousarray([e.ist for e, _, _ in lanes])
    cfg = np.ascontiguousarray([e.cfg for e, _, _ in lanes])
    par = np.ascontiguousarray([e.par for e, _, _ in lanes])
    f_ext = np.ascontiguousarray([e.f_ext for e, _, _ in lanes])
    out = np.empty((n, n_rows, K.N_OUT))
    rows = np.zeros(n, dtype=np.int64)
    chunk = max(every, round(chunk_seconds / step_size) // every * every)
    k = 0
    k_last = int(n_end.max())
    while k <= k_last:
        m = min(chunk, k_last + 1 - k)
        K.advance_batch(xc, ds, ist, cfg, par, f_ext, n_end, k, m, every, out, rows)
        k += m
        if progress is not None:
            for i, (_, t_stop, _) in enumerate(lanes):
                progress(i, min(k, int(n_end[i])) * step_size, t_stop)
    results = []
    for i, (eng, _, meta) in enumerate(lanes):
        res = eng.result(out[i, :rows[i]], DGEN_COLUMNS)
        res.meta.update(meta)
        results.append(res)
    return results


def dgen_batch(runs: Iterable, *, solver: str = "ode4", step_size: float = 0.0025,
               lanes: int = DEFAULT_LANES,
               progress: Callable[[int, float, float], None] | None = None,
               chunk_seconds: float = 100.0) -> list[Result]:
    """Run DGen (blocks.md §13) for several runs in lockstep lanes; one Result per run, in order.

    ``runs``: :class:`BatchRun` items, dicts of its fields, or tuples ``(fault, mode[, t_stop[,
    noise_seed]])``, e.g. ``[(13, "incipient", None, s) for s in range(1, 9)]`` for eight
    noise realisations of one scenario.  Each Result equals ``dgen(fault, mode, t_stop,
    solver=solver, step_size=step_size, noise_seed=noise_seed)`` bit for bit (same columns and
    meta).  ``lanes`` (1 ... 64): runs per batch.  ``progress(index, t_now, t_stop)`` is called
    per chunk of ``chunk_seconds`` simulated seconds and run (index into ``runs``).
    Every run is checked before any step; a bad one raises ``ValueError`` naming it.
    """
    items = [_as_run(r) for r in runs]
    if isinstance(lanes, bool) or not isinstance(lanes, (int, np.integer)) or not (
            1 <= int(lanes) <= MAX_LANES):
        raise ValueError(f"lanes must be an integer 1 ... {MAX_LANES}, got {lanes!r}")
    lanes = int(lanes)
    built = []
    for i, run in enumerate(items):
        try:
            built.append(_lane(run, solver, step_size))
        except ValueError as exc:
            raise ValueError(f"runs[{i}] {run}: {exc}") from None
    if not batching_enabled():
        return [_scalar(e, t, m, progress, i) for i, (e, t, m) in enumerate(built)]
    results: list[Result] = []
    for start in range(0, len(built), lanes):
        group = built[start:start + lanes]
        sink = None
        if progress is not None:
            def sink(i, t_now, t_end, start=start):
                progress(start + i, t_now, t_end)
        results.extend(_run_lanes(group, step_size, sink, chunk_seconds))
    return results


def dgen_seeds(fault: int | str | None, mode: int | str, seeds: Iterable[int],
               t_stop: float | None = None, **options) -> list[Result]:
    """One DGen scenario with several noise seeds, in lockstep lanes: a Result per seed, each
    ``dgen(fault, mode, t_stop, noise_seed=seed)`` bit for bit.  ``options``: as
    :func:`dgen_batch` (solver, step_size, lanes, progress)."""
    return dgen_batch([BatchRun(fault, mode, t_stop, s) for s in seeds], **options)
