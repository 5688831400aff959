"""Example V of DABLib v1.22: performance indexes with ``PICalc`` (examples.md §5).

A synthetic FDI decision is evaluated on the 0.1 s grid of the example model (0-100 s).  The
fault strength fs ramps from 0 at 25 s to 1 at 50 s, holds until 75 s and is 0 afterwards; the
"Exemplary FDI Decision" gives DD = pulses (35, 45), (50, 80), (90, 95) s; PID = (45, 50) s;
CID = DGN1 (25, 35) + DGN3 (30, 40); FFID = NOT PID AND NOT CID; and the 19-element f vector
(f1-f3 = FFID, f4-f7 = DGN1, f8-f14 = PID, f15-f19 = DGN3).  PICalc: Benchmark "Other",
benchmark zone t_on = 0 s, t_hor = 100 s.

The example prints the twelve indexes of ``dablib_fmi.workbench.picalc.compute_indexes`` (the
sampled algorithm of performance-indexes.md §3) next to the values of the manual's Figure 33
display, with the tolerances of examples.md §5, and the time course of dacc.  The display comes
from a Simulink ode4 run whose integrators see RK4 stage values, so the rates differ from the
sampled ones by up to 0.002 (performance-indexes.md §6.2).  It writes ``example5_picalc.png``: the
decision signals and the running indexes t_dt, t_drt, r_fd, r_td, fs_d and dacc.

Run: ``python examples/example5_picalc.py [--out DIR]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dablib_fmi.workbench.picalc import INDEX_NAMES, PICalcTrace, example_v_signals, picalc_trace

H = 0.1  # PICalc sample time of the example model [s]
K = np.arange(1001)  # samples k, t = k*H = 0..100 s
#: Figure 33 display (examples.md §5): name -> (displayed value, tolerance of §5 "Python test")
DISPLAY = {
    "t_dt": (25.0, 0.1), "t_drt": (20.0, 0.1), "r_fd": (0.1989, 0.002),
    "r_td": (0.6984, 0.002), "fs_d": (1.0, 0.0), "t_it": (20.0, 0.1), "t_irt": (-1.0, 0.0),
    "r_fi": (0.0, 0.0), "r_ti": (0.09786, 0.002), "r_mi": (0.1993, 0.002),
    "fs_i": (0.804, 0.004), "dacc": (0.25, 0.0),
}  # fmt: skip
UNITS = {"t_dt": "s", "t_drt": "s", "t_it": "s", "t_irt": "s"}
#: dacc time course of examples.md §5: (from [s], to [s], value)
DACC_COURSE = ((0, 25, 0.25), (25, 30, 0.25), (30, 35, 1 / 9), (35, 40, 0.2), (40, 45, 0.25),
               (45, 50, 1 / 7), (50, 100, 0.25))


def signals() -> dict[str, np.ndarray]:
    """The inputs of PICalc: t [s], fs, DD, PID, CID, FFID [1] and f (1001 x 19) [1]."""
    return example_v_signals()


def run(sig: dict[str, np.ndarray]) -> PICalcTrace:
    """Run PICalc (Benchmark Other, zone 0-100 s) on the example signals."""
    return picalc_trace(sig["t"], sig["fs"], sig["DD"], sig["PID"], sig["CID"], sig["FFID"],
                        sig["f"], benchmark="Other", t_on=0.0, t_hor=100.0)


def plot(sig: dict[str, np.ndarray], trace: PICalcTrace, path: Path) -> None:
    """Write the scopes of Figure 33: decision signals and running indexes."""
    from dablib_fmi.workbench.plots import pyplot, save_figure

    t = sig["t"]
    names_in = ("fs", "DD", "PID", "CID", "FFID")
    names_out = ("t_dt", "t_drt", "r_fd", "r_td", "fs_d", "dacc")
    fig, axes = pyplot().subplots(len(names_in) + len(names_out), 1, sharex=True, figsize=(8, 12))
    for ax, name in zip(axes, names_in):
        ax.step(t, sig[name], where="post", lw=0.9, color="tab:blue")
        ax.set_ylabel(name)
    for ax, name in zip(axes[len(names_in):], names_out):
        ax.step(t, trace.series(name), where="post", lw=0.9, color="tab:red")
        ax.set_ylabel(name)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title("Example V: PICalc on the exemplary FDI decision (Figure 33)")
    axes[-1].set(xlabel="t [s]", xlim=(0, 100))
    fig.tight_layout()
    save_figure(fig, path, dpi=90)


def main(argv: list[str] | None = None) -> int:
    """Run Example V; return 0 if every index is within the §5 tolerance of the display."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    ap.add_argument("--fast", action="store_true",
                    help="accepted for uniformity; the run takes milliseconds")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    sig = signals()
    trace = run(sig)
    final = trace.final.as_dict()
    print("Example V (examples.md §5): PICalc, Benchmark Other, zone 0-100 s, h = 0.1 s")
    print(f"measured fault times: t_from = {trace.t_from[-1]:g} s, t_to = {trace.t_to[-1]:g} s")
    print(f"{'index':6s} {'unit':4s} {'computed':>10s} {'Fig. 33':>9s} {'tolerance':>9s} within")
    ok = True
    for name in INDEX_NAMES:
        shown, tol = DISPLAY[name]
        value = final[name]
        within = abs(value - shown) <= tol
        ok &= within
        print(f"{name:6s} {UNITS.get(name, '1'):4s} {value:10.6g} {shown:9.6g} {tol:9.3g} "
              f"{'yes' if within else 'no'}")
    dacc = trace.series("dacc")
    print("dacc time course (examples.md §5):")
    for a, b, expect in DACC_COURSE:
        seg = dacc[round(a / H) + 1: round(b / H)]  # inside the open interval (a, b)
        same = bool(np.allclose(seg, expect, rtol=0, atol=1e-12))
        ok &= same
        print(f"  {a:3d}-{b:3d} s: {seg.min():.4f}..{seg.max():.4f} "
              f"(expected {expect:.4f}) {'yes' if same else 'no'}")
    png = args.out / "example5_picalc.png"
    plot(sig, trace, png)
    print(f"wrote {png}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
