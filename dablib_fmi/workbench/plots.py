"""Plots of runs in the manner of the DABLib manual's Figure 31, and of scored decisions.

:func:`plot_run` (``dablib-fmi plot``) and :func:`plot_table` draw any run table: a
``dablib-fmi dgen`` CSV or a workbench Parquet/CSV table, labelled or not;
:func:`plot_score` adds the decision signals of a scored run.  Headless (Agg); needs
matplotlib.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dablib_fmi.io import atomic_path
from dablib_fmi.workbench.runs import read_run

__all__ = ["plot_run", "plot_table", "plot_score", "SCOPE_COLOURS", "pyplot", "scope",
           "save_figure"]

_SIGNALS = (("CV", "CV"), ("X_meas", "X'"), ("F_meas", "F'"), ("P1_meas", "P1'"),
            ("P2_meas", "P2'"), ("T1_meas", "T1'"), ("f", "fault f"))


#: Trace colours of a Simulink scope, in the order of its inputs (the manual's figures).
SCOPE_COLOURS = ("#e6c200", "magenta", "cyan", "red", "green", "#4060ff", "#fff27a")


def pyplot():
    """``matplotlib.pyplot`` on the headless Agg backend (ImportError without matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def scope(ax, t, traces, *, lw: float = 0.9, legend: dict | None = None) -> None:
    """Draw ``traces`` (``(label, y)`` pairs) over ``t`` on ``ax`` as a Simulink scope shows
    them: black background, :data:`SCOPE_COLOURS` in input order, grey grid, a legend
    (``legend``: ``ax.legend`` arguments; default dark, centre right)."""
    ax.set_facecolor("black")
    for (label, y), colour in zip(traces, SCOPE_COLOURS):
        ax.plot(t, y, color=colour, lw=lw, label=label)
    ax.grid(color="0.4", lw=0.4)
    ax.legend(**(legend or {"loc": "center right", "fontsize": 8, "facecolor": "0.15",
                            "labelcolor": "white"}))


def save_figure(fig, out: str | os.PathLike, *, dpi: int = 90) -> Path:
    """Write ``fig`` as PNG to ``out`` atomically and close it; returns the path."""
    out = Path(out)
    if not out.parent.exists():
        raise ValueError(f"plot: directory {str(out.parent)!r} does not exist")
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png")
    pyplot().close(fig)
    return out


def _figure(table: dict, zone: dict | None, decisions: dict | None, title: str, fs=None):
    plt = pyplot()

    t = np.asarray(table["t"], dtype=np.float64)
    sig = [(n, lab) for n, lab in _SIGNALS if n in table]
    if fs is not None and "f" not in table:
        sig.append(("f", "fault f"))
        table = {**table, "f": fs}
    n_panels = len(sig) + (2 if decisions is not None else 0)
    fig, axes = plt.subplots(n_panels, 1, sharex=True, figsize=(10, 1.45 * n_panels + 0.8))
    axes = np.atleast_1d(axes)
    f = np.asarray(table["f"]) if "f" in table else None
    nz = np.nonzero(f)[0] if f is not None else np.array([], dtype=int)
    t_on = zone["t_on"] if zone else 300.0
    t_hor = zone.get("t_hor") if zone else None

    def shade(ax) -> None:
        ax.axvspan(t[0], min(t_on, t[-1]), color="0.88", lw=0)
        if t_hor is not None and t_hor < t[-1]:
            ax.axvspan(t_hor, t[-1], color="#dde6f0", lw=0)
        if nz.size:
            ax.axvspan(t[nz[0]], t[nz[-1]], color="#fde0dd", lw=0)
        ax.grid(alpha=0.3)

    for ax, (name, label) in zip(axes, sig):
        ax.plot(t, table[name], lw=0.7)
        ax.set_ylabel(label)
        shade(ax)
    if decisions is not None:
        ax = axes[len(sig)]
        for name, off, color in (("DD", 0.0, "C3"), ("PID", 1.2, "C2"), ("FFID", 2.4, "C0")):
            ax.step(t, (decisions[name] >= 0.5) + off, where="post", lw=0.9, color=color,
                    label=name)
        ax.set_yticks([0.5, 1.7, 2.9], ["DD", "PID", "FFID"])
        shade(ax)
        ax = axes[len(sig) + 1]
        nf = sum((decisions[f"f{i}"] >= 0.5).astype(int) for i in range(1, 20))
        ax.step(t, decisions["CID"], where="post", lw=0.9, color="C1", label="CID")
        ax.step(t, nf, where="post", lw=0.9, color="C4", label="#f_i >= 0.5")
        ax.set_ylabel("CID, #f")
        ax.legend(loc="upper left", fontsize=7, frameon=False)
        shade(ax)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    return fig, plt


def plot_run(run: str | Path, out: str | Path | None = None) -> Path:
    """Plot a run (``dablib-fmi dgen`` CSV or a workbench CSV/Parquet table).

    CV, X', F', P1', P2', T1' and the fault over time; the set-up zone (t < 300 s) and the
    fault zone are shaded.  Returns the PNG path (default: the run path with ``.png``).
    """
    run = Path(run)
    if not run.exists():
        raise ValueError(f"run file {str(run)!r} does not exist")
    return plot_table(run, out)


def plot_table(run: str | os.PathLike, out: str | os.PathLike | None = None) -> Path:
    """Plot any run table (Parquet/CSV): CV, X', F', P1', P2', T1' and f over time.

    Grey: set-up zone (t < 300 s); red: fault present.  Default PNG: RUN with ``.png``.
    """
    run = Path(run)
    table = read_run(run)
    if "t" not in table:
        raise ValueError(f"run file {str(run)!r} has no column 't'")
    out = Path(out) if out is not None else run.with_suffix(".png")
    fig, plt = _figure(table, None, None, f"{run.stem}  (grey: set-up zone, red: fault present)")
    return save_figure(fig, out)


def plot_score(score, out: str | os.PathLike) -> Path:
    """Plot a scored run: the signals, the fault, DD/PID/FFID, CID and the number of indicated
    faults; zones shaded (grey set-up, blue after t_hor, red fault present); the main indexes
    in the title.  ``score`` is a :class:`dablib_fmi.workbench.scoring.RunScore` from
    ``score_run``."""
    table = read_run(score.run)
    ix = score.indexes

    def v(name: str) -> str:
        x = ix[name]
        return "inf" if x == float("inf") else f"{x:.4g}"

    title = (f"{score.run_id}: t_dt {v('t_dt')} s, r_fd {v('r_fd')}, r_td {v('r_td')}, "
             f"t_it {v('t_it')} s, r_fi {v('r_fi')}, r_ti {v('r_ti')}, dacc {v('dacc')}")
    fig, plt = _figure(table, score.zone, score.extra["decisions"], title,
                       fs=score.extra.get("fs"))
    return save_figure(fig, out)
