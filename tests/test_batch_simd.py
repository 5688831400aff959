"""The vectorised lockstep kernel (issue 20): every fault's path through the lanes' workspace.

tests/test_batch.py checks the DGen reference files as lanes (faults from 900 s).  Here every
one of the 19 faults (and none) acts from 1 s on, abrupt and incipient, rising and falling,
some ending again, so that within a few seconds each fault input of the vectorised stage
pieces (``kernel._lanes_front``/``_lanes_rod``/``_lanes_rates``) changes from stage to stage.
Each lane must equal the scalar kernel's run of the same schedule and seed (``cordgen``,
itself checked against the reference data) bit for bit.  20 lanes run as groups of 8, 8 and
4 (:data:`dablib_fmi.model.kernel.BATCH_WIDTHS`); 1 and 5 lanes run padded to 4 and 8.
The SLP vectoriser is on for the batch kernel's compile only: never in numba's settings of a
process after it, nor in the environment of a single-run process.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
import pytest

from dablib_fmi import FaultSchedule
from dablib_fmi.model import kernel as K
from dablib_fmi.sim.batch import run_lanes
from dablib_fmi.sim.blocks import cordgen


def _lanes() -> list[tuple[FaultSchedule, float, int]]:
    """(schedule, t_stop, seed): f1 ... f19 from 1 s and NO FAULT, mixed kinds and horizons."""
    lanes = []
    for i in range(1, 20):
        incipient = i % 2 == 1
        sched = FaultSchedule(i, 0.3 + 0.035 * i, 1.0,
                              end=5.0 if i % 5 == 0 else math.inf,
                              development_time=3.0 if incipient else 0.0,
                              direction=-1 if i % 3 == 0 else 1)
        lanes.append((sched, 4.0 + (i % 5), 100 + i))
    lanes.append((FaultSchedule(), 6.0, 7))
    return lanes


def _assert_lane_equal(got, ref, what):
    assert got.names == ref.names and len(got) == len(ref), what
    for c in ref.names:
        assert np.array_equal(got[c].view(np.uint64), ref[c].view(np.uint64)), (what, c)


@pytest.mark.parametrize("solver", ["ode4", "ode5"])
def test_every_fault_as_a_lane_equals_its_scalar_run(solver):
    lanes = _lanes()
    results = run_lanes(lanes, solver=solver)
    assert len(results) == 20
    moved = 0
    for (sched, t_stop, seed), res in zip(lanes, results):
        ref = cordgen(sched, t_stop, solver=solver, noise_seed=seed)
        _assert_lane_equal(res, ref, f"f{sched.fault} {solver}")
        moved += bool(np.any(res["f"] != 0.0))
    assert moved == 19  # every scheduled fault acted within its lane's horizon


@pytest.mark.parametrize("n", [1, 5])
def test_small_batches_run_padded_to_a_compiled_width(n):
    assert K.batch_width(n) == (4 if n <= 4 else 8)
    lanes = _lanes()[::3][:n]
    for (sched, t_stop, seed), res in zip(lanes, run_lanes(lanes, solver="ode4")):
        _assert_lane_equal(res, cordgen(sched, t_stop, noise_seed=seed), f"f{sched.fault}")


def test_batch_widths():
    assert K.BATCH_WIDTHS == (4, 8)
    assert [K.batch_width(n) for n in (1, 4, 5, 8, 9, 64)] == [4, 4, 8, 8, 8, 8]


# ---- the SLP vectoriser: on for the batch kernel's compile only ------------------------------

@pytest.mark.requires("numba")
def test_slp_is_on_only_while_the_batch_kernel_compiles(monkeypatch):
    """numba's SLP setting is switched on around the batch kernel's compile and restored; the
    environment never gets NUMBA_SLP_VECTORIZE; DABLIB_FMI_SLP=0 leaves it off."""
    from numba.core import config

    from dablib_fmi.model._jit import slp_vectorized

    before = config.SLP_VECTORIZE
    assert before == 0  # numba's default: nothing here set it process-wide
    assert slp_vectorized(lambda: config.SLP_VECTORIZE) == 1
    assert config.SLP_VECTORIZE == before
    run_lanes([(FaultSchedule(), 1.0, 0)] * 2)
    assert config.SLP_VECTORIZE == before and "NUMBA_SLP_VECTORIZE" not in os.environ
    monkeypatch.setenv("DABLIB_FMI_SLP", "0")
    assert slp_vectorized(lambda: config.SLP_VECTORIZE) == before


@pytest.mark.requires("numba")
def test_a_single_run_process_never_sees_slp(tmp_path):
    """A process that imports dablib_fmi for one run (as an FMU host does) keeps numba's
    defaults: SLP off in numba's config and absent from the environment."""
    code = ("import os, dablib_fmi\n"
            "from numba.core import config\n"
            "dablib_fmi.dgen(1, 'abrupt-large', 1.0)\n"
            "print(config.SLP_VECTORIZE, 'NUMBA_SLP_VECTORIZE' in os.environ)\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_SLP_VECTORIZE"}
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    assert out == ["0", "False"]
