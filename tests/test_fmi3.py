"""FMI 3.0 co-simulation FMUs ACT, ExtAct, ProcAct, DGen (interface.md §2.2, issue 13 item 1).

Expected values: the names, causalities and units of interface.md §2; SI base units; the DGen
reference data (DATA/dgen-reference, independent of this code); and the FMI 2.0 FMUs, which
the FMI 3.0 ones must equal bit for bit on the same inputs.
"""

from __future__ import annotations

import gzip
import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import DATA, REPO, require

pytestmark = pytest.mark.fmu
BIN = Path(sys.executable).parent
FMI3 = ("ACT", "ExtAct", "ProcAct", "DGen")


def _md(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


# ---- modelDescription ----
#: interface.md §2: (name, FMI 3.0 type, causality, unit) per FMU
_COMMON_IN = [("CV", "Float64", "input", "1"), ("P1", "Float64", "input", "Pa"),
              ("P2", "Float64", "input", "Pa"), ("T1", "Float64", "input", "degC")]
_F_IN = [(f"f[{i}]", "Float64", "input", "1") for i in range(1, 20)]
_FAULT = [("fault", "Int32", "parameter", None), ("fault_strength", "Float64", "parameter", "1"),
          ("fault_start", "Float64", "parameter", "s"),
          ("fault_end", "Float64", "parameter", "s"),
          ("fault_development_time", "Float64", "parameter", "s"),
          ("fault_direction", "Int32", "parameter", None)]
_SOLVER = [("solver", "Int32", "parameter", None), ("step_size", "Float64", "parameter", "s")]
_ACT_MEAS = [(n, "Float64", "output", "1")
             for n in ("P1_meas", "P2_meas", "T1_meas", "X_meas", "F_meas")]
_EXT_MEAS = [(n, "Float64", "output", "1") for n in ("Pz_meas", "CVI_meas", "Ps_meas")]
EXPECTED = {
    "ACT": _COMMON_IN + _F_IN + [("F", "Float64", "output", "t/h")] + _ACT_MEAS + _FAULT
    + [("noise_enabled", "Boolean", "parameter", None)]
    + [(f"seed_{c}", "Int32", "parameter", None) for c in ("CV", "P1", "P2", "T1", "X", "F")]
    + [("noise_seed", "Int32", "parameter", None)] + _SOLVER,
    "ProcAct": _COMMON_IN + [("Pz", "Float64", "input", "Pa")] + _F_IN
    + [("Fv", "Float64", "output", "t/h"), ("X_meas", "Float64", "output", "1")] + _EXT_MEAS
    + _FAULT + _SOLVER,
    "DGen": [(n, "Float64", "output", "1")
             for n in ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f")]
    + [("fault", "Int32", "parameter", None), ("mode", "Int32", "parameter", None),
       ("noise_seed", "Int32", "parameter", None)] + _SOLVER,
}


@pytest.mark.parametrize("name", ["ACT", "ProcAct", "DGen"])
def test_fmi3_variables_are_interface_section2(fmi3_dist, name):
    root = _md(fmi3_dist / f"{name}.fmu")
    assert root.get("fmiVersion") == "3.0"
    els = list(root.find("ModelVariables"))
    got = [(e.get("name"), e.tag, e.get("causality"), e.get("unit")) for e in els]
    assert got[:-1] == EXPECTED[name]
    assert got[-1] == ("time", "Float64", "independent", "s")  # FMI 3.0 needs one
    assert [int(e.get("valueReference")) for e in els] == list(range(len(els)))
    assert all(e.get("description") for e in els)
    params = [e for e in els if e.get("causality") == "parameter"]
    assert all(e.get("start") is not None for e in params)


def test_fmi3_model_description_structure(fmi3_dist):
    for name in FMI3:
        root = _md(fmi3_dist / f"{name}.fmu")
        cs = root.find("CoSimulation")
        assert cs.get("modelIdentifier") == name
        assert cs.get("canGetAndSetFMUState") == "true" == cs.get("canSerializeFMUState")
        assert root.find("DefaultExperiment").get("stopTime") == "1500"
        units = {u.get("name"): u.find("BaseUnit").attrib for u in root.iter("Unit")}
        assert units["s"] == {"s": "1"}
        if "Pa" in units:
            assert units["Pa"] == {"kg": "1", "m": "-1", "s": "-2"}  # N/m2
        outs = {e.get("valueReference") for e in root.find("ModelVariables")
                if e.get("causality") == "output"}
        ms = root.find("ModelStructure")
        assert {e.get("valueReference") for e in ms.iter("Output")} == outs
        assert {e.get("valueReference") for e in ms.iter("InitialUnknown")} == outs
        assert re.fullmatch(r"\{[0-9a-f-]{36}\}", root.get("instantiationToken"))


def test_fmi3_token_stable_per_source(fmi3_dist, tmp_path):
    proc = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), "--fmi", "3", "--out",
                           str(tmp_path), "ACT"], capture_output=True, text=True, cwd=REPO)
    assert proc.returncode == 0, proc.stderr
    token = _md(tmp_path / "ACT.fmu").get("instantiationToken")
    assert token == _md(fmi3_dist / "ACT.fmu").get("instantiationToken")
    assert token != _md(fmi3_dist / "ExtAct.fmu").get("instantiationToken")


def test_fmi3_fmpy_validate_clean(fmi3_dist):
    from fmpy.validation import validate_fmu

    for name in FMI3:
        assert validate_fmu(str(fmi3_dist / f"{name}.fmu")) == [], name


def test_build_refuses_a_non_fmi3_fmu(tmp_path):
    from dablib_fmi.fmi.build3 import build_all3

    with pytest.raises(ValueError, match="no FMI 3.0 FMU 'Tank'; FMI 3.0 FMUs: ACT, ExtAct"):
        build_all3(tmp_path, ("Tank",))


# ---- the same numbers as FMI 2.0 ----
def _inputs(names: list[str], t_end: float) -> np.ndarray:
    """A CV step, pressures and an external f13 pulse, held over each communication step."""
    t = np.array([0.0, 4.0, 4.0, 9.0, 9.0, t_end])
    cols = {"CV": [0.3, 0.3, 0.8, 0.8, 0.4, 0.4], "P1": [3.5e6] * 6, "P2": [2.6e6] * 6,
            "T1": [20.0] * 6, "Pz": [6e5, 6e5, 5.5e5, 5.5e5, 5.5e5, 5.5e5],
            "f[13]": [0.0, 0.0, 0.3, 0.3, 0.0, 0.0]}
    keep = [n for n in cols if n in names]
    arr = np.zeros(len(t), dtype=[("time", np.float64)] + [(n, np.float64) for n in keep])
    arr["time"] = t
    for n in keep:
        arr[n] = cols[n]
    return arr


START = {"ACT": {"fault": 2, "fault_start": 6.0, "fault_strength": 0.5, "seed_F": 12345},
         "ExtAct": {"noise_enabled": True, "noise_seed": 7, "fault": 16,
                    "fault_strength": 0.3, "fault_start": 3.0, "fault_development_time": 5.0},
         "ProcAct": {"solver": 5, "fault": 8, "fault_strength": 0.5, "fault_start": 2.0}}


def _simulate(fmu: Path, start: dict, t_end: float, step: float) -> np.ndarray:
    from fmpy import read_model_description, simulate_fmu

    md = read_model_description(str(fmu))
    names = [v.name for v in md.modelVariables if v.causality == "input"]
    outs = [v.name for v in md.modelVariables if v.causality == "output"]
    return simulate_fmu(str(fmu), start_values=start, input=_inputs(names, t_end),
                        stop_time=t_end, output_interval=step, output=outs)


@pytest.mark.parametrize("name", ["ACT", "ExtAct", "ProcAct"])
def test_consistency_fmi3_equals_fmi2_bit_for_bit(fmi3_dist, fmu_dist, name):
    r3 = _simulate(fmi3_dist / f"{name}.fmu", START[name], 12.0, 0.05)
    r2 = _simulate(fmu_dist / f"{name}.fmu", START[name], 12.0, 0.05)
    assert r3.dtype.names == r2.dtype.names and len(r3) == len(r2) == 241
    for n in r2.dtype.names:
        assert np.array_equal(r3[n], r2[n]), n
    # the inputs reached the model: the CV step moves X' by more than the noise
    assert abs(float(r3["X_meas"][-1]) - float(r3["X_meas"][60])) > 0.05


def _reference(name: str) -> np.ndarray:
    with gzip.open(DATA / "dgen-reference" / name, "rt") as fh:
        return np.genfromtxt(fh, delimiter=",", names=True)


def test_dgen_fmi3_equals_dgen_reference_and_cli(fmi3_dist, tmp_path):
    """DGen.fmu (FMI 3.0) equals the DGen reference data and `dablib-fmi dgen` bit for bit."""
    from fmpy import simulate_fmu

    t_stop = 1000.0
    rows = simulate_fmu(str(fmi3_dist / "DGen.fmu"), start_values={"fault": 13, "mode": 4},
                        stop_time=t_stop, output_interval=1.0)
    ref = _reference("f13-incipient-ode4-1000s.csv.gz")
    assert len(rows) == len(ref) == 1001
    for n in ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f"):
        assert np.array_equal(rows[n], ref[n]), n
    out = tmp_path / "dgen.csv"
    proc = subprocess.run([str(BIN / "dablib-fmi"), "dgen", "--fault", "13", "--mode",
                           "incipient", "--t-stop", "200", "--out", str(out)],
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    cli = np.genfromtxt(out, delimiter=",", names=True)
    for n in ("CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f"):
        assert np.array_equal(rows[n][:201], cli[n]), n


# ---- errors refused by name, state save and restore ----
_INIT = "fmi3ExitInitializationMode"


@pytest.mark.parametrize("fmu,args,call,message", [
    ("ACT", ["--start-values", "fault_strength", "1.5"], "fmi3SetFloat64",
     "fault_strength = 1.5 is outside its range 0.0..1.0"),  # the declared min/max, at set
    ("ACT", ["--start-values", "step_size", "0.3", "--output-interval", "0.5"], "fmi3DoStep",
     "not an integer multiple of step_size"),
    ("ProcAct", ["--start-values", "fault", "19"], _INIT, "fault f19 is not modelled by ProcAct"),
    ("DGen", ["--start-values", "fault", "7", "mode", "4"], _INIT, "allowed modes for f7"),
    ("ACT", ["--start-values", "solver", "3"], "fmi3SetInt32",
     "solver = 3 is outside its range 4..5"),
])
def test_fmi3_errors_are_refused_by_name(fmi3_dist, fmu, args, call, message):
    """fmi3Error (status 3) from the call that failed, as the FMI 2.0 FMUs (shim3), and the
    reason in the host's log."""
    proc = subprocess.run([str(BIN / "fmpy"), "simulate", str(fmi3_dist / f"{fmu}.fmu"),
                           "--stop-time", "2", *args], capture_output=True, text=True)
    assert proc.returncode == 1
    out = proc.stdout + proc.stderr
    assert f"{call} failed with status 3 (error)" in out
    assert message in out


def test_fmi3_setter_errors_return_fmi3error(fmi3_dist, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi3 import FMU3Slave

    fmu = fmi3_dist / "ProcAct.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu), str(tmp_path / "u"))
    logged = []
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="p")
    s.instantiate(logMessage=lambda env, status, cat, msg: logged.append(msg))
    try:
        s.enterInitializationMode()
        s.exitInitializationMode()
        with pytest.raises(FMICallException, match="fmi3SetInt32 failed with status 3"):
            s.setInt32([vr["solver"]], [5])
        with pytest.raises(FMICallException, match="fmi3SetFloat64 failed with status 3"):
            s.setFloat64([vr["Fv"]], [1.0])
        # refused by the slave, returned as fmi3Error by shim3 (pythonfmu3 would say fmi3OK)
        with pytest.raises(FMICallException,
                           match="fmi3DeserializeFMUState failed with status 3"):
            s.deserializeFMUState(b"not a state")
        text = b" ".join(logged).decode()
        assert "parameter solver is fixed" in text and "Fv is an output" in text
        # the messages name the FMI 3.0 functions (FMI 3.0 §3.2.1, §2.2.4), never fmi2*
        assert "(use fmi3Reset)" in text
        assert "fmi3DeserializeFMUState refused: not a serialised FMU state" in text
        assert "fmi2" not in text
    finally:
        s.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


def test_fmi3_state_save_restore_replays_bit_for_bit(fmi3_dist, tmp_path):
    from fmpy import extract, read_model_description
    from fmpy.fmi3 import FMU3Slave

    fmu = fmi3_dist / "ACT.fmu"
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = extract(str(fmu), str(tmp_path / "u"))
    s = FMU3Slave(guid=md.guid, unzipDirectory=unzip,
                  modelIdentifier=md.coSimulation.modelIdentifier, instanceName="a")
    s.instantiate()
    try:
        s.setInt32([vr["fault"]], [13])
        s.setFloat64([vr["fault_start"]], [0.3])
        s.enterInitializationMode()
        s.exitInitializationMode()
        outs = [vr[n] for n in ("F", "X_meas", "F_meas")]
        t = 0.0
        for _ in range(20):
            s.doStep(t, 0.05)
            t += 0.05
        state = s.getFMUState()
        blob = s.serializeFMUState(state)
        t0 = t

        def run() -> list:
            tt, rows = t0, []
            for k in range(20):
                s.setFloat64([vr["CV"]], [0.2 + 0.02 * k])
                s.doStep(tt, 0.05)
                tt += 0.05
                rows.append(s.getFloat64(outs))
            return rows

        first = run()
        s.setFMUState(state)
        again = run()
        s.setFMUState(s.deserializeFMUState(blob))
        third = run()
        assert first == again == third
        assert s.getFloat64([vr["time"]]) == [pytest.approx(t0 + 1.0)]
        s.freeFMUState(state)
        s.terminate()
    finally:
        s.freeInstance()
        shutil.rmtree(unzip, ignore_errors=True)


# ---- docs/fmu.md, section "FMI 3.0" ----
def _fmi3_doc_blocks() -> list[str]:
    text = (REPO / "docs" / "fmu.md").read_text()
    return [b for b in re.findall(r"```sh\n(.*?)```", text, flags=re.S) if "dist/fmi3/" in b]


@pytest.mark.slow
def test_docs_fmi3_commands_run(fmi3_dist, tmp_path):
    blocks = _fmi3_doc_blocks()
    assert blocks, "docs/fmu.md has no FMI 3.0 ```sh block"
    (tmp_path / "dist" / "fmi3").mkdir(parents=True)
    for p in fmi3_dist.glob("*.fmu"):
        shutil.copy(p, tmp_path / "dist" / "fmi3" / p.name)
    env = {"PATH": f"{BIN}:/usr/bin:/bin"}
    for block in blocks:
        if "build --fmi 3" in block:
            continue  # the build itself: the fixture fmi3_dist
        proc = subprocess.run(["bash", "-e", "-c", block], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, f"{block}\n{proc.stdout}\n{proc.stderr}"
    lines = (tmp_path / "act3.csv").read_text().splitlines()
    assert lines[0].startswith('"time","F"') and len(lines) == 62


_ECOS = """
import json, sys
from ecospy import EcosSimulation, EcosSimulationStructure
rows = []
with EcosSimulationStructure() as ss:
    ss.add_model("act", sys.argv[1])
    ss.add_parameter_set("init", {"act::fault": 13, "act::fault_start": 5.0,
                                  "act::fault_strength": 0.5})
    with EcosSimulation(structure=ss, step_size=1.0) as sim:
        sim.init(parameter_set="init")
        for _ in range(21):
            rows.append([sim.get_real(f"act::{o}") for o in ("F", "X_meas", "F_meas")])
            sim.step()
        sim.terminate()
print("ROWS", json.dumps(rows), flush=True)
"""


def test_consistency_ecospy_runs_fmi3_act_as_fmi2(fmi3_dist, fmu_dist):
    """A third FMI 3.0 importer: ecospy (its own FMI 3.0 loader) gives the FMI 2.0 numbers."""
    require("ecospy")
    rows = {}
    for label, fmu in (("fmi3", fmi3_dist / "ACT.fmu"), ("fmi2", fmu_dist / "ACT.fmu")):
        proc = subprocess.run([sys.executable, "-c", _ECOS, str(fmu)], capture_output=True,
                              text=True, timeout=300)
        assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
        (line,) = [x for x in proc.stdout.splitlines() if x.startswith("ROWS ")]
        rows[label] = line
    assert rows["fmi3"] == rows["fmi2"]
    assert json.loads(rows["fmi3"][5:])[0][0] > 300.0  # F at CV = 0.5: the model ran


def test_cli_build_flag_chooses_the_fmi_version(monkeypatch, tmp_path, capsys):
    """`dablib-fmi build --fmi 3` builds the FMI 3.0 set into dist/fmi3/, plain `build` FMI 2.0
    into dist/ (issue 13: the build hooks; the builds themselves run in the fixtures)."""
    import dablib_fmi.fmi.build as b2
    import dablib_fmi.fmi.build3 as b3
    from dablib_fmi.cli import main

    calls = []
    monkeypatch.setattr(b3, "build_all3", lambda out, names=None: calls.append((3, out)) or [])
    monkeypatch.setattr(b2, "build_all", lambda out, names=None: calls.append((2, out)) or [])
    assert main(["build", "--fmi", "3"]) == 0
    assert main(["build", "--fmi", "3", "--out", str(tmp_path)]) == 0
    assert main(["build"]) == 0
    assert b3.main(["--fmi", "3"]) == 0 and b3.main([]) == 0  # build_fmu.py
    assert calls == [(3, "dist/fmi3"), (3, str(tmp_path)), (2, "dist"), (3, "dist/fmi3"),
                     (2, "dist")]
    with pytest.raises(SystemExit):
        main(["build", "--fmi", "4"])
    assert "invalid choice: '4'" in capsys.readouterr().err


_MIXED = """
import sys
import numpy as np
from fmpy import simulate_fmu
a = simulate_fmu(sys.argv[1], stop_time=2, output_interval=0.5)  # FMI 2.0 first
b = simulate_fmu(sys.argv[2], stop_time=2, output_interval=0.5)  # then FMI 3.0
assert all(np.array_equal(a[n], b[n]) for n in a.dtype.names)
print("SAME")
"""


def test_fmi3_after_fmi2_in_one_process(fmi3_dist, fmu_dist):
    """Both wrappers are called libpythonfmu-export.so: the FMI 3.0 shim loads its own by path."""
    proc = subprocess.run([sys.executable, "-c", _MIXED, str(fmu_dist / "ACT.fmu"),
                           str(fmi3_dist / "ACT.fmu")], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0 and "SAME" in proc.stdout, proc.stdout + proc.stderr
