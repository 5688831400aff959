"""Hand-made mutation check of the fault wiring and the ode5 solver (issue 9, item 2 proof).

Not collected by pytest (the name does not start with ``test_``); run it as a script::

    DABLIB_SHARED_DATA=/path/to/shared/data python tests/mutation_check.py [--jit] [-k TEXT]

Each mutation is (description, exact old text, new text, killing test node ids).  For each one
the script copies the work tree (dablib_fmi/, tests/, pyproject.toml) to a temporary directory
-- never touching the tree itself --, searches the old text across ``dablib_fmi/**/*.py`` of the
copy and requires it to occur exactly once (0 = "stale": the code moved or changed and the list
must be updated; > 1 = "ambiguous"), replaces it, and runs the killing tests with the copy first
on PYTHONPATH.  Result: "killed" (a test failed), "survived" (all passed), "error" (the tests
errored or could not be collected: neither proof nor disproof).  Node ids are tried in order
until one kills.

Before the mutations the killing tests run once on an unmutated copy: they must pass there,
otherwise a "kill" would prove nothing.

By default the tests run interpreted (DABLIB_FMI_JIT=0): the same source without numba gives the
same bits (tests/test_example1_recorded.py), and a cold numba compile of the mutated kernel costs
more than the interpreted killing tests (tests/README.md has the measurements).  ``--jit`` compiles
each mutant instead, in a throw-away NUMBA_CACHE_DIR.

Exit status 0 when every mutation is killed, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data")).resolve()

W = "tests/test_fault_wiring.py::"
ODE5_START = "tests/test_dgen_reference.py::test_ode5_start_equals_reference"
ODE5_FULL = [f"tests/test_dgen_reference.py::test_dgen_equals_reference[{n}]" for n in (
    "f07-abrupt-large-ode5", "f16-abrupt-medium-ode5", "f02-abrupt-large-ode5",
    "f18-incipient-ode5")]

#: (fault number, test function) of the wiring tests.
WIRING = {1: "test_f1_clogging", 2: "test_f2_sedimentation_valve_and_travel_bound",
          3: "test_f3_erosion_valve_and_travel_bound", 4: "test_f4_friction_travel_limit",
          5: "test_f5_external_leakage", 6: "test_f6_internal_leakage",
          7: "test_f7_evaporation", 8: "test_f8_twisted_rod_widens_the_travel_limit",
          9: "test_f9_housing_leak", 10: "test_f10_diaphragm_area_and_leak",
          11: "test_f11_spring", 12: "test_f12_freezes_a_moving_valve",
          13: "test_f13_rod_sensor", 14: "test_f14_pressure_sensor",
          15: "test_f15_positioner_feedback", 16: "test_f16_supply_pressure_drop",
          17: "test_f17_pressure_change", 18: "test_f18_bypass", 19: "test_f19_flow_sensor"}


def _w(fault: int) -> list[str]:
    return [W + WIRING[fault]]


# ---- 1. each fault's entry into the kernel (where the kernel hands fv[i] to a block) ----------
_TB = "travel_bound(fv[F1], fv[F2], fv[F3])"
_VO = "valve_opening(X, fv[F2], fv[F3], fv[F6], memo)"
_DB = "dead_band(fv[F4], fv[F8], X_mem)"
_MR = "chamber_mass_rate(Pzf, CVP, Ps_mem, fv[F9], fv[F10])"
ENTRIES: list[tuple[str, str, str, list[str]]] = [
    ("f1 -> 0 in the travel bound", _TB, "travel_bound(0.0, fv[F2], fv[F3])", _w(1)),
    ("f2 -> 0 in the travel bound", _TB, "travel_bound(fv[F1], 0.0, fv[F3])", _w(2)),
    ("f3 -> 0 in the travel bound", _TB, "travel_bound(fv[F1], fv[F2], 0.0)", _w(3)),
    ("f2 -> 0 in the valve", _VO, "valve_opening(X, 0.0, fv[F3], fv[F6], memo)", _w(2)),
    ("f3 -> 0 in the valve", _VO, "valve_opening(X, fv[F2], 0.0, fv[F6], memo)", _w(3)),
    ("f6 -> 0 in the valve", _VO, "valve_opening(X, fv[F2], fv[F3], 0.0, memo)", _w(6)),
    ("f4 -> 0 in the dead band", _DB, "dead_band(0.0, fv[F8], X_mem)", _w(4)),
    ("f8 -> 0 in the dead band", _DB, "dead_band(fv[F4], 0.0, X_mem)", _w(8)),
    ("f5 -> 0 in the flow rate", "valve_flow_rate(P1e, P2f, pv, Kv, Km, fv[F5], memo)",
     "valve_flow_rate(P1e, P2f, pv, Kv, Km, 0.0, memo)", _w(5)),
    ("f7 -> 0 in the f7 block", "evaporation_f7(T1, fv[F7])", "evaporation_f7(T1, 0.0)", _w(7)),
    ("f9 -> 0 in the chamber leak", _MR, "chamber_mass_rate(Pzf, CVP, Ps_mem, 0.0, fv[F10])",
     _w(9)),
    ("f10 -> 0 in the chamber leak", _MR, "chamber_mass_rate(Pzf, CVP, Ps_mem, fv[F9], 0.0)",
     _w(10)),
    ("f10 -> 0 in the diaphragm area", "diaphragm_area(fv[F10])", "diaphragm_area(0.0)", _w(10)),
    ("f11 -> 0 in the spring force", "net_force(Ps, Aef, Fvc, X_mem, v, fv[F11], lb, hb)",
     "net_force(Ps, Aef, Fvc, X_mem, v, 0.0, lb, hb)", _w(11)),
    ("f12 -> 0 in the E/P transducer", "ep_transducer(CVI, fv[F12])", "ep_transducer(CVI, 0.0)",
     _w(12)),
    ("f13 -> 0 in the rod sensor", "rod_sensor(X, fv[F13])", "rod_sensor(X, 0.0)", _w(13)),
    ("f14 -> 0 in the Ps' measurement", "chamber_measurement(Ps, fv[F14])",
     "chamber_measurement(Ps, 0.0)", _w(14)),
    ("f15 -> 0 in the feedback backlash", "feedback_backlash_f15(fv[F15])",
     "feedback_backlash_f15(0.0)", _w(15)),
    ("f16 -> 0 in the f16 block", "supply_drop_f16(Pz, fv[F16])", "supply_drop_f16(Pz, 0.0)",
     _w(16)),
    ("f17 -> 0 in the f17 block", "pressure_change_f17(P1, P2, fv[F17])",
     "pressure_change_f17(P1, P2, 0.0)", _w(17)),
    ("f18 -> 0 in the bypass", "bypass_opening_f18(fv[F18])", "bypass_opening_f18(0.0)", _w(18)),
    ("f19 -> 0 in the F transducer", "flow_measurement_f19(y[O_F], fv[F19], en, sine,",
     "flow_measurement_f19(y[O_F], 0.0, en, sine,", _w(19)),
]

# ---- 2. each fault's scheduled value (FGen -> FSel -> fault vector) wired to 0 ---------------
_FV = "fv[idx] = f_ext[idx] + y"
SCHEDULED = [(f"f{i} -> 0 in the scheduled fault vector", _FV,
              f"fv[idx] = f_ext[idx] + (0.0 if idx == {i - 1} else y)", _w(i))
             for i in range(1, 20)]

# ---- 3. the f12 freeze and the f19 gain ------------------------------------------------------
OTHER = [
    ("f12 freeze: E/P factor 1 - 0.999*f12 (no longer 0 at f12 = 1)",
     "Lep * (1.0 - 1.0 * clip(f12, -1.0, 1.0))", "Lep * (1.0 - 0.999 * clip(f12, -1.0, 1.0))",
     _w(12)),
    ("f19 gain 1.00 -> 1.01 in the transducer fault", "u1 * (1.0 - 1.00 * clip(fs, -1.0, 1.0))",
     "u1 * (1.0 - 1.01 * clip(fs, -1.0, 1.0))", _w(19)),
]

# ---- 4. each Dormand-Prince coefficient (core-actuator.md §6.9) times (1 + 1e-9) -------------
# (unique context, coefficient text).  c6 = 1 is not listed: the last stage is evaluated at
# t_{k+1} = (k+1)*h (§6.7), so that table entry is never read; nor are the zeros above the
# diagonal of A.  b2 = 0 is listed (it is read: set to 1e-9).
_COEFFS = [
    ("_C5 = np.array([0.0, 1.0 / 5.0,", "1.0 / 5.0", "c2"),
    ("1.0 / 5.0, 3.0 / 10.0, 4.0 / 5.0", "3.0 / 10.0", "c3"),
    ("3.0 / 10.0, 4.0 / 5.0, 8.0 / 9.0", "4.0 / 5.0", "c4"),
    ("4.0 / 5.0, 8.0 / 9.0, 1.0])", "8.0 / 9.0", "c5"),
    ("[1.0 / 5.0, 0.0, 0.0, 0.0, 0.0]", "1.0 / 5.0", "a21"),
    ("[3.0 / 40.0, 9.0 / 40.0,", "3.0 / 40.0", "a31"),
    ("3.0 / 40.0, 9.0 / 40.0, 0.0", "9.0 / 40.0", "a32"),
    ("44.0 / 45.0,", "44.0 / 45.0", "a41"),
    ("-56.0 / 15.0,", "-56.0 / 15.0", "a42"),
    ("32.0 / 9.0, 0.0", "32.0 / 9.0", "a43"),
    ("19372.0 / 6561.0", "19372.0 / 6561.0", "a51"),
    ("-25360.0 / 2187.0", "-25360.0 / 2187.0", "a52"),
    ("64448.0 / 6561.0", "64448.0 / 6561.0", "a53"),
    ("-212.0 / 729.0", "-212.0 / 729.0", "a54"),
    ("9017.0 / 3168.0", "9017.0 / 3168.0", "a61"),
    ("-355.0 / 33.0", "-355.0 / 33.0", "a62"),
    ("46732.0 / 5247.0", "46732.0 / 5247.0", "a63"),
    ("49.0 / 176.0", "49.0 / 176.0", "a64"),
    ("-5103.0 / 18656.0", "-5103.0 / 18656.0", "a65"),
    ("[35.0 / 384.0,", "35.0 / 384.0", "b1"),
    ("35.0 / 384.0, 0.0, 500.0", "0.0", "b2"),
    ("500.0 / 1113.0", "500.0 / 1113.0", "b3"),
    ("125.0 / 192.0", "125.0 / 192.0", "b4"),
    ("-2187.0 / 6784.0", "-2187.0 / 6784.0", "b5"),
    ("11.0 / 84.0", "11.0 / 84.0", "b6"),
]


def _coeff_mutation(context: str, coeff: str, name: str):
    new = "1e-9" if coeff == "0.0" else f"({coeff} * (1.0 + 1e-9))"
    if coeff == "0.0":
        mutated = context.replace(", 0.0,", ", 1e-9,")
    else:
        mutated = context.replace(coeff, new, 1)
    return (f"ode5 {name} = {coeff} -> {new}", context, mutated, [ODE5_START, *ODE5_FULL])


ODE5 = [_coeff_mutation(*c) for c in _COEFFS]

MUTATIONS = ENTRIES + SCHEDULED + OTHER + ODE5


# ----------------------------------------------------------------------------------------------

def make_copy(dest: Path) -> None:
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", ".pytest_cache")
    shutil.copytree(REPO / "dablib_fmi", dest / "dablib_fmi", ignore=ignore)
    shutil.copytree(REPO / "tests", dest / "tests", ignore=ignore)
    shutil.copy2(REPO / "pyproject.toml", dest / "pyproject.toml")


def apply(copy: Path, old: str, new: str) -> str:
    """Replace the single occurrence of ``old``; returns "ok", "stale" or "ambiguous (n)"."""
    hits = []
    for path in sorted((copy / "dablib_fmi").rglob("*.py")):
        text = path.read_text()
        n = text.count(old)
        if n:
            hits.append((path, text, n))
    total = sum(n for _, _, n in hits)
    if total == 0:
        return "stale"
    if total > 1:
        return f"ambiguous ({total} occurrences)"
    path, text, _ = hits[0]
    path.write_text(text.replace(old, new, 1))
    return "ok"


def _env(copy: Path, jit: bool) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = str(copy) + os.pathsep + env.get("PYTHONPATH", "")
    env["DABLIB_SHARED_DATA"] = str(DATA)
    env["DABLIB_FMI_JIT"] = "1" if jit else "0"
    if jit:
        env["NUMBA_CACHE_DIR"] = str(copy / "numba-cache")
    return env


def run_node(copy: Path, node: str, jit: bool) -> str:
    """Run one node id in the copy: "failed", "passed" or "error: ..."."""
    xml = copy / "junit.xml"
    if xml.exists():
        xml.unlink()
    cmd = [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider",
           f"--junitxml={xml}", node]
    proc = subprocess.run(cmd, cwd=copy, env=_env(copy, jit), capture_output=True, text=True)
    if not xml.exists():
        return f"error: pytest exit {proc.returncode}: {proc.stdout[-300:]}{proc.stderr[-300:]}"
    suite = ET.parse(xml).getroot()
    suite = suite if suite.tag == "testsuite" else suite[0]
    tests, failures, errors = (int(suite.get(k, 0)) for k in ("tests", "failures", "errors"))
    if failures:
        return "failed"
    if errors or tests == 0:
        return f"error: {tests} tests, {errors} errors (exit {proc.returncode})"
    return "passed" if proc.returncode == 0 else f"error: exit {proc.returncode}"


def check_import(copy: Path, jit: bool) -> None:
    out = subprocess.run([sys.executable, "-c", "import dablib_fmi; print(dablib_fmi.__file__)"],
                         cwd=copy, env=_env(copy, jit), capture_output=True, text=True,
                         check=True).stdout.strip()
    if not Path(out).resolve().is_relative_to(copy.resolve()):
        raise SystemExit(f"the copy is not imported first: dablib_fmi from {out}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jit", action="store_true", help="compile each mutant with numba")
    ap.add_argument("-k", default="", help="only mutations whose description contains this")
    ap.add_argument("--no-baseline", action="store_true", help="skip the unmutated run")
    ap.add_argument("--markdown", type=Path, help="also write the result table here")
    ap.add_argument("--shard", default="1/1",
                    help="I/N: run only every N-th mutation starting at the I-th (parallel runs)")
    args = ap.parse_args(argv)
    shard, n_shards = (int(v) for v in args.shard.split("/"))
    numbered = [(i, m) for i, m in enumerate(MUTATIONS, 1) if args.k in m[0]]
    numbered = numbered[shard - 1::n_shards]
    chosen = [m for _, m in numbered]
    if not (DATA / "dgen-reference").is_dir():
        raise SystemExit(f"no reference data under {DATA} (set DABLIB_SHARED_DATA)")
    rows = []
    with tempfile.TemporaryDirectory(prefix="dablib-mutation-") as tmp:
        base = Path(tmp) / "base"
        make_copy(base)
        check_import(base, args.jit)
        if not args.no_baseline:
            nodes = sorted({n for m in chosen for n in m[3][:1]})
            t0 = time.perf_counter()
            for node in nodes:
                res = run_node(base, node, args.jit)
                print(f"baseline {node}: {res}", flush=True)
                if res != "passed":
                    raise SystemExit(f"killing test {node} does not pass unmutated: {res}")
            print(f"baseline: {len(nodes)} tests passed in {time.perf_counter() - t0:.0f} s")
        for i, (desc, old, new, nodes) in enumerate(chosen):
            copy = Path(tmp) / f"m{i:03d}"
            make_copy(copy)
            t0 = time.perf_counter()
            status = apply(copy, old, new)
            killer, result = "-", status
            if status == "ok":
                result = "survived"
                for node in nodes:
                    res = run_node(copy, node, args.jit)
                    if res == "failed":
                        killer, result = node, "killed"
                        break
                    if res != "passed":
                        killer, result = node, res
                        break
            dt = time.perf_counter() - t0
            rows.append((numbered[i][0], desc, killer, result, dt))
            print(f"[{i + 1}/{len(chosen)}] {result:8s} {dt:6.1f} s  {desc}  <- {killer}",
                  flush=True)
            shutil.rmtree(copy, ignore_errors=True)
    n_killed = sum(r[3] == "killed" for r in rows)
    print(f"\n{n_killed} of {len(rows)} mutations killed")
    if args.markdown:
        lines = ["| # | mutation | killing test | result | time |", "|---|---|---|---|---|"]
        for num, desc, killer, result, dt in rows:
            short = killer.replace("tests/", "")
            lines.append(f"| {num} | {desc} | `{short}` | {result} | {dt:.0f} s |")
        args.markdown.write_text("\n".join(lines) + "\n")
    return 0 if n_killed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
