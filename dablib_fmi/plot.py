"""Plots of benchmark runs in the manner of the DABLib manual's Figure 31 (headless)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dablib_fmi.io import atomic_path, read_csv

__all__ = ["plot_run"]

_T_ON = 300.0  # end of the benchmark set-up zone [s] (blocks.md §13.6)
_SIGNALS = (("CV", "CV"), ("X_meas", "X'"), ("F_meas", "F'"), ("P1_meas", "P1'"),
            ("P2_meas", "P2'"), ("T1_meas", "T1'"), ("f", "fault f"))


def plot_run(run: str | Path, out: str | Path | None = None) -> Path:
    """Plot a ``dablib-fmi dgen`` CSV: CV, X', F', P1', P2', T1' and the fault over time.

    The set-up zone (t < 300 s) and the fault zone (from the first non-zero fault value)
    are shaded.  Returns the PNG path (default: the CSV path with suffix ``.png``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = Path(run)
    if not run.exists():
        raise ValueError(f"run file {str(run)!r} does not exist")
    data = read_csv(run)
    missing = [n for n, _ in _SIGNALS if n not in data.dtype.names] + (
        [] if "t" in data.dtype.names else ["t"])
    if missing:
        raise ValueError(f"run file {str(run)!r} lacks the columns {', '.join(missing)}")
    out = Path(out) if out is not None else run.with_suffix(".png")
    t = data["t"]
    fig, axes = plt.subplots(len(_SIGNALS), 1, sharex=True, figsize=(10, 11))
    nz = np.nonzero(data["f"])[0]
    for ax, (name, label) in zip(axes, _SIGNALS):
        ax.plot(t, data[name], lw=0.7)
        ax.set_ylabel(label)
        ax.axvspan(t[0], min(_T_ON, t[-1]), color="0.9", lw=0)
        if nz.size:
            ax.axvspan(t[nz[0]], t[-1], color="#fde0dd", lw=0)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    axes[0].set_title(f"{run.stem}  (grey: set-up zone, red: fault present)")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    plt.close(fig)
    return out
