"""Example I of DABLib v1.22: the ``Act`` block with an abrupt f2 fault (examples.md §1).

Act is driven with constant Actuator 3 conditions (P1 = 3.5 MPa, P2 = 2.6 MPa, T1 = 20 degC)
and the control value CV = 0.5, stepped to 1.0 at 25 s.  At 15 s the fault f2 (valve plug or
seat sedimentation) is switched on abruptly at full strength; noise is on, ode4, h = 0.0025 s.

The example

* prints the checks of examples.md §1 ("Python test") with the value measured here, the value
  read from the manual's Figure 29 and the suggested band.  The figure readings are only
  approximate: the recorded run of the original library disagrees with some of them (e.g. the
  mean F' over 8-14.9 s is 0.739, not 0.62), so nothing is asserted on them;
* compares the 1-s samples with the recorded run of the original library
  (``dablib-example1-recorded.csv``) and prints whether they are bit-identical;
* writes ``example1_act.png``, the scope of Figure 29: [CV, X', P1'-P2', F', CV-X'] over 0-50 s.

Run: ``python examples/example1_act.py [--out DIR] [--data DIR]``.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np

from dablib_fmi import FaultSchedule, Inputs, Result, act

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data"))
RECORDED = "dablib-example1-recorded.csv"
#: (column of the recorded CSV, Result field)
RECORDED_COLUMNS = (("CV", "CV"), ("F_t_per_h", "F"), ("P1_meas", "P1_meas"),
                    ("P2_meas", "P2_meas"), ("T1_meas", "T1_meas"), ("X_meas", "X_meas"),
                    ("F_meas", "F_meas"))
STEP = 0.0025  # solver step and output interval [s]
T_STOP = 50.0  # [s]


def simulate(noise: bool = True) -> Result:
    """Run Example I, 0-50 s, output at every solver step (0.0025 s)."""
    inputs = Inputs(t=[0.0, 25.0], CV=[0.5, 1.0], P1=3.5e6, P2=2.6e6, T1=20.0,
                    interpolation="previous")
    return act(inputs, T_STOP, FaultSchedule(fault=2, strength=1.0, start=15.0), noise=noise,
               output_interval=STEP)


def _k(t: float) -> int:
    """Row index of time t [s] on the 0.0025 s output grid."""
    return round(t / STEP)


def _window(res: Result, name: str, a: float, b: float) -> np.ndarray:
    """Samples of ``name`` for a <= t <= b [s]."""
    return res[name][_k(a): _k(b) + 1]


def _crossing(res: Result, name: str, level: float, after: float = 0.0) -> float:
    """First time [s] at or after ``after`` where ``name`` >= level (nan if never)."""
    k0 = _k(after)
    idx = np.nonzero(res[name][k0:] >= level)[0]
    return float(res["t"][k0 + idx[0]]) if idx.size else float("nan")


def checks(res: Result) -> list[tuple[str, float, str, float, float]]:
    """The checks of examples.md §1: (name, measured, figure value, band low, band high)."""
    x, f, cv = res["X_meas"], res["F_meas"], res["CV"]
    dp = res["P1_meas"] - res["P2_meas"]
    p1 = _window(res, "P1_meas", 8.0, 14.9)
    p1_coarse = p1[::4]  # 0.01 s grid: the 50 Hz term vanishes there
    k34 = _k(34.0)
    # Largest drop of X' between successive 0.1 s samples in 25-32 s: monotone within the
    # noise means below about 5 sigma of a difference of two white samples, 5*sqrt(2)*0.0014.
    x_rise = x[_k(25.0): _k(32.0) + 1: 40]
    return [
        ("max X' for t <= 2.0 s", float(_window(res, "X_meas", 0, 2.0).max()), "0.00",
         -np.inf, 0.01),
        ("X'(3.0 s)", float(x[_k(3.0)]), "0.09", 0.05, np.inf),
        ("t where X' >= 0.25 [s]", _crossing(res, "X_meas", 0.25), "4.3", 3.8, 4.9),
        ("t where X' >= 0.49 [s]", _crossing(res, "X_meas", 0.49), "~6.9", 6.3, 7.5),
        ("mean X' 8-14.9 s", float(_window(res, "X_meas", 8, 14.9).mean()), "0.50", 0.49, 0.51),
        ("mean F' 8-14.9 s", float(_window(res, "F_meas", 8, 14.9).mean()), "0.62", 0.59, 0.65),
        ("min F' 0-5.0 s", float(_window(res, "F_meas", 0, 5.0).min()), "1.00", 0.99, np.inf),
        ("F'(15.0 s) - F'(15.5 s)", float(f[_k(15.0)] - f[_k(15.5)]), "~0.41", 0.3, np.inf),
        ("min X' 15-16 s", float(_window(res, "X_meas", 15, 16).min()), "0.47", 0.45, 0.49),
        ("mean F' 17-24.9 s", float(_window(res, "F_meas", 17, 24.9).mean()), "0.18",
         0.155, 0.215),
        ("t where X' >= 0.79 after 25 s [s]", _crossing(res, "X_meas", 0.79, 25.0), "32",
         31.0, 34.0),
        ("largest X' drop per 0.1 s, 25-32 s", float(max(0.0, -np.diff(x_rise).min())), "0",
         -np.inf, 0.01),
        ("mean X' 34-50 s", float(x[k34:].mean()), "0.80", 0.79, 0.81),
        ("mean CV - X' 34-50 s", float((cv - x)[k34:].mean()), "0.20", 0.19, 0.21),
        ("max F' 34-50 s", float(f[k34:].max()), "0.00", -np.inf, 0.01),
        ("mean P1' - P2'", float(dp.mean()), "0.225", 0.224, 0.226),
        ("std P1' 8-14.9 s, 0.0025 s grid", float(p1.std()), "-", 0.0015, 0.0030),
        ("std P1' 8-14.9 s, 0.01 s grid", float(p1_coarse.std()), "-", 0.0010, 0.0020),
    ]


def compare_recorded(res: Result, path: Path) -> tuple[bool, float, int]:
    """Compare the 1-s samples with the recorded run: (bit-identical, max |diff|, values)."""
    ref = np.genfromtxt(path, delimiter=",", names=True)
    rows = np.array([_k(t) for t in ref["t_s"]])
    if not np.array_equal(res["t"][rows], ref["t_s"]):
        raise ValueError(f"time axis of {path} does not match the simulation")
    same, max_diff, count = True, 0.0, 0
    for rec, ours in RECORDED_COLUMNS:
        a, b = ref[rec], res[ours][rows]
        same &= bool(np.array_equal(a.view(np.int64), b.view(np.int64)))
        max_diff = max(max_diff, float(np.max(np.abs(a - b))))
        count += a.size
    return same, max_diff, count


def plot(res: Result, path: Path) -> None:
    """Write the Figure 29 scope: [CV, X', P1'-P2', F', CV-X'] over 0-50 s."""
    from dablib_fmi.workbench.plots import pyplot, save_figure, scope

    traces = (("CV", res["CV"]), ("X'", res["X_meas"]),
              ("P1' - P2'", res["P1_meas"] - res["P2_meas"]), ("F'", res["F_meas"]),
              ("CV - X'", res["CV"] - res["X_meas"]))
    fig, ax = pyplot().subplots(figsize=(9, 5))
    scope(ax, res["t"], traces)
    ax.axvline(15.0, color="white", lw=0.5, ls=":")
    ax.set(xlim=(0, T_STOP), ylim=(-0.02, 1.05), xlabel="t [s]", ylabel="normalised [1]",
           title="Example I: Act, CV 0.5 -> 1.0 at 25 s, f2 abrupt at 15 s (noise on)")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    """Run Example I; return 0, or 1 if the recorded run is not reproduced bit for bit."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA,
                    help=f"directory holding {RECORDED} (default: {DEFAULT_DATA})")
    ap.add_argument("--fast", action="store_true",
                    help="accepted for uniformity; the 50-s run is already short")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    res = simulate(noise=True)
    print("Example I (examples.md §1): Act, f2 abrupt at 15 s, noise on, ode4, h = 0.0025 s")
    print(f"{'check':38s} {'measured':>10s} {'Fig. 29':>8s}  {'§1 band':17s} in band")
    for name, value, fig_value, lo, hi in checks(res):
        band = f"[{lo:g}, {hi:g}]".replace("-inf", "").replace("inf", "")
        inside = "yes" if lo <= value <= hi else "no"
        print(f"{name:38s} {value:10.4f} {fig_value:>8s}  {band:17s} {inside}")
    lo_all = min(float(res[n].min()) for n in ("P1_meas", "P2_meas", "T1_meas", "X_meas",
                                               "F_meas"))
    hi_all = max(float(res[n].max()) for n in ("P1_meas", "P2_meas", "T1_meas", "X_meas",
                                               "F_meas"))
    print(f"all normalised outputs in [{lo_all:.4f}, {hi_all:.4f}] (must lie in [0, 1])")
    print("note: the Fig. 29 values are pixel readings of the manual's screenshot; where they")
    print("      disagree with the recorded run of the original library, the recording rules.")

    status = 0
    path = args.data / RECORDED
    if path.exists():
        same, max_diff, count = compare_recorded(res, path)
        print(f"recorded run {path.name}: {count} values (t = 0..50 s, 7 columns)")
        print(f"bit-identical: {'yes' if same else 'no'} (max |difference| = {max_diff:.3g})")
        status = 0 if same else 1
    else:
        print(f"recorded run not found: {path} (use --data DIR); comparison skipped")

    png = args.out / "example1_act.png"
    plot(res, png)
    print(f"wrote {png}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
