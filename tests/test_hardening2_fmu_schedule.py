"""Issue 19, class 3 in the FMUs: ``fault_end <= fault_start`` with a fault selected is refused
by the shared FaultSchedule rule (dablib_fmi.model.faults), so every FMU inherits it: status
Error (fmi2Error / fmi3Error) at exitInitializationMode with a log line that names both
parameters, and the host survives (the next instance runs).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require

require("fmpy")
from dablib_fmi.fmi.host import FmuError, FmuSession  # noqa: E402

pytestmark = pytest.mark.fmu
BIN = Path(sys.executable).parent
CASES = [(13, 500.0, 100.0), (2, 300.0, 300.0), (19, 0.0, 0.0), (1, 1e27, 1e30)]


def _init(path: Path, params: dict[str, float | int]) -> FmuSession:
    s = FmuSession(path).__enter__()
    s.call("setup", s.fmu.setupExperiment, None, 0.0)
    s.call("enter", s.fmu.enterInitializationMode)
    for name, value in params.items():
        setter = s.fmu.setInteger if isinstance(value, int) else s.fmu.setReal
        s.call(f"set {name}", setter, [s.vr[name]], [value])
    s.call("exit", s.fmu.exitInitializationMode)
    return s


@pytest.mark.parametrize("name", ["ACT", "ExtAct", "ProcAct"])
@pytest.mark.parametrize("fault, start, end", CASES)
def test_fmi2_fault_end_not_after_start_is_fmi2error(fmus, name, fault, start, end):
    if name == "ProcAct" and fault == 19:
        fault = 13  # f19 is not modelled by ProcAct (a different refusal)
    with pytest.raises(FmuError) as err:
        _init(fmus[name], {"fault": fault, "fault_start": start, "fault_end": end})
    text = str(err.value)
    assert "exit failed" in text and "status 3 (error)" in text, text
    assert "fault_start" in text and ("fault_end" in text or start >= 1e26), text
    assert "[3] " + name + ": invalid parameters" in text  # the log line, status Error
    ok = _init(fmus[name], {"fault": fault, "fault_start": 5.0, "fault_end": 10.0})
    ok.call("doStep", ok.fmu.doStep, 0.0, 1.0)  # the host and the FMU still work
    ok.__exit__(None, None, None)


@pytest.mark.parametrize("fault, start, end", CASES[:2])
def test_fmi3_fault_end_not_after_start_is_fmi3error(fmi3_dist, fault, start, end):
    proc = subprocess.run([str(BIN / "fmpy"), "simulate", str(fmi3_dist / "ACT.fmu"),
                           "--stop-time", "2", "--start-values", "fault", str(fault),
                           "fault_start", str(start), "fault_end", str(end)],
                          capture_output=True, text=True, timeout=300)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 1, out
    assert "fmi3ExitInitializationMode failed with status 3 (error)" in out, out
    assert f"fault_end ({end:g} s) must be after fault_start ({start:g} s)" in out, out
