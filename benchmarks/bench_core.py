"""Speed and memory of the model core: DGen with noise, ode4 and ode5 (issue: core).

Prints, measured in this run:
* cold start: first call in a fresh process with an empty numba cache (compile time), wall
  and CPU seconds (user + sys of the process up to the first result, imports included; the
  CPU figure is the one to compare on a shared machine);
* warm start: first call in a fresh process with the cache filled, wall and CPU;
* real-time factor (simulated seconds per wall-clock second, one core) and ns per solver step
  (wall and CPU) of a DGen run (default: f2 incipient, 85 500 s) for ode4 and ode5, each in
  its own process, the median (and best) of ``--repeat`` processes;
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
first_cpu = time.process_time()  # the whole process so far: interpreter, imports, compile
t1 = time.perf_counter()
c1 = time.process_time()
res = dgen({fault!r}, {mode!r}, t_stop={t_stop!r}, solver={solver!r})
run = time.perf_counter() - t1
run_cpu = time.process_time() - c1
rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
print(json.dumps(dict(first=first, first_cpu=first_cpu, run=run, run_cpu=run_cpu,
                      rows=len(res), rss_mb=rss)))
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
        print(f"cold start (compile, empty cache): {cold['first']:.1f} s wall, "
              f"{cold['first_cpu']:.1f} s CPU (process {time.perf_counter() - t0:.1f} s wall)")
        warm = child(args.fault, args.mode, "ode4", 1.0, cache)
        print(f"warm start (cached):               {warm['first']:.2f} s wall, "
              f"{warm['first_cpu']:.2f} s CPU")
    for solver in ("ode4", "ode5"):
        child(args.fault, args.mode, solver, 1.0)  # fill the default cache
        runs = [child(args.fault, args.mode, solver, args.t_stop) for _ in range(args.repeat)]
        walls = sorted(r["run"] for r in runs)
        med = statistics.median(walls)
        steps = args.t_stop / 0.0025
        cpu_ns = statistics.median(r["run_cpu"] for r in runs) / steps * 1e9
        print(f"{solver}: {args.t_stop:g} s simulated in {med:.2f} s wall (median of "
              f"{len(walls)}: {', '.join(f'{w:.2f}' for w in walls)}) -> real-time factor "
              f"{args.t_stop / med:,.0f} (best {args.t_stop / walls[0]:,.0f}); "
              f"{med / steps * 1e9:,.0f} ns/step wall, {cpu_ns:,.0f} ns/step CPU (medians); "
              f"rows {runs[0]['rows']}; peak RSS {max(r['rss_mb'] for r in runs):.0f} MB")


if __name__ == "__main__":
    main()
