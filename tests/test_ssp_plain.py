"""Example4.ssp runs as bound in a master that applies no SSP parameter binding (issue 18
item 8): plain ``fmpy.ssp.simulate_ssp``, with no ``parameter_set``.

Expected values: the single-process loop (docs/example4.md; examples.md §4: PV' = h/2 with
the PV transducer's span 2 m, 0.510 at 50 s), Proc_f7 (blocks.md §5.1: f7 = 0.5 gives 293 degC,
the flow then saturates F'), ProcTran (blocks.md §15.3: out = in/ScFact + noise).
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from dablib_fmi.fmi.ssp import INSTANCE_DIR, SspError, check_ssp, instance_fmu
from dablib_fmi.fmi.ssp_faults import write_fault_ssp
from dablib_fmi.model.faults import FaultSchedule
from dablib_fmi.sim.example4 import run_example4

STEP = 0.01  # the masters' communication step (docs/example4.md)


def _plain(ssp: Path, t_stop: float) -> np.ndarray:
    """fmpy.ssp as a user calls it: the archive, times and step, nothing else."""
    from fmpy.ssp.simulation import simulate_ssp

    return simulate_ssp(str(ssp), start_time=0.0, stop_time=t_stop - STEP / 2, step_size=STEP)


@pytest.mark.slow
def test_plain_fmpy_ssp_gives_the_loops_pv(fmu_dist):
    """PV' at 50 s is 0.510 (not 0.909, the level 0.9 m through a span-1 transducer)."""
    rows = _plain(fmu_dist / "Example4.ssp", 50.0)
    core = run_example4(50.0, output_interval=STEP).data  # noise on, as the SSP's EN = 1
    pv = rows["PV_tran.y"]  # row i: t = (i + 1) * 0.01 s
    assert len(pv) == 5000
    assert round(core["PV_meas"][-1], 3) == 0.510
    assert abs(pv[-1] - core["PV_meas"][-1]) < 1e-3
    late = slice(99, None)  # t >= 1 s (fmpy.ssp starts every connector at 0)
    assert np.max(np.abs(pv[late] - core["PV_meas"][100:])) < 5e-4  # docs/example4.md


def test_plain_fmpy_ssp_runs_the_f7_system_with_its_fault(fmu_dist, tmp_path):
    """`dablib-fmi ssp --fault f7` (From 5 s here) shows its fault without a parameter set:
    T1f = 293 degC from 5 s on, and the valve flow Fv jumps from 350 to 510 t/h, as in the
    single-process loop (NO FAULT keeps 350 t/h; docs/example4.md, "f7 abrupt-medium")."""
    ssp = write_fault_ssp(tmp_path / "f7.ssp", fmu_dist, "f7", "abrupt-medium", start=5.0)
    rows = _plain(ssp, 7.0)
    t = np.arange(1, len(rows) + 1) * STEP
    core = run_example4(7.0, noise=False, schedule=FaultSchedule(7, 0.5, 5.0),
                        output_interval=STEP).data
    t1f = rows["Faults.T1f"]
    assert np.all(t1f[t <= 5.0] == 43.0) and np.all(t1f[t >= 5.02] == 293.0)  # §5.1
    fv, fv_core = rows["ProcAct.Fv"], core["Fv"][1:len(rows) + 1]
    before, after = (t >= 1.0) & (t <= 5.0), t >= 5.1
    assert np.all(np.abs(fv_core[before] - 350.0) < 1.0)
    assert np.all(np.abs(fv_core[after] - 510.2) < 0.1)
    assert np.max(np.abs(fv[before | after] - fv_core[before | after])) < 1.0


def test_every_parameter_set_names_a_component_of_example4(fmu_dist):
    """The build's fault sets (.ssv) are parameter sets of Example4.ssp: by fmpy.ssp's own
    rule (component path, '.', variable), each name reaches a parameter of FGen."""
    from fmpy import read_model_description
    from fmpy.ssp.ssd import read_ssd, read_ssv

    ssp = fmu_dist / "Example4.ssp"
    ssd = read_ssd(str(ssp))
    comps = {c.name: c.source for c in ssd.system.elements}
    assert comps["FGen"] == "resources/FGen.fmu"
    with zipfile.ZipFile(ssp) as zf:
        zf.extract("resources/FGen.fmu", fmu_dist / "x")
    fgen = {v.name: v for v in read_model_description(
        str(fmu_dist / "x" / "resources" / "FGen.fmu")).modelVariables}
    files = sorted((fmu_dist / "faults").glob("*.ssv"))
    assert len(files) == 6
    for path in files:
        ps = read_ssv(str(path))
        for p in ps.parameters:
            hits = [c for c in comps if p.name.startswith(c)]
            assert hits == ["FGen"], (path.name, p.name)
            assert fgen[p.name[len("FGen."):]].causality == "parameter"
        values = {p.name: p.value for p in ps.parameters}
        if path.name == "Example4-f7-abrupt-medium.ssv":
            assert int(values["FGen.fault"]) == 7 and float(values["FGen.fault_strength"]) == 0.5


def _extract(ssp: Path, member: str, dst: Path) -> Path:
    with zipfile.ZipFile(ssp) as zf:
        zf.extract(member, dst)
    return dst / member


def test_instance_fmu_starts_with_its_bound_values(fmu_dist, tmp_path):
    """The PV transducer of Example4.ssp alone in fmpy, no start values given: span 2 m,
    so x = 0.6 m reads 0.3 (ProcTran.fmu itself, span 1, reads 0.6)."""
    from fmpy import read_model_description, simulate_fmu

    pv = _extract(fmu_dist / "Example4.ssp", f"{INSTANCE_DIR}/PV_tran.fmu", tmp_path)
    md = read_model_description(str(pv))
    start = {v.name: v.start for v in md.modelVariables}
    assert (start["scale"], start["seed"], start["fault"]) == ("2.0", "568478435", "0")
    base = read_model_description(str(fmu_dist / "ProcTran.fmu"))
    assert md.guid != base.guid
    x = np.array([(0.0, 0.6), (1.0, 0.6)], dtype=[("time", float), ("x", float)])
    for fmu, level in ((pv, 0.3), (fmu_dist / "ProcTran.fmu", 0.6)):
        res = simulate_fmu(str(fmu), stop_time=1.0, step_size=STEP, output_interval=STEP,
                           input=x, output=["y"])
        assert len(res) == 101
        assert abs(np.mean(res["y"][10:]) - level) < 0.01, fmu.name


def test_a_bad_instance_start_is_refused(fmu_dist, tmp_path):
    """instance_fmu refuses a value its FMU cannot start with; a damaged instance (start
    values in its build information outside the parameter's range) fails at initialisation
    with fmi2Error and a message naming the value, as a bad start value given by a host."""
    base = (fmu_dist / "ProcTran.fmu").read_bytes()
    with pytest.raises(SspError, match=r"component 'x': its FMU has no parameter \['span'\]"):
        instance_fmu(base, "x", {"span": 2.0})
    with pytest.raises(SspError, match=r"component 'x': fault = 20 is not a parameter value "
                                       r"of ProcTran \(0 \.\. 19\)"):
        instance_fmu(base, "x", {"fault": 20})
    good = instance_fmu(base, "x", {"fault": 19})
    bad = tmp_path / "bad.fmu"
    with zipfile.ZipFile(io.BytesIO(good)) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item)
            if item.filename == "resources/dablib_fmi_build.json":
                info = json.loads(data)
                info["start"]["fault"] = 20
                data = json.dumps(info).encode()
            zout.writestr(item, data)
    proc = subprocess.run([str(Path(sys.executable).parent / "fmpy"), "simulate", str(bad),
                           "--stop-time", "0.1"], capture_output=True, text=True)
    assert proc.returncode == 1  # an fmi2Error, not a signal
    assert "the start value fault = 20 of its dablib_fmi_build.json" in proc.stdout + proc.stderr


def test_a_binding_its_fmu_does_not_start_with_is_refused(fmu_dist, tmp_path):
    """A master that applies no binding would run another system: check_ssp (and both
    runners) refuse such an archive, naming the component and the value."""
    src = fmu_dist / "Example4.ssp"
    bad = tmp_path / "bad.ssp"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for item in zin.namelist():
            data = zin.read(item)
            if item == "SystemStructure.ssd":
                old = b'<ssv:Parameter name="area">\n                    <ssv:Real value="20.0" />'
                assert old in data
                data = data.replace(old, old.replace(b"20.0", b"21.0"), 1)
            zout.writestr(item, data)
    with pytest.raises(SspError, match=r"component 'Tank' binds area = 21.0, but "
                                       r"resources/Tank.fmu starts with 20.0"):
        check_ssp(bad)
