"""Speed and memory of the model core: DGen with noise, ode4 and ode5 (issue: core).

Prints, measured in this run:
* cold start: first call in a fresh process with an empty numba cache (compile time);
* warm start: first call in a fresh process with the cache filled;
* real-time factor (simulated seconds per wall-clock second, one core) of a DGen run
  (default: f2 incipient, 85 500 s) for ode4 and ode5, each in its own process, the median
  (and best) of ``--repeat`` processes;
* peak resident memory of those processes.

Usage: python benchmarks/bench_core.py [--t-stop 85500] [--fault 2 --mode incipient] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from dablib_fmi import dgen
dgen({fault!r}, {mode!r}, t_stop=1.0, solver={solver!r})
first = time.perf_counter() - t0
t1 = time.perf_counter()
res = dgen({fault!r}, {mode!r}, t_stop={t_stop!r}, solver={solver!r})
run = time.perf_counter() - t1
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(dict(first=first, run=run, rows=len(res), rss_mb=rss)))
"""


def child(fault, mode, solver, t_stop, cache_dir=None) -> dict:
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    code = _CHILD.format(fault=fault, mode=mode, solver=solver, t_stop=t_stop)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fault", default="2")
    ap.add_argument("--mode", default="incipient")
    ap.add_argument("--t-stop", type=float, default=85500.0)
    ap.add_argument("--repeat", type=int, default=3,
                    help="processes per solver; the median is quoted (shared machines are noisy)")
    args = ap.parse_args()
    print(f"DGen f{args.fault} {args.mode}, noise on, h = 0.0025 s, t_stop = {args.t_stop:g} s")
    with tempfile.TemporaryDirectory() as cache:
        t0 = time.perf_counter()
        cold = child(args.fault, args.mode, "ode4", 1.0, cache)
        print(f"cold start (compile, empty cache): {cold['first']:.1f} s "
              f"(process {time.perf_counter() - t0:.1f} s)")
        warm = child(args.fault, args.mode, "ode4", 1.0, cache)
        print(f"warm start (cached):               {warm['first']:.2f} s")
    for solver in ("ode4", "ode5"):
        child(args.fault, args.mode, solver, 1.0)  # fill the default cache
        runs = [child(args.fault, args.mode, solver, args.t_stop) for _ in range(args.repeat)]
        walls = sorted(r["run"] for r in runs)
        med = statistics.median(walls)
        print(f"{solver}: {args.t_stop:g} s simulated in {med:.2f} s wall (median of "
              f"{len(walls)}: {', '.join(f'{w:.2f}' for w in walls)}) -> real-time factor "
              f"{args.t_stop / med:,.0f} (best {args.t_stop / walls[0]:,.0f}); "
              f"rows {runs[0]['rows']}; peak RSS {max(r['rss_mb'] for r in runs):.0f} MB")


if __name__ == "__main__":
    main()
