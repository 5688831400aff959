"""ACT.fmu through FMPy against the core on a long scenario; instantiation time and memory.

    python benchmarks/bench_fmu.py [--t-stop 85500] [--fmu dist/ACT.fmu]

Prints (all measured in this run):

* the wall time of the scenario (constant inputs, scheduled incipient fault f2 from 900 s,
  noise on, 1 s communication/output interval) through ACT.fmu with ``fmpy.simulate_fmu``
  and on the core (``Engine`` held-input mode, ``Engine.run``), their ratio, and whether the
  two results are bit-identical;
* the time of fmi2Instantiate and to the end of the first 1 s step of ACT.fmu in a fresh
  process (the first instance imports the FMU's dablib_fmi copy, numba and the cached kernel)
  and of further instances in the same process;
* the resident memory of a process with one instance, and per further instance;
* the memory drift under repeated use (issue 11, item 6; target <= 1 MB each), in fresh
  processes: ``--cycles`` load/simulate/free cycles of ACT.fmu with ``fmpy.simulate_fmu``
  (each extracts the FMU to a new folder), with the count of ``libpythonfmu-export.so``
  mappings, and ``--instances-cycles`` instantiate/initialise/step/free cycles on one
  extracted FMU; both after a warm-up of 50 cycles (first imports, caches, the kept instance).

* the cost of verifying the user-cache copy of the FMU's bundled sources at the first use in
  a process (issue 19, class 6: ``dablib_fmi_boot._verified``, one read and SHA-256 of the
  copy), median of repeated calls on the warm file cache, against the first instance's time.

    python benchmarks/bench_fmu.py --only-memory [--cycles 400] [--instance-cycles 2000]
    python benchmarks/bench_fmu.py --only-drift (the drift figures alone)
    python benchmarks/bench_fmu.py --only-verify (the verification cost alone)
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

INPUTS = {"CV": 0.6, "P1": 3.5e6, "P2": 2.6e6, "T1": 20.0}
FAULT = {"fault": 2, "fault_strength": 1.0, "fault_start": 900.0,
         "fault_development_time": 86400.0}

_PROBE = r"""
import json, resource, sys, time
t0 = time.perf_counter()
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
path, n = sys.argv[1], int(sys.argv[2])
md = read_model_description(path)
d = extract(path)
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
base = rss()
times, inst, mem, fmus = [], [], [], []
for i in range(n):
    t = time.perf_counter()
    f = FMU2Slave(guid=md.guid, unzipDirectory=d, modelIdentifier="ACT", instanceName=f"i{i}")
    f.instantiate()
    inst.append(time.perf_counter() - t)
    f.setupExperiment(startTime=0.0)
    f.enterInitializationMode()
    f.exitInitializationMode()
    f.doStep(0.0, 1.0)
    times.append(time.perf_counter() - t)
    mem.append(rss())
    fmus.append(f)
print(json.dumps({"times": times, "instantiate": inst, "rss": mem, "base": base,
                  "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
                  "process": time.perf_counter() - t0}))
"""


_DRIFT = r"""
import gc, json, sys, time
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave
path, mode, n, warm = sys.argv[1], sys.argv[2], int(sys.argv[3]), 50
def rss():
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
def maps():
    with open("/proc/self/maps") as fh:
        return sum("libpythonfmu-export" in line for line in fh)
if mode == "load":
    def cycle():
        simulate_fmu(path, stop_time=1.0, output_interval=1.0)
else:
    md = read_model_description(path)
    f = FMU2Slave(guid=md.guid, unzipDirectory=extract(path), modelIdentifier="ACT",
                  instanceName="bench")
    def cycle():
        f.instantiate()
        f.setupExperiment(startTime=0.0)
        f.enterInitializationMode()
        f.exitInitializationMode()
        f.doStep(0.0, 1.0)
        f.fmi2FreeInstance(f.component)  # fmpy's freeInstance also unloads the library
for _ in range(warm):
    cycle()
gc.collect()
r0, m0, t0 = rss(), maps(), time.perf_counter()
series = []
for k in range(n):
    cycle()
    if (k + 1) % max(1, n // 8) == 0:
        gc.collect()
        series.append(round(rss() - r0, 2))
gc.collect()
print(json.dumps({"rss0": r0, "rss1": rss(), "maps0": m0, "maps1": maps(), "series": series,
                  "seconds": time.perf_counter() - t0}))
"""


def drift(fmu: Path, mode: str, n: int) -> dict:
    """RSS [MiB] before/after ``n`` cycles ('load' or 'instance') in a fresh process."""
    out = subprocess.run([sys.executable, "-c", _DRIFT, str(fmu), mode, str(n)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def print_drift(fmu: Path, cycles: int, instance_cycles: int) -> None:
    """Print the memory drift figures of issue 11, item 6."""
    print("memory drift (resident, after 50 warm-up cycles; target <= 1 MB):")
    d = drift(fmu, "load", cycles)
    print(f"  {cycles} fmpy.simulate_fmu load/simulate/free cycles: {d['rss0']:.1f} -> "
          f"{d['rss1']:.1f} MiB ({d['rss1'] - d['rss0']:+.2f} MiB, "
          f"{(d['rss1'] - d['rss0']) * 1024 / cycles:.2f} KiB/cycle, {d['seconds']:.1f} s); "
          f"libpythonfmu-export.so mappings {d['maps0']} -> {d['maps1']}")
    print(f"    drift after each eighth [MiB]: {d['series']}")
    d = drift(fmu, "instance", instance_cycles)
    print(f"  {instance_cycles} instantiate/initialise/step/free cycles:  {d['rss0']:.1f} -> "
          f"{d['rss1']:.1f} MiB ({d['rss1'] - d['rss0']:+.2f} MiB, "
          f"{(d['rss1'] - d['rss0']) * 1024 / instance_cycles:.2f} KiB/cycle, "
          f"{d['seconds']:.1f} s)")
    print(f"    drift after each eighth [MiB]: {d['series']}")


def _fmu(path: str | None) -> Path:
    if path:
        return Path(path)
    from dablib_fmi.fmi.build import build_all

    out = Path(tempfile.mkdtemp(prefix="bench_fmu_"))
    return build_all(out, ("ACT",))[0]


def run_fmu(fmu: Path, t_stop: float) -> tuple[float, np.ndarray]:
    """Wall time [s] and the outputs of ACT.fmu through fmpy.simulate_fmu."""
    from fmpy import simulate_fmu

    t = time.perf_counter()
    res = simulate_fmu(str(fmu), stop_time=t_stop, output_interval=1.0,
                       start_values={**INPUTS, **FAULT})
    return time.perf_counter() - t, res


def run_core(t_stop: float) -> tuple[float, np.ndarray]:
    """Wall time [s] and the outputs of the core (held inputs, 1 s rows)."""
    from dablib_fmi.model.faults import FaultSchedule
    from dablib_fmi.sim.engine import Engine

    t = time.perf_counter()
    eng = Engine("Act", schedule=FaultSchedule(2, 1.0, 900.0, development_time=86400.0))
    eng.set_inputs(**INPUTS)
    rows = eng.run(t_stop, 1.0)
    return time.perf_counter() - t, rows


def probe(fmu: Path, n: int) -> dict:
    """Instantiate ``n`` ACT instances in a fresh process; times [s] and RSS [MiB]."""
    out = subprocess.run([sys.executable, "-c", _PROBE, str(fmu), str(n)], check=True,
                         capture_output=True, text=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--t-stop", type=float, default=85500.0, help="scenario length [s]")
    ap.add_argument("--fmu", help="ACT.fmu to use (default: build one into a temp folder)")
    ap.add_argument("--instances", type=int, default=4, help="instances for the memory probe")
    ap.add_argument("--cycles", type=int, default=400, help="load/simulate/free cycles")
    ap.add_argument("--instance-cycles", type=int, default=2000,
                    help="instantiate/free cycles on one extracted FMU")
    ap.add_argument("--only-drift", action="store_true", help="only the memory drift figures")
    ap.add_argument("--only-memory", action="store_true",
                    help="instantiate times, memory per instance and drift (no scenario)")
    ap.add_argument("--only-verify", action="store_true",
                    help="the cost of verifying the cached sources at first use")
    args = ap.parse_args(argv)
    fmu = _fmu(args.fmu)
    if args.only_verify:
        print_verify(fmu)
        return 0
    if args.only_drift or args.only_memory:
        if args.only_memory:
            print_memory(fmu, args.instances)
        print_drift(fmu, args.cycles, args.instance_cycles)
        return 0
    from dablib_fmi.model import kernel as K

    run_core(1.0)  # load the compiled kernel once, outside the timings
    t_core, rows = run_core(args.t_stop)
    t_fmu, res = run_fmu(fmu, args.t_stop)
    names = [n for n in res.dtype.names if n != "time"]
    idx = [K.OUT_NAMES.index(n) for n in names]
    same = all(np.array_equal(res[n].view(np.int64), rows[:, i].copy().view(np.int64))
               for n, i in zip(names, idx))
    print(f"scenario: {args.t_stop:g} s, ACT, f2 incipient from 900 s, 1 s steps, noise on")
    print(f"  core (Engine.run, held inputs): {t_core:8.2f} s")
    print(f"  ACT.fmu via fmpy.simulate_fmu:   {t_fmu:8.2f} s")
    print(f"  FMU/core time ratio:             {t_fmu / t_core:8.3f}")
    print(f"  outputs bit-identical:           {same}")
    print_memory(fmu, args.instances)
    print_verify(fmu)
    print_drift(fmu, args.cycles, args.instance_cycles)
    return 0


def print_verify(fmu: Path, repeats: int = 200) -> None:
    """Print the time of the per-process check of the user-cache copy of the FMU's sources
    (``dablib_fmi_boot._verified``) and the first instance's time in a fresh process."""
    import zipfile

    p = probe(fmu, 1)  # a fresh process: materialises (or verifies) the copy
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "fmu_src"))
    try:
        import dablib_fmi_boot as boot
    finally:
        sys.path.pop(0)
    digest = json.loads(zipfile.ZipFile(fmu).read("resources/dablib_fmi_build.json"))["digest"]
    target = str(Path(boot.cache_root()) / digest)
    pkg = Path(target) / f"{boot.BUNDLE_PREFIX}{digest}"
    files = [f for f in pkg.rglob("*.py") if "__pycache__" not in f.parts]
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        assert boot._verified(target, digest)
        times.append(time.perf_counter() - t)
    med = float(np.median(times))
    print(f"verification of the cached sources ({len(files)} files, "
          f"{sum(f.stat().st_size for f in files) / 1024:.0f} KiB), once per process:")
    print(f"  median of {repeats} calls (warm file cache): {med * 1e3:.2f} ms "
          f"(min {min(times) * 1e3:.2f}, max {max(times) * 1e3:.2f} ms)")
    print(f"  first instance to the end of its first 1 s step: {p['times'][0]:.3f} s; "
          f"the check is {100 * med / p['times'][0]:.2f} % of it")


def print_memory(fmu: Path, instances: int) -> None:
    """Print instantiate times and memory per instance, measured in a fresh process."""
    p = probe(fmu, instances)
    print("ACT.fmu in a fresh process (numba's kernel cache warm from an earlier run):")
    print(f"  first instance: fmi2Instantiate {p['instantiate'][0]:.3f} s, to the end of the "
          f"first 1 s step {p['times'][0]:.3f} s (process start to that point "
          f"{p['process'] - sum(p['times'][1:]):.3f} s)")
    print(f"  further instances (mean): fmi2Instantiate {np.mean(p['instantiate'][1:]):.3f} s, "
          f"to the end of the first step {np.mean(p['times'][1:]):.3f} s")
    per = (p["rss"][-1] - p["rss"][0]) / max(1, len(p["rss"]) - 1)
    print("memory (resident):")
    print(f"  process before the first instance: {p['base']:7.1f} MiB")
    print(f"  with one instance:                 {p['rss'][0]:7.1f} MiB "
          f"(+{p['rss'][0] - p['base']:.1f} MiB: dablib_fmi, numba, kernel)")
    print(f"  per further instance:              {per:7.2f} MiB")
    print(f"  peak of the process ({len(p['rss'])} instances):   {p['peak']:7.1f} MiB")


if __name__ == "__main__":
    sys.exit(main())
