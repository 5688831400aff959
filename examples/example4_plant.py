"""Example IV of DABLib v1.22: process components in a tank level control loop (examples.md §4).

A 20 m² tank with gravity outflow, fed by a 3.5 MPa pump through constant pipe resistances and
the ProcAct + ProcBV valves, level held at SP = 0.5 (1 m) by a P controller (gain 100, lag
0.5 s, reverse acting as wired).  ProcTran transducers with the Example IV seeds; all faults
zero.  ode4-style fixed step 0.0025 s, 0-150 s (:mod:`dablib_fmi.sim.example4`).

The example

* runs the single-process loop without noise (the deterministic checks of examples.md §4) and
  with noise (as the original model runs), and prints each check with the value measured, the
  Figure 32 reading and the suggested band;
* with ``--ssp dist/Example4.ssp`` (``dablib-fmi build`` writes it) also runs the FMU system
  with fmpy's SSP support and with libcosim, and prints their largest differences from the
  single-process loop;
* writes ``example4_plant.png``, the scope of Figure 32: [SP, CV, X', F', PV'] over 0-150 s.

``--fast`` runs 0-50 s only (the initial and saturation checks).
Run: ``python examples/example4_plant.py [--out DIR] [--fast] [--ssp FILE]``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dablib_fmi.sim.example4 import checks, run_example4

T_STOP = 150.0  # [s]
T_FAST = 50.0  # [s]
#: check name -> (label, Figure 32 reading, band low, band high) from examples.md §4.
CHECKS = {
    "PV_0": ("PV'(0)", "0.45", 0.448, 0.452),
    "CV_max_0_20": ("max CV, t <= 20 s", "0", -np.inf, 0.01),
    "PV_cross_0.5_s": ("t where PV' first >= 0.5 [s]", "~23", 20.0, 27.0),
    "CV_min_30_42": ("min CV 30-42 s", "1.0", 0.99, np.inf),
    "X_max_34_41": ("max X' 34-41 s", "1.0", 0.98, np.inf),
    "F_max_38_45": ("max F' 38-45 s", "~0", -np.inf, 0.03),
    "F_80": ("F'(80 s)", "~0.38", 0.34, 0.46),
    "CV_end": ("mean CV 140-150 s", "0.60", 0.57, 0.63),
    "X_end": ("mean X' 140-150 s", "0.60", 0.57, 0.63),
    "F_end": ("mean F' 140-150 s", "0.50", 0.46, 0.54),
    "PV_end": ("mean PV' 140-150 s", "0.500-0.505", 0.500, 0.508),
    "control_error_end_%": ("control error 100(SP-PV') [%]", "-0.6", -0.8, 0.0),
    "equilibrium_gap": ("|F_in - outflow|/40 at 150 s", "-", -np.inf, 0.05),
}


def _print_checks(title: str, values: dict[str, float]) -> None:
    print(title)
    print(f"{'check':34s} {'measured':>10s} {'Fig. 32':>12s}  {'§4 band':16s} in band")
    for key, (label, fig, lo, hi) in CHECKS.items():
        if key not in values:
            continue
        v = values[key]
        band = f"[{lo:g}, {hi:g}]".replace("-inf", "").replace("inf", "")
        print(f"{label:34s} {v:10.4f} {fig:>12s}  {band:16s} {'yes' if lo <= v <= hi else 'no'}")


def plot(data: np.ndarray, path: Path, t_stop: float) -> None:
    """Write the Figure 32 scope: [SP, CV, X', F', PV'] over the run."""
    from dablib_fmi.workbench.plots import pyplot, save_figure, scope

    fig, ax = pyplot().subplots(figsize=(9, 5))
    scope(ax, data["t"], [(label, data[name]) for label, name in (
        ("SP", "SP"), ("CV", "CV"), ("X'", "X_meas"), ("F'", "F_meas"), ("PV'", "PV_meas"))])
    ax.set(xlim=(0, t_stop), ylim=(0, 1.02), xlabel="t [s]", ylabel="normalised [1]",
           title="Example IV: tank level control with ProcAct, ProcBV, ProcTran (noise on)")
    fig.tight_layout()
    save_figure(fig, path, dpi=100)


def compare_masters(ssp: Path, t_stop: float) -> int:
    """Run the SSP with fmpy and libcosim (noise off, 0.01 s step); print the differences."""
    from dablib_fmi.fmi.ssp import COMM_STEP, SspError, run_fmpy, run_libcosim

    core = run_example4(t_stop, noise=False, output_interval=COMM_STEP).data[1:]
    try:
        runs = {"fmpy.ssp": run_fmpy(ssp, t_stop, noise=False)}
        try:
            runs["libcosim"] = run_libcosim(ssp, t_stop, noise=False)
        except (ImportError, RuntimeError) as exc:
            print(f"libcosim run skipped: {str(exc).splitlines()[0]}")
    except (SspError, RuntimeError) as exc:
        print(f"error: {exc}")
        return 1
    print(f"FMU system {ssp.name}, communication step {COMM_STEP} s, noise off, "
          f"0-{t_stop:g} s: max |master - single-process loop| (t >= 1 s)")
    late = core["t"] >= 1.0
    for master, rows in runs.items():
        diffs = {n: float(np.max(np.abs(rows[n][late] - core[n][late])))
                 for n in ("CV", "X_meas", "F_meas", "PV_meas")}
        print(f"{master:10s} " + "  ".join(f"{n} {d:.4f}" for n, d in diffs.items()))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run Example IV; return 0 (1 if the SSP given by --ssp is unusable)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out"), help="output directory")
    ap.add_argument("--fast", action="store_true", help=f"run 0-{T_FAST:g} s only")
    ap.add_argument("--ssp", type=Path, default=None,
                    help="also run this Example4.ssp with fmpy and libcosim")
    args = ap.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    t_stop = T_FAST if args.fast else T_STOP

    clean = run_example4(t_stop, noise=False)
    noisy = run_example4(t_stop, noise=True)
    print(f"Example IV (examples.md §4): tank level loop, 0-{t_stop:g} s, h = 0.0025 s")
    _print_checks("noise off (deterministic checks):", checks(clean.data))
    _print_checks("noise on (as the original model runs):", checks(noisy.data))
    print("note: with noise on, PV'(0) and the first PV' >= 0.5 move by the noise itself "
          "(sigma 0.0014 + 0.0025 sine); §4 applies its bands to the noise-free run")
    lo = min(float(noisy.data[n].min()) for n in ("CV_noisy", "X_meas", "F_meas", "PV_meas"))
    hi = max(float(noisy.data[n].max()) for n in ("CV_noisy", "X_meas", "F_meas", "PV_meas"))
    h = clean.data["h"]
    print(f"level h in [{h.min():.4f}, {h.max():.4f}] m (must lie in [0, 2]); normalised "
          f"measurements in [{lo:.4f}, {hi:.4f}]")
    print("note: P1', P2', T1' use span 1 as in the original (they saturate at 1.0)")
    status = 0
    if args.ssp is not None:
        status = compare_masters(args.ssp, t_stop)
    png = args.out / "example4_plant.png"
    plot(noisy.data, png, t_stop)
    print(f"wrote {png}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
