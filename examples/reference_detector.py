"""A tiny reference FDI method, end to end: generate -> detect -> score.

Detector: the residual of the flow measurement F' against a static valve characteristic
F' ~ g(X', sqrt(P1' - P2')) (a least-squares polynomial fitted on the set-up zone of the NO
FAULT reference run), smoothed by a 15 s moving average and compared with a threshold.  A
decision is raised after 3 samples beyond it in a row (PICalc counts no true detection time
for a detection less than 0.5 s after the fault start, performance-indexes.md §4.4 (d)) and
held for 60 s (the characteristic is not used where it predicts a saturated F', which happens
once per period of the CV sine; the hold bridges those gaps).

The sign of the residual gives the diagnosis:

* DGN+ = {f13, f18, f19}: more flow than the characteristic says (rod sensor, bypass, flow
  sensor faults),
* DGN- = {f15, f17}: less flow (positioner feedback, pressure change across the valve),
* DGN0 = OK and every other fault.

The decision file then follows the benchmark's definitions (performance-indexes.md §1.1):
DD = residual beyond the threshold; PID = the indicated diagnosis contains the scenario's
fault; CID = 1 when a diagnosis that does not contain it is indicated; FFID = DGN0 indicated;
f_i = 1 for the faults of the indicated diagnosis.

Usage::

    python examples/reference_detector.py --out work/   # 11 abrupt scenarios + reference

writes work/data/ (the data set), work/decisions/<run_id>.csv and work/scores/summary.md,
and prints the summary (S1-FF forms).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from dablib_fmi.cli import main as cli
from dablib_fmi.workbench.manifest import iter_run_files
from dablib_fmi.workbench.runs import read_run

DGN_POS = (13, 18, 19)
DGN_NEG = (15, 17)
THRESHOLD = 0.01  # on the smoothed residual of F' [1]; the fault-free maximum is ~0.004
WINDOW = 15  # moving-average length [samples = s]
CONFIRM = 3  # samples beyond the threshold in a row before a decision is raised
HOLD = 60  # a decision is held this long after the residual was last beyond the threshold [s]
T_FIT = (30.0, 300.0)  # set-up zone used for the fit [s] (after the start-up transient)


def features(run: dict) -> np.ndarray:
    """Regressors of the static characteristic: X'^0..5 and X'^0..2 * sqrt(P1' - P2')."""
    x = run["X_meas"]
    dp = np.sqrt(np.clip(run["P1_meas"] - run["P2_meas"], 0.0, None))
    return np.column_stack([x**k for k in range(6)] + [x**k * dp for k in range(3)])


def fit_characteristic(reference: dict) -> np.ndarray:
    """Least-squares coefficients on the reference run's set-up zone, unsaturated samples."""
    t = reference["t"]
    m = (t >= T_FIT[0]) & (t < T_FIT[1]) & (reference["F_meas"] < 0.97)
    coef, *_ = np.linalg.lstsq(features(reference)[m], reference["F_meas"][m], rcond=None)
    return coef


def residual(run: dict, coef: np.ndarray) -> np.ndarray:
    """Causal moving average of F' - g(...); 0 where g predicts saturation or t < 30 s."""
    pred = features(run) @ coef
    r = run["F_meas"] - np.clip(pred, 0.0, 1.0)
    r[(pred >= 0.95) | (run["t"] < T_FIT[0])] = 0.0
    return np.convolve(r, np.ones(WINDOW) / WINDOW)[: len(r)]


def confirm(x: np.ndarray, n: int = CONFIRM) -> np.ndarray:
    """x held for the last n samples (a causal debounce)."""
    run = np.convolve(x.astype(int), np.ones(n, dtype=int))[: len(x)]
    return run >= n


def hold(x: np.ndarray, n: int = HOLD) -> np.ndarray:
    """x[k] or any of the n samples before it (a causal hold of n samples)."""
    last = np.where(x, np.arange(len(x)), -(10**9))
    return np.arange(len(x)) - np.maximum.accumulate(last) <= n


def decisions(run: dict, coef: np.ndarray, fault: int) -> dict[str, np.ndarray]:
    """The decision columns t, DD, PID, CID, FFID, f1..f19 for a run of ``fault``."""
    r = residual(run, coef)
    pos, neg = hold(confirm(r > THRESHOLD)), hold(confirm(r < -THRESHOLD))
    neg &= ~pos
    dd = pos | neg
    primary = np.where(pos, fault in DGN_POS, np.where(neg, fault in DGN_NEG, False))
    out = {"t": run["t"], "DD": dd.astype(float), "PID": primary.astype(float),
           "CID": (dd & ~primary).astype(float), "FFID": (~dd).astype(float)}
    for i in range(1, 20):
        out[f"f{i}"] = ((pos & (i in DGN_POS)) | (neg & (i in DGN_NEG))).astype(float)
    return out


def write_decisions(path: Path, dec: dict[str, np.ndarray]) -> None:
    names = list(dec)
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*(dec[n].tolist() for n in names)):
            fh.write(",".join(map(repr, row)) + "\n")


def run(out: Path, faults: str, modes: str, jobs: int | None, engine: str,
        t_stop: float | None) -> int:
    data, dec_dir = out / "data", out / "decisions"
    # 1. generate (resumable: a second call skips the complete runs)
    args = ["benchmark", "--out", str(data), "--faults", faults, "--modes", modes,
            "--engine", engine]
    args += ["--jobs", str(jobs)] if jobs else []
    args += ["--t-stop", f"{t_stop:g}"] if t_stop else []
    if cli(args) != 0:
        return 2
    # 2. detect
    runs = list(iter_run_files(data))
    ref = next(read_run(p) for rec, p in runs if rec["fault"] == 0)
    coef = fit_characteristic(ref)
    dec_dir.mkdir(exist_ok=True)
    for rec, path in runs:
        write_decisions(dec_dir / f"{rec['run_id']}.csv",
                        decisions(read_run(path), coef, rec["fault"]))
    # 3. score: per-run scores and the S1-FF summary
    return cli(["score", "--data", str(data), "--decisions", str(dec_dir),
                "--out", str(out / "scores")])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="work directory (created)")
    ap.add_argument("--faults", default="13,15,17,18,19")
    ap.add_argument("--modes", default="abrupt-small,abrupt-medium,abrupt-large")
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--engine", choices=("core", "fmu"), default="core")
    ap.add_argument("--t-stop", type=float, default=None, help="shorter runs [s] (a quick look)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    return run(out, a.faults, a.modes, a.jobs, a.engine, a.t_stop)


if __name__ == "__main__":
    sys.exit(main())
