"""FMUs that travel (issue 11, interface.md §2.1): an FMU carries its model sources and runs
where only CPython with numpy (and numba) is installed.

The FMUs come from the session fixture ``fmus`` (tests/conftest.py).  The FMU runs here are
subprocesses driven by :data:`HOST_SCRIPT`, which needs nothing but fmpy and numpy, so the same
script runs in this test environment and in a fresh venv without dablib-fmi.  References are
the core's outputs computed in this process; outputs are compared bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import installed_versions, make_venv, native_host, require, uv_binary

require("fmpy")
require("pythonfmu")

from test_fmu import PARAMS, Runner, _bits, _inputs, _outs, _reference  # noqa: E402

from dablib_fmi import dgen  # noqa: E402
from dablib_fmi.fmi.host import FmuError  # noqa: E402
from dablib_fmi.sim.engine import DEFAULT_SEEDS  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
#: The kernel cache of this machine: tests that move XDG_CACHE_HOME keep it (no recompiles).
_NUMBA_CACHE = os.environ.get("NUMBA_CACHE_DIR") or str(Path(
    os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dablib-fmi" / "numba")

#: Runs one FMU with fmpy's FMI 2.0 API: ``python HOST_SCRIPT FMU SPEC.json OUT.json``.
#: SPEC: params {name: value}, inputs [per step {name: value}], dt [s], steps (without
#: inputs), unzipdir (default: a new temporary folder), preimport (import an installed
#: dablib_fmi first).  OUT: rows (outputs after init and after each step, as IEEE
#: bit patterns), log, the times of instantiate / initialisation / first step [s], modules.
HOST_SCRIPT = r'''
import json, struct, sys, time
t_start = time.perf_counter()
spec = json.load(open(sys.argv[2], encoding="utf-8"))
pre = None
if spec.get("preimport"):
    import dablib_fmi
    from dablib_fmi.sim.engine import DEFAULT_SEEDS
    pre = {"file": dablib_fmi.__file__, "version": dablib_fmi.__version__,
           "seeds": DEFAULT_SEEDS}
from fmpy import extract, read_model_description
from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE, free)
path = sys.argv[1]
md = read_model_description(path)
vr = {v.name: v.valueReference for v in md.modelVariables}
types = {v.name: v.type for v in md.modelVariables}
outs = [v.name for v in md.modelVariables if v.causality == "output"]
log = []
def logger(env, name, status, category, message):
    log.append([status, message.decode("utf-8", "replace")])
cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
unzipdir = extract(path, spec["unzipdir"]) if spec.get("unzipdir") else extract(path)
fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir,
                modelIdentifier=md.coSimulation.modelIdentifier, instanceName="colleague")
def put(values):
    for name, value in values.items():
        if name == "f":
            fmu.setReal([vr[f"f[{i}]"] for i in range(1, 20)], value)
        elif types[name] == "Real":
            fmu.setReal([vr[name]], [value])
        elif types[name] == "Integer":
            fmu.setInteger([vr[name]], [value])
        else:
            fmu.setBoolean([vr[name]], [value])
def row():
    return [struct.unpack("<q", struct.pack("<d", x))[0]
            for x in fmu.getReal([vr[o] for o in outs])]
result = {"pre": pre, "log": log, "rows": []}
try:
    t0 = time.perf_counter()
    fmu.instantiate(callbacks=cb)
    t1 = time.perf_counter()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    put(spec["params"])
    if spec["inputs"]:
        put(spec["inputs"][0])
    fmu.exitInitializationMode()
    t2 = time.perf_counter()
    result["rows"].append(row())
    n = spec.get("steps", len(spec["inputs"]))
    for i in range(n):
        if spec["inputs"]:
            put(spec["inputs"][i])
        fmu.doStep(i * spec["dt"], spec["dt"])
        if i == 0:
            t3 = time.perf_counter()
        result["rows"].append(row())
    result["times"] = {"process_to_instantiate": t0 - t_start, "instantiate": t1 - t0,
                       "initialise": t2 - t1, "first_step": t3 - t2}
    fmu.terminate()
    fmu.freeInstance()
except Exception as exc:
    result["error"] = f"{type(exc).__name__}: {exc}"
result["modules"] = sorted(m for m in sys.modules if "dablib" in m)
json.dump(result, open(sys.argv[3], "w", encoding="utf-8"))
'''


def _host(python: str, fmu: Path, spec: dict, work: Path, env: dict | None = None,
          timeout: float = 900, host_script: str = HOST_SCRIPT) -> dict:
    """Run :data:`HOST_SCRIPT` (or ``host_script``, e.g. the FMI 3.0 one of
    test_fmi3_portable) with ``python`` on ``fmu``; returns its result."""
    work.mkdir(parents=True, exist_ok=True)
    script, spec_file, out = work / "host.py", work / "spec.json", work / "out.json"
    script.write_text(host_script, encoding="utf-8")
    spec_file.write_text(json.dumps(spec), encoding="utf-8")
    proc = subprocess.run([python, str(script), str(fmu), str(spec_file), str(out)], cwd=work,
                          env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    res = json.loads(out.read_text(encoding="utf-8"))
    res["stdout"], res["stderr"] = proc.stdout, proc.stderr
    return res


def _floats(rows: list[list[int]]) -> np.ndarray:
    return np.array(rows, dtype=np.int64).view(np.float64)


def _act_spec(t_stop: int, **extra) -> dict:
    """ACT with the PARAMS fault and the time-varying inputs of test_fmu, 1 s steps."""
    return {"params": dict(PARAMS), "dt": 1.0,
            "inputs": [_inputs(float(i), "Act") for i in range(t_stop)], **extra}


def _act_reference(t_stop: int) -> np.ndarray:
    return _reference("Act", PARAMS, 1.0, float(t_stop), _outs("ACT"), True)


def _dgen_reference(t_stop: int) -> np.ndarray:
    data = dgen(13, "incipient", t_stop).data
    return np.column_stack([data[c] for c in data.dtype.names if c != "t"])


def _env(**extra: str) -> dict:
    """This environment without PYTHON* variables, plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env.update(extra)
    return env


def _digest(folder: Path) -> str:
    """interface.md §2.1's model digest, written out: SHA-256 over path NUL bytes, sorted."""
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*.py"), key=lambda p: p.relative_to(folder).as_posix()):
        h.update(path.relative_to(folder).as_posix().encode() + b"\0" + path.read_bytes())
    return h.hexdigest()[:20]


# ---- what the FMU carries ----
def test_fmu_carries_its_model_sources(fmus, tmp_path):
    with zipfile.ZipFile(fmus["ACT"]) as zf:
        zf.extractall(tmp_path)
    res = tmp_path / "resources"
    info = json.loads((res / "dablib_fmi_build.json").read_text())
    bundle = res / f"_dablib_fmi_{info['digest']}"
    assert _digest(bundle) == info["digest"]
    rel = {p.relative_to(bundle).as_posix() for p in bundle.rglob("*.py")}
    assert {"model/kernel.py", "sim/engine.py", "fmi/slave.py", "__init__.py"} <= rel
    assert not any(r.startswith(("workbench/", "cli")) or r == "fmi/build.py" for r in rel)
    for r in rel:  # the bundled sources are the package's, byte for byte
        assert (bundle / r).read_bytes() == (ROOT / "dablib_fmi" / r).read_bytes()
    reqs = (res / "requirements.txt").read_text().split()
    assert [r.split(">=")[0] for r in reqs] == ["numpy", "numba"]
    doc = (tmp_path / "documentation" / "index.html").read_text()
    assert "numpy" in doc and "numba" in doc and "python3 -m pip install numpy numba" in doc
    assert (res / "dablib_fmi_boot.py").is_file()


# ---- an installed dablib-fmi of another version in the same process ----
def _other_version_site(tmp_path: Path) -> Path:
    """A folder with dablib_fmi 9.9.9: this package with another version and a changed seed."""
    site = tmp_path / "site"
    shutil.copytree(ROOT / "dablib_fmi", site / "dablib_fmi",
                    ignore=shutil.ignore_patterns("__pycache__"))
    ver = site / "dablib_fmi" / "version.py"
    assert '__version__ = "0.1.0"' in ver.read_text()
    ver.write_text(ver.read_text().replace('__version__ = "0.1.0"', '__version__ = "9.9.9"'))
    eng = site / "dablib_fmi" / "sim" / "engine.py"
    text = eng.read_text()
    first = str(DEFAULT_SEEDS[next(iter(DEFAULT_SEEDS))])
    assert f": {first}," in text
    eng.write_text(text.replace(f": {first},", f": {int(first) + 1},", 1))
    return site


def test_installed_other_version_does_not_mix(fmus, tmp_path):
    site = _other_version_site(tmp_path)
    got = _host(sys.executable, fmus["ACT"], _act_spec(6, preimport=True), tmp_path / "run",
                _env(PYTHONPATH=str(site)))
    assert "error" not in got, got
    assert got["pre"]["version"] == "9.9.9"  # the other version was imported first
    assert got["pre"]["file"].startswith(str(site))
    assert got["pre"]["seeds"] != {k: v for k, v in DEFAULT_SEEDS.items()}
    assert _bits(_floats(got["rows"])) == _bits(_act_reference(6))  # the FMU's own model
    assert any(m.startswith("_dablib_fmi_") for m in got["modules"])
    # the changed seeds would change the noise: a mixed run could not have matched
    alt = dict(PARAMS, seed_CV=got["pre"]["seeds"]["CV"])
    other = _reference("Act", alt, 1.0, 6.0, _outs("ACT"), True)
    assert _bits(other) != _bits(_act_reference(6))


def _damaged_copy(src: Path, dst: Path) -> Path:
    """``src`` with the build information naming other sources (as an older build would)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "resources/dablib_fmi_build.json":
                data = json.dumps(dict(json.loads(data), version="0.0.1",
                                       digest="0123456789abcdef0123")).encode()
            zout.writestr(item, data)
    return dst


def _damaged_first_then_good(fmu: Path, tmp_path: Path, start: dict) -> np.ndarray:
    """In one fmpy process: simulate a damaged copy of ``fmu`` (must be refused, naming its
    missing sources), then ``fmu`` itself with ``start`` for 3 s of 1 s steps; its F."""
    bad = _damaged_copy(fmu, tmp_path / f"old {fmu.name}")
    code = f"""
import json, struct, sys
from fmpy import simulate_fmu
try:
    simulate_fmu({str(bad)!r}, stop_time=2.0, output_interval=1.0)
    print("BAD RAN")
except Exception as exc:
    print("BAD REFUSED", exc)
res = simulate_fmu({str(fmu)!r}, stop_time=3.0, output_interval=1.0, start_values={start!r})
print(json.dumps([struct.unpack("<q", struct.pack("<d", float(x)))[0] for x in res["F"]]))
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=tmp_path, env=_env(), timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    lines = proc.stdout.splitlines()
    assert any(x.startswith("BAD REFUSED") for x in lines) and "BAD RAN" not in lines, lines
    assert "carries no model sources resources/_dablib_fmi_0123456789abcdef0123/" in proc.stdout
    return _floats([json.loads(lines[-1])])[0]


def test_builds_of_one_fmu_in_one_process_each_run_their_own(fmus, tmp_path):
    """pythonfmu imports a slave module once per process: a second FMU file with the same
    model identifier must still get its own model (here: a damaged one first, refused; then
    the good one runs, bit for bit)."""
    got = _damaged_first_then_good(fmus["ACT"], tmp_path, {
        "fault": 13, "fault_start": 1.5, "fault_strength": 0.3, "fault_development_time": 4.0,
        "fault_direction": -1})
    # the core's Act at the FMU's input start values, with the same fault
    from fmpy import read_model_description

    from dablib_fmi.model import kernel as K
    from dablib_fmi.model.faults import FaultSchedule
    from dablib_fmi.sim.engine import Engine

    start = {v.name: float(v.start) for v in read_model_description(str(fmus["ACT"])).modelVariables
             if v.name in ("CV", "P1", "P2", "T1")}
    eng = Engine("Act", noise=True, schedule=FaultSchedule(13, 0.3, 1.5, development_time=4.0,
                                                            direction=-1))
    eng.set_inputs(f=[0.0] * 19, **start)
    want = [eng.outputs()[K.OUT_NAMES.index("F")]]
    for _ in range(3):
        eng.do_step(400)
        want.append(eng.outputs()[K.OUT_NAMES.index("F")])
    assert _bits(got) == _bits(want)


# ---- the copy in the user cache ----
def test_concurrent_first_uses_copy_once(fmus, tmp_path):
    with zipfile.ZipFile(fmus["DGen"]) as zf:
        zf.extractall(tmp_path / "fmu")
    res = tmp_path / "fmu" / "resources"
    digest = json.loads((res / "dablib_fmi_build.json").read_text())["digest"]
    code = ("import sys, time; sys.path.insert(0, sys.argv[1]); import dablib_fmi_boot as b; "
            "time.sleep(max(0.0, float(sys.argv[3]) - time.time())); "
            f"print(b._materialize(sys.argv[2], {digest!r}))")
    cache = tmp_path / "xdg"
    start = f"{time.time() + 2.0}"
    procs = [subprocess.Popen([sys.executable, "-c", code, str(res),
                               str(res / f"_dablib_fmi_{digest}"), start],
                              env=_env(XDG_CACHE_HOME=str(cache)), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(6)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0] * 6, outs
    models = cache / "dablib-fmi" / "models"
    target = models / digest / f"_dablib_fmi_{digest}"
    assert {o.strip() for o, _ in outs} == {str(target)}
    assert sorted(p.name for p in models.iterdir()) == [digest, f"{digest}.lock"]
    assert (models / digest / "COMPLETE").read_text().strip() == digest
    assert _digest(target) == digest


def test_second_unpack_imports_from_the_cache_copy(fmus, tmp_path):
    spec = {"params": {"fault": 13, "mode": 4}, "dt": 1.0, "inputs": [], "steps": 3}
    env = _env(XDG_CACHE_HOME=str(tmp_path / "xdg"), NUMBA_CACHE_DIR=_NUMBA_CACHE)
    for k in range(2):  # fmpy extracts into a new temporary folder each time
        got = _host(sys.executable, fmus["DGen"], spec, tmp_path / f"run{k}", env)
        assert "error" not in got, got
        assert _bits(_floats(got["rows"])) == _bits(_dgen_reference(3))
    copies = list((tmp_path / "xdg" / "dablib-fmi" / "models").glob("*/_dablib_fmi_*"))
    assert len(copies) == 1 and (copies[0] / "model" / "__pycache__").is_dir()


# ---- a host without numba, without numpy ----
_BLOCK_IMPORT = '''
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, _Block())
'''


def _blocker(folder: Path, *names: str) -> Path:
    """A folder whose sitecustomize.py makes ``names`` unimportable."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "sitecustomize.py").write_text(_BLOCK_IMPORT.format(BLOCKED=set(names)))
    return folder


def test_without_numba_runs_interpreted_with_a_warning(fmus, tmp_path):
    block = _blocker(tmp_path / "block", "numba", "llvmlite")
    got = _host(sys.executable, fmus["ACT"], _act_spec(2), tmp_path / "run",
                _env(PYTHONPATH=str(block), XDG_CACHE_HOME=str(tmp_path / "xdg")))
    assert "error" not in got, got
    assert _bits(_floats(got["rows"])) == _bits(_act_reference(2))  # the same bits, slowly
    warnings = [m for s, m in got["log"] if s == 1]
    assert len(warnings) == 1, got["log"]
    assert "numba is not available (ModuleNotFoundError: No module named 'numba')" in warnings[0]
    assert "about 400 times slower" in warnings[0]
    assert "python3 -m pip install numba" in warnings[0]


def test_without_numpy_one_clear_error(fmus, tmp_path):
    """A native host whose Python has no numpy: one fmi2Error line, no traceback."""
    host = native_host(tmp_path)
    with zipfile.ZipFile(fmus["ACT"]) as zf:
        zf.extractall(tmp_path / "act")
    block = _blocker(tmp_path / "block", "numpy")
    env = _env(PYTHONPATH=str(block), XDG_CACHE_HOME=str(tmp_path / "xdg"),
               NUMBA_CACHE_DIR=_NUMBA_CACHE)
    proc = subprocess.run([str(host), str(tmp_path / "act"), "ACT", "2", "0"], env=env,
                          capture_output=True, text=True, timeout=300)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 13, text  # 10 + fmi2Error, at the first call
    lines = [x for x in text.splitlines() if "numpy" in x]
    assert len(lines) == 1, text
    assert "the Python package numpy is missing" in lines[0]
    assert "python3 -m pip install numpy" in lines[0]
    assert "Traceback" not in text


# ---- fmi2DeSerializeFMUstate ----
def _blob(fmus, name: str) -> bytes:
    r = Runner(fmus[name], dict(PARAMS))
    r.step(0.0, 1.0)
    state = r.fmu.getFMUstate()
    blob = bytes(r.fmu.serializeFMUstate(state))
    r.fmu.freeFMUstate(state)
    r.close()
    return blob


@pytest.mark.parametrize("case,message", [
    ("garbage", "not a serialised FMU state (64 bytes of garbage)"),
    ("truncated", "not a serialised FMU state"),
    ("ACT into ExtAct", "a state of model 'ACT', this FMU has model 'ExtAct' (another FMU's"),
    ("other GUID", "a state of guid '{00000000-0000-0000-0000-000000000000}'"),
    ("other version", "a state of version '0.0.1', this FMU has version"),
    ("other tag", "format tag 'something else'"),
    ("shape", "engine state array 0 (xc): 5 values, expected a list of 6"),
])
def test_deserialize_refuses_states_of_others(fmus, case, message):
    target = "ExtAct" if case == "ACT into ExtAct" else "ACT"
    blob = _blob(fmus, "ACT")
    doc = json.loads(blob)
    assert doc["format"] == "dablib-fmi FMU state 1" and doc["model"] == "ACT"
    if case == "garbage":
        data = bytes(range(64))
    elif case == "truncated":
        data = blob[: len(blob) // 2]
    elif case == "ACT into ExtAct":
        data = blob
    else:
        if case == "other GUID":
            doc["guid"] = "{00000000-0000-0000-0000-000000000000}"
        elif case == "other version":
            doc["version"] = "0.0.1"
        elif case == "other tag":
            doc["format"] = "something else"
        else:
            doc["state"]["engine"][0] = doc["state"]["engine"][0][:-1]
        data = json.dumps(doc).encode()
    r = Runner(fmus[target], dict(PARAMS))
    r.step(0.0, 1.0)
    before = r.get()
    with pytest.raises(FmuError, match="status 3") as info:
        r.session.call("deserialize", r.fmu.deSerializeFMUstate, data)
    assert f"fmi2DeSerializeFMUstate refused: {message}" in str(info.value)
    assert r.get() == before  # the instance is unchanged and goes on
    r.step(1.0, 1.0)
    r.close()


def test_deserialized_own_state_still_restores(fmus):
    blob = _blob(fmus, "ACT")
    r = Runner(fmus["ACT"], dict(PARAMS))
    for k in range(3):
        r.set(_inputs(float(k), "Act"))
        r.step(float(k), 1.0)
    r.fmu.setFMUstate(r.fmu.deSerializeFMUstate(blob))
    r.set(_inputs(1.0, "Act"))
    r.step(1.0, 1.0)
    got = r.get()
    r.close()
    ref = Runner(fmus["ACT"], dict(PARAMS))
    ref.step(0.0, 1.0)
    ref.set(_inputs(1.0, "Act"))
    ref.step(1.0, 1.0)
    assert _bits(got) == _bits(ref.get())
    ref.close()


# ---- fresh virtual environments: conftest.make_venv; the colleague's venv is conftest's
# session fixture colleague_python (one per test run, shared with test_fmi3_portable) ----
#: the former names, for modules that import them from here
_make_venv, _versions = make_venv, installed_versions


# ---- item 7: `dablib-fmi build` from a wheel ----
@pytest.mark.slow
@pytest.mark.integration
def test_build_from_a_wheel_outside_the_checkout(fmus, tmp_path):
    """The wheel built from the sources (a PEP 517 build in an isolated environment with the
    backend pyproject.toml declares: ``uv build --wheel``, which takes setuptools from uv's
    cache, where uv is installed, else ``pip wheel``) carries the FMU sources; installed with
    pip into a fresh venv, its ``dablib-fmi build`` run outside the checkout finds them in
    site-packages and gives FMUs with the checkout's bundle digest.  Only the Linux shims are
    compiled here (``CC_WIN64`` names no compiler): the Windows shims from the same sources
    are test_native_layer's test_build_carries_windows_binaries_when_mingw_is_there."""
    src = tmp_path / "src"  # a copy: setuptools writes build/ into the source tree
    for part in ("dablib_fmi", "fmu_src"):
        shutil.copytree(ROOT / part, src / part, ignore=shutil.ignore_patterns("__pycache__"))
    for part in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / part, src / part)
    wheels = tmp_path / "wheels"
    uv = uv_binary()
    frontend = ([uv, "build", "-q", "--wheel", "--out-dir", str(wheels), str(src)] if uv else
                [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels),
                 str(src)])
    proc = subprocess.run(frontend, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (wheel,) = wheels.glob("dablib_fmi-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    assert {"dablib_fmi_fmu_src/dablib_fmi_shim.c", "dablib_fmi_fmu_src/dablib_fmi_boot.py",
            "dablib_fmi_fmu_src/dablib_fmi_act_slave.py",
            "dablib_fmi_fmu_src/dablib_fmi_shim_common.h",  # both shims include it
            "dablib_fmi_fmu_src/dablib_fmi_shim_posix.h",  # and it one of its platform parts
            "dablib_fmi_fmu_src/dablib_fmi_shim_win32.h",
            "dablib_fmi_fmu_src/dablib_fmi_shim3.c",
            "dablib_fmi_fmu_src/fmi3/dablib_fmi_act_slave3.py"} <= names
    # the dependencies from make_venv (uv's cache where uv is installed), our wheel with pip,
    # as a user installs it
    py = make_venv(tmp_path / "venv", *installed_versions("numpy", "numba", "pythonfmu", "fmpy"),
                   pip=True)
    proc = subprocess.run([str(py), "-m", "pip", "install", "-q", "--no-deps", str(wheel)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = tmp_path / "elsewhere"
    out.mkdir()
    proc = subprocess.run([str(tmp_path / "venv" / "bin" / "dablib-fmi"), "build", "--out",
                           str(out / "dist")], capture_output=True, text=True,
                          timeout=900, cwd=out, env=_env(CC_WIN64=str(tmp_path / "no-mingw")))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    unpacked = tmp_path / "unpacked"
    with zipfile.ZipFile(out / "dist" / "ACT.fmu") as zf:
        info = json.loads(zf.read("resources/dablib_fmi_build.json"))
        zf.extractall(unpacked)
    bundle = unpacked / "resources" / f"_dablib_fmi_{info['digest']}"
    assert (bundle / "model" / "kernel.py").is_file()
    assert _digest(bundle) == info["digest"]
    # the wheel's sources are the checkout's: the same digest as the session's FMUs
    with zipfile.ZipFile(fmus["ACT"]) as zf:
        assert json.loads(zf.read("resources/dablib_fmi_build.json"))["digest"] == info["digest"]
    where = subprocess.run([str(py), "-c", "import dablib_fmi.fmi.build as b; print(b.FMU_SRC)"],
                           capture_output=True, text=True, cwd=out, env=_env()).stdout.strip()
    assert "site-packages" in where and where.endswith("dablib_fmi_fmu_src")


# ---- item 9: what a colleague does ----
_ODD = "Kollege Messungen ä %20"  # a space, a '%' and an 'ä'


def _core_act_default_F(fmu: Path, n: int) -> list[float]:
    """F [t/h] of the core's Act (noise on, no fault) held at ACT.fmu's input start values."""
    from fmpy import read_model_description

    from dablib_fmi.model import kernel as K
    from dablib_fmi.sim.engine import Engine

    start = {v.name: float(v.start) for v in read_model_description(str(fmu)).modelVariables
             if v.name in ("CV", "P1", "P2", "T1")}
    eng = Engine("Act", noise=True)
    eng.set_inputs(f=[0.0] * 19, **start)
    out = []
    for _ in range(n):
        eng.do_step(400)
        out.append(float(eng.outputs()[K.OUT_NAMES.index("F")]))
    return out


def _colleague_cases() -> tuple[dict, dict]:
    """The colleague's runs, 20 s of 1 s steps: the core's references and the host specs of
    ACT (PARAMS, time-varying inputs) and DGen (f13 incipient)."""
    refs = {"ACT": _act_reference(20), "DGen": _dgen_reference(20)}
    specs = {"ACT": _act_spec(20), "DGen": {"params": {"fault": 13, "mode": 4}, "dt": 1.0,
                                            "inputs": [], "steps": 20}}
    return refs, specs


@pytest.mark.slow
@pytest.mark.integration
def test_a_colleague_runs_the_fmus(fmus, tmp_path, colleague_python, cold_start):
    """A colleague with a fresh venv (numpy, numba, fmpy; no dablib-fmi, no checkout) runs
    ACT.fmu and DGen.fmu copied into a folder with a space, '%' and 'ä', with fmpy and with
    the native host, under ``env -i`` (PATH and HOME only): the core's numbers bit for bit.

    The colleague's first run, from an empty HOME, is the session's cold start (conftest
    ``cold_start``: the strict native host with this venv's python first on PATH, FMUs
    unpacked into such folders): its ACT compiled the kernel and saved it to numba's cache,
    the FMUs after it loaded it (asserted here).  The kernel cache it filled is copied into
    this test's new HOME (no model copy: the first fmpy run makes it from the FMU), so every
    fmpy run here loads every kernel from the cache and none compiles."""
    venv_bin = colleague_python.parent
    assert cold_start.python == colleague_python
    assert set(cold_start.env) == {"PATH", "HOME", "HOST_STRICT", "FMI2_HOST_LOGGING",
                                   "NUMBA_DEBUG_CACHE"}  # env -i: nothing else
    assert cold_start.env["PATH"] == f"{venv_bin}:/usr/bin:/bin"
    for name, run in cold_start.runs.items():
        assert run["returncode"] == 0, run
        if name == "ACT":  # cold: compiled and cached
            assert "data saved to" in run["stdout"], run
        else:
            assert "data loaded from" in run["stdout"] and "data saved to" not in run["stdout"]
        print(f"native host, cold start (conftest cold_start), {name} run: "
              f"{run['wall']:.3f} s for the whole process")
    folder = tmp_path / _ODD
    folder.mkdir()
    for name in ("ACT", "DGen"):
        shutil.copy(fmus[name], folder / f"{name}.fmu")
    home = tmp_path / "home"  # the colleague after the first run: the kernel cache is warm
    shutil.copytree(cold_start.numba_cache(), home / ".cache" / "dablib-fmi" / "numba")
    base = {"PATH": f"{venv_bin}:/usr/bin:/bin", "HOME": str(home)}  # env -i: nothing else
    probe = subprocess.run([str(colleague_python), "-c", "import dablib_fmi"], cwd=folder,
                           env=base, capture_output=True, text=True)
    assert "No module named 'dablib_fmi'" in probe.stderr  # no install, no checkout
    refs, specs = _colleague_cases()
    times = {}
    for name in ("ACT", "DGen"):
        for k in range(2):
            work = folder / f"run {name} {k}"
            spec = dict(specs[name], unzipdir=str(folder / f"{name} unpacked ä% {k}"))
            got = _host(str(colleague_python), folder / f"{name}.fmu", spec, work,
                        dict(base, NUMBA_DEBUG_CACHE="1"))
            assert "error" not in got, got
            assert _bits(_floats(got["rows"])) == _bits(refs[name]), name
            assert got["modules"] and all(m.startswith(("_dablib_fmi_", "dablib_fmi_"))
                                          for m in got["modules"])
            times[name, k] = got["times"]
            # every run loads every kernel from the cache the cold start filled
            assert "data loaded from" in got["stdout"]
            assert "data saved to" not in got["stdout"]
    for (name, k), t in times.items():
        total = t["instantiate"] + t["initialise"] + t["first_step"]
        print(f"fmpy {name} run {k + 1}: instantiate {t['instantiate']:.3f} s, initialise "
              f"{t['initialise']:.3f} s, first step {t['first_step']:.3f} s, total {total:.3f} s")
    # the native C host, with nothing but PATH and HOME set
    host = native_host(tmp_path)
    unpacked = folder / "ACT native ä %"
    with zipfile.ZipFile(folder / "ACT.fmu") as zf:
        zf.extractall(unpacked)
    from fmpy import read_model_description

    vr = {v.name: v.valueReference
          for v in read_model_description(str(folder / "ACT.fmu")).modelVariables}
    want = _core_act_default_F(folder / "ACT.fmu", 5)
    for k in range(2):
        t0 = time.perf_counter()
        proc = subprocess.run(["env", "-i", f"PATH={base['PATH']}", f"HOME={home}", str(host),
                               str(unpacked), "ACT", "5", str(vr["F"])], capture_output=True,
                              text=True, timeout=900)
        wall = time.perf_counter() - t0
        assert proc.returncode == 0, proc.stdout + proc.stderr
        got = [float(x.split()[1]) for x in proc.stdout.splitlines() if not x.startswith("log")]
        assert got == want
        print(f"native host run {k + 1}: {wall:.3f} s for the whole process (5 steps of 1 s)")
