"""Example III of DABLib v1.22: benchmark data generation with ``DGen`` (examples.md §3).

DGen runs the Step I scenario f13 (rod displacement sensor fault) in incipient mode: the fault
ramps from 0 at 900 s to full strength at 1800 s.  DGen's own sources drive Act
(CV = 0.5 + 0.25 sin(2 pi 0.01 t), P1 = 3.5 MPa + 175 kPa sin(2 pi 0.1 t),
P2 = 2.6 MPa + 26 kPa sin(2 t), T1 = 43 degC), noise on, fixed step 0.0025 s with ode5 as the
example model is saved.  Because the positioner uses the faulty reading as its feedback, the
measured X' keeps following CV while the real stem drifts open and F' rises.

The example writes ``example3_dgen_f13_incipient.csv`` (the rows of ``actuator_data.mat``:
t [s], CV, P1', P2', X', F', T1', f13, one row per second) and ``example3_dgen.png`` (the scope
of Figure 31, with the legend corrected), and prints the checks of examples.md §3 that the
original satisfies: CV and fault ramp, pressure and temperature readings, X' tracking CV before
and during the fault, and the per-cycle minima of F' against the figure.

Run: ``python examples/example3_dgen.py [--t-stop S] [--solver ode4|ode5] [--out DIR]``;
``--fast`` stops at 1800 s (end of the ramp).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dablib_fmi import Result, dgen
from dablib_fmi.io import write_csv

#: Per-cycle minimum of F' read from Figure 31: cycle start [s] -> value
FIG31_F_MIN = {900: 0.16, 1000: 0.26, 1100: 0.40, 1200: 0.45, 1300: 0.61, 1400: 0.79,
               1500: 0.93}
#: The scope's inputs in order (colours: dablib_fmi.workbench.plots.SCOPE_COLOURS)
SCOPE = (("CV", "CV"), ("P1_meas", "P1'"), ("P2_meas", "P2'"), ("X_meas", "X'"),
         ("F_meas", "F'"), ("T1_meas", "T1'"), ("f", "f13"))

Check = tuple[str, str, str, bool]


def simulate(t_stop: float, solver: str) -> Result:
    """Run DGen f13 incipient from 0 to t_stop [s]; one row per second."""
    return dgen(13, "incipient", t_stop=t_stop, solver=solver)


def _cycles(t: np.ndarray, a: float, b: float) -> list[int]:
    """Start times [s] of the complete 100-s CV cycles in [a, b)."""
    return [c for c in range(int(a), int(b), 100) if c + 100 <= t[-1] + 1]


def checks(res: Result) -> list[Check]:
    """The checks of examples.md §3 that apply to the simulated horizon.

    Each row is (check, measured, criterion, holds).
    """
    t, cv, x, f_meas, f = (res[n] for n in ("t", "CV", "X_meas", "F_meas", "f"))
    t_end = float(t[-1])
    out: list[Check] = []

    def add(name: str, value: str, criterion: str, holds: bool) -> None:
        out.append((name, value, criterion, bool(holds)))

    add("sampling: rows, t", f"{t.size}, {t[0]:g}..{t_end:g} s", "one row per integer second",
        np.array_equal(t, np.arange(t.size, dtype=float)))
    e = float(np.max(np.abs(cv - (0.5 + 0.25 * np.sin(2 * np.pi * 0.01 * t)))))
    add("max |CV - (0.5 + 0.25 sin(2 pi 0.01 t))|", f"{e:.2g}", "<= 1e-12", e <= 1e-12)
    e = float(np.max(np.abs(f - np.clip((t - 900.0) / 900.0, 0.0, 1.0))))
    add("max |f - ramp 900..1800 s|", f"{e:.2g}", "<= 1e-12", e <= 1e-12)
    for name, ref in (("P1_meas", 0.875 + 0.04375 * np.sin(2 * np.pi * 0.1 * t)),
                      ("P2_meas", 0.65 + 0.0065 * np.sin(2.0 * t))):
        d = res[name] - ref
        label = name.replace("_meas", "'")
        add(f"{label} - nominal: |mean|", f"{abs(d.mean()):.2g}", "<= 5e-4",
            abs(d.mean()) <= 5e-4)
        add(f"{label} - nominal: std", f"{d.std():.5f}", "0.0010-0.0020",
            0.0010 <= d.std() <= 0.0020)
    t1 = res["T1_meas"]
    add("T1' mean", f"{t1.mean():.5f}", "0.2150 +- 0.0005", abs(t1.mean() - 0.215) <= 5e-4)
    add("T1' std", f"{t1.std():.5f}", "0.0010-0.0020", 0.0010 <= t1.std() <= 0.0020)

    s = (t >= 100) & (t <= min(1800.0, t_end))
    d = float(np.mean(x[s] - cv[s]))
    add(f"|mean(X' - CV)| 100-{min(1800.0, t_end):g} s", f"{abs(d):.4f}", "<= 0.05",
        abs(d) <= 0.05)
    for a, b, phase in ((100, 900, "before"), (900, 1800, "during")):
        cyc = _cycles(t, a, b)
        if not cyc:
            continue
        lo = [float(x[(t >= c) & (t < c + 100)].min()) for c in cyc]
        hi = [float(x[(t >= c) & (t < c + 100)].max()) for c in cyc]
        add(f"X' troughs {phase} the fault", f"{min(lo):.3f}..{max(lo):.3f}", "0.24 +- 0.03",
            all(abs(v - 0.24) <= 0.03 for v in lo))
        add(f"X' peaks {phase} the fault", f"{min(hi):.3f}..{max(hi):.3f}", "0.82 +- 0.05",
            all(abs(v - 0.82) <= 0.05 for v in hi))
    cyc = _cycles(t, 100, 900)
    lo = [float(f_meas[(t >= c) & (t < c + 100)].min()) for c in cyc]
    hi = [float(f_meas[(t >= c) & (t < c + 100)].max()) for c in cyc]
    add("F' cycle minima 100-900 s", f"{min(lo):.3f}..{max(lo):.3f}", "0.10-0.19",
        all(0.10 <= v <= 0.19 for v in lo))
    add("F' cycle maxima 100-900 s", f"{min(hi):.3f}", ">= 0.99", min(hi) >= 0.99)
    mins = []
    for c, fig in FIG31_F_MIN.items():
        if c + 100 > t_end + 1:
            break
        m = float(f_meas[(t >= c) & (t < c + 100)].min())
        mins.append(m)
        add(f"F' minimum, cycle {c}-{c + 100} s", f"{m:.3f}", f"Fig. 31: {fig:.2f} +- 0.06",
            abs(m - fig) <= 0.06)
    if len(mins) > 1:
        drop = max(0.0, -float(np.min(np.diff(mins))))
        add("F' cycle minima non-decreasing (largest drop)", f"{drop:.3f}", "<= 0.02",
            drop <= 0.02)
    if t_end >= 1800:
        m = float(f_meas[(t >= 1600) & (t <= 1800)].mean())
        add("mean F' 1600-1800 s", f"{m:.4f}", ">= 0.95", m >= 0.95)
    return out


def plot(res: Result, path: Path) -> None:
    """Write the Figure 31 scope: CV, P1', P2', X', F', T1', f over the run (at most 2100 s)."""
    from dablib_fmi.workbench.plots import pyplot, save_figure, scope

    t = res["t"]
    fig, ax = pyplot().subplots(figsize=(10, 5.5))
    scope(ax, t, [(label, res[name]) for name, label in SCOPE], lw=0.6,
          legend={"loc": "upper center", "bbox_to_anchor": (0.5, -0.12), "ncol": 7,
                  "fontsize": 8})
    ax.set(xlim=(0.0, min(2100.0, float(t[-1]))), ylim=(0.0, 1.02), xlabel="t [s]",
           ylabel="normalised [1]",
           title="Example III: DGen, f13 incipient (900 s -> 1800 s), noise on, 1-s samples")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    """Run Example III; return 0 if every applicable check holds, else 1."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-stop", type=float, default=2400.0,
                    help="stop time [s] (default 2400, the Step I horizon of f13 incipient; "
                         "the example model runs to 85500 s)")
    ap.add_argument("--solver", choices=("ode4", "ode5"), default="ode5",
                    help="fixed-step solver (default ode5, as in the example model)")
    ap.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    ap.add_argument("--fast", action="store_true", help="stop at 1800 s")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t_stop = 1800.0 if args.fast else args.t_stop

    res = simulate(t_stop, args.solver)
    print(f"Example III (examples.md §3): DGen f13 incipient, 0-{t_stop:g} s, {args.solver}, "
          "h = 0.0025 s, noise on")
    print(f"{'check':46s} {'measured':>16s}  {'criterion':26s} holds")
    rows = checks(res)
    for name, value, criterion, holds in rows:
        print(f"{name:46s} {value:>16s}  {criterion:26s} {'yes' if holds else 'no'}")
    t = res["t"]
    after = t > 1800.0
    if after.any():
        print(f"after full strength (1800-{t[-1]:g} s, not in the spec): "
              f"X' {res['X_meas'][after].min():.3f}..{res['X_meas'][after].max():.3f}, "
              f"F' {res['F_meas'][after].min():.3f}..{res['F_meas'][after].max():.3f}")

    csv = args.out / "example3_dgen_f13_incipient.csv"
    write_csv(csv, res.data)
    png = args.out / "example3_dgen.png"
    plot(res, png)
    print(f"wrote {csv} (columns {', '.join(res.names)})")
    print(f"wrote {png}")
    return 0 if all(r[3] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
