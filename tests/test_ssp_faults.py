"""Fault scenarios of the Example IV SSP system (issue 13 item 2, docs/example4.md).

Expected values: DGen's timings (blocks.md §13.4, §13.5: From 900 s, MFS 0.5 abrupt-medium,
MFS 1 with FDT 3 600 s for f17 and 86 400 s for f18 incipient, no incipient f7/f16, f17 only
abrupt-large) and Proc_f7 (blocks.md §5.1: 43 degC with f7 = 0.5 gives 293 degC); the master
runs are compared with the single-process loop within the NO FAULT figures of docs/example4.md.
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from conftest import require

from dablib_fmi.cli import main
from dablib_fmi.fmi.ssp import NS, check_ssp
from dablib_fmi.fmi.ssp_faults import SCENARIOS, fgen_parameters, read_ssv, write_fault_ssp
from dablib_fmi.model.faults import FaultSchedule
from dablib_fmi.sim.example4 import run_example4

#: max |master - single process| at the 0.01 s step, NO FAULT figures (docs/example4.md)
TOL_CORE = {"CV": 0.02, "X_meas": 0.03, "F_meas": 0.06, "PV_meas": 5e-4, "h": 1e-3}
#: events within 10 communication steps (docs/example4.md)
T_EVENT = 0.1
START = 60.0  # the f7 start of the master runs (DGen's 900 s would need a 900-s co-simulation)
T_STOP = 90.0


def test_fault_parameters_are_dgens_timings():
    assert fgen_parameters("f7", "abrupt-medium") == {
        "fault": 7, "fault_strength": 0.5, "fault_start": 900.0, "fault_end": 1e30,
        "fault_development_time": 0.0, "fault_direction": 1}
    assert fgen_parameters("f17", "incipient")["fault_development_time"] == 3600.0
    f18 = fgen_parameters("f18", "incipient")
    assert (f18["fault_strength"], f18["fault_development_time"]) == (1.0, 86400.0)
    assert fgen_parameters("none", "abrupt-medium")["fault"] == 0
    assert fgen_parameters(16, 2, start=60.0)["fault_start"] == 60.0


@pytest.mark.parametrize("fault,mode,allowed", [
    ("f7", "incipient", "abrupt-small, abrupt-medium, abrupt-large"),
    ("f16", "incipient", "abrupt-small, abrupt-medium, abrupt-large"),
    ("f17", "abrupt-medium", "abrupt-large, incipient"),
])
def test_pairs_dgen_refuses_are_refused_by_name(fault, mode, allowed, tmp_path, capsys):
    out = tmp_path / "x.ssp"
    assert main(["ssp", "--fault", fault, "--mode", mode, "--fmus", str(tmp_path),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"allowed modes for {fault}: {allowed}" in err
    assert not out.exists()


@pytest.mark.parametrize("argv,message", [
    (["--fault", "f7", "--mode", "abrupt-medium", "--out", "x.zip"], "--out must end in .ssp"),
    (["--fault", "f7", "--mode", "abrupt-medium", "--start", "-1", "--out", "x.ssp"],
     "--start must be a finite number >= 0 s, got -1.0"),
    (["--fault", "f7", "--mode", "abrupt-medium", "--fmus", "/nonexistent", "--out", "x.ssp"],
     "--fmus: directory"),
])
def test_bad_ssp_arguments(argv, message, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["ssp", *argv]) == 2
    assert message in capsys.readouterr().err


def test_build_writes_the_parameter_sets(fmu_dist):
    files = sorted((fmu_dist / "faults").glob("*.ssv"))
    assert {p.name for p in files} == {
        "Example4-none.ssv", "Example4-f7-abrupt-medium.ssv", "Example4-f16-abrupt-medium.ssv",
        "Example4-f17-incipient.ssv", "Example4-f18-abrupt-medium.ssv",
        "Example4-f18-incipient.ssv"}
    assert len(SCENARIOS) == len(files)
    for p in files:
        root = ET.parse(p).getroot()
        assert root.tag == f"{{{NS['ssv']}}}ParameterSet" and root.get("version") == "1.0"
    f16 = read_ssv(fmu_dist / "faults" / "Example4-f16-abrupt-medium.ssv")
    # a parameter set of the system Example4.ssp: names relative to it (the FGen component)
    assert f16 == {"FGen.fault": 16, "FGen.fault_strength": 0.5, "FGen.fault_start": 900.0,
                   "FGen.fault_end": 1e30, "FGen.fault_development_time": 0.0,
                   "FGen.fault_direction": 1}


@pytest.fixture(scope="module")
def f7_ssp(fmu_dist, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("faults") / "f7.ssp"
    assert main(["ssp", "--fault", "f7", "--mode", "abrupt-medium", "--start", str(START),
                 "--fmus", str(fmu_dist), "--out", str(out)]) == 0
    return out


def test_fault_ssp_binds_fgen_and_routes_the_vector(f7_ssp, fmu_dist, tmp_path):
    from fmpy.ssp.ssd import read_ssd

    ssd = read_ssd(str(f7_ssp))  # SSP 1.0 schema
    assert "FGen" in {c.name for c in ssd.system.elements}
    assert check_ssp(f7_ssp)["FGen"] == fgen_parameters("f7", "abrupt-medium", START)
    with zipfile.ZipFile(f7_ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    routes = {(k.get("startConnector"), k.get("endElement"))
              for k in root.iterfind("ssd:System/ssd:Connections/ssd:Connection", NS)
              if k.get("startElement") == "FGen"}
    assert ("f[7]", "Faults") in routes and ("f[16]", "Faults") in routes
    assert ("f[18]", "Faults") in routes and ("f[19]", "F_tran") in routes
    assert ("f[13]", "ProcAct") in routes
    assert not any(c in ("f[7]", "f[16]", "f[17]", "f[18]", "f[19]") for c, e in routes
                   if e == "ProcAct")  # ProcAct discards them (blocks.md §15.1)
    assert not any(c == "f[17]" for c, _ in routes)  # Example IV has no Proc_f17
    # a missing FGen.fmu is named
    for p in fmu_dist.glob("*.fmu"):
        if p.name != "FGen.fmu":
            (tmp_path / p.name).write_bytes(p.read_bytes())
    with pytest.raises(ValueError, match="FGen.fmu"):
        write_fault_ssp(tmp_path / "y.ssp", tmp_path, "f7", "abrupt-medium")


@pytest.fixture(scope="module")
def core_f7():
    return run_example4(T_STOP, noise=False, schedule=FaultSchedule(7, 0.5, START),
                        output_interval=0.01).data


def test_single_process_f7_follows_proc_f7(core_f7):
    t = core_f7["t"]
    assert np.all(core_f7["T1"][t <= START] == 43.0)
    assert np.all(core_f7["T1"][t > START] == 293.0)  # blocks.md §5.1
    ref = run_example4(START, noise=False, output_interval=0.01).data
    n = len(ref)
    for name in ("CV", "X_meas", "F_meas", "h"):  # identical bits before the fault
        assert np.array_equal(core_f7[name][:n], ref[name])


def _compare(rows: np.ndarray, core: np.ndarray, label: str) -> None:
    idx = np.rint(rows["t"] / 0.01).astype(int)
    assert np.allclose(core["t"][idx], rows["t"], rtol=0, atol=1e-9)
    t = rows["t"]
    # the onset of the abrupt fault: F' jumps to 1 (saturated) within T_EVENT of the core
    t_core = core["t"][np.argmax((core["t"] >= START) & (core["F_meas"] >= 0.99))]
    t_master = t[np.argmax((t >= START) & (rows["F_meas"] >= 0.99))]
    assert t_core == pytest.approx(START, abs=T_EVENT)
    assert abs(t_master - t_core) <= T_EVENT, label
    assert np.all(rows["F_meas"][(t >= START + T_EVENT) & (t <= START + 10.0)] > 0.99)
    # elsewhere within the NO FAULT figures (outside the onset window)
    sel = (t >= 1.0) & ~((t >= START) & (t < START + T_EVENT))
    for name, tol in TOL_CORE.items():
        diff = float(np.max(np.abs(rows[name][sel] - core[name][idx][sel])))
        assert diff <= tol, f"{label} {name}: {diff}"


@pytest.mark.slow  # a 90-s co-simulation
def test_consistency_fmpy_f7_agrees_with_single_process(f7_ssp, core_f7):
    from dablib_fmi.fmi.ssp import run_fmpy

    _compare(run_fmpy(f7_ssp, T_STOP, noise=False), core_f7, "fmpy")


@pytest.mark.slow  # a 90-s co-simulation
def test_consistency_libcosim_f7_agrees_with_single_process(f7_ssp, core_f7):
    require("libcosimpy")
    from dablib_fmi.fmi.ssp import run_libcosim

    _compare(run_libcosim(f7_ssp, T_STOP, noise=False), core_f7, "libcosim")
