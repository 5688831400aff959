"""The FMUs' notice of a cold numba cache (issue 14): "compiling the model kernel, ...".

Cold means no numba index file of the kernel in the folder of the current cache key
(:func:`dablib_fmi.model.kernel_cache_cold`); these tests construct the slaves in a fresh
process and compile nothing: the cold compile they assert on is the session's cold start
(conftest ``cold_start``, shared with test_native_layer.py and test_fmu_portable.py).
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import require

from dablib_fmi.model import kernel_cache_cold

FMU_SRC = Path(__file__).resolve().parent.parent / "fmu_src"
NOTICE = "compiling the model kernel, first use on this machine"

_CHILD = """
import json, sys
sys.path.insert(0, {src!r})
from dablib_fmi.model import kernel_cache_cold
from dablib_fmi_act_slave import ACT
from dablib_fmi_tank_slave import Tank
act = ACT(instance_name="a", resources=None)
tank = Tank(instance_name="t", resources=None)
print(json.dumps(dict(cached=not kernel_cache_cold(),
                      act=[m.msg for m in act.log_queue], tank=[m.msg for m in tank.log_queue],
                      status=[[int(m.status), m.category] for m in act.log_queue])))
"""


#: One compiled call: the cache of this machine is cold before and filled after it.
_COMPILE = ("from dablib_fmi import dgen; from dablib_fmi.model import kernel_cache_cold as c;"
            "assert c(); dgen(1, 'abrupt-large', t_stop=1.0); assert not c()")


def _construct(**env: str) -> dict:
    require("pythonfmu")
    out = subprocess.run([sys.executable, "-c", _CHILD.format(src=str(FMU_SRC))],
                         env=dict(os.environ, **env), capture_output=True, text=True,
                         check=True, timeout=120)
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_empty_cache_logs_the_compile_notice(tmp_path):
    """An empty NUMBA_CACHE_DIR: ACT (kernel) says it compiles, Tank (no kernel) does not."""
    require("numba")
    got = _construct(NUMBA_CACHE_DIR=str(tmp_path), DABLIB_FMI_JIT="1")
    assert got["cached"] is False
    notes = [m for m in got["act"] if NOTICE in m]
    assert len(notes) == 1 and re.fullmatch(rf"ACT: {NOTICE}, ~\d+ s", notes[0]), notes
    # fmi2Warning (= 1, FMI 2.0 §2.1.3: shown to the user even with debug logging off)
    assert got["status"][got["act"].index(notes[0])] == [1, "logStatusWarning"]
    assert not any(NOTICE in m for m in got["tank"])
    assert list(tmp_path.rglob("*.nbi")) == []  # nothing was compiled


@pytest.mark.integration
def test_filled_cache_and_interpreted_path_log_nothing(cold_start, tmp_path):
    """After one compiled call the index files exist (no notice); interpreted, no notice.

    The compiled call is the session's cold start (conftest ``cold_start``: ACT.fmu's first
    process on an empty HOME, the FMUs' bundled copy of the package): ACT logged the notice
    (the cache was cold, :func:`kernel_cache_cold`), compiled, and left index files of
    ``kernel._steps`` only; ExtAct, ProcAct and DGen, constructed after it, logged none (the
    cache was no longer cold).  The package's own slaves constructed on a filled cache (this
    machine's, which any kernel run fills) log none either."""
    require("numba")
    notices = {name: re.findall(rf"status=1: {name}: {NOTICE}", run["stdout"])
               for name, run in cold_start.runs.items()}
    assert notices == {"ACT": [f"status=1: ACT: {NOTICE}"], "ExtAct": [], "ProcAct": [],
                       "DGen": []}, notices
    # the one entry point; its helpers are linked into it as IR, not compiled on their own
    nbi = list(cold_start.numba_cache().rglob("*.nbi"))
    assert {p.name.split("-")[0] for p in nbi} == {"kernel._steps"}, nbi
    from dablib_fmi.model._jit import cache_folder

    if kernel_cache_cold():  # a new machine where no kernel ran yet: fill its cache
        subprocess.run([sys.executable, "-c", _COMPILE], check=True, timeout=900)
    got = _construct(NUMBA_CACHE_DIR=os.path.dirname(cache_folder()), DABLIB_FMI_JIT="1")
    assert got["cached"] is True and not any(NOTICE in m for m in got["act"])
    got = _construct(NUMBA_CACHE_DIR=str(tmp_path / "empty"), DABLIB_FMI_JIT="0")
    assert got["cached"] is True and not any(NOTICE in m for m in got["act"])


_FMU_CHILD = """
import json, sys
from dablib_fmi.fmi.host import FmuSession
with FmuSession(sys.argv[1], "cold") as s:  # fmpy's default: loggingOn = fmi2False
    status = s.fmu.setupExperiment(None, 0.0)
    print(json.dumps(dict(status=status, log=list(s.log))))
"""


def test_fmu_shows_the_notice_with_logging_off(fmus, tmp_path):
    """Through ACT.fmu (its shim), debug logging off, a cold cache: the host's logger gets the
    notice as fmi2Warning (1), and the call that delivers it, the first after fmi2Instantiate,
    returns fmi2OK: a notice is a log message, the status is what the call achieved (FMI 2.0
    §2.1.3; issue 18 item 1: fmusim stopped on the Warning).  Nothing is compiled."""
    require("numba")
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cold"), DABLIB_FMI_JIT="1")
    out = subprocess.run([sys.executable, "-c", _FMU_CHILD, str(fmus["ACT"])], env=env,
                         capture_output=True, text=True, check=True, timeout=300)
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["status"] == 0
    notes = [line for line in got["log"] if NOTICE in line]
    assert len(notes) == 1 and re.fullmatch(rf"\[1\] ACT: {NOTICE}, ~\d+ s", notes[0]), got
