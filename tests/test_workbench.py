"""The benchmark workbench: data sets (manifest, resume, --jobs, Dask), hidden sets, scoring.

Generation tests use short runs (``--t-stop``) of a few scenarios; the expected scoring values
are copied from spec/performance-indexes.md §6 (none was produced with the code under test).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import EXV_FS, EXV_K, EXV_T, TextStream, pulse, require

from dablib_fmi.cli import main
from dablib_fmi.model.faults import FaultSchedule
from dablib_fmi.sim.blocks import cordgen, dgen, run_cordgen
from dablib_fmi.workbench.hidden import load_scenarios
from dablib_fmi.workbench.manifest import load_manifest
from dablib_fmi.workbench.progress import Progress
from dablib_fmi.workbench.runs import read_run

pytestmark = pytest.mark.workbench

REPO = Path(__file__).resolve().parents[1]
SUBSET = ["--faults", "13,16", "--modes", "abrupt-medium,incipient", "--t-stop", "930",
          "--runs", "2", "--engine", "core"]
SUBSET_IDS = sorted(f"{s}_seed{k}" for s in ("f13-abrupt-medium", "f13-incipient",
                                              "f16-abrupt-medium", "none-abrupt-small")
                    for k in (0, 1))


def sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def tree(path: Path) -> dict[str, str]:
    """{relative path: sha256} of every file below ``path``."""
    return {str(p.relative_to(path)): sha(p) for p in sorted(path.rglob("*")) if p.is_file()}


def bench(out: Path, *extra: str) -> int:
    return main(["benchmark", "--out", str(out), *SUBSET, "--no-progress", *extra])


@pytest.fixture(scope="module")
def subset(tmp_path_factory) -> Path:
    """The reference subset, generated in this process (--jobs 1), Parquet + CSV."""
    require("pyarrow")
    out = tmp_path_factory.mktemp("sets") / "s1"
    assert bench(out, "--jobs", "1", "--csv") == 0
    return out


# --------------------------------------------------------------------------------------------
# Generation and manifest
# --------------------------------------------------------------------------------------------


def test_manifest_records_every_run_with_hashes(subset):
    m = load_manifest(subset)
    assert m["status"] == "complete" and m["kind"] == "benchmark"
    assert m["package"]["name"] == "dablib-fmi" and m["package"]["version"]
    assert m["config"] == {"kind": "benchmark", "step": "1", "engine": "core", "solver": "ode4",
                           "step_size": 0.0025, "formats": ["parquet", "csv"],
                           "subdir": "runs", "sample_interval": 1.0}
    assert sorted(r["run_id"] for r in m["runs"]) == SUBSET_IDS
    units = {c["name"]: c.get("unit") for c in m["columns"]}
    assert units["t"] == "s" and units["F_meas"] == "1" and "seed" in units
    for r in m["runs"]:
        assert r["rows"] == 931 and r["t_start"] == 0.0 and r["t_end"] == 930.0
        assert r["zone"]["benchmark"] == "I" and r["zone"]["t_on"] == 300.0
        for f in r["files"].values():
            p = subset / f["path"]
            assert sha(p) == f["sha256"] and p.stat().st_size == f["bytes"]
    seeds = {r["run_id"]: r["seed"] for r in m["runs"]}
    assert seeds["f13-incipient_seed0"] == 0 and seeds["f13-incipient_seed1"] == 1
    inc = next(r for r in m["runs"] if r["run_id"] == "f13-incipient_seed0")
    assert inc["zone"]["t_hor"] == 2400.0
    assert inc["definition"]["fault_schedule"] == {
        "fault": 13, "strength": 1.0, "start": 900.0, "end": None,
        "development_time": 900.0, "direction": 1}
    assert sorted(p.name for p in subset.iterdir()) == ["manifest.json", "runs"]


def test_run_files_are_the_dgen_data_with_labels(subset):
    ref = dgen(13, "incipient", 930.0, noise_seed=1).data
    pq = require("pyarrow.parquet")
    table = pq.read_table(subset / "runs" / "f13-incipient_seed1.parquet")
    assert table.column_names == list(ref.dtype.names) + [
        "scenario_id", "run_id", "fault", "mode", "seed"]
    assert table.schema.field("t").metadata[b"unit"] == b"s"
    for name in ref.dtype.names:
        assert np.array_equal(table.column(name).to_numpy(), ref[name]), name
    assert set(table.column("mode").to_pylist()) == {"incipient"}
    assert set(table.column("seed").to_pylist()) == {1}
    assert set(table.column("fault").to_pylist()) == {13}
    csv = read_run(subset / "runs" / "f13-incipient_seed1.csv")  # repr floats: exact
    for name in ref.dtype.names:
        assert csv[name].tobytes() == ref[name].tobytes(), name
    assert csv["run_id"][0] == "f13-incipient_seed1"
    # distinct seeds give distinct noise; the reference run is fault-free
    other = read_run(subset / "runs" / "f13-incipient_seed0.parquet")
    assert not np.array_equal(other["F_meas"], csv["F_meas"])
    assert not read_run(subset / "runs" / "none-abrupt-small_seed0.parquet")["f"].any()


@pytest.mark.slow
def test_consistency_jobs_2_gives_identical_files(subset, tmp_path):
    out = tmp_path / "j2"
    assert bench(out, "--jobs", "2", "--csv") == 0
    assert tree(out / "runs") == tree(subset / "runs")


def test_resume_regenerates_only_missing_or_damaged_runs(subset, tmp_path, capsys):
    out = tmp_path / "resume"
    shutil.copytree(subset, out)
    runs = out / "runs"
    (runs / "f13-incipient_seed1.parquet").unlink()  # lost file
    with open(runs / "f16-abrupt-medium_seed0.csv", "ab") as fh:  # damaged file
        fh.write(b"0.0\n")
    (runs / ".f13-abrupt-medium_seed0.parquet.x1y2.part").write_bytes(b"half")  # killed write
    (out / ".manifest.json.k3j4.part").write_text("{")
    m = json.loads((out / "manifest.json").read_text())  # killed before the manifest update
    m["runs"] = [r for r in m["runs"] if r["run_id"] != "none-abrupt-small_seed1"]
    (out / "manifest.json").write_text(json.dumps(m))
    kept = {p.name: p.stat().st_mtime_ns for p in runs.iterdir()
            if p.stem.split(".")[0] not in ("f13-incipient_seed1", "f16-abrupt-medium_seed0",
                                            "none-abrupt-small_seed1") and "part" not in p.name}
    capsys.readouterr()
    assert bench(out, "--jobs", "1", "--csv") == 0
    assert "3 run(s) generated, 5 skipped" in capsys.readouterr().out
    assert tree(runs) == tree(subset / "runs")
    assert {p: (runs / p).stat().st_mtime_ns for p in kept} == kept  # untouched
    assert load_manifest(out)["status"] == "complete"
    assert sorted(p.name for p in out.iterdir()) == ["manifest.json", "runs"]


#: ``dablib-fmi ARGS`` in which every run after the first waits (writing ``HELD`` first) to
#: be killed: the kill lands between the first commit and the last, however fast the machine.
_HOLD_AFTER_FIRST = """
import pathlib, sys, time
from dablib_fmi.workbench import manifest
real, calls = manifest.execute_batch, []
def held(*args):
    calls.append(1)
    if len(calls) > 1:
        pathlib.Path(sys.argv[1]).write_text("held")
        time.sleep(120)
    return real(*args)
manifest.execute_batch = held
from dablib_fmi.cli import main
sys.exit(main(sys.argv[2:]))
"""


@pytest.mark.usefixtures("pyarrow")
@pytest.mark.slow
def test_resume_after_a_real_kill(tmp_path):
    out = tmp_path / "killed"
    held = tmp_path / "HELD"
    args = ["benchmark", "--out", str(out), "--faults", "4,17", "--modes", "incipient",
            "--t-stop", "2500", "--engine", "core", "--jobs", "1", "--no-batch"]  # per run
    proc = subprocess.Popen([sys.executable, "-c", _HOLD_AFTER_FIRST, str(held), *args],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while not held.exists() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.05)
        if not held.exists():
            pytest.fail(f"the second run did not start within 120 s (exit {proc.poll()})")
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
    m = load_manifest(out)
    assert m["status"] == "incomplete" and len(m["runs"]) == 1  # the first run, committed
    assert main(args) == 0
    m = load_manifest(out)
    assert m["status"] == "complete" and len(m["runs"]) == 3
    ref = dgen(17, "incipient", 2500.0).data
    got = read_run(out / "runs" / "f17-incipient_seed0.parquet")
    assert all(got[n].tobytes() == ref[n].tobytes() for n in ref.dtype.names)
    for r in m["runs"]:
        assert sha(out / r["files"]["parquet"]["path"]) == r["files"]["parquet"]["sha256"]


def test_consistency_engine_fmu_writes_the_same_files(subset, tmp_path, fmu_dist):
    """--engine fmu (DGen.fmu found where the first-use build puts it, see conftest.py)."""
    out = tmp_path / "fmu"
    assert main(["benchmark", "--out", str(out), "--faults", "13", "--modes", "incipient",
                 "--t-stop", "930", "--no-reference", "--engine", "fmu", "--jobs", "1"]) == 0
    m = load_manifest(out)
    assert m["config"]["engine"] == "fmu"
    assert m["fmu"]["model_identifier"] == "DGen" and len(m["fmu"]["sha256"]) == 64
    assert m["fmu"]["guid"] and m["environment"]["fmpy"]
    name = "f13-incipient_seed0.parquet"
    assert sha(out / "runs" / name) == sha(subset / "runs" / name)


# --------------------------------------------------------------------------------------------
# Dask distributed: a scheduler and two workers on loopback, started here
# --------------------------------------------------------------------------------------------


@pytest.fixture
def dask_cluster(tmp_path):
    require("distributed")
    from distributed import Client

    sched_file = tmp_path / "scheduler.json"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    dask = [sys.executable, "-m", "dask"]
    procs = [subprocess.Popen(
        dask + ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                "--scheduler-file", str(sched_file)], env=env, cwd=tmp_path,
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        for i in range(2):
            procs.append(subprocess.Popen(
                dask + ["worker", address, "--nthreads", "1", "--no-dashboard", "--no-nanny",
                        "--name", f"w{i}", "--local-directory", str(tmp_path / f"w{i}")],
                env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        # the workers run without a nanny (one process each, nothing left behind by a kill):
        # killed at once, not shut down gracefully (seconds each, not the test's point)
        for p in reversed(procs):
            if p is procs[0]:
                p.terminate()
            else:
                p.kill()
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


@pytest.mark.slow
@pytest.mark.integration
def test_consistency_dask_cluster_gives_the_same_files_and_resumes(dask_cluster, subset, tmp_path,
                                                                   capsys):
    out = tmp_path / "dask"
    assert bench(out, "--scheduler", dask_cluster, "--csv") == 0
    assert tree(out / "runs") == tree(subset / "runs")
    hosts = {r["host"] for r in load_manifest(out)["runs"]}
    assert hosts  # recorded per run
    (out / "runs" / "f16-abrupt-medium_seed1.parquet").unlink()
    capsys.readouterr()
    assert bench(out, "--scheduler", dask_cluster, "--csv") == 0
    assert "1 run(s) generated, 7 skipped" in capsys.readouterr().out
    assert tree(out / "runs") == tree(subset / "runs")


# --------------------------------------------------------------------------------------------
# CorDGen with several faults, custom scenarios, hidden data sets
# --------------------------------------------------------------------------------------------

TOML = """
[defaults]
t_stop = 1000
t_on = 300

[[scenario]]
name = "S2-SF-1"
faults = [
  { fault = "f16", strength = 0.4, start = 400, end = 600 },
  { fault = 18, strength = 1.0, start = 700, development_time = 200 },
]

[[scenario]]
name = "S2-SF-2"
t_stop = 200
t_on = 50
"""


def test_consistency_run_cordgen_single_fault_equals_cordgen_and_segments_switch_exactly():
    a = FaultSchedule(16, 0.4, 400.0, 600.0)
    b = FaultSchedule(18, 1.0, 700.0, math.inf, 200.0)
    one, lab1 = run_cordgen([a], 1000.0, noise_seed=3)
    assert one.tobytes() == cordgen(a, 1000.0, noise_seed=3).data.tobytes()
    assert set(lab1) == {16}
    two, lab2 = run_cordgen([b, a], 1000.0, noise_seed=3)  # any order: sorted by start
    assert two[:701].tobytes() == one[:701].tobytes()  # identical until f18 starts
    assert two["f"][800] == pytest.approx(0.5) and two["f"][500] == 0.4
    assert list(lab2[[0, 599, 600, 1000]]) == [16, 16, 18, 18]
    wired, _ = run_cordgen([a, b], 1000.0, as_wired=True)
    assert wired["f"][500] == 0.4
    free = cordgen(FaultSchedule(), 1000.0).data
    assert all(wired[n].tobytes() == free[n].tobytes() for n in ("X_meas", "F_meas", "P1_meas"))


@pytest.mark.usefixtures("pyarrow")
def test_custom_scenarios_are_labelled_and_scored_in_zone_other(tmp_path):
    sc = tmp_path / "custom.toml"
    sc.write_text(TOML)
    out = tmp_path / "custom"
    assert main(["benchmark", "--scenarios", str(sc), "--out", str(out), "--jobs", "1"]) == 0
    m = load_manifest(out)
    assert m["config"]["step"] == "custom" and m["config"]["engine"] == "core"
    rec = {r["run_id"]: r for r in m["runs"]}["S2-SF-1_seed0"]
    assert rec["zone"] == {"benchmark": "Other", "t_on": 300.0, "t_hor": 1000.0}
    assert rec["mode"] == "custom"
    run = read_run(out / "runs" / "S2-SF-1_seed0.parquet")
    assert run["fault"][0] == 16 and run["fault"][-1] == 18 and run["mode"][0] == "custom"
    ref, _ = run_cordgen(load_scenarios(sc)[0].faults, 1000.0)
    assert run["F_meas"].tobytes() == ref["F_meas"].tobytes()
    dec = decisions_for(run["t"], (run["f"] != 0).astype(float), shift=3)
    write_csv(tmp_path / "d.csv", dec)
    assert main(["score", "--data", str(out / "runs" / "S2-SF-1_seed0.parquet"),
                 "--decisions", str(tmp_path / "d.csv")]) == 0
    res = json.loads((tmp_path / "d.score.json").read_text())
    assert res["zone"]["benchmark"] == "Other" and res["measured"]["t_from"] == 401.0
    assert res["indexes"]["t_dt"] == 303.0  # last leading edge 704 s: f18 (701 s) + 3 s


@pytest.mark.usefixtures("pyarrow")
def test_hidden_data_without_labels_and_separate_key(tmp_path, capsys):
    sc = tmp_path / "s2.toml"
    sc.write_text(TOML)
    out = tmp_path / "s2"
    assert main(["hidden", "--scenarios", str(sc), "--out", str(out), "--jobs", "1"]) == 0
    key_path = tmp_path / "s2-answer-key.json"
    assert sorted(p.name for p in out.iterdir()) == ["data", "manifest.json"]
    assert sorted(p.name for p in (out / "data").iterdir()) == ["S2-SF-1.parquet",
                                                               "S2-SF-2.parquet"]
    data = read_run(out / "data" / "S2-SF-1.parquet")
    assert list(data) == ["t", "CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas"]
    public = (out / "manifest.json").read_text()
    for secret in ("strength", "noise_seed", "\"faults\"", "development_time"):
        assert secret not in public
    key = json.loads(key_path.read_text())
    e1 = key["scenarios"][0]
    assert e1["name"] == "S2-SF-1" and [f["fault"] for f in e1["faults"]] == [16, 18]
    assert e1["faults"][0]["end"] == 600.0 and e1["faults"][1]["end"] is None
    assert e1["zone"] == {"benchmark": "Other", "t_on": 300.0, "t_hor": 1000.0}
    seed = e1["noise_seed"]
    # drawn at random in the noise_seed range 1 .. 2^31-1 (interface.md §2.1), not DABLib's 0
    assert isinstance(seed, int) and 1 <= seed <= 2**31 - 1
    ref, _ = run_cordgen(load_scenarios(sc)[0].faults, 1000.0, noise_seed=seed)
    assert data["F_meas"].tobytes() == ref["F_meas"].tobytes()
    # resume: same seeds from the key, nothing regenerated
    capsys.readouterr()
    assert main(["hidden", "--scenarios", str(sc), "--out", str(out)]) == 0
    assert "0 run(s) generated, 2 skipped" in capsys.readouterr().out
    # scoring needs the key
    write_csv(tmp_path / "d.csv", decisions_for(data["t"], ref["f"] != 0, shift=5))
    assert main(["score", "--data", str(out / "data" / "S2-SF-1.parquet"),
                 "--decisions", str(tmp_path / "d.csv")]) == 2
    assert "--key" in capsys.readouterr().err
    assert main(["score", "--data", str(out / "data" / "S2-SF-1.parquet"), "--decisions",
                 str(tmp_path / "d.csv"), "--key", str(key_path)]) == 0
    res = json.loads((tmp_path / "d.score.json").read_text())
    assert res["measured"] == {"t_from": 401.0, "t_to": 600.0}
    assert res["moments"]["t_dm"] == 706.0  # t_from + t_dt, last leading edge (f18 + 5 s)


@pytest.mark.requires("jsonschema")
def test_hidden_json_scenario_file(tmp_path):
    sc = tmp_path / "s.json"
    sc.write_text(json.dumps({"scenario": [{"name": "a", "t_stop": 50, "noise_seed": 4,
                                            "faults": [{"fault": 19, "strength": 0.5,
                                                        "start": 20, "end": "inf"}]}]}))
    out = tmp_path / "j"
    assert main(["hidden", "--scenarios", str(sc), "--out", str(out), "--format", "csv",
                 "--key", str(tmp_path / "k.json")]) == 0
    got = read_run(out / "data" / "a.csv")
    ref = cordgen(FaultSchedule(19, 0.5, 20.0, direction=-1), 50.0, noise_seed=4).data
    assert got["F_meas"].tobytes() == ref["F_meas"].tobytes()
    key = json.loads((tmp_path / "k.json").read_text())
    assert key["scenarios"][0]["faults"][0]["direction"] == -1  # DGen's sign for f19


# --------------------------------------------------------------------------------------------
# Scoring: performance-indexes.md §6 through files and the command line
# --------------------------------------------------------------------------------------------


def write_csv(path: Path, cols: dict) -> None:
    names = list(cols)
    with open(path, "w") as fh:
        fh.write(",".join(names) + "\n")
        for row in zip(*(np.asarray(cols[n], dtype=float).tolist() for n in names)):
            fh.write(",".join(map(repr, row)) + "\n")


def decisions_for(t, dd, pid=None, cid=None, ffid=None, f=None, shift: int = 0) -> dict:
    n = len(t)
    dd = np.asarray(dd, dtype=float)
    if shift:
        dd = np.concatenate([np.zeros(shift), dd[:-shift]])
    z = np.zeros(n)
    out = {"t": t, "DD": dd, "PID": z if pid is None else pid, "CID": z if cid is None else cid,
           "FFID": np.ones(n) if ffid is None else ffid}
    fm = np.zeros((n, 19)) if f is None else f
    for i in range(19):
        out[f"f{i + 1}"] = fm[:, i]
    return out


def score_files(tmp_path: Path, t, fs, dec: dict, *opts: str, name: str = "x") -> dict:
    write_csv(tmp_path / f"{name}-run.csv", {"t": t, "f": fs})
    write_csv(tmp_path / f"{name}-dec.csv", dec)
    assert main(["score", "--data", str(tmp_path / f"{name}-run.csv"), "--decisions",
                 str(tmp_path / f"{name}-dec.csv"), *opts]) == 0
    doc = json.loads((tmp_path / f"{name}-dec.score.json").read_text())
    csv_rows = (tmp_path / f"{name}-dec.score.csv").read_text().splitlines()
    assert len(csv_rows) == 2 and csv_rows[0].startswith("run_id,")
    return doc["indexes"]


def check(got: dict, expected: dict) -> None:
    for k, v in expected.items():
        if v == math.inf:
            assert got[k] == "inf", k
        else:
            assert got[k] == pytest.approx(v, abs=1e-6), k


K, T01, FS_EXV = EXV_K, EXV_T, EXV_FS  # the grid and fault strength of PI-spec §6.1 (conftest.py)


@pytest.mark.requires("jsonschema")
def test_score_example_i(tmp_path):
    from dablib_fmi.workbench.picalc import example_v_signals

    s = example_v_signals()
    assert np.array_equal(s["fs"], FS_EXV) and np.array_equal(s["t"], T01)
    got = score_files(tmp_path, T01, FS_EXV,
                      decisions_for(T01, s["DD"], s["PID"], s["CID"], s["FFID"], s["f"]),
                      "--t-on", "0", "--t-hor", "100")
    check(got, {"t_dt": 25, "t_drt": 20, "r_fd": 0.198, "r_td": 0.697395, "fs_d": 1,
                "t_it": 20, "t_irt": -1, "r_fi": 0, "r_ti": 0.0981964, "r_mi": 0.198198,
                "fs_i": 0.804, "dacc": 0.25})


@pytest.mark.requires("jsonschema")
def test_score_examples_ii_and_iii(tmp_path):
    d = pulse(30, 70)
    got = score_files(tmp_path, T01, FS_EXV, decisions_for(T01, d, pid=d), "--t-on", "0",
                      "--t-hor", "100", name="ii")
    check(got, {"t_dt": 5, "t_drt": -1, "r_fd": 0, "r_td": 0.799599, "fs_d": 0.204,
                "t_it": 5, "t_irt": -1, "r_fi": 0, "r_ti": 0.799599, "r_mi": 0, "fs_i": 0.204})
    d = pulse(20, 70)
    got = score_files(tmp_path, T01, FS_EXV, decisions_for(T01, d, pid=d), "--t-on", "0",
                      "--t-hor", "100", name="ii1")
    assert all(v == -1 for k, v in got.items() if k != "dacc")
    d = np.select([K <= 300, K < 400, K < 800], [0.0, (K - 300) / 100, 1.0], 0.0)
    got = score_files(tmp_path, T01, FS_EXV, decisions_for(T01, d, pid=d), "--t-on", "0",
                      "--t-hor", "100", name="iii")
    check(got, {"t_dt": 9.9, "t_drt": 5, "r_fd": 0.1, "r_td": 0.801603, "fs_d": 0.4,
                "t_it": 9.9, "t_irt": 5, "r_fi": 0.1, "r_ti": 0.801603, "r_mi": 0,
                "fs_i": 0.4, "dacc": 1})


def example_iv() -> tuple[np.ndarray, np.ndarray, dict]:
    k = np.arange(1601)
    t = k * 1.0
    fs = np.where(k >= 901, 0.5, 0.0)
    dd = (((k >= 400) & (k <= 419)) | (k >= 930)).astype(float)
    pid = (k >= 1000).astype(float)
    cid = ((k >= 950) & (k <= 999)).astype(float)
    ffid = (k < 930).astype(float)
    f = np.zeros((len(k), 19))
    f[:, 15], f[:, 11] = pid, cid
    return t, fs, decisions_for(t, dd, pid, cid, ffid, f)


EX_IV = {"t_dt": 29, "t_drt": -1, "r_fd": 0.0332779, "r_td": 0.951505, "fs_d": 0.5,
         "t_it": 99, "t_irt": -1, "r_fi": 0, "r_ti": 0.834448, "r_mi": 0.0417014,
         "fs_i": 0.5, "dacc": 1}


@pytest.mark.requires("jsonschema")
def test_score_example_iv_step_i(tmp_path, capsys):
    t, fs, dec = example_iv()
    got = score_files(tmp_path, t, fs, dec, "--fault", "16", "--mode", "abrupt-medium")
    check(got, EX_IV)
    out = capsys.readouterr().out
    assert "zone I [300, 1500) s" in out and "t_from = 901 s" in out


EDGE = [  # PI-spec §6.6: (fs, dd, extra decisions, t_on, expected)
    ("E1", lambda k: np.where(k >= 5, 0.5, 0.0), lambda k: k >= 5, {}, 0,
     {"t_dt": 0, "r_fd": 0, "r_td": 0, "fs_d": 0.5, "t_it": -1}),
    ("E2", lambda k: np.where(k >= 5, 0.5, 0.0), lambda k: k >= 6, {}, 0,
     {"t_dt": 1, "r_td": 0.928571}),
    ("E3", lambda k: 0 * k, lambda k: (k >= 3) & (k < 6), {}, 0,
     {n: -1 for n in ("t_dt", "t_drt", "r_fd", "r_td", "fs_d", "t_it", "r_mi")} | {"dacc": 1}),
    ("E4", lambda k: np.where(k >= 5, 0.5, 0.0), lambda k: k >= 6, {"FFID": 0}, 0,
     {"t_dt": 1, "r_td": 0.928571, "dacc": math.inf}),
    ("E5", lambda k: 0.5 + 0 * k, lambda k: k >= 6, {}, 2,
     {"t_dt": 4, "r_fd": -1, "r_td": 0.764706}),
    ("E6", lambda k: np.where(k >= 5, 0.5, 0.0), lambda k: k >= 3, {}, 0,
     {"t_dt": -1, "r_fd": -1, "r_td": -1, "fs_d": -1}),
    ("E7", lambda k: np.where(k >= 5, 0.5, 0.0), lambda k: 0 * k,
     {"PID": lambda k: k >= 8, "CID": lambda k: (k >= 10) & (k < 12)}, 0,
     {"t_it": 3, "fs_i": 0.5, "r_mi": 0.105263, "r_fi": -1, "r_ti": -1, "t_irt": -1,
      "t_dt": -1}),
    ("E8", lambda k: np.where(k >= 5, -0.5, 0.0), lambda k: k >= 7,
     {"PID": lambda k: k >= 9}, 0,
     {"t_dt": 2, "fs_d": -0.5, "r_td": 0.857143, "t_it": 4, "fs_i": -0.5, "r_ti": 0.714286,
      "r_mi": 0}),
    ("E9", lambda k: np.where((k >= 5) & (k < 12), 1.0, 0.0),
     lambda k: ((k >= 7) & (k < 10)) | (k >= 14), {}, 0,
     {"t_dt": 2, "t_drt": -1, "r_fd": 0.416667, "r_td": 0.428571}),
]


@pytest.mark.parametrize("case", EDGE, ids=[c[0] for c in EDGE])
@pytest.mark.requires("jsonschema")
def test_score_edge_cases(tmp_path, case):
    name, fs, dd, extra, t_on, expected = case
    k = np.arange(21)
    cols = {n: (v(k) if callable(v) else np.full(21, float(v))) for n, v in extra.items()}
    dec = decisions_for(k * 1.0, dd(k), pid=cols.get("PID"), cid=cols.get("CID"),
                        ffid=cols.get("FFID"))
    got = score_files(tmp_path, k * 1.0, fs(k), dec, "--t-on", str(t_on), "--t-hor", "20",
                      name=name)
    check(got, expected)


@pytest.mark.slow
def test_score_directory_summary_s1_ff_forms(subset, tmp_path, capsys):
    dec_dir = tmp_path / "dec"
    dec_dir.mkdir()
    for rec in load_manifest(subset)["runs"]:
        run = read_run(subset / rec["files"]["parquet"]["path"])
        write_csv(dec_dir / f"{rec['run_id']}.csv",
                  decisions_for(run["t"], run["f"] != 0, pid=run["f"] != 0, shift=2))
    capsys.readouterr()
    assert main(["score", "--data", str(subset), "--decisions", str(dec_dir), "--plot"]) == 0
    md = (dec_dir / "scores" / "summary.md").read_text()
    assert "## S1-FF-f13: f13 — Rod displacement sensor fault" in md
    assert "| index | Abrupt medium | Incipient |" in md
    assert "## S1-FF-f16" in md and "S1-FF (NO FAULT)" in md
    assert "| t_dt (detection time) | 2 s | 2 s |" in md
    summary = (dec_dir / "scores" / "summary.csv").read_text().splitlines()
    assert summary[0].startswith("scenario_id,fault,mode,runs,t_on,t_hor,t_dt,")
    assert len(summary) == 1 + 4
    assert ",2,300.0," in summary[1]  # two runs per scenario
    per_run = (dec_dir / "scores" / "scores.csv").read_text().splitlines()
    assert len(per_run) == 1 + 8
    assert (dec_dir / "scores" / "f13-incipient_seed0.png").read_bytes()[:4] == b"\x89PNG"
    assert "S1-FF-f13" in capsys.readouterr().out


# --------------------------------------------------------------------------------------------
# Bad input: exit code 2, a message naming the problem, nothing written
# --------------------------------------------------------------------------------------------

BAD_BENCH = [
    (["--faults", "20"], "--faults must be 1..19"),
    (["--faults", "3", "--modes", "abrupt-small"], "allowed modes for f3: incipient"),
    (["--modes", "sudden"], "--modes must be one of"),
    (["--faults", "none"], "reference run"),
    (["--step", "2"], "dablib-fmi hidden"),
    (["--step", "3"], "real plant data"),
    (["--t-stop", "-5"], "--t-stop must be"),
    (["--t-stop", "10.001"], "not a whole number of output intervals"),
    (["--step-size", "0.003"], "not an integer multiple"),
    (["--scheduler", "localhost"], "--scheduler must be a Dask scheduler address"),
    (["--fmu", "x.fmu", "--engine", "core"], "--fmu goes with --engine fmu"),
]


@pytest.mark.parametrize("args, message", BAD_BENCH, ids=[m for _, m in BAD_BENCH])
def test_benchmark_bad_input(tmp_path, capsys, args, message):
    if "--scheduler" in args:
        require("pyarrow")  # the Parquet check comes first
    out = tmp_path / "out"
    assert main(["benchmark", "--out", str(out), "--engine", "core", *args]
                if "--engine" not in args else ["benchmark", "--out", str(out), *args]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_benchmark_refuses_foreign_files_and_other_settings(subset, tmp_path, capsys):
    out = tmp_path / "foreign"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    assert bench(out) == 2
    assert "do not belong to this data set (notes.txt)" in capsys.readouterr().err
    assert [p.name for p in out.iterdir()] == ["notes.txt"]
    other = tmp_path / "other"
    shutil.copytree(subset, other)
    (other / "runs" / "stray.parquet").write_bytes(b"x")
    before = tree(other)
    assert bench(other, "--csv") == 2
    assert "runs/stray.parquet" in capsys.readouterr().err
    (other / "runs" / "stray.parquet").unlink()
    assert bench(other, "--solver", "ode5", "--csv") == 2  # other settings than the set's
    assert "solver: 'ode4' there, 'ode5' now" in capsys.readouterr().err
    assert tree(other) == {k: v for k, v in before.items() if k != "runs/stray.parquet"}
    assert bench(tmp_path / "missing" / "deeper") == 2
    assert "parent directory" in capsys.readouterr().err


def test_argparse_errors_exit_2(tmp_path):
    for args in (["benchmark", "--out", str(tmp_path / "x"), "--runs", "0"],
                 ["benchmark", "--out", str(tmp_path / "x"), "--jobs", "zero"],
                 ["hidden", "--out", str(tmp_path / "x")]):
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 2
    assert list(tmp_path.iterdir()) == []


BAD_SCENARIOS = [
    ("[[scenario]\nname = 'a'", ".toml", "not valid TOML"),
    ("[[scenario]]\nname = 'a'\n", ".toml", "missing t_stop"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\ncolour = 1\n", ".toml", "unknown key(s) colour"),
    ("[[scenario]]\nname = 'a b'\nt_stop = 100\n", ".toml", "name must be"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\n[[scenario]]\nname = 'a'\nt_stop = 100\n",
     ".toml", "duplicate name"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nfaults = [{fault = 2, strength = 1.5, "
     "start = 10}]\n", ".toml", "strength must be in [0, 1]"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nfaults = [{fault = 21, strength = 1, "
     "start = 10}]\n", ".toml", "fault must be 1..19"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nfaults = [{fault = 2, strength = 1, start = 10},"
     " {fault = 3, strength = 1, start = 50}]\n", ".toml", "overlap: f2 never ends"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nfaults = [{fault = 2, strength = 1, start = 10,"
     " end = 60}, {fault = 3, strength = 1, start = 50}]\n", ".toml", "overlap: f2 ends at 60"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nfaults = [{fault = 2, strength = 1, "
     "start = 100}]\n", ".toml", "at or after t_stop"),
    ("[[scenario]]\nname = 'a'\nt_stop = 100\nt_on = 200\n", ".toml", "must be greater than"),
    ("[[scenario]]\nname = 'a'\nt_stop = nan\n", ".toml", "t_stop: must be a finite number"),
    ('{"scenario": [{"name": "a", "t_stop": 10, "faults": [{"fault": 1, "start": 1}]}]',
     ".json", "not valid JSON"),
    ('{"scenario": [{"name": "a", "t_stop": 10, "faults": [{"fault": 1, "start": 1}]}]}',
     ".json", "missing key 'strength'"),
    ('{"scenario": []}', ".json", "no scenarios"),
    ("name: a", ".yaml", "must be a .toml or .json file"),
]


@pytest.mark.parametrize("text, suffix, message", BAD_SCENARIOS,
                         ids=[m for _, _, m in BAD_SCENARIOS])
@pytest.mark.requires("jsonschema")
def test_bad_scenario_files(tmp_path, capsys, text, suffix, message):
    sc = tmp_path / f"scen{suffix}"
    sc.write_text(text)
    before = sorted(tmp_path.iterdir())
    assert main(["hidden", "--scenarios", str(sc), "--out", str(tmp_path / "h")]) == 2
    assert message in capsys.readouterr().err
    assert sorted(tmp_path.iterdir()) == before
    assert main(["benchmark", "--scenarios", str(sc), "--out", str(tmp_path / "b")]) == 2
    assert message in capsys.readouterr().err
    assert sorted(tmp_path.iterdir()) == before


@pytest.mark.requires("jsonschema")
def test_hidden_refuses_key_inside_data_dir_and_engine_fmu_for_custom(tmp_path, capsys):
    sc = tmp_path / "s.toml"
    sc.write_text(TOML)
    out = tmp_path / "h"
    assert main(["hidden", "--scenarios", str(sc), "--out", str(out), "--key",
                 str(out / "key.json")]) == 2
    assert "lies inside the data directory" in capsys.readouterr().err
    assert main(["benchmark", "--scenarios", str(sc), "--out", str(out), "--engine",
                 "fmu"]) == 2
    assert "use --engine core" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def _bad_decisions(tmp_path: Path):
    t, fs, dec = example_iv()
    cases = {}
    d = dict(dec)
    del d["FFID"], d["f7"]
    cases["missing column(s) FFID, f7"] = d
    d = dict(dec)
    d["t"] = t.copy()
    d["t"][500] = d["t"][499]
    cases["t is not strictly increasing (data rows 500 and 501"] = d
    d = dict(dec)
    d["DD"] = dec["DD"].copy()
    d["DD"][7] = np.nan
    cases["column 'DD' has NaN"] = d
    cases["has 1600 rows, the run"] = {k: v[:-1] for k, v in dec.items()}
    d = dict(dec)
    d["t"] = t + 0.5
    cases["decision times must equal the run's"] = d
    d = dict(dec)
    d["PID"] = dec["PID"] * 2
    cases["PID (primary isolation decision) must lie in [0, 1]"] = d
    return t, fs, cases


@pytest.mark.requires("jsonschema")
def test_bad_decision_files(tmp_path, capsys):
    t, fs, cases = _bad_decisions(tmp_path)
    run = tmp_path / "run.csv"
    write_csv(run, {"t": t, "f": fs})
    for i, (message, dec) in enumerate(cases.items()):
        path = tmp_path / f"d{i}.csv"
        write_csv(path, dec)
        before = sorted(tmp_path.iterdir())
        assert main(["score", "--data", str(run), "--decisions", str(path), "--fault", "16",
                     "--mode", "abrupt-medium"]) == 2, message
        assert message in capsys.readouterr().err
        assert sorted(tmp_path.iterdir()) == before
    (tmp_path / "e.csv").write_text("t,DD\n0,x\n")
    assert main(["score", "--data", str(run), "--decisions", str(tmp_path / "e.csv"),
                 "--t-on", "0", "--t-hor", "5"]) == 2
    assert "'x' is not a number" in capsys.readouterr().err
    write_csv(tmp_path / "ok.csv", example_iv()[2])
    assert main(["score", "--data", str(run), "--decisions", str(tmp_path / "ok.csv")]) == 2
    assert "cannot tell the benchmark zone" in capsys.readouterr().err
    assert main(["score", "--data", str(run), "--decisions", str(tmp_path / "ok.csv"),
                 "--fault", "3", "--mode", "abrupt-small"]) == 2
    assert "no abrupt Step I scenario" in capsys.readouterr().err
    assert not list(tmp_path.glob("*.score.*"))


# --------------------------------------------------------------------------------------------
# Progress display, example
# --------------------------------------------------------------------------------------------


@pytest.mark.usefixtures("pyarrow")
def test_progress_only_on_a_terminal(tmp_path, capsys):
    tty = TextStream(True)
    p = Progress(3000.0, 2, stream=tty)
    p.update("f13-incipient_seed0", 100.0, 2400.0)
    p.finish("f13-incipient_seed0", 2400.0)
    p.update("f4-incipient_seed0", 300.0, 600.0)
    p.close()
    assert "f13-incipient_seed0" in tty.text and "overall " in tty.text
    assert "1/2 runs" in tty.text and "ETA" in tty.text
    assert "f4-incipient_seed0" in tty.text and "300/600 s" in tty.text  # the run's own line
    assert "2700/3000 s simulated" in tty.text  # 2400 s of the finished run + 300 s
    quiet = TextStream(False)
    q = Progress(3000.0, 2, stream=quiet)
    q.update("a", 1.0, 2.0)
    q.finish("a", 2.0)
    q.close()
    assert quiet.text == ""
    capsys.readouterr()
    assert main(["benchmark", "--out", str(tmp_path / "p"), "--faults", "1", "--modes",
                 "abrupt-small", "--t-stop", "5", "--engine", "core", "--jobs", "1"]) == 0
    assert capsys.readouterr().err == ""  # stderr is not a terminal here


@pytest.mark.usefixtures("pyarrow")
def test_reference_detector_example_end_to_end(tmp_path, capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "reference_detector", REPO / "examples" / "reference_detector.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(["--out", str(tmp_path / "ex"), "--faults", "18,17", "--modes",
                     "abrupt-large", "--jobs", "1", "--t-stop", "1500"]) == 0
    out = capsys.readouterr().out
    assert "S1-FF-f18" in out and "S1-FF-f17" in out
    rows = {r["run_id"]: r for r in json.loads(
        (tmp_path / "ex" / "scores" / "scores.json").read_text())}
    f18 = rows["f18-abrupt-large_seed0"]["indexes"]
    assert f18["t_dt"] == 2.0 and f18["r_fd"] == 0.0 and f18["r_td"] > 0.99
    assert f18["dacc"] == pytest.approx(1 / 3)
    assert rows["none-abrupt-small_seed0"]["indexes"]["t_dt"] == -1.0
