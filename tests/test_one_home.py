"""One home per fact (issue 21 item 5): one argument order, one list of sources, one "never"."""

from __future__ import annotations

import inspect
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dablib_fmi import digest, parsers
from dablib_fmi.fmi.build import BUNDLE
from dablib_fmi.workbench import plans


def test_parsers_take_value_then_name():
    """Every ``parse_*`` of dablib_fmi.parsers (and plans.check_t_stop, built on them) takes
    the value first and the parameter's name second."""
    funcs = [getattr(parsers, n) for n in parsers.__all__ if n.startswith("parse_")]
    funcs.append(plans.check_t_stop)
    assert len(funcs) >= 14
    for fn in funcs:
        params = list(inspect.signature(fn).parameters)
        assert params[0] != "name" and params[1] == "name", (fn.__name__, params)


def test_parse_int_and_float_value_first():
    assert parsers.parse_int("7", "--runs", 1) == 7
    assert parsers.parse_float("2.5", "--t-on") == 2.5
    with pytest.raises(ValueError, match=r"^--runs must be an integer >= 1, got '0'$"):
        parsers.parse_int("0", "--runs", 1)
    with pytest.raises(ValueError, match=r"^--t-on must be a number, got 'x'$"):
        parsers.parse_float("x", "--t-on")
    assert plans.check_t_stop(60, "--t-stop", 0.0025) == 60.0


# ---- the three lists of sources: one import closure (issue 21 items 5 and 6) ----
ROOT = Path(__file__).resolve().parent.parent
PKG = ROOT / "dablib_fmi"
#: The modules that run a model or produce a result file, named here independently of
#: dablib_fmi.digest: the FMU slave bases (FMI 2.0, 3.0, the Example IV plant), the FMU host
#: (the workbench's --engine fmu), the workbench's run plans, its worker runs and hidden
#: scenarios.
ENTRY_MODULES = ("dablib_fmi.fmi.slave", "dablib_fmi.fmi.slave3", "dablib_fmi.fmi.plant",
                 "dablib_fmi.fmi.host", "dablib_fmi.workbench.plans", "dablib_fmi.workbench.runs",
                 "dablib_fmi.workbench.hidden")


def _loaded_by(modules: tuple[str, ...], pkg_parent: Path = ROOT, name: str = "dablib_fmi"
               ) -> set[str]:
    """The package files (relative to the package) that importing ``modules`` really loads,
    in a fresh interpreter: an import closure measured, not read from the sources."""
    code = ("import sys, importlib, os; mods = sys.argv[1:]\n"
            "for m in mods: importlib.import_module(m)\n"
            f"pkg = os.path.dirname(sys.modules[{name!r}].__file__)\n"
            f"print('\\n'.join(sorted(os.path.relpath(m.__file__, pkg) for n, m in "
            f"list(sys.modules.items()) if (n == {name!r} or n.startswith({name!r} + '.')) "
            "and getattr(m, '__file__', None))))")
    proc = subprocess.run([sys.executable, "-c", code, *modules], cwd=pkg_parent,
                          capture_output=True, text=True,
                          env={**os.environ, "DABLIB_FMI_JIT": "0",
                               "PYTHONPATH": str(pkg_parent)})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return {line.replace(os.sep, "/") for line in proc.stdout.split()}


@pytest.mark.requires("pythonfmu", "pythonfmu3")  # the closures are measured by loading the slaves
def test_model_digest_covers_every_module_the_entry_points_load():
    """Every source that decides the numbers of a run (everything the entry modules import;
    fmi/logic.py, workbench/runs.py and parsers.py among them) is in the model digest."""
    loaded = _loaded_by(ENTRY_MODULES)
    assert {"fmi/logic.py", "workbench/runs.py", "parsers.py", "sim/engine.py",
            "model/kernel.py", "fmi/variables.py", "workbench/hidden.py"} <= loaded
    missing = loaded - set(digest.model_sources())
    assert not missing, f"sources that decide results but are not in the model digest: {missing}"


@pytest.mark.requires("pythonfmu", "pythonfmu3")  # the closures are measured by loading the slaves
def test_model_digest_changes_with_each_source_it_covers(tmp_path):
    """An edit of any module the entry points load changes the model digest (a mutant that
    leaves one out of the digest fails here); an edit of the CLI does not."""
    copy = tmp_path / "dablib_fmi"
    shutil.copytree(PKG, copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = digest.model_digest(copy)
    assert before == digest.model_digest()
    unchanged = []
    for rel in sorted(_loaded_by(ENTRY_MODULES)):
        path = copy / rel
        text = path.read_bytes()
        path.write_bytes(text + b"\n# edited\n")
        if digest.model_digest(copy) == before:
            unchanged.append(rel)
        path.write_bytes(text)
    assert not unchanged, f"editing these leaves the model digest unchanged: {unchanged}"
    (copy / "cli.py").write_bytes((copy / "cli.py").read_bytes() + b"\n# edited\n")
    assert digest.model_digest(copy) == before


@pytest.mark.requires("pythonfmu", "pythonfmu3")  # the closures are measured by loading the slaves
def test_fmu_bundle_is_what_the_slaves_load():
    """An FMU carries exactly what importing its slave modules loads (and every slave base
    that fmu_src/dablib_fmi_boot.py binds is one of them)."""
    boot = (ROOT / "fmu_src" / "dablib_fmi_boot.py").read_text()
    kinds = set(re.findall(r'\("(fmi\.[a-z0-9_]+)", "[A-Za-z0-9]+"\)', boot))
    assert kinds == {"fmi.slave", "fmi.slave3", "fmi.plant"}
    assert {k.replace(".", "/") + ".py" for k in kinds} == set(digest.FMU_ROOTS)
    loaded = _loaded_by(tuple(f"dablib_fmi.{k}" for k in sorted(kinds)))
    assert loaded <= set(BUNDLE)
    assert not any(r.startswith("workbench/") or r in ("cli.py", "fmi/build.py") for r in BUNDLE)
    assert set(BUNDLE) <= set(digest.model_sources())


def test_compiled_code_lives_in_the_model_package():
    """Only modules of dablib_fmi.model use ``njit`` (the numba cache key covers the model
    package's import closure), and that closure is inside every FMU's bundle."""
    users = sorted(p.relative_to(PKG).as_posix() for p in PKG.rglob("*.py")
                   if re.search(r"import[^\n]*\bnjit\b", p.read_text()))
    assert users and all(u.startswith("model/") for u in users), users
    kernel = digest.import_closure(digest.KERNEL_ROOTS, packages=False)
    assert {"model/kernel.py", "model/fdlibm.py", "parsers.py"} <= set(kernel)
    assert set(kernel) <= set(BUNDLE)


def _cache_folder_of(pkg_parent: Path) -> str:
    code = "import dablib_fmi.model._jit as j; print(j.cache_folder())"
    proc = subprocess.run([sys.executable, "-c", code], cwd=pkg_parent, capture_output=True,
                          text=True, env={**os.environ, "PYTHONPATH": str(pkg_parent),
                                          "NUMBA_CACHE_DIR": str(pkg_parent / "cache")})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return os.path.basename(proc.stdout.strip())


@pytest.mark.parametrize("rel, changes", [("model/valve.py", True), ("parsers.py", True),
                                          ("sim/engine.py", False), ("cli.py", False)])
def test_numba_cache_key_follows_the_kernel_closure(tmp_path, rel, changes):
    """The numba cache folder is named after the kernel's import closure: a change there
    (a component, the parsers FaultSchedule uses) compiles afresh; one outside does not."""
    pytest.importorskip("numba")
    a, b = tmp_path / "a", tmp_path / "b"
    for d in (a, b):
        shutil.copytree(PKG, d / "dablib_fmi", ignore=shutil.ignore_patterns("__pycache__"))
    path = b / "dablib_fmi" / rel
    path.write_bytes(path.read_bytes() + b"\n# edited\n")
    key_a, key_b = _cache_folder_of(a), _cache_folder_of(b)
    assert len(key_a) == 20
    assert (key_a != key_b) is changes


# ---- "never": one meaning, four encodings, converted in model/faults.py ----
def test_never_encodings():
    import json
    import math

    from dablib_fmi.fmi.ssp_faults import fgen_parameters
    from dablib_fmi.fmi.variables import FMUS
    from dablib_fmi.model import faults

    assert faults.NEVER == math.inf and faults.NEVER_KERNEL == 1e26  # blocks.md §11
    s = faults.FaultSchedule(13, 0.5, 10.0)  # end left out = never
    assert s.end == math.inf
    assert s.params()[2] == 1e26  # the mask's To for inf (blocks.md §11, examples.md)
    assert faults.FaultSchedule(13, 0.5, 10.0, 1e30).params()[2] == 1e26
    assert faults.FaultSchedule(13, 0.5, 10.0, 40.0).params()[2] == 40.0
    rec = s.record()
    assert rec["end"] is None and json.dumps(rec["end"]) == "null"
    assert faults.FaultSchedule.from_record(json.loads(json.dumps(rec))) == s
    # interface.md §2: fault_end's default 1e30 (never) in every FMU that has it
    ends = [v for spec in FMUS.values() for v in spec.variables if v.name == "fault_end"]
    assert len(ends) >= 3 and all(v.start == 1e30 for v in ends)
    assert fgen_parameters("f7", "abrupt-medium")["fault_end"] == 1e30


# ---- ProcAct's discarded faults: one tuple, and the kernel agrees with it ----
def _procact_rows(i: int | None) -> np.ndarray:
    from dablib_fmi.sim.engine import Engine

    eng = Engine("ProcAct", sources="held")
    f = np.zeros(19)
    if i is not None:
        f[i - 1] = 0.5 if i not in (12, 14, 19) else -0.5
    eng.set_inputs(CV=0.5, P1=3.5e6, P2=2.6e6, T1=20.0, Pz=600000.0, f=f)
    rows = eng.run(10.0, 0.5)
    eng.set_inputs(CV=0.7)
    return np.vstack([rows, eng.run(20.0, 0.5)])


def test_procact_discards_exactly_its_faults():
    """f7, f16, f17, f18, f19 in ProcAct's fault vector change nothing (blocks.md §15.1);
    f5 (external leakage) and f13 (rod sensor), which it takes, do."""
    from dablib_fmi.fmi.ssp import FAULT_CONNECTIONS
    from dablib_fmi.model.faults import PROCACT_DISCARDS, PROCACT_FAULTS, FaultSchedule
    from dablib_fmi.sim.engine import Engine

    assert PROCACT_DISCARDS == (7, 16, 17, 18, 19)
    assert PROCACT_FAULTS == (1, 2, 3, 4, 5, 6, 8, 9, 10, 11, 12, 13, 14, 15)
    base = _procact_rows(None)
    for i in PROCACT_DISCARDS:
        assert np.array_equal(_procact_rows(i), base, equal_nan=True), f"f{i}"
    for i in (5, 13):
        assert not np.array_equal(_procact_rows(i), base, equal_nan=True), f"f{i}"
    wired = sorted(int(a[2:-1]) for _, a, b, _ in FAULT_CONNECTIONS if b == "ProcAct")
    assert tuple(wired) == PROCACT_FAULTS
    for i in PROCACT_DISCARDS:
        with pytest.raises(ValueError, match=rf"^fault f{i} is not modelled by ProcAct .*"
                                             r"ProcAct accepts faults 1-6 and 8-15$"):
            Engine("ProcAct", schedule=FaultSchedule(i, 0.5, 1.0))


# ---- Act's air supply: no Pz input (blocks.md §9.1, §10), as the ACT FMU ----
def test_act_and_extact_have_no_pz_input():
    from dablib_fmi import Inputs, act, extact, procact
    from dablib_fmi.fmi.variables import FMUS
    from dablib_fmi.sim.engine import Engine

    assert not any(v.name == "Pz" for v in FMUS["ACT"].variables + FMUS["ExtAct"].variables)
    assert any(v.name == "Pz" and v.causality == "input" for v in FMUS["ProcAct"].variables)
    low = Inputs(t=[0.0], CV=0.5, Pz=500000.0)
    for fn in (act, extact):
        with pytest.raises(ValueError, match=r"input Pz = 500000.0 Pa: (Act|ExtAct) has no Pz "
                                             r"input, its air supply is the constant 600000 Pa"):
            fn(low, 5.0)
    with pytest.raises(ValueError, match="Act has no Pz input"):
        Engine("Act", sources="held").set_inputs(Pz=500000.0)
    # the constant itself is accepted, and ProcAct takes any Pz: 500 kPa in, Pz' = 0.5
    Engine("Act", sources="held").set_inputs(Pz=600000.0)
    assert procact(low, 5.0)["Pz_meas"][-1] == 0.5


# ---- the Step I zone: PICalc's table is DGen's scenario table ----
def test_benchmark_zone_is_the_scenario_table():
    from dablib_fmi.sim.scenarios import MODES, scenario, valid_modes
    from dablib_fmi.workbench.picalc import benchmark_zone

    n = 0
    for fault in range(1, 20):
        for mode in MODES:
            if mode in valid_modes(fault):
                assert benchmark_zone("I", fault, mode) == (300.0, scenario(fault, mode).horizon)
                n += 1
            else:
                allowed = ", ".join(map(repr, valid_modes(fault)))
                with pytest.raises(ValueError, match=f"allowed: {allowed}$"):
                    benchmark_zone("I", fault, mode)
    assert n == 44
    with pytest.raises(ValueError, match="mode='incipient' is not a Step I scenario for f15; "
                                         "allowed: 'abrupt-large'$"):
        benchmark_zone("I", 15, "incipient")
