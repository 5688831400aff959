"""Plots of benchmark runs in the manner of the DABLib manual's Figure 31 (headless)."""

from __future__ import annotations

from pathlib import Path

__all__ = ["plot_run"]


def plot_run(run: str | Path, out: str | Path | None = None) -> Path:
    """Plot a run (``dablib-fmi dgen`` CSV or a workbench CSV/Parquet table).

    CV, X', F', P1', P2', T1' and the fault over time; the set-up zone (t < 300 s) and the
    fault zone are shaded.  Returns the PNG path (default: the run path with ``.png``).
    """
    from dablib_fmi.report_plot import plot_table

    run = Path(run)
    if not run.exists():
        raise ValueError(f"run file {str(run)!r} does not exist")
    return plot_table(run, out)
