"""Speed of the workbench: the full Step I set (44 scenarios + NO FAULT reference) at scale.

For each engine (core, and fmu if DGen.fmu can be built), runs

    dablib-fmi benchmark --step 1 --out TMP --engine ENGINE --jobs J

in a fresh process tree and prints: wall time, simulated seconds, per-core real-time factor
(simulated s / (wall s * jobs)), the peak resident memory of the largest process (the
coordinator or one worker), and the size of the data set.  Not run by the tests.

Usage: python benchmarks/bench_workbench.py [--jobs 2] [--engines core,fmu] [--csv] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_WRAPPER = r"""
import json, resource, subprocess, sys, time
t0 = time.perf_counter()
r = subprocess.run(sys.argv[1:], capture_output=True, text=True)
wall = time.perf_counter() - t0
rss = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
print(json.dumps({"rc": r.returncode, "wall": wall, "rss_mb": rss, "out": r.stdout,
                  "err": r.stderr[-2000:]}))
"""


def measure(engine: str, jobs: int, out: Path, csv: bool) -> dict:
    cmd = [sys.executable, "-m", "dablib_fmi", "benchmark", "--step", "1", "--out", str(out),
           "--engine", engine, "--jobs", str(jobs), "--no-progress"] + (["--csv"] if csv else [])
    res = subprocess.run([sys.executable, "-c", _WRAPPER, *cmd], capture_output=True,
                         text=True, check=True)
    info = json.loads(res.stdout.strip().splitlines()[-1])
    if info["rc"] != 0:
        raise SystemExit(f"{engine}: benchmark failed (exit {info['rc']}):\n{info['err']}")
    m = json.loads((out / "manifest.json").read_text())
    info["simulated_s"] = m["totals"]["simulated_s"]
    info["runs"] = m["totals"]["runs"]
    info["bytes"] = sum(f["bytes"] for r in m["runs"] for f in r["files"].values())
    info["longest_run_wall"] = max(r["wall_s"] for r in m["runs"])
    return info


def fmu_available() -> str | None:
    try:
        import fmpy  # noqa: F401

        from dablib_fmi.fmi.host import default_fmu

        default_fmu("DGen")  # what `benchmark --engine fmu` runs (never ./dist unless named)
    except Exception as exc:  # noqa: BLE001
        return str(exc)
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--engines", default="core,fmu")
    ap.add_argument("--csv", action="store_true", help="also write CSV files")
    ap.add_argument("--keep", default=None, help="keep the data sets under this directory")
    args = ap.parse_args()
    print(f"full Step I set: 44 scenarios (662 100 s) + NO FAULT reference (1 500 s), "
          f"--jobs {args.jobs}, {os.cpu_count()} CPUs, formats parquet{'+csv' if args.csv else ''}")
    # warm the numba cache (and build the FMU) outside the timed runs
    subprocess.run([sys.executable, "-c", "from dablib_fmi import dgen; dgen(0, 1, 1.0)"],
                   check=True)
    for engine in args.engines.split(","):
        if engine == "fmu":
            why = fmu_available()
            if why:
                print(f"fmu : skipped, DGen.fmu not available ({why})")
                continue
        with tempfile.TemporaryDirectory(dir=args.keep) as tmp:
            out = Path(tmp) / f"step1-{engine}"
            t0 = time.perf_counter()
            r = measure(engine, args.jobs, out, args.csv)
            total = time.perf_counter() - t0
            rtf = r["simulated_s"] / (r["wall"] * args.jobs)
            print(f"{engine:<4}: wall {r['wall']:.1f} s for {r['runs']} runs, "
                  f"{r['simulated_s']:.0f} s simulated -> per-core RTF {rtf:.0f} "
                  f"(aggregate {r['simulated_s'] / r['wall']:.0f}); longest run "
                  f"{r['longest_run_wall']:.1f} s; peak RSS {r['rss_mb']:.0f} MB (largest "
                  f"process); data {r['bytes'] / 1e6:.1f} MB (measured in {total:.1f} s)")
            if args.keep:
                keep = Path(args.keep) / out.name
                if not keep.exists():
                    out.rename(keep)


if __name__ == "__main__":
    main()
