"""Lockstep batches against the scalar kernel: time and instructions per scenario-step (issue 20).

The same eight DGen scenarios (mixed faults and modes, each its own noise seed) are run
* N = 1: one after another through the scalar kernel (:func:`dablib_fmi.dgen`);
* N = 4: two batches of four lanes; N = 8: one batch of eight (:func:`dgen_batch`).

Prints, for each N:
* ns per scenario-step, CPU and wall: the best of ``--rounds`` rounds, the three N
  interleaved within each round in one process (so the machine's load hits all alike);
* instructions per scenario-step counted by callgrind (valgrind) over the runs only: a child
  process under ``valgrind --tool=callgrind --collect-atstart=no`` switches collection on
  around each run (client requests from a small C helper built with the system compiler), at
  two run lengths; the difference divided by the extra scenario-steps cancels imports, the
  kernel load and the per-run set-up.  Instruction counts do not depend on the machine's load.
  numba's cache key includes the CPU name and features, and valgrind reports another CPU than
  the host's: so both the compile (outside valgrind, a warm-up child) and the counted child
  run with the same ``NUMBA_CPU_NAME=haswell`` and ``NUMBA_CPU_FEATURES`` (AVX2, no AVX-512)
  in a private ``NUMBA_CACHE_DIR``, and the counted child checks that it compiled nothing
  (every kernel a cache hit).  The counts are of code compiled for that CPU.

The batch kernel is compiled with LLVM's SLP vectoriser (``_jit.slp_vectorized``); ``--no-slp``
runs everything (timing and counts) in child processes with ``DABLIB_FMI_SLP=0`` (the batch
kernel without it) and a private cache folder (numba's cache key does not tell the builds
apart).  The scalar kernel is never compiled with SLP.

Usage: python benchmarks/bench_batch.py [--t-stop 100] [--rounds 5] [--solver ode4] [--no-slp]
       [--no-callgrind] [--only-callgrind]
"""

from __future__ import annotations

import argparse
import ctypes
import glob
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time

#: (fault, mode, noise_seed): eight lanes with different faults, modes and seeds.
LANES = [(13, "incipient", 1), (1, "abrupt-large", 2), (7, "abrupt-medium", 3),
         (17, "incipient", 4), (15, "abrupt-large", 5), (12, "abrupt-large", 6),
         (8, "abrupt-small", 7), (None, "abrupt-small", 8)]
H = 0.0025
WIDTHS = (1, 4, 8)

_HELPER_C = r"""
#include <valgrind/callgrind.h>
void cg_toggle(void) { CALLGRIND_TOGGLE_COLLECT; }
void cg_zero(void) { CALLGRIND_ZERO_STATS; }
void cg_dump(const char *what) { CALLGRIND_DUMP_STATS_AT(what); }
"""


def run(width: int, t_stop: float, solver: str = "ode4") -> None:
    """The eight lanes to ``t_stop`` [s], ``width`` per batch (1: the scalar kernel)."""
    from dablib_fmi import dgen
    from dablib_fmi.sim.batch import dgen_batch

    if width == 1:
        for f, m, s in LANES:
            dgen(f, m, t_stop, solver=solver, noise_seed=s)
    else:
        dgen_batch([(f, m, t_stop, s) for f, m, s in LANES], lanes=width, solver=solver)


def timing(t_stop: float, rounds: int, solver: str) -> dict:
    warm(solver)  # load (or compile) the kernels first
    best = {w: (float("inf"), float("inf")) for w in WIDTHS}
    steps = len(LANES) * round(t_stop / H)
    for _ in range(rounds):
        for w in WIDTHS:
            c0, t0 = time.process_time(), time.perf_counter()
            run(w, t_stop, solver)
            cpu, wall = time.process_time() - c0, time.perf_counter() - t0
            best[w] = (min(best[w][0], cpu), min(best[w][1], wall))
    return {w: {"cpu_ns": 1e9 * c / steps, "wall_ns": 1e9 * t / steps}
            for w, (c, t) in best.items()}


#: The CPU numba compiles for in the callgrind children (outside and inside valgrind alike).
CG_CPU = {"NUMBA_CPU_NAME": "haswell",
          "NUMBA_CPU_FEATURES": "+64bit,+avx,+avx2,+bmi,+bmi2,+cmov,+cx16,+cx8,+f16c,+fma,+fxsr,"
                                "+lzcnt,+mmx,+movbe,+popcnt,+sahf,+sse,+sse2,+sse3,+sse4.1,"
                                "+sse4.2,+ssse3,+xsave"}


def warm(solver: str) -> None:
    """Compile (or load) the scalar kernel and the batch kernel of every width."""
    run(1, 1.0, solver)
    for w in WIDTHS[1:]:
        run(w, 1.0, solver)


def _misses() -> int:
    """Compilations of the kernels' entry points in this process (0: all from the cache)."""
    from dablib_fmi.model import kernel as K

    return sum(sum(fn.stats.cache_misses.values()) for fn in (K._steps, K._steps_batch))


def callgrind_child(helper: str, t1: float, t2: float, solver: str) -> None:
    """Under callgrind: each width at two lengths, collection on around the run only."""
    lib = ctypes.CDLL(helper)
    warm(solver)
    if _misses():
        raise SystemExit("callgrind child: a kernel was compiled under valgrind (cache miss)")
    for w in WIDTHS:
        for t in (t1, t2):
            lib.cg_zero()
            lib.cg_toggle()
            run(w, t, solver)
            lib.cg_toggle()
            lib.cg_dump(f"N{w}-T{t:g}".encode())


def _dump_counts(folder: str) -> dict[str, int]:
    out = {}
    for path in glob.glob(os.path.join(folder, "cg.out*")):
        text = open(path, errors="replace").read()
        m = re.search(r"^desc: Trigger: Client Request: (\S+)", text, re.M)
        s = re.search(r"^(?:summary|totals): (\d+)", text, re.M)
        if m and s:
            out[m.group(1)] = int(s.group(1))
    return out


def instructions(t1: float, t2: float, solver: str) -> dict:
    if not shutil.which("valgrind") or not shutil.which("cc"):
        raise SystemExit("callgrind needs valgrind and a C compiler (or use --no-callgrind)")
    with tempfile.TemporaryDirectory() as tmp:
        src = os.path.join(tmp, "cg.c")
        lib = os.path.join(tmp, "libcg.so")
        with open(src, "w") as fh:
            fh.write(_HELPER_C)
        subprocess.run(["cc", "-O1", "-shared", "-fPIC", "-o", lib, src], check=True)
        env = dict(os.environ, **CG_CPU, NUMBA_CACHE_DIR=os.path.join(tmp, "numba"))
        subprocess.run([sys.executable, __file__, "--warm-child", "--solver", solver], env=env,
                       check=True)
        cmd = ["valgrind", "--tool=callgrind", "--collect-atstart=no",
               f"--callgrind-out-file={tmp}/cg.out.%p", sys.executable, __file__,
               "--callgrind-child", lib, "--t1", str(t1), "--t2", str(t2), "--solver", solver]
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL,
                       stderr=open(os.path.join(tmp, "stderr"), "w"))
        counts = _dump_counts(tmp)
    extra = len(LANES) * round((t2 - t1) / H)
    return {w: (counts[f"N{w}-T{t2:g}"] - counts[f"N{w}-T{t1:g}"]) / extra for w in WIDTHS}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-stop", type=float, default=100.0, help="simulated s per lane (timing)")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--solver", choices=("ode4", "ode5"), default="ode4")
    ap.add_argument("--no-callgrind", action="store_true")
    ap.add_argument("--only-callgrind", action="store_true")
    ap.add_argument("--no-slp", action="store_true", help="the batch kernel without SLP")
    ap.add_argument("--t1", type=float, default=2.0, help="callgrind: short run [s]")
    ap.add_argument("--t2", type=float, default=12.0, help="callgrind: long run [s]")
    ap.add_argument("--callgrind-child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--warm-child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--timing-child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.callgrind_child:
        callgrind_child(args.callgrind_child, args.t1, args.t2, args.solver)
        return
    if args.warm_child:
        warm(args.solver)
        return
    if args.timing_child:
        print(json.dumps(timing(args.t_stop, args.rounds, args.solver)))
        return
    if args.no_slp and os.environ.get("DABLIB_FMI_SLP") != "0":
        with tempfile.TemporaryDirectory() as tmp:
            os.environ.update(DABLIB_FMI_SLP="0", NUMBA_CACHE_DIR=tmp)
            sys.exit(subprocess.run([sys.executable, *sys.argv]).returncode)
    res = {"solver": args.solver, "lanes": len(LANES), "t_stop": args.t_stop,
           "rounds": args.rounds, "slp": os.environ.get("DABLIB_FMI_SLP") != "0"}
    if args.only_callgrind:
        res["time"] = None
    else:
        res["time"] = {int(w): v for w, v in json.loads(subprocess.run(
            [sys.executable, __file__, "--timing-child", "--solver", args.solver, "--t-stop",
             str(args.t_stop), "--rounds", str(args.rounds)], check=True,
            stdout=subprocess.PIPE, text=True).stdout).items()}
    print(f"{len(LANES)} DGen scenarios, {args.solver}, h = {H} s, batch kernel's SLP "
          f"vectoriser {'on' if res['slp'] else 'off'}")
    if res["time"]:
        print(f"best of {args.rounds} interleaved rounds of {args.t_stop:g} s per scenario:")
        print(f"{'N':>3} {'CPU ns/scen-step':>17} {'wall ns/scen-step':>18} {'vs N=1':>7}")
        t1 = res["time"][1]["cpu_ns"]
        for w in WIDTHS:
            t = res["time"][w]
            print(f"{w:>3} {t['cpu_ns']:>17.0f} {t['wall_ns']:>18.0f} {t['cpu_ns'] / t1:>7.3f}",
                  flush=True)
    if not args.no_callgrind:
        res["instructions"] = ins = instructions(args.t1, args.t2, args.solver)
        print(f"callgrind, runs of {args.t2:g} s minus runs of {args.t1:g} s per scenario:")
        print(f"{'N':>3} {'instr/scen-step':>16} {'vs N=1':>7}")
        for w in WIDTHS:
            print(f"{w:>3} {ins[w]:>16.0f} {ins[w] / ins[1]:>7.3f}")
    print(json.dumps(res))


if __name__ == "__main__":
    main()
