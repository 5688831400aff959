"""The FMUs (ACT, ExtAct, ProcAct, DGen) driven through FMPy, against the core (interface.md §2).

The FMUs are built once per session into a temporary folder by ``build_fmu.py`` (in a
subprocess, like a user would).  Bit-exactness is checked on the IEEE bits of every output.
"""

from __future__ import annotations

import gc
import json
import math
import os
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import native_host, require

fmpy = require("fmpy")  # skips only if not installed; a failing import fails
require("pythonfmu")
pytestmark = pytest.mark.fmu

from fmpy import read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from dablib_fmi import dgen  # noqa: E402
from dablib_fmi.fmi.host import FmuError, FmuSession, run_dgen_fmu  # noqa: E402
from dablib_fmi.model import kernel as K  # noqa: E402
from dablib_fmi.model.faults import FaultSchedule  # noqa: E402
from dablib_fmi.sim.engine import Engine  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
FMPY_CLI = [str(BIN / "fmpy")]
OUT = {n: i for i, n in enumerate(K.OUT_NAMES)}

# interface.md §2, written out independently of dablib_fmi.fmi.variables.FMUS
_FAULT_PARAMS = {"fault": ("Integer", None), "fault_strength": ("Real", "1"),
                 "fault_start": ("Real", "s"), "fault_end": ("Real", "s"),
                 "fault_development_time": ("Real", "s"), "fault_direction": ("Integer", None),
                 "solver": ("Integer", None), "step_size": ("Real", "s")}
_IN = {"CV": "1", "P1": "Pa", "P2": "Pa", "T1": "degC", **{f"f[{i}]": "1" for i in range(1, 20)}}
_ACT_OUT = {"F": "t/h", "P1_meas": "1", "P2_meas": "1", "T1_meas": "1", "X_meas": "1",
            "F_meas": "1"}
_EXT_OUT = {"Pz_meas": "1", "CVI_meas": "1", "Ps_meas": "1"}


def _noise(channels):
    return {"noise_enabled": ("Boolean", None), "noise_seed": ("Integer", None),
            **{f"seed_{c}": ("Integer", None) for c in channels}}


INTERFACE = {
    "ACT": (_IN, _ACT_OUT, {**_FAULT_PARAMS, **_noise("CV P1 P2 T1 X F".split())}),
    "ExtAct": (_IN, {**_ACT_OUT, **_EXT_OUT},
               {**_FAULT_PARAMS, **_noise("CV P1 P2 T1 X F Pz CVI Ps".split())}),
    "ProcAct": ({**_IN, "Pz": "Pa"}, {"Fv": "t/h", "X_meas": "1", **_EXT_OUT}, _FAULT_PARAMS),
    "DGen": ({}, {n: "1" for n in "CV P1_meas P2_meas X_meas F_meas T1_meas f".split()},
             {"fault": ("Integer", None), "mode": ("Integer", None),
              "noise_seed": ("Integer", None), "solver": ("Integer", None),
              "step_size": ("Real", "s")}),
}
BLOCK = {"ACT": "Act", "ExtAct": "ExtAct", "ProcAct": "ProcAct"}


@pytest.fixture(scope="session")
def fmus(fmu_dist) -> dict[str, Path]:
    """The FMUs built once per session by build_fmu.py (conftest.py fmu_dist)."""
    return {n: fmu_dist / f"{n}.fmu" for n in INTERFACE}


def _bits(a) -> bytes:
    return np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes()


# ---- a held-input scenario: inputs change every communication step ----
def _inputs(t: float, block: str) -> dict:
    u = {"CV": 0.5 + 0.3 * math.sin(0.21 * t), "P1": 3.5e6 + 1.5e5 * math.sin(0.7 * t),
         "P2": 2.6e6 + 2e4 * math.cos(1.3 * t), "T1": 20.0 + 5.0 * math.sin(0.05 * t)}
    if block == "ProcAct":
        u["Pz"] = 6e5 - 5e4 * (t > 3.0)
    f = [0.0] * 19
    f[18] = 0.2 if t >= 2.0 else 0.0  # f19 from outside, on top of the scheduled fault
    f[3] = 0.1 if t >= 1.0 else 0.0  # f4
    u["f"] = f
    return u


PARAMS = {"fault": 13, "fault_strength": 0.3, "fault_start": 1.5,
          "fault_development_time": 4.0, "fault_direction": -1}


def _reference(block: str, params: dict, dt: float, t_stop: float, outs: list[str],
               noise: bool) -> np.ndarray:
    sched = FaultSchedule(params["fault"], params["fault_strength"], params["fault_start"],
                          development_time=params["fault_development_time"],
                          direction=params["fault_direction"])
    seeds = {k[5:]: v for k, v in params.items() if k.startswith("seed_")} or None
    eng = Engine(block, noise=noise, schedule=sched, seeds=seeds,
                 noise_seed=params.get("noise_seed", 0))
    n = round(dt / eng.step_size)
    rows = []
    for i in range(round(t_stop / dt)):
        u = _inputs(i * dt, block)
        eng.set_inputs(**u)
        if i == 0:
            rows.append([eng.outputs()[OUT[o]] for o in outs])
        eng.do_step(n)
        rows.append([eng.outputs()[OUT[o]] for o in outs])
    return np.array(rows)


class Runner:
    """One initialised instance: parameters set in initialisation mode, then steps."""

    def __init__(self, path: Path, params: dict, name: str = "instance") -> None:
        self.session = FmuSession(path, name)
        s = self.session.__enter__()
        self.fmu, self.vr = s.fmu, s.vr
        md = read_model_description(str(path))
        self.types = {v.name: v.type for v in md.modelVariables}
        self.outs = [v.name for v in md.modelVariables if v.causality == "output"]
        s.call("setup", self.fmu.setupExperiment, None, 0.0)
        s.call("enter", self.fmu.enterInitializationMode)
        self.set(params)
        s.call("exit", self.fmu.exitInitializationMode)

    def set(self, values: dict) -> None:
        for name, value in values.items():
            if name == "f":
                self.fmu.setReal([self.vr[f"f[{i}]"] for i in range(1, 20)], value)
                continue
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger,
                      "Boolean": self.fmu.setBoolean}[self.types[name]]
            self.session.call(f"set {name}", setter, [self.vr[name]], [value])

    def get(self) -> list[float]:
        return self.fmu.getReal([self.vr[o] for o in self.outs])

    def step(self, t: float, dt: float) -> None:
        self.session.call(f"doStep({t})", self.fmu.doStep, t, dt)

    def close(self) -> None:
        self.session.__exit__(None, None, None)


def _run_fmu(path: Path, block: str, params: dict, dt: float, t_stop: float) -> np.ndarray:
    r = Runner(path, {**params, **_inputs(0.0, block)})
    rows = [r.get()]
    for i in range(round(t_stop / dt)):
        t = i * dt
        r.set(_inputs(t, block))
        r.step(t, dt)
        rows.append(r.get())
    r.close()
    return np.array(rows)


def _outs(name: str) -> list[str]:
    return list(INTERFACE[name][1])


# ---- bit-exactness against the core ----
@pytest.mark.parametrize("name,dt,t_stop", [
    ("ACT", 1.0, 40.0), ("ACT", 0.0025, 3.0), ("ExtAct", 1.0, 30.0), ("ExtAct", 0.0025, 2.0),
    ("ProcAct", 1.0, 30.0), ("ProcAct", 0.0025, 2.0)])
def test_consistency_held_input_bit_exact(fmus, name, dt, t_stop):
    params = dict(PARAMS)
    noise = name != "ProcAct"
    if name == "ExtAct":
        params.update(noise_enabled=True, seed_Pz=12345, seed_X=-7)
    got = _run_fmu(fmus[name], BLOCK[name], params, dt, t_stop)
    ref = _reference(BLOCK[name], params, dt, t_stop, _outs(name), noise)
    assert got.shape == ref.shape
    assert _bits(got) == _bits(ref)
    if noise:  # the scenario exercises noise and the fault
        assert np.std(np.diff(got[:, _outs(name).index("P1_meas")])) > 0


@pytest.mark.parametrize("fault,mode,t_stop,solver,seed", [
    (13, "incipient", 30, "ode4", 0), (19, "abrupt-large", 905, "ode5", 7),
    (None, "abrupt-small", 5, "ode4", 0)])
def test_consistency_dgen_fmu_equals_core(fmus, fault, mode, t_stop, solver, seed):
    got = run_dgen_fmu(fault, mode, t_stop, solver, 0.0025, seed, fmu_path=fmus["DGen"])
    ref = dgen(fault, mode, t_stop, solver=solver, noise_seed=seed).data
    assert got.dtype == ref.dtype
    assert got.tobytes() == ref.tobytes()


def test_dgen_fmu_default_path_builds_from_installed_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("DABLIB_FMI_FMU_DIR", str(tmp_path))
    got = run_dgen_fmu(14, "abrupt-small", 3)
    assert got.tobytes() == dgen(14, "abrupt-small", 3).data.tobytes()
    assert list(tmp_path.glob("*/DGen.fmu"))


def test_simulate_fmu_twice_in_one_process(fmus):
    """FMPy deletes its extraction folder after simulate_fmu; a second run must still work."""
    from fmpy import simulate_fmu

    runs = [simulate_fmu(str(fmus["ExtAct"]), stop_time=5.0, output_interval=1.0,
                         start_values={"fault": 17, "fault_start": 1.0}) for _ in range(2)]
    assert runs[0].tobytes() == runs[1].tobytes()


def test_dgen_fmu_holds_outputs_between_seconds(fmus):
    """With 0.25 s steps the DGen outputs 1-6 are held at the last integer second, f is not."""
    ref = dgen(19, "abrupt-medium", 902).data
    r = Runner(fmus["DGen"], {"fault": 19, "mode": 2})
    held = _outs("DGen")[:-1]
    t = 0.0
    while t < 902.0:
        r.step(t, 0.25)
        t += 0.25
        y = dict(zip(r.outs, r.get()))
        row = ref[int(math.floor(t))]
        assert [y[n] for n in held] == [row[n] for n in held]
        assert y["f"] == FaultSchedule(19, 0.5, 900.0, direction=-1).value(t)
    r.close()


def test_dgen_fmu_refuses_invalid_pair(fmus):
    with pytest.raises(ValueError, match="allowed modes for f3: incipient"):
        run_dgen_fmu(3, "abrupt-small", 5, fmu_path=fmus["DGen"])
    with pytest.raises(FmuError, match="allowed modes for f3: incipient"):
        Runner(fmus["DGen"], {"fault": 3, "mode": 1})


# ---- model description ----
@pytest.mark.parametrize("name", list(INTERFACE))
def test_variables_units_causality(fmus, name):
    md = read_model_description(str(fmus[name]))
    ins, outs, params = INTERFACE[name]
    got = {v.name: v for v in md.modelVariables}
    want = {**{n: ("input", "Real", u) for n, u in ins.items()},
            **{n: ("output", "Real", u) for n, u in outs.items()},
            **{n: ("parameter", t, u) for n, (t, u) in params.items()}}
    assert set(got) == set(want)
    for n, (causality, typ, unit) in want.items():
        v = got[n]
        assert (v.causality, v.type, v.unit) == (causality, typ, unit), n
        assert v.description
        if causality != "output":
            assert v.start is not None, n
    units = {u.name for u in md.unitDefinitions}
    assert {v.unit for v in md.modelVariables if v.unit} <= units
    if name != "DGen":
        assert got["fault_end"].start == "1e+30"
        assert got["CV"].min == "0.0" and got["CV"].max == "1.0"
        assert got["fault_strength"].max == "1.0"
    if name in ("ACT", "ExtAct"):
        assert got["noise_enabled"].start == ("true" if name == "ACT" else "false")
        assert got["seed_CV"].start == "435435431"
    if name == "ExtAct":
        assert got["seed_Pz"].start == str(65487986798 % 2**32)
    assert got["solver"].start == "4" and got["step_size"].start == "0.0025"
    assert [u.variable.name for u in md.outputs] == list(outs)
    assert {u.variable.name for u in md.initialUnknowns} == set(outs)
    de = md.defaultExperiment
    assert (float(de.startTime), float(de.stopTime), float(de.stepSize)) == (0.0, 1500.0, 1.0)
    assert md.generationTool.startswith("dablib-fmi ") and "pythonfmu 0.7.0" in md.generationTool
    with zipfile.ZipFile(fmus[name]) as zf:
        doc = zf.read("documentation/index.html").decode()
        assert all(n in doc for n in want)
        info = json.loads(zf.read("resources/dablib_fmi_build.json"))
        assert info["model"] == name


@pytest.mark.parametrize("name", list(INTERFACE))
def test_fmpy_validate_clean(fmus, name):
    from fmpy.validation import validate_fmu

    assert validate_fmu(str(fmus[name])) == []
    proc = subprocess.run(FMPY_CLI + ["validate", str(fmus[name])], capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr


def test_guid_stable_for_identical_sources(fmus, tmp_path):
    from dablib_fmi.fmi.build import build_all

    (again,) = build_all(tmp_path, ("ACT",))
    assert read_model_description(str(again)).guid == read_model_description(
        str(fmus["ACT"])).guid


# ---- errors: fmi2Error with a clear message, the host survives ----
@pytest.mark.parametrize("name,params,message", [
    ("ACT", {"fault_strength": 2.0},
     "parameter fault_strength = 2.0 is outside its range 0.0..1.0"),
    ("ACT", {"fault": 25}, "parameter fault = 25 is outside its range 0..19"),
    ("ExtAct", {"fault_direction": 0}, "fault_direction must be +1 or -1"),
    ("ACT", {"step_size": -1.0},
     "parameter step_size = -1.0 is outside its range 1e-05..1.0"),
    ("ACT", {"solver": 3}, "solver = 3 is outside its range 4..5 (fixed-step solver: 4 = ode4"),
    ("ACT", {"fault_start": -5.0}, "fault_start = -5.0 is outside its range 0.0..inf"),
    ("ACT", {"noise_seed": -1}, "noise_seed = -1 is outside its range 0..2147483647"),
    ("ExtAct", {"noise_seed": -7}, "noise_seed = -7 is outside its range 0..2147483647"),
    ("ProcAct", {"fault": 19}, "fault f19 is not modelled by ProcAct"),
    ("DGen", {"fault": 4, "mode": 2}, "allowed modes for f4: incipient"),
    ("DGen", {"mode": 7}, "mode = 7 is outside its range 1..4 (failure mode: 1 abrupt-small"),
    ("DGen", {"step_size": 0.003}, "not an integer multiple of step_size"),
])
def test_bad_parameters_give_fmi2error(fmus, name, params, message):
    with pytest.raises(FmuError) as err:
        Runner(fmus[name], params)
    # refused where it is known: at fmi2Set* (outside the declared min/max) or at
    # fmi2ExitInitializationMode (combinations, grid)
    assert ": exit failed" in str(err.value) or ": set " in str(err.value)
    assert "status 3 (error)" in str(err.value)
    assert message in str(err.value)


def test_bad_communication_step_gives_fmi2error(fmus):
    r = Runner(fmus["ACT"], {})
    with pytest.raises(FmuError, match=r"status 3 \(error\)[\s\S]*0.001 s is not an integer "
                                       r"multiple of step_size = 0.0025 s"):
        r.step(0.0, 0.001)
    r.step(0.0, 1.0)  # a refused step changes nothing: the next valid step proceeds ...
    got = r.get()
    r.close()
    ref = Runner(fmus["ACT"], {})
    ref.step(0.0, 1.0)
    assert _bits(got) == _bits(ref.get())  # ... from the unchanged state
    ref.close()


def test_nonzero_start_time_is_an_error(fmus):
    with FmuSession(fmus["ACT"]) as s:
        with pytest.raises(FmuError, match="startTime must be 0 s"):
            s.call("fmi2SetupExperiment", s.fmu.setupExperiment, None, 5.0)


def test_setting_fixed_parameter_after_init_is_an_error(fmus):
    r = Runner(fmus["ACT"], {})
    with pytest.raises(FMICallException):
        r.fmu.setInteger([r.vr["fault"]], [3])
    r.close()


def test_fmpy_cli_refuses_bad_parameter_without_crash(fmus):
    proc = subprocess.run(FMPY_CLI + ["simulate", str(fmus["ACT"]), "--start-values",
                                      "fault_strength", "1.5", "--stop-time", "2"],
                          capture_output=True, text=True)
    assert proc.returncode == 1  # a Python exception in fmpy, not a signal
    assert "fault_strength = 1.5 is outside its range 0.0..1.0" in proc.stdout + proc.stderr


def test_version_mismatch_is_refused(fmus, tmp_path):
    old = tmp_path / "ACT.fmu"
    with zipfile.ZipFile(fmus["ACT"]) as zin, zipfile.ZipFile(old, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "resources/dablib_fmi_build.json":
                info = json.loads(data)
                info.update(version="0.0.1", digest="0123456789abcdef0123")
                data = json.dumps(info).encode()
            zout.writestr(item, data)
    with pytest.raises(FmuError, match=r"built from dablib-fmi 0.0.1 \(sources "
                                       r"0123456789abcdef0123\)[\s\S]*rebuild the FMU"):
        Runner(old, {})


# ---- instances ----
def test_instances_independent_and_fmus_load_together(fmus):
    """Two ACT (different seeds), ExtAct and ProcAct in one process, stepped interleaved."""
    cases = [("ACT", {**PARAMS, "seed_X": 11}), ("ACT", {**PARAMS, "noise_seed": 99}),
             ("ExtAct", dict(PARAMS)), ("ProcAct", dict(PARAMS))]
    runners = [Runner(fmus[n], {**p, **_inputs(0.0, BLOCK[n])}, f"i{k}")
               for k, (n, p) in enumerate(cases)]
    rows = [[r.get()] for r in runners]
    for i in range(20):
        for (n, _), r, rr in zip(cases, runners, rows):
            r.set(_inputs(float(i), BLOCK[n]))
            r.step(float(i), 1.0)
            rr.append(r.get())
    for r in runners:
        r.close()
    for (n, p), rr in zip(cases, rows):
        ref = _reference(BLOCK[n], p, 1.0, 20.0, _outs(n), n == "ACT")
        assert _bits(rr) == _bits(ref), n
    assert _bits(rows[0]) != _bits(rows[1])


def test_consistency_reset_and_reinstantiate_identical(fmus):
    def run(r):
        out = [r.get()]
        for i in range(10):
            r.set(_inputs(float(i), "Act"))
            r.step(float(i), 1.0)
            out.append(r.get())
        return out

    r = Runner(fmus["ACT"], {**PARAMS, **_inputs(0.0, "Act")})
    first = run(r)
    r.fmu.reset()
    r.fmu.setupExperiment(startTime=0.0)
    r.fmu.enterInitializationMode()
    r.set({**PARAMS, **_inputs(0.0, "Act")})
    r.fmu.exitInitializationMode()
    second = run(r)
    r.close()
    r = Runner(fmus["ACT"], {**PARAMS, **_inputs(0.0, "Act")})
    third = run(r)
    r.close()
    assert _bits(first) == _bits(second) == _bits(third)


@pytest.mark.parametrize("name", ["ACT", "DGen"])
def test_consistency_fmu_state_replays_bit_identically(fmus, name):
    block = BLOCK.get(name, "Act")
    params = dict(PARAMS) if name != "DGen" else {"fault": 13, "mode": 4}
    r = Runner(fmus[name], params)

    def run(t0, n, dt):
        out = []
        for i in range(n):
            if name != "DGen":
                r.set(_inputs(t0 + i * dt, block))
            r.step(t0 + i * dt, dt)
            out.append(r.get())
        return out

    run(0.0, 4, 0.5)
    state = r.fmu.getFMUstate()
    blob = r.fmu.serializeFMUstate(state)
    a = run(2.0, 6, 0.75)
    r.fmu.setFMUstate(state)
    b = run(2.0, 6, 0.75)
    r.fmu.setFMUstate(r.fmu.deSerializeFMUstate(blob))
    c = run(2.0, 6, 0.75)
    r.fmu.freeFMUstate(state)
    r.close()
    assert _bits(a) == _bits(b) == _bits(c)


def test_slave_module_dict_keeps_its_references(fmus):
    """pythonfmu's loader releases the slave module's globals once per instantiation.

    pin_module must give that reference back, or the dictionary is freed too early during
    interpreter shutdown (the exit crash of pythonfmu issue #229).
    """
    for i in range(4):
        r = Runner(fmus["ProcAct"], {}, f"pin{i}")
        r.close()
    gc.collect()
    d = sys.modules["dablib_fmi_procact_slave"].__dict__
    referrers = [x for x in gc.get_referrers(d) if x is not globals()]
    assert sys.getrefcount(d) - 1 > len(referrers)


# ---- command lines (docs/fmu.md and the README's FMU section) ----
def _doc_blocks(kind: str) -> list[str]:
    text = (ROOT / "docs" / "fmu.md").read_text() + (ROOT / "README.md").read_text()
    return re.findall(rf"```{kind}\n(.*?)```", text, flags=re.S)


#: ```sh blocks not run here (a text they contain -> why); tests/test_docs.py checks that
#: every documentation block is run or listed
DOC_SH_NOT_RUN = {
    "build_fmu.py": "the build itself: the session fixture fmu_dist runs build_fmu.py --out DIR",
    "build --fmi 3": "the FMI 3.0 build: tests/test_fmi3.py fixture fmi3_dist",
    "dist/fmi3/": "the FMI 3.0 commands: tests/test_fmi3.py::test_docs_fmi3_commands_run",
}


@pytest.fixture()
def doc_dir(fmus, tmp_path) -> Path:
    """A folder with dist/ holding the built FMUs, as the docs assume."""
    (tmp_path / "dist").mkdir()
    for p in fmus.values():
        shutil.copy(p, tmp_path / "dist" / p.name)
    return tmp_path


def _env() -> dict:
    env = dict(os.environ)
    env["PATH"] = f"{BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


@pytest.mark.slow
def test_docs_shell_commands_run(doc_dir):
    blocks = _doc_blocks("sh")
    assert blocks, "docs/fmu.md has no ```sh blocks"
    for block in dict.fromkeys(blocks):  # a block repeated word for word (README) runs once
        if any(key in block for key in DOC_SH_NOT_RUN):
            continue  # listed in DOC_SH_NOT_RUN with the reason
        refused = block.startswith("! ")  # a command that must fail cleanly
        proc = subprocess.run(["bash", "-e", "-c", block[2:] if refused else block],
                              cwd=doc_dir, env=_env(), capture_output=True, text=True,
                              timeout=300)
        if refused:
            assert 0 < proc.returncode < 128, f"{block}\n{proc.stdout}\n{proc.stderr}"
            assert "fault_strength = 1.5 is outside its range 0.0..1.0" in proc.stdout + proc.stderr
        else:
            assert proc.returncode == 0, f"{block}\n{proc.stdout}\n{proc.stderr}"
    out = (doc_dir / "act.csv").read_text().splitlines()
    assert out[0].startswith('"time","F"') and len(out) == 62


DOC_PYTHON_BLOCKS = _doc_blocks("python")


def test_docs_have_python_blocks():
    assert DOC_PYTHON_BLOCKS, "docs/fmu.md has no ```python blocks"


@pytest.mark.slow
@pytest.mark.parametrize("block", DOC_PYTHON_BLOCKS,
                         ids=[f"block{i}" for i in range(len(DOC_PYTHON_BLOCKS))])
def test_docs_python_examples_run(doc_dir, block, monkeypatch):
    """Every ```python block of docs/fmu.md and the README runs; a block that imports a
    third-party importer skips, naming it, only where that importer is not installed.

    A block with a third-party importer (native co-simulation libraries) runs in a Python
    process of its own; the others run here, as a script in ``doc_dir`` would: in a fresh
    namespace, with ``doc_dir`` the working directory (no Python start and kernel load each)."""
    importers = [i for i in ("libcosimpy", "ecospy") if f"from {i}" in block
                 or f"import {i}" in block]
    for importer in importers:
        _require_importer(importer)
    if importers:
        proc = subprocess.run([sys.executable, "-c", block], cwd=doc_dir, env=_env(),
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode == 0, f"{block}\n{proc.stdout}\n{proc.stderr}"
        return
    monkeypatch.chdir(doc_dir)
    exec(compile(block, "<docs/fmu.md or README.md block>", "exec"), {"__name__": "__main__"})


@pytest.mark.slow
def test_consecutive_fmpy_processes_exit_cleanly(doc_dir):
    """The exit crash: N consecutive `fmpy simulate` processes all exit with code 0."""
    n = int(os.environ.get("DABLIB_FMI_EXIT_RUNS", "10"))
    codes = [subprocess.run(FMPY_CLI + ["simulate", "dist/ACT.fmu", "--stop-time", "5"],
                            cwd=doc_dir, capture_output=True).returncode for _ in range(n)]
    assert codes == [0] * n


@pytest.mark.integration
def test_native_host_without_python(fmus, tmp_path):
    """A C host with no Python in it: the FMU loads libpython and runs, errors are fmi2Error."""
    host = native_host(tmp_path)
    unpacked = tmp_path / "act"
    with zipfile.ZipFile(fmus["ACT"]) as zf:
        zf.extractall(unpacked)
    import numba

    import dablib_fmi

    paths = {str(Path(m.__file__).resolve().parents[1]) for m in (dablib_fmi, np, numba)}
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTHON")}
    env["PYTHONPATH"] = os.pathsep.join(sorted(paths))
    vr = {v.name: v.valueReference for v in read_model_description(str(fmus["ACT"])).modelVariables}
    proc = subprocess.run([str(host), str(unpacked), "ACT", "3", str(vr["F"])], env=env,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    r = Runner(fmus["ACT"], {})
    ref = []
    for k in range(3):
        r.step(float(k), 1.0)
        ref.append(f"{k + 1} {r.get()[r.outs.index('F')]!r}")
    r.close()
    got = [line for line in proc.stdout.splitlines() if not line.startswith("log")]
    assert [float(x.split()[1]) for x in got] == [float(x.split()[1]) for x in ref]
    proc = subprocess.run([str(host), str(unpacked), "ACT", "1", str(vr["F"]),
                           str(vr["fault"]), "25"], env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 13  # 10 + fmi2Error, and no crash at exit
    assert "parameter fault = 25 is outside its range 0..19" in proc.stdout


# ---- third-party importers ----
def _require_importer(module: str) -> None:
    """libcosimpy / ecospy (importers extra); ecospy also needs Debian's libtbb12 (conftest
    NATIVE; .ci/run installs both where it can)."""
    require(module)


def _fmpy_reference(path: Path, t_stop: float = 20.0) -> np.ndarray:
    r = Runner(path, {"fault": 13, "fault_start": 5.0, "fault_strength": 0.5})
    rows = [r.get()]
    for i in range(int(t_stop)):
        r.step(float(i), 1.0)
        rows.append(r.get())
    r.close()
    return np.array(rows)


_LIBCOSIM = """
import json, sys
from fmpy import read_model_description
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave
path, outs = sys.argv[1], sys.argv[2].split(",")
vr = {v.name: v.valueReference for v in read_model_description(path).modelVariables}
ex = CosimExecution.from_step_size(step_size=10**9)  # 1 s in ns
idx = ex.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name="act"))
ex.integer_initial_value(idx, vr["fault"], 13)
ex.real_initial_value(idx, vr["fault_start"], 5.0)
ex.real_initial_value(idx, vr["fault_strength"], 0.5)
obs = CosimObserver.create_last_value()
ex.add_observer(observer=obs)
rows = []
for _ in range(20):  # the observer has values from the first step on
    ex.step()
    rows.append(obs.last_real_values(slave_index=idx, variable_references=[vr[o] for o in outs]))
print("ROWS", json.dumps(rows), flush=True)
"""

_ECOS = """
import json, sys
from ecospy import EcosSimulation, EcosSimulationStructure
path, outs = sys.argv[1], sys.argv[2].split(",")
rows = []
with EcosSimulationStructure() as ss:
    ss.add_model("act", path)
    ss.add_parameter_set("init", {"act::fault": 13, "act::fault_start": 5.0,
                                  "act::fault_strength": 0.5})
    with EcosSimulation(structure=ss, step_size=1.0) as sim:
        sim.init(parameter_set="init")
        for _ in range(21):
            rows.append([sim.get_real(f"act::{o}") for o in outs])
            sim.step()
        sim.terminate()
print("ROWS", json.dumps(rows), flush=True)
"""


@pytest.mark.parametrize("importer,script,first", [("libcosimpy", _LIBCOSIM, 1),
                                                   ("ecospy", _ECOS, 0)])
def test_consistency_third_party_importer_agrees_with_fmpy(fmus, importer, script, first):
    """libcosimpy (libcosim) and ecospy run ACT.fmu in a process of their own."""
    _require_importer(importer)
    outs = list(INTERFACE["ACT"][1])
    proc = subprocess.run([sys.executable, "-c", script, str(fmus["ACT"]), ",".join(outs)],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    (line,) = [x for x in proc.stdout.splitlines() if x.startswith("ROWS ")]
    got = np.array(json.loads(line[5:]))
    ref = _fmpy_reference(fmus["ACT"])[first:]
    np.testing.assert_allclose(got, ref, rtol=1e-12, atol=1e-12)


def test_consistency_cli_engine_fmu_file_equals_engine_core(fmus, tmp_path):
    """interface.md §1: `dablib-fmi dgen --engine fmu` and `--engine core` write identical files."""
    from dablib_fmi.cli import main

    core, fmu = tmp_path / "core.csv", tmp_path / "fmu.csv"
    common = ["dgen", "--fault", "f19", "--mode", "abrupt-medium", "--t-stop", "905"]
    assert main(common + ["--out", str(core)]) == 0
    assert main(common + ["--engine", "fmu", "--fmu", str(fmus["DGen"]), "--out", str(fmu)]) == 0
    assert fmu.read_bytes() == core.read_bytes()
