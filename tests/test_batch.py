"""Lockstep batches (issue 20): every lane of :func:`dablib_fmi.sim.batch.dgen_batch` bit for bit.

* Each of the 49 DGen reference files (tests/test_dgen_reference.py: independent data, exact
  values) is reproduced as a lane of a batch, with 4 and with 8 lanes per batch.  The lanes of a
  batch mix faults, modes and horizons (a file is compared over the rows of its lane's horizon);
  ode4 and ode5 lanes run in separate batches (a batch shares its solver).
* One scenario with 8 different noise seeds in one batch equals 8 scalar :func:`dgen` runs.

Values are compared as raw 64-bit patterns, as in tests/test_dgen_reference.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_dgen_reference import (
    CASES,
    _name,
    assert_bits_equal,
    read_reference,
    reference_dir,  # noqa: F401 - the session fixture
)
from test_workbench import dask_cluster  # noqa: F401 - the Dask fixture

from dablib_fmi import dgen
from dablib_fmi.sim.batch import BatchRun, dgen_batch, dgen_seeds

#: Lane horizons [s], cycled over the lanes of a batch: all after the faults' start (900 s).
HORIZONS = (1000.0, 985.0, 1000.0, 940.0, 960.0, 1000.0, 910.0, 1000.0)


def _lanes(solver: str, width: int) -> list[list[tuple[int, str, float]]]:
    """The reference cases of ``solver`` in batches of ``width`` lanes (fault, mode, t_stop).

    The cases are taken with a stride coprime to their count, so that neighbouring lanes have
    different faults and modes; the last batch is filled up with the first cases again (every
    lane is compared with its file)."""
    cases = [(f, m) for f, m, s in CASES if s == solver]
    n = len(cases)
    stride = 7 if np.gcd(7, n) == 1 else 1
    order = [cases[(i * stride) % n] for i in range(n)]
    pad = (-n) % width
    order += [order[i % n] for i in range(pad)]
    lanes = [(f, m, HORIZONS[i % len(HORIZONS)]) for i, (f, m) in enumerate(order)]
    return [lanes[i:i + width] for i in range(0, len(lanes), width)]


BATCHES = [(solver, width, b) for width in (4, 8) for solver in ("ode4", "ode5")
           for b in _lanes(solver, width)]


@pytest.mark.reference
@pytest.mark.slow
@pytest.mark.parametrize("solver, width, lanes", BATCHES,
                         ids=[f"N{w}-{s}-batch{i}" for i, (s, w, _) in enumerate(BATCHES)])
def test_reference_files_as_lanes(reference_dir, solver, width, lanes):  # noqa: F811
    """Every lane of a mixed batch equals its reference file over the lane's horizon."""
    assert len(lanes) == width
    runs = [BatchRun(f or None, m, t) for f, m, t in lanes]
    results = dgen_batch(runs, solver=solver, lanes=width)
    assert len(results) == width
    for (f, m, t), res in zip(lanes, results):
        ref = read_reference(reference_dir / _name(f, m, solver))
        n = int(t) + 1
        assert_bits_equal(res, ref, n, f"{_name(f, m, solver)} as a lane to {t} s")


def test_every_reference_file_is_a_lane_at_both_widths():
    """The batches above cover all 49 reference files, with N = 4 and with N = 8."""
    for width in (4, 8):
        covered = {(f, m, s) for s, w, b in BATCHES if w == width for f, m, _ in b}
        assert covered == set(CASES) and len(covered) == 49
        assert all(len(b) == width for s, w, b in BATCHES if w == width)
        # lanes of one batch mix faults and horizons
        assert all(len({f for f, _, _ in b}) > 1 and len({t for _, _, t in b}) > 1
                   for s, w, b in BATCHES if w == width)


@pytest.mark.slow
def test_eight_noise_seeds_in_one_batch_equal_eight_scalar_runs():
    """f1 abrupt-large (fault from 900 s) with 8 noise seeds: one batch, every bit of 8 runs."""
    seeds = [0, 1, 2, 7, 12345, 99991, 2**30, 2**31 - 1]
    t_stop = 910.0
    results = dgen_seeds(1, "abrupt-large", seeds, t_stop, lanes=8)
    assert len(results) == 8
    firsts = set()
    for s, res in zip(seeds, results):
        ref = dgen(1, "abrupt-large", t_stop, noise_seed=s)
        assert res.meta == ref.meta
        assert res.names == ref.names and len(res) == len(ref) == 911
        for c in ref.names:
            assert np.array_equal(res[c].view(np.uint64), ref[c].view(np.uint64)), (s, c)
        firsts.add(float(res["P1_meas"][1]))
    assert len(firsts) == 8  # eight different noise realisations


def test_lanes_of_unequal_horizons_and_the_scalar_switch(monkeypatch):
    """Short lanes (0 s, 3 s, 7 s) in one batch: the scalar rows, also with DABLIB_FMI_BATCH=0."""
    runs = [(13, "incipient", 7.0, 3), (None, "abrupt-small", 0.0, 0), (12, "abrupt-large", 3.0)]
    got = dgen_batch(runs, lanes=4, solver="ode5")
    monkeypatch.setenv("DABLIB_FMI_BATCH", "0")
    off = dgen_batch(runs, lanes=4, solver="ode5")
    for r, a, b in zip(runs, got, off):
        ref = dgen(r[0], r[1], r[2], solver="ode5", noise_seed=r[3] if len(r) > 3 else 0)
        assert len(a) == int(r[2]) + 1
        for c in ref.names:
            assert np.array_equal(a[c].view(np.uint64), ref[c].view(np.uint64)), (r, c)
            assert np.array_equal(b[c].view(np.uint64), ref[c].view(np.uint64)), (r, c)


@pytest.mark.parametrize("runs, lanes, match", [
    ([(4, "abrupt-small")], 4, r"runs\[0\].*allowed modes for f4: incipient"),
    ([(1, "abrupt-large", 2.5)], 4, r"runs\[0\].*t_stop"),
    ([(1, "abrupt-large", 2.0, -1)], 4, r"runs\[0\].*noise_seed"),
    ([(1,)], 4, r"runs: each run must be"),
    ([(1, "abrupt-large")], 0, r"lanes must be an integer 1 \.\.\. 64"),
    ([(1, "abrupt-large")], True, r"lanes must be an integer"),
])
def test_bad_runs_are_refused_naming_them(runs, lanes, match):
    with pytest.raises(ValueError, match=match):
        dgen_batch(runs, lanes=lanes)


# ---- the workbench: batches change no byte of any file ---------------------------------------

def _hashes(out) -> dict[str, str]:
    import json

    doc = json.loads((out / "manifest.json").read_text())
    return {r["run_id"]: {f: d["sha256"] for f, d in r["files"].items()} for r in doc["runs"]}


@pytest.mark.requires("pyarrow")  # the default Parquet format
@pytest.mark.workbench
@pytest.mark.parametrize("jobs", [1, 2])
def test_benchmark_files_equal_with_and_without_batches(tmp_path, monkeypatch, jobs):
    """A Step I subset (f1: 3 scenarios, f13: 4, NO FAULT; 2 seeds; 6 s) written with
    batches (in process and in a 2-worker pool) has the same file hashes as without."""
    from dablib_fmi.workbench import plans
    from dablib_fmi.workbench.executors import batch_lanes, plan_tasks
    from dablib_fmi.workbench.manifest import generate

    plan = plans.step1_plan(["f1", "f13"], None, runs=2, t_stop=6.0)
    cfg = plans.GenConfig(kind="benchmark", step="1", engine="core", formats=("parquet", "csv"))
    monkeypatch.delenv("DABLIB_FMI_BATCH", raising=False)
    assert batch_lanes() == 8 and batch_lanes(True) == 8 and batch_lanes(False) == 1
    tasks = plan_tasks(plan, cfg, jobs)  # default: batches
    assert sorted(s.run_id for t in tasks for s in t) == sorted(s.run_id for s in plan)
    assert max(len(t) for t in tasks) > 1 and len(tasks) >= jobs  # batches, for every worker
    assert max(len(t) for t in plan_tasks(plan, cfg, jobs, batch_lanes(False))) == 1
    generate(plan, tmp_path / "on", cfg, jobs=jobs, progress=False)
    generate(plan, tmp_path / "off", cfg, jobs=jobs, progress=False, batch=False)
    on, off = _hashes(tmp_path / "on"), _hashes(tmp_path / "off")
    assert len(on) == 16 and on == off
    monkeypatch.setenv("DABLIB_FMI_BATCH", "0")
    assert batch_lanes() == 1 and batch_lanes(True) == 8


def test_fmu_engine_runs_are_never_batched():
    from dablib_fmi.workbench import plans
    from dablib_fmi.workbench.executors import plan_tasks

    plan = plans.step1_plan(["f1"], None, t_stop=6.0)
    cfg = plans.GenConfig(kind="benchmark", step="1", engine="fmu")
    assert [len(t) for t in plan_tasks(plan, cfg, 1, 8)] == [1] * 4


def test_cordgen_lanes_encode_the_bytes_of_scalar_runs():
    """CorDGen runs with one FGen segment (and none) as lanes: the same file bytes."""
    from dablib_fmi import FaultSchedule
    from dablib_fmi.workbench.plans import GenConfig, RunSpec
    from dablib_fmi.workbench.runs import batchable, execute, execute_batch

    cfg = GenConfig(kind="hidden", step="hidden", engine="core", formats=("csv",))
    specs = [RunSpec(run_id=f"r{i}", scenario_id=f"s{i}", kind="cordgen", fault=f.fault,
                     mode="custom", seed=seed, t_stop=t, faults=(f.record(),) if f.fault else (),
                     labels=labels)
             for i, (f, seed, t, labels) in enumerate([
                 (FaultSchedule(7, 0.6, 2.0), 3, 5.0, True),
                 (FaultSchedule(), 0, 4.0, True),
                 (FaultSchedule(19, 0.8, 1.0, development_time=3.0, direction=-1), 9, 6.0, False)])]
    assert all(batchable(s, cfg) for s in specs)
    got = execute_batch(specs, cfg)
    for spec, res in zip(specs, got):
        assert res["files"] == execute(spec, cfg)["files"], spec.run_id


@pytest.mark.workbench
@pytest.mark.integration
def test_dask_batches_and_the_cli_flag_write_the_same_files(dask_cluster, tmp_path):  # noqa: F811
    """`benchmark --batch` on a Dask cluster of two workers: the files of a run without."""
    import json

    from dablib_fmi.cli import main

    args = ["benchmark", "--faults", "1,13", "--t-stop", "6", "--engine", "core", "--runs", "2",
            "--csv", "--no-progress"]
    assert main([*args, "--out", str(tmp_path / "dask"), "--scheduler", dask_cluster,
                 "--batch"]) == 0
    assert main([*args, "--out", str(tmp_path / "one"), "--jobs", "1"]) == 0
    on, off = _hashes(tmp_path / "dask"), _hashes(tmp_path / "one")
    assert len(on) == 16 and on == off
    doc = json.loads((tmp_path / "dask" / "manifest.json").read_text())
    assert "batch" not in doc["command"]
