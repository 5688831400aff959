"""Example II of DABLib v1.22: validation of ``Act`` against real plant data (examples.md §2).

One hour of Actuator 3 data from the Lublin Sugar Factory (11 Oct 2001, 1-s samples) drives Act:
CV = CV_pct/100, P1 = P1_kPa*1000 Pa, P2 = P2_kPa*1000 Pa, T1 = T1_degC, interpolated linearly
between the samples as Simulink's From File block does; no fault; ode4, h = 0.0025 s.  The
model outputs X' and F' are compared with the measured X_meas = X_pct/100 and
F_meas = F_t_per_h/40 at the data instants, leaving out the start-up transient (t < 30 s).

The example prints the error figures of examples.md §2 ("Python test", step 3) with their
thresholds and PASS/FAIL, the naive baselines and the plausibility checks of step 4; it writes
``example2_validation.md`` (the table) and ``example2_validation.png`` (the 1680-1800 s window of
Figure 30: X and F panels with model, error and measurement).

Noise is off by default (deterministic check; the original model has it on): ``--noise``
switches it on.  ``--fast`` simulates only 0-1800 s, which still holds the Figure 30 window.

Run: ``python examples/example2_validation.py [--data DIR] [--out DIR] [--noise] [--fast]``.
"""

from __future__ import annotations

import argparse
import os
from collections.abc import Callable
from pathlib import Path

import numpy as np

from dablib_fmi import Inputs, Result, act

REPO = Path(__file__).resolve().parents[1]
DEFAULT_DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data"))
LUBLIN = "lublin-actuator3-2001-10-11.csv"
T_SKIP = 30.0  # start-up transient left out of the statistics [s]
WINDOW = (1680.0, 1800.0)  # Figure 30 [s]
DP_DATA = "mean((P1-P2)/4 MPa) data (spec, 1 h: 0.2350)"


def load(data_dir: Path) -> np.ndarray:
    """Read the Lublin CSV (3600 rows, t_s = 0..3599 s) as a structured array."""
    path = data_dir / LUBLIN
    if not path.exists():
        raise FileNotFoundError(f"{path} not found (use --data DIR)")
    data = np.genfromtxt(path, delimiter=",", names=True)
    if data.shape != (3600,) or not np.array_equal(data["t_s"], np.arange(3600.0)):
        raise ValueError(f"{path}: expected 3600 rows with t_s = 0..3599 s")
    return data


def simulate(data: np.ndarray, t_stop: float, noise: bool) -> Result:
    """Run Act on the plant inputs from 0 to t_stop [s], output every 0.1 s."""
    inputs = Inputs(t=data["t_s"], CV=data["CV_pct"] / 100.0, P1=data["P1_kPa"] * 1000.0,
                    P2=data["P2_kPa"] * 1000.0, T1=data["T1_degC"], interpolation="linear")
    return act(inputs, t_stop, noise=noise, output_interval=0.1)


def _rms(e: np.ndarray) -> float:
    return float(np.sqrt(np.mean(e**2)))


def _corr(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.corrcoef(a, b)[0, 1])


def _frac(e: np.ndarray, lo: float, hi: float) -> float:
    return float(np.mean((e >= lo) & (e <= hi)))


#: (metric, threshold text, test) of examples.md §2 step 3
Metric = tuple[str, float, str, Callable[[float], bool] | None]


def metrics(data: np.ndarray, res: Result) -> tuple[list[Metric], dict[str, float]]:
    """Error figures of examples.md §2 over t in [30 s, end] and the Figure 30 window.

    Returns the metric rows (name, value, threshold, test or None) and further figures
    (baselines, plausibility, window levels on the scopes' 0.1 s grid), all normalised.
    """
    rows = res["t"][::10]  # the data instants 0, 1, 2, ... s
    n = min(rows.size, data.size)
    t = rows[:n]
    x_mod, f_mod = res["X_meas"][::10][:n], res["F_meas"][::10][:n]
    x_meas, f_meas = data["X_pct"][:n] / 100.0, data["F_t_per_h"][:n] / 40.0
    cv = data["CV_pct"][:n] / 100.0
    s = t >= T_SKIP
    e_x, e_f = x_meas[s] - x_mod[s], f_meas[s] - f_mod[s]
    w = (t >= WINDOW[0]) & (t <= WINDOW[1])
    we_x, we_f = x_meas[w] - x_mod[w], f_meas[w] - f_mod[w]
    table: list[Metric] = [
        ("mean(e_X)", float(e_x.mean()), "in [-0.02, +0.06]", lambda v: -0.02 <= v <= 0.06),
        ("RMS(e_X)", _rms(e_x), "<= 0.08", lambda v: v <= 0.08),
        ("corr(X'_model, X_meas)", _corr(x_mod[s], x_meas[s]), ">= 0.6", lambda v: v >= 0.6),
        ("99th percentile of |e_X|", float(np.percentile(np.abs(e_x), 99)), "<= 0.25",
         lambda v: v <= 0.25),
        ("mean(e_F)", float(e_f.mean()), "in [-0.06, +0.06]", lambda v: -0.06 <= v <= 0.06),
        ("RMS(e_F)", _rms(e_f), "<= 0.12", lambda v: v <= 0.12),
        ("corr(F'_model, F_meas)", _corr(f_mod[s], f_meas[s]), ">= 0.5", lambda v: v >= 0.5),
        ("99th percentile of |e_F|", float(np.percentile(np.abs(e_f), 99)), "-", None),
        ("window 1680-1800 s: e_X in [-0.06, +0.20]", _frac(we_x, -0.06, 0.20), ">= 0.95",
         lambda v: v >= 0.95),
        ("window 1680-1800 s: e_F in [-0.25, +0.20]", _frac(we_f, -0.25, 0.20), ">= 0.95",
         lambda v: v >= 0.95),
    ]
    cv1 = np.concatenate(([cv[0]], cv[:-1]))  # CV(t - 1 s)
    # Window levels as the scopes show them: 0.1 s samples, measurement interpolated linearly.
    t01 = res["t"]
    w01 = (t01 >= WINDOW[0]) & (t01 <= WINDOW[1])
    x01, f01 = res["X_meas"][w01], res["F_meas"][w01]
    ex01 = np.interp(t01[w01], data["t_s"], data["X_pct"] / 100.0) - x01
    ef01 = np.interp(t01[w01], data["t_s"], data["F_t_per_h"] / 40.0) - f01
    extra = {
        "baseline X'=CV(t): mean(e_X) (spec, 1 h: 0.022)": float((x_meas[s] - cv[s]).mean()),
        "baseline X'=CV(t): RMS(e_X) (spec, 1 h: 0.062)": _rms(x_meas[s] - cv[s]),
        "baseline X'=CV(t-1 s): RMS(e_X) (spec, 1 h: 0.042)": _rms(x_meas[s] - cv1[s]),
        "baseline X'=CV(t-1 s): corr (spec, 1 h: 0.77)": _corr(cv1[s], x_meas[s]),
        "F' model min": float(res["F_meas"].min()),
        "F' model max": float(res["F_meas"].max()),
        "corr(F'_model, X'_model)": _corr(f_mod[s], x_mod[s]),
        "mean(P1'-P2') model": float(np.mean(res["P1_meas"][::10][:n]
                                              - res["P2_meas"][::10][:n])),
        DP_DATA: float(
            np.mean(data["P1_kPa"][:n] - data["P2_kPa"][:n]) / 4000.0),
        "window: X'_model min (Fig. 30 ~0.43)": float(x01.min()),
        "window: X'_model max (Fig. 30 ~0.66)": float(x01.max()),
        "window: e_X mean (Fig. 30 +0.02..+0.05)": float(ex01.mean()),
        "window: e_X min (Fig. 30 ~-0.01)": float(ex01.min()),
        "window: e_X max (Fig. 30 ~+0.15)": float(ex01.max()),
        "window: F'_model max (Fig. 30 >=0.8)": float(f01.max()),
        "window: e_F min (Fig. 30 ~-0.2)": float(ef01.min()),
        "window: e_F max (Fig. 30 ~+0.15)": float(ef01.max()),
        "t_end": float(t[-1]),
    }
    return table, extra


def _verdict(value: float, test: Callable[[float], bool] | None) -> str:
    return "-" if test is None else ("PASS" if test(value) else "FAIL")


def _md(text: str) -> str:
    """Escape a table cell for Markdown."""
    return text.replace("|", "\\|")


def write_report(path: Path, table: list[Metric], extra: dict[str, float], noise: bool,
                 t_stop: float) -> None:
    """Write the Markdown validation report."""
    lines = [
        "# Example II: validation of Act against Lublin Actuator 3 data (examples.md §2)",
        "",
        f"Simulated 0-{t_stop:g} s, ode4, h = 0.0025 s, linear input interpolation, "
        f"noise {'on' if noise else 'off'}. Errors e = measured - model (normalised units), "
        f"t in [{T_SKIP:g}, {extra['t_end']:g}] s.",
        "",
        "| Metric | Value | Threshold | Result |",
        "|---|---|---|---|",
    ]
    lines += [f"| {_md(name)} | {value:.4f} | {thr} | {_verdict(value, test)} |"
              for name, value, thr, test in table]
    lines += ["", "| Further figure | Value |", "|---|---|"]
    lines += [f"| {_md(name)} | {value:.4f} |" for name, value in extra.items()
              if name != "t_end"]
    lines.append("")
    path.write_text("\n".join(lines), encoding="utf-8")


def plot(data: np.ndarray, res: Result, path: Path) -> None:
    """Write the Figure 30 window (1680-1800 s): X and F panels, model / error / measured."""
    from dablib_fmi.workbench.plots import pyplot, save_figure, scope

    t = res["t"]
    sel = (t >= WINDOW[0]) & (t <= WINDOW[1])
    t_w = t[sel]
    # The scopes sample the measurement, linearly interpolated as From File does, every 0.1 s.
    x_meas = np.interp(t_w, data["t_s"], data["X_pct"] / 100.0)
    f_meas = np.interp(t_w, data["t_s"], data["F_t_per_h"] / 40.0)
    fig, axes = pyplot().subplots(2, 1, sharex=True, figsize=(9, 7))
    panels = (("X'", res["X_meas"][sel], x_meas, "L74_20X"),
              ("F'", res["F_meas"][sel], f_meas, "F74_00"))
    for ax, (name, model, meas, tag) in zip(axes, panels):
        scope(ax, t_w, ((f"{name} model", model),
                        ("modelling error (measured - model)", meas - model),
                        (f"{tag} process", meas)),
              legend={"loc": "upper right", "fontsize": 8, "facecolor": "0.15",
                      "labelcolor": "white"})
        ax.set(ylim=(-0.2, 1.0), ylabel=f"{name} [1]")
    axes[0].set_title("Example II: Act vs. Lublin Actuator 3 data, 11.10.2001 (Figure 30)")
    axes[1].set(xlabel="t [s]", xlim=WINDOW)
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def main(argv: list[str] | None = None) -> int:
    """Run Example II; return 0 if every thresholded metric passes, else 1."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=DEFAULT_DATA,
                    help=f"directory holding {LUBLIN} (default: {DEFAULT_DATA})")
    ap.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    ap.add_argument("--noise", action="store_true", help="measurement noise on (as the .mdl)")
    ap.add_argument("--fast", action="store_true", help="simulate 0-1800 s only")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    data = load(args.data)
    t_stop = 1800.0 if args.fast else 3600.0
    res = simulate(data, t_stop, args.noise)
    table, extra = metrics(data, res)

    print(f"Example II (examples.md §2): Act vs. Lublin data, 0-{t_stop:g} s, "
          f"noise {'on' if args.noise else 'off'}; e = measured - model, "
          f"t in [{T_SKIP:g}, {extra['t_end']:g}] s")
    print(f"{'metric':52s} {'value':>8s}  {'threshold':18s} result")
    for name, value, thr, test in table:
        print(f"{name:52s} {value:8.4f}  {thr:18s} {_verdict(value, test)}")
    for name, value in extra.items():
        if name != "t_end":
            print(f"{name:52s} {value:8.4f}")
    plausible = (extra["F' model min"] >= 0.0 and extra["F' model max"] <= 1.0
                 and extra["corr(F'_model, X'_model)"] < 0.0
                 and abs(extra["mean(P1'-P2') model"]
                         - extra[DP_DATA]) <= 0.001)
    print("plausibility (F' in [0, 1], F' falls as X' rises, mean P1'-P2' = data +- 0.001): "
          + ("PASS" if plausible else "FAIL"))
    ok = plausible and all(test(value) for _, value, _, test in table if test is not None)
    print(f"overall: {'PASS' if ok else 'FAIL'}")

    report = args.out / "example2_validation.md"
    write_report(report, table, extra, args.noise, t_stop)
    png = args.out / "example2_validation.png"
    plot(data, res, png)
    print(f"wrote {report}")
    print(f"wrote {png}")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
