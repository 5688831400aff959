"""Per-step CPU of the Example IV loop: through the FMUs (fmpy.ssp) and in one process.

    python benchmarks/bench_step.py [--t-stop 30] [--repeat 3] [--baseline DIR]

Prints, for the source tree of this script and (``--baseline DIR``, a checkout of another
commit, e.g. ``git worktree add /tmp/main main``) for that tree, measured in this run:

* ``fmpy``: CPU per communication step (0.01 s) of :func:`dablib_fmi.fmi.ssp.run_fmpy` on
  Example4.ssp, noise off and on, the FMUs built from that tree (``build_fmu.py``); a step is
  17 FMUs' DoStep plus fmpy's get/set of every connection;
* ``core``: CPU per solver step (0.0025 s) of :func:`dablib_fmi.sim.example4.run_example4`,
  noise off and on.

CPU is the measuring process's (``time.process_time``, fmpy runs the FMUs in it), after a
1-s warm-up run (first imports, the kernel compile on a cold cache); the median of
``--repeat`` runs, the trees interleaved (A, B, A, B, ...) so that load on a shared machine
falls on both alike.  Outputs are not compared here: the tests do that (tests/test_example4.py).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent.parent

_CHILD = r"""
import json, sys, time
which, t_stop, noise, dist = sys.argv[1], float(sys.argv[2]), sys.argv[3] == "1", sys.argv[4]
if which == "fmpy":
    from dablib_fmi.fmi.ssp import COMM_STEP, run_fmpy
    ssp = f"{dist}/Example4.ssp"
    run_fmpy(ssp, 1.0, noise=noise)
    t = time.process_time()
    run_fmpy(ssp, t_stop, noise=noise)
    steps = round(t_stop / COMM_STEP)
else:
    from dablib_fmi.sim.example4 import STEP, run_example4
    run_example4(1.0, noise=noise)
    t = time.process_time()
    run_example4(t_stop, noise=noise)
    steps = round(t_stop / STEP)
print(json.dumps((time.process_time() - t) / steps))
"""


def _env(tree: Path) -> dict:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(tree) + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _build(tree: Path, out: Path) -> None:
    subprocess.run([sys.executable, str(tree / "build_fmu.py"), "--out", str(out)],
                   env=_env(tree), check=True, capture_output=True, cwd=tree)


def _measure(tree: Path, which: str, t_stop: float, noise: bool, dist: Path) -> float:
    proc = subprocess.run([sys.executable, "-c", _CHILD, which, str(t_stop),
                           "1" if noise else "0", str(dist)],
                          env=_env(tree), check=True, capture_output=True, text=True,
                          cwd=tempfile.gettempdir())
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--t-stop", type=float, default=30.0, help="simulated seconds per run")
    ap.add_argument("--repeat", type=int, default=3, help="runs per case (median)")
    ap.add_argument("--baseline", type=Path, help="another source tree to compare (A/B)")
    ap.add_argument("--only", choices=("fmpy", "core"), help="one of the two loops")
    args = ap.parse_args(argv)
    trees = {"this": HERE}
    if args.baseline:
        trees = {"baseline": args.baseline.resolve(), "this": HERE}
    cases = [(w, n) for w in ("fmpy", "core") if args.only in (None, w) for n in (False, True)]
    with tempfile.TemporaryDirectory() as tmp:
        dists = {}
        for label, tree in trees.items():
            dists[label] = Path(tmp) / label
            if any(w == "fmpy" for w, _ in cases):
                _build(tree, dists[label])
        results: dict = {}
        for which, noise in cases:
            for _ in range(args.repeat):
                for label, tree in trees.items():
                    results.setdefault((which, noise, label), []).append(
                        _measure(tree, which, args.t_stop, noise, dists[label]))
    unit = {"fmpy": "per 0.01 s step", "core": "per 0.0025 s step"}
    print(f"CPU per step, median of {args.repeat} runs of {args.t_stop:g} s")
    for which, noise in cases:
        med = {lab: statistics.median(results[(which, noise, lab)]) for lab in trees}
        text = ", ".join(f"{lab} {1e6 * v:8.1f} us" for lab, v in med.items())
        ratio = (f"  ({med['this'] / med['baseline']:.2f}x)" if "baseline" in med else "")
        print(f"  {which:4s} noise {'on ' if noise else 'off'} {unit[which]}: {text}{ratio}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
