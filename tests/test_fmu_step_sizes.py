"""Communication steps of varying size through one FMU (fmi2DoStep, interface.md §2).

A master may change the communication step between calls, or send one that is not a whole
multiple of the solver step (refused: fmi2Error, nothing changed).  The ProcTran FMU draws one
noise value per 0.0025 s sample (blocks.md §3.2), so its output after each step pins how many
samples every accepted step took: each is compared bit for bit with the core's ProcTran
sampled at t = k*0.0025 s, k = 0 (the initial output), 1, 2, ...  The slave remembers the
last step it checked (a fixed-step master repeats it); these cases alternate sizes so that
memory is exercised.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("fmpy")
from fmpy.fmi1 import FMICallException  # noqa: E402

from dablib_fmi.sim.process import ProcTran  # noqa: E402

H = 0.0025
#: (communication step [s], accepted?) in call order
STEPS = [(0.01, True), (0.0101, False), (0.02, True), (0.0101, False), (0.01, True),
         (1e20, False), (0.0025, True), (0.0, False), (0.01, True), (0.02, True)]
X, SCALE, SEED = 0.37, 2.0, 4242


def _core(n_samples: int) -> list[float]:
    """y at k = 0..n_samples of the core's ProcTran (noise on, no fault)."""
    tran = ProcTran(SCALE, SEED, True, 0)
    return [tran.measure(k * H, X) for k in range(n_samples + 1)]


def test_steps_of_changing_size_take_the_right_number_of_samples(fmus):
    from dablib_fmi.fmi.host import FmuSession

    total = sum(round(dt / H) for dt, ok in STEPS if ok)
    want = _core(total)
    with FmuSession(fmus["ProcTran"]) as s:
        s.call("setup", s.fmu.setupExperiment, None, 0.0)
        s.call("enter", s.fmu.enterInitializationMode)
        s.fmu.setReal([s.vr["scale"]], [SCALE])
        s.fmu.setInteger([s.vr["seed"]], [SEED])
        s.fmu.setReal([s.vr["x"]], [X])
        s.call("exit", s.fmu.exitInitializationMode)
        t, k = 0.0, 0
        assert s.fmu.getReal([s.vr["y"]])[0] == want[0]
        for dt, ok in STEPS:
            before = s.fmu.getReal([s.vr["y"]])[0]
            if ok:
                s.call("step", s.fmu.doStep, t, dt)
                t, k = t + dt, k + round(dt / H)
                got = s.fmu.getReal([s.vr["y"]])[0]
                assert np.float64(got).view(np.int64) == np.float64(want[k]).view(
                    np.int64), (dt, k, got, want[k])
            else:
                with pytest.raises(FMICallException, match="status 3"):
                    s.fmu.doStep(t, dt)
                assert s.fmu.getReal([s.vr["y"]])[0] == before, dt  # nothing changed
        refused = [line for line in s.log if "communication step size" in line]
        assert len(refused) == 4, s.log
        assert sum("not an integer multiple of step_size = 0.0025 s" in m for m in refused) == 2
        assert any("is too long" in m for m in refused) and any("> 0 s" in m for m in refused)
