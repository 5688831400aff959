"""The lockstep batch kernel: N DGen scenarios stepped together, each lane bit-identical.

Spec: core-actuator.md §6 (stepping), blocks.md §13 (DGen).  The lanes are Act blocks driven
by DGen's sources, as :func:`dablib_fmi.sim.blocks.dgen` runs them, sharing the solver, the
step size and the recording interval.  What the lanes share is computed once per stage for
all of them: the three DGen source sines and the 50 Hz mains sine depend on time only
(blocks.md §2, §13.2).  Everything else is per lane: the fault schedule (``cfg``/``par`` rows),
the noise generators (``ist`` rows), the state, the memos and the horizon ``n_end``; a lane
whose horizon is reached records its last row (the scalar run's final ``peek``) and stops.

One implementation of the physics: each lane is evaluated by the scalar kernel's own
component functions (:func:`kernel._evaluate`, ``_measure``, ``_faults``, ``_commit`` and the
Runge-Kutta stage helpers), on a row view of the lane's arrays; nothing of the model is
written twice.  Each lane keeps its own memo array, so the memos neither diverge nor need
an "all lanes hit" rule (docs/model-notes.md "Lane batching").
"""

from __future__ import annotations

import numpy as np

from ._jit import njit
from .faults import N_FAULTS
from .kernel import (
    _A5,
    _B5,
    _C5,
    BLOCK_PROCACT,
    C_BLOCK,
    C_NOISE,
    C_SOLVER,
    I_STEP,
    MEMO_SIZE,
    N_OUT,
    O_FV_SCHED,
    P_H,
    _commit,
    _evaluate,
    _faults,
    _mains,
    _measure,
    _ode4_stage,
    _ode4_update,
    _ode5_stage,
    _ode5_update,
    _sources,
)
from .noise import GRID_STEP

__all__ = ["advance_batch"]


def advance_batch(xc, ds, ist, cfg, par, f_ext, n_end, k, n_steps, rec_every, out, rows):
    """Run ``n_steps`` lockstep solver steps of all lanes from their common step ``k``.

    Arrays have one row per lane: ``xc`` (N, 6), ``ds`` (N, DS_SIZE), ``ist`` (N, IST_SIZE),
    ``cfg`` (N, CFG_SIZE), ``par`` (N, PAR_SIZE), ``f_ext`` (N, 19); ``n_end`` (N,) int64 is
    each lane's last step (its horizon / h); a lane with ``n_end < k`` has finished.  The major
    evaluation of step k is recorded in ``out[lane, rows[lane]]`` when ``k % rec_every == 0``
    and ``k <= n_end[lane]``; the lane stops after its step ``n_end``'s major evaluation (the
    scalar run's final ``peek``).  ``rows`` (N,) int64 is updated in place.
    Returns the number of lanes still running.  Python, as :func:`kernel.advance`: it allocates
    the work arrays of the compiled :func:`_steps_batch`.
    """
    n = xc.shape[0]
    h = par[0, P_H]
    work = (np.empty((n, 6)), np.empty((n, 6, 6)), np.empty((n, N_FAULTS)), np.empty(5),
            np.empty((n, N_OUT)), np.empty(N_OUT), np.full((n, MEMO_SIZE), np.nan),
            h * _B5, h * _A5, np.zeros(n), np.zeros(1), np.zeros((1, 5)))
    return int(_steps_batch(xc, ds, ist, cfg, par, f_ext, n_end, int(k), int(n_steps),
                            int(rec_every), out, rows, work))


@njit(_nrt=False)
def _steps_batch(xc, ds, ist, cfg, par, f_ext, n_end, k, n_steps, rec_every, out, rows, work):
    """The lockstep step loop of :func:`advance_batch` (the batch's one compiled entry point).

    The stage order per lane is that of :func:`kernel._steps`; the shared sources and mains
    sine of a stage are computed once before the lanes.  Compiled without reference counting,
    as ``_steps`` (each lane's row views are borrowed for the duration of the call).
    """
    xs, f, fv, u5, y, dummy, memo, hb5, ha5, fval, src_t, src_u = work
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
        # ---- major evaluation (shared sources, per-lane faults) ----
        if not have_next:
            _sources(tk, c0, i0, u5, src_t, src_u, u5)
            sine = _mains(tk, en, grid)
        rec = rec_every > 0 and phase == 0
        for L in range(nl):
            if k > n_end[L]:
                continue
            if not have_next:
                fval[L] = _faults(tk, cfg[L], par[L], f_ext[L], fv[L])
            yL = y[L]
            _evaluate(True, rec, k, tk, xc[L], ds[L], ist[L], cfg[L], fv[L], u5, sine, memo[L],
                      f[L], 0, yL)
            if rec:
                yL[O_FV_SCHED] = fval[L]
                _measure(cfg[L], ds[L], fv[L], sine, yL)
                r = rows[L]
                for j in range(N_OUT):
                    out[L, r, j] = yL[j]
                rows[L] = r + 1
            if k == n_end[L]:
                alive -= 1
        if alive == 0:
            break
        # ---- minor evaluations ----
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
                a = h if st == 3 else h2
                for L in range(nl):
                    if k >= n_end[L]:
                        continue
                    xsL = xs[L]
                    fL = f[L]
                    _ode4_stage(xc[L], fL, a, st, xsL)
                    if st == 1:
                        _faults(tm, cfg[L], par[L], f_ext[L], fv[L])
                    elif st == 3:
                        fval[L] = _faults(t_next, cfg[L], par[L], f_ext[L], fv[L])
                    _evaluate(False, False, k, tm, xsL, ds[L], ist[L], cfg[L], fv[L], u5, sine,
                              memo[L], fL, st, dummy)
            for L in range(nl):
                if k < n_end[L]:
                    _ode4_update(xc[L], f[L], h6)
        else:
            for st in range(1, 6):
                ts = t_next if st == 5 else tk + h * _C5[st]
                _sources(ts, c0, i0, u5, src_t, src_u, u5)
                sine = _mains(ts, en, grid)
                for L in range(nl):
                    if k >= n_end[L]:
                        continue
                    xsL = xs[L]
                    fL = f[L]
                    _ode5_stage(xc[L], fL, ha5, st, xsL)
                    fval[L] = _faults(ts, cfg[L], par[L], f_ext[L], fv[L])
                    _evaluate(False, False, k, ts, xsL, ds[L], ist[L], cfg[L], fv[L], u5, sine,
                              memo[L], fL, st, dummy)
            for L in range(nl):
                if k < n_end[L]:
                    _ode5_update(xc[L], f[L], hb5)
        for L in range(nl):
            if k < n_end[L]:
                _commit(ds[L])
                ist[L, I_STEP] = k + 1
        k += 1
        have_next = True
        phase += 1
        if phase == rec_every:
            phase = 0
    return alive
