"""Issue 19 (hardening round 2), classes 1, 2, 3, 7, 8 and the unclear messages, through the
real entry points: the Python API and the command line run in-process (``main([...])``: exit
code 2, one line naming the parameter or file, no traceback, nothing written).

Each class has a loop over generated variants besides the examples of the issue.  Class 4
(the distributed engine) is in tests/test_hardening2_dask.py.
"""

from __future__ import annotations

import contextlib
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
from test_workbench import EX_IV, example_iv, write_csv

from dablib_fmi import FaultSchedule, Inputs, act, cordgen
from dablib_fmi.cli import main
from dablib_fmi.parsers import parse_int, parse_name
from dablib_fmi.workbench.hidden import load_answer_key, parse_scenarios
from dablib_fmi.workbench.manifest import load_manifest
from dablib_fmi.workbench.plans import PLAN_MAX
from dablib_fmi.workbench.scoring import read_decisions, score_run

pytestmark = [pytest.mark.workbench, pytest.mark.requires("jsonschema")]  # workbench files

SMALL = ["--faults", "1", "--modes", "abrupt-large", "--t-stop", "5", "--engine", "core",
         "--jobs", "1", "--no-progress", "--no-reference", "--format", "csv"]


@contextlib.contextmanager
def bounded(seconds: float = 20.0):
    """Fail (not hang) if the body takes longer than ``seconds`` (a FIFO that blocks)."""
    def ring(signum, frame):
        raise TimeoutError(f"blocked for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, ring)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def refused(capsys, args: list[str], message: str, *, folder: Path | None = None) -> str:
    """``main(args)`` in-process: exit 2, ``message`` on one stderr line, no traceback, and
    (with ``folder``) nothing written or removed there."""
    before = files(folder) if folder is not None else None
    with bounded():
        rc = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    if folder is not None:
        assert files(folder) == before
    return err


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A valid benchmark set: one run of 5 s (f1 abrupt-large), CSV."""
    out = tmp_path_factory.mktemp("h2") / "d"
    assert main(["benchmark", "--out", str(out), *SMALL]) == 0
    return out


@pytest.fixture
def copy(dataset, tmp_path) -> Path:
    d = tmp_path / "d"
    shutil.copytree(dataset, d)
    return d


def _edit(d: Path, fn) -> None:
    m = json.loads((d / "manifest.json").read_text())
    fn(m)
    (d / "manifest.json").write_text(json.dumps(m))


def _scenario_json(folder: Path, name="S1", **over) -> Path:
    doc = {"scenario": [{"name": name, "t_stop": 20, "faults": [
        {"fault": 2, "strength": 0.5, "start": 5}], **over}]}
    path = folder / "scen.json"
    path.write_text(json.dumps(doc))
    return path


# ============================================================================================
# Class 1: names from files become file names
# ============================================================================================

BAD_NAMES = ["../../X", "../x", "/etc/passwd", "S1\n", "S1\r", "a/b", "a\\b", "..", ".",
             "", " S1", "S1 ", "-S1", ".hidden", "x" * 65, "Ś1", "S\x001", "S1\n\n", "é",
             "S1/", "a b"]
GOOD_NAMES = ["S1", "S2-SF-1", "a.b_c-d", "9", "x" * 64, "f13-incipient_seed0"]


@pytest.mark.parametrize("name", BAD_NAMES)
def test_name_rule_refuses(name):
    with pytest.raises(ValueError, match="must be a name of 1-64 characters"):
        parse_name(name, "scenario name")


@pytest.mark.parametrize("name", GOOD_NAMES)
def test_name_rule_accepts(name):
    assert parse_name(name, "scenario name") == name


def test_name_rule_generated():
    """Every name the rule accepts is one path component of the allowed characters that stays
    inside its folder; generated: every ASCII character in every position, plus suffixes."""
    allowed = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789._-")
    for code in range(0, 0x250):
        ch = chr(code)
        for cand in (ch, f"S{ch}", f"S1{ch}", f"{ch}S1", f"S{ch}1"):
            ok = all(c in allowed for c in cand) and cand[0].isascii() and cand[0].isalnum()
            try:
                parse_name(cand, "n")
                accepted = True
            except ValueError:
                accepted = False
            assert accepted == ok, repr(cand)
            if accepted:
                assert Path("/base", cand).resolve().parent == Path("/base")


@pytest.mark.parametrize("name", ["../../X", "S1\n", "/abs", "a/b", ".."])
def test_scenario_file_names_refused(tmp_path, capsys, name):
    scen = _scenario_json(tmp_path, name=name)
    with pytest.raises(ValueError, match="scenario 1: name must be a name"):
        parse_scenarios(json.loads(scen.read_text()))
    refused(capsys, ["hidden", "--scenarios", scen, "--out", tmp_path / "h", "--no-progress"],
            "name must be a name of 1-64 characters", folder=tmp_path)


@pytest.mark.parametrize("run_id", ["../../X", "S1\n", "/tmp/x", "a/b", ".."])
def test_manifest_run_ids_refused(copy, capsys, tmp_path, run_id):
    _edit(copy, lambda m: m["runs"][0].update(run_id=run_id))
    with pytest.raises(ValueError, match="runs\\[0\\].run_id: must be a name"):
        load_manifest(copy)
    refused(capsys, ["benchmark", "--out", copy, *SMALL], "run_id: must be a name",
            folder=copy)
    dec = tmp_path / "dec"
    dec.mkdir()
    refused(capsys, ["score", "--data", copy, "--decisions", dec, "--plot"],
            "run_id: must be a name", folder=tmp_path)


def test_resume_checks_the_recorded_file_is_the_runs_own(copy, capsys):
    """A manifest entry pointing at another file of the set (here the manifest itself, or a
    file of another run) is refused: resume only ever verifies runs/<run_id>.<fmt>."""
    rid = json.loads((copy / "manifest.json").read_text())["runs"][0]["run_id"]
    for path in ("manifest.json", "runs/other.csv", f"runs/{rid}.parquet", f"data/{rid}.csv",
                 f"runs/./{rid}.csv", f"runs//{rid}.csv"):
        _edit(copy, lambda m, p=path: m["runs"][0]["files"]["csv"].update(path=p))
        with pytest.raises(ValueError, match="is not the run's file|must be relative"):
            load_manifest(copy)
        refused(capsys, ["benchmark", "--out", copy, *SMALL], "--out", folder=copy)


@pytest.mark.parametrize("sub, cmd", [("runs", "benchmark"), ("data", "hidden")])
def test_symlinked_runs_or_data_folder_refused(tmp_path, capsys, sub, cmd):
    target = tmp_path / "elsewhere"
    target.mkdir()
    out = tmp_path / "set"
    out.mkdir()
    os.symlink(target, out / sub)
    args = ["benchmark", "--out", out, *SMALL] if cmd == "benchmark" else [
        "hidden", "--scenarios", _scenario_json(tmp_path), "--out", out, "--no-progress",
        "--format", "csv"]
    refused(capsys, args, f"{sub} is a symbolic link", folder=tmp_path)
    assert list(target.iterdir()) == []


def _labelled_run(path: Path, n: int = 11, **labels) -> None:
    cols = {"t": np.arange(n) * 1.0, "CV": np.full(n, 0.5), "f": np.zeros(n)}
    lab = {"scenario_id": "none-abrupt-small", "run_id": "none-abrupt-small_seed0",
           "fault": "0", "mode": "abrupt-small", "seed": "0", **labels}
    with open(path, "w") as fh:
        fh.write(",".join(list(cols) + list(lab)) + "\n")
        for i in range(n):
            fh.write(",".join([repr(float(cols[c][i])) for c in cols] + list(lab.values()))
                     + "\n")


@pytest.mark.parametrize("run_id", ["../../X", "../x", "/tmp/abs", "a/b", ".."])
def test_score_plot_cannot_write_outside(tmp_path, capsys, run_id):
    """`score DIR --plot` wrote <out>/<run_id>.png with run_id from the run file."""
    data, dec = tmp_path / "data", tmp_path / "dec"
    data.mkdir()
    dec.mkdir()
    _labelled_run(data / "r.csv", run_id=run_id)
    t = np.arange(11) * 1.0
    write_csv(dec / "r.csv", {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t, "FFID": 0 * t,
                              **{f"f{i}": 0 * t for i in range(1, 20)}})
    refused(capsys, ["score", "--data", data, "--decisions", dec, "--plot"],
            "run_id must be a name", folder=tmp_path)
    assert not list(tmp_path.parent.glob("*.png"))


# ============================================================================================
# Class 2: files that are not regular files (a FIFO blocks forever when opened for reading)
# ============================================================================================

def _fifo(path: Path) -> Path:
    if path.exists() or path.is_symlink():
        path.unlink()
    os.mkfifo(path)
    return path


def test_fifo_everywhere_is_refused_at_once(dataset, copy, tmp_path, capsys):
    """Every file dablib-fmi reads back, replaced by a FIFO (and by a link to a character
    device): refused by name within the time limit, nothing written."""
    t, fs, dec = example_iv()
    write_csv(tmp_path / "run.csv", {"t": t, "f": fs})
    write_csv(tmp_path / "dec.csv", dec)
    scen = _scenario_json(tmp_path)
    (tmp_path / "s").mkdir()
    cases = []
    # manifest.json of a set to resume / to score
    m = copy / "manifest.json"
    cases.append((lambda: _fifo(m), ["benchmark", "--out", copy, *SMALL], "manifest.json"))
    cases.append((lambda: _fifo(m), ["score", "--data", copy, "--decisions", tmp_path],
                  "manifest.json"))
    # the scenario file
    cases.append((lambda: _fifo(scen), ["hidden", "--scenarios", scen, "--out",
                                        tmp_path / "h"], "--scenarios"))
    # the answer key (hidden resume and score --key)
    key = tmp_path / "k.json"
    cases.append((lambda: _fifo(key), ["hidden", "--scenarios", _scenario_json(tmp_path / "s"),
                                       "--out", tmp_path / "h2", "--key", key], "answer key"))
    cases.append((lambda: _fifo(key), ["score", "--data", tmp_path / "run.csv", "--decisions",
                                       tmp_path / "dec.csv", "--key", key], "answer key"))
    # the run and the decision file of `score`, the run of `plot`
    rr, dd = tmp_path / "fifo-run.csv", tmp_path / "fifo-dec.csv"
    cases.append((lambda: _fifo(rr), ["score", "--data", rr, "--decisions",
                                      tmp_path / "dec.csv", "--t-on", "0", "--t-hor", "10"],
                  "run file"))
    cases.append((lambda: _fifo(dd), ["score", "--data", tmp_path / "run.csv", "--decisions",
                                      dd, "--t-on", "0", "--t-hor", "10"], "decision file"))
    pq_ = tmp_path / "fifo-run.parquet"
    cases.append((lambda: _fifo(pq_), ["score", "--data", pq_, "--decisions",
                                       tmp_path / "dec.csv", "--t-on", "0", "--t-hor", "10"],
                  "run file"))
    # DIR/.lock of a set (and of a new directory)
    cases.append((lambda: _fifo(copy / ".lock"), ["benchmark", "--out", copy, *SMALL],
                  "lock file"))
    for make, args, what in cases:
        shutil.rmtree(copy)
        shutil.copytree(dataset, copy)
        make()
        err = refused(capsys, args, what)
        assert "FIFO" in err or "not a regular file" in err, err
    # a character device behind a name that passes the suffix checks
    dev = tmp_path / "dev.json"
    os.symlink("/dev/zero", dev)
    refused(capsys, ["hidden", "--scenarios", dev, "--out", tmp_path / "h3"],
            "is a character device, not a regular file")


def test_lock_fifo_does_not_block_check_or_lock(tmp_path):
    from dablib_fmi.lifecycle import check_unlocked, dir_lock

    _fifo(tmp_path / ".lock")
    with bounded(5):
        with pytest.raises(ValueError, match="is not a regular file"):
            check_unlocked(tmp_path)
        with pytest.raises(ValueError, match="is not a regular file"):
            with dir_lock(tmp_path):
                pass


# ============================================================================================
# Class 3: values that pass the type but not the meaning
# ============================================================================================

@pytest.mark.parametrize("literal", ["NaN", "Infinity", "-Infinity"])
@pytest.mark.parametrize("field", ["t_end", "t_start", "wall_s"])
def test_manifest_nan_inf_refused(copy, capsys, literal, field):
    text = (copy / "manifest.json").read_text()
    m = json.loads(text)
    m["runs"][0][field] = "@@"
    (copy / "manifest.json").write_text(json.dumps(m).replace('"@@"', literal))
    with pytest.raises(ValueError, match=f"holds {literal}, which is not a number"):
        load_manifest(copy)
    refused(capsys, ["benchmark", "--out", copy, *SMALL], "which is not a number in JSON",
            folder=copy)


def test_manifest_schema_refuses_non_finite_numbers():
    from dablib_fmi.workbench.schemas import MANIFEST_SCHEMA, check

    doc = {"format": "dablib-fmi/data-set-manifest", "format_version": 1, "kind": "benchmark",
           "status": "complete", "config": {}, "runs": [
               {"run_id": "a", "files": {}, "rows": 1, "t_start": 0.0, "t_end": 0.0}]}
    check(doc, MANIFEST_SCHEMA, "m")
    for bad in (math.nan, math.inf, -math.inf):
        doc["runs"][0]["t_end"] = bad
        with pytest.raises(ValueError, match="must be a finite number"):
            check(doc, MANIFEST_SCHEMA, "m")


@pytest.mark.parametrize("key, value", [("t_on", "nan"), ("t_hor", "inf"), ("t_stop", "nan"),
                                        ("t_stop", "-inf")])
def test_toml_nan_inf_refused_by_name(tmp_path, key, value):
    from dablib_fmi.workbench.hidden import load_scenarios

    p = tmp_path / "s.toml"
    p.write_text(f'[[scenario]]\nname = "S1"\nt_stop = 20\n{key} = {value}\n'
                 .replace("t_stop = 20\nt_stop", "t_stop"))
    with pytest.raises(ValueError, match=key):
        load_scenarios(p)


def _key_doc(start=100.0, end=50.0) -> dict:
    return {"format": "dablib-fmi/hidden-answer-key", "format_version": 1, "scenarios": [
        {"name": "S1", "noise_seed": 1, "t_stop": 200, "zone": {
            "benchmark": "Other", "t_on": 0, "t_hor": 200}, "faults": [
            {"fault": 2, "strength": 0.5, "start": start, "end": end,
             "development_time": 0, "direction": 1}]}]}


@pytest.mark.parametrize("start, end", [(100.0, 50.0), (100.0, 100.0), (0.0, 0.0)])
def test_answer_key_fault_ending_before_it_starts_refused(tmp_path, capsys, start, end):
    """It scored the run as NO FAULT with exit 0."""
    key = tmp_path / "k.json"
    key.write_text(json.dumps(_key_doc(start, end)))
    with pytest.raises(ValueError, match=r"scenarios\[0\].faults\[0\]: fault_end"):
        load_answer_key(key)
    t = np.arange(201) * 1.0
    write_csv(tmp_path / "S1.csv", {"t": t, "CV": 0 * t})
    write_csv(tmp_path / "dec.csv", {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t,
                                     "FFID": 0 * t, **{f"f{i}": 0 * t for i in range(1, 20)}})
    refused(capsys, ["score", "--data", tmp_path / "S1.csv", "--decisions",
                     tmp_path / "dec.csv", "--key", key], "must be after fault_start",
            folder=tmp_path)


def test_fault_end_not_after_start_refused_generated():
    """FaultSchedule (and so cordgen, the scenario files and the FMUs) refuses every end <=
    start for a scheduled fault; end > start is accepted.  Generated over a grid."""
    vals = [0.0, 1e-9, 0.5, 1.0, 300.0, 900.0, 1e5, 1e25, 2e26, math.inf]
    for fault in (1, 13, 19):
        for start in vals[:-1]:
            for end in vals:
                ok = end > start and start < 1e26
                try:
                    FaultSchedule(fault, 0.5, start, end)
                    accepted = True
                except ValueError as exc:
                    accepted = False
                    assert "fault_end" in str(exc) or "fault_start" in str(exc)
                assert accepted == ok, (fault, start, end)
    FaultSchedule(0, 0.0, 300.0, 100.0)  # NO FAULT: the times do not matter
    with pytest.raises(ValueError, match=r"fault_end \(100 s\) must be after fault_start "
                                         r"\(300 s\)"):
        cordgen(FaultSchedule(13, 1.0, 300.0, 100.0), 10)


def test_scenario_file_with_scenario_and_scenarios_refused(tmp_path, capsys):
    one = {"name": "A", "t_stop": 10}
    doc = {"scenario": [one], "scenarios": [{**one, "name": "B"}]}
    with pytest.raises(ValueError, match="both 'scenario' and 'scenarios'"):
        parse_scenarios(doc)
    p = tmp_path / "s.json"
    p.write_text(json.dumps(doc))
    refused(capsys, ["hidden", "--scenarios", p, "--out", tmp_path / "h"],
            "both 'scenario' and 'scenarios'", folder=tmp_path)


INPUTS = Inputs(t=[0, 25], CV=[0.5, 1.0], P1=3.5e6, P2=2.6e6, T1=20.0)


@pytest.mark.parametrize("interval", [0, 0.0, -0.0, -1.0, math.nan, math.inf, 1e10, 1e7,
                                      "x", None, True])
def test_output_interval_refused_by_name(interval):
    with pytest.raises(ValueError, match="output_interval"):
        act(INPUTS, t_stop=5, output_interval=interval)


def test_output_interval_larger_than_t_stop_is_not_t_stop_0():
    """1e10 made t_stop 0 silently; a t_stop shorter than one interval is now refused."""
    with pytest.raises(ValueError, match="t_stop = 5 s is not a whole number of output "
                                         "intervals"):
        act(INPUTS, t_stop=5, output_interval=100.0)


HUGE = "1" * 5000


@pytest.mark.parametrize("args, message", [
    (["benchmark", "--runs", HUGE], "--runs must be an integer >= 1"),
    (["benchmark", "--first-seed", HUGE], "--first-seed must be an integer in 0..2147483647"),
    (["dgen", "--fault", "1", "--mode", "abrupt-large", "--noise-seed", HUGE],
     "--noise-seed must be an integer in 0..2147483647"),
    (["benchmark", "--jobs", "-" + HUGE], "--jobs must be an integer >= 1"),
])
def test_integers_of_thousands_of_digits_name_the_parameter(tmp_path, capsys, args, message):
    with pytest.raises(SystemExit) as exc:
        main([*args, "--out", str(tmp_path / "o.csv")])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Exceeds the limit" not in err and len(err) < 2000


def test_integers_of_thousands_of_digits_in_files(tmp_path):
    from dablib_fmi.workbench.hidden import load_scenarios

    for text, suffix in [(f'{{"scenario": [{{"name": "S1", "t_stop": 20, "noise_seed": '
                          f'{HUGE}}}]}}', ".json"),
                         (f'[[scenario]]\nname = "S1"\nt_stop = 20\nnoise_seed = {HUGE}\n',
                          ".toml")]:
        p = tmp_path / f"s{suffix}"
        p.write_text(text)
        with pytest.raises(ValueError) as exc:
            load_scenarios(p)
        assert p.name in str(exc.value) and "Exceeds the limit" not in str(exc.value)
    for n in (1, 50, 100, 101, 4301, 10000):  # generated: the parser's own limit
        text = "7" * n
        if n <= 100:
            assert parse_int(text, "--runs") == int(text)
        else:
            with pytest.raises(ValueError, match="--runs must be an integer"):
                parse_int(text, "--runs")


@pytest.mark.parametrize("runs", [2147483647, PLAN_MAX + 1, 10**9])
def test_plan_size_limit_checked_up_front(tmp_path, capsys, runs):
    t0 = time.perf_counter()
    refused(capsys, ["benchmark", "--out", tmp_path / "b", "--runs", runs, "--engine", "core"],
            f"<= {PLAN_MAX}",
            folder=tmp_path)
    assert time.perf_counter() - t0 < 10  # refused before any plan is built


def test_plan_size_limit_counts_scenarios_times_runs(tmp_path, capsys):
    # 45 Step I runs (44 + reference) x 223 = 10 035 > 10 000; 222 -> 9 990 is allowed
    refused(capsys, ["benchmark", "--out", tmp_path / "b", "--runs", "223", "--engine",
                     "core"], "223 x 45 scenario(s) = 10035 runs", folder=tmp_path)
    from dablib_fmi.workbench.plans import step1_plan

    assert len(step1_plan(runs=222)) == 9990


# ============================================================================================
# Class 7: readers in `score` and the decision files
# ============================================================================================

@pytest.mark.parametrize("column, value, message", [
    ("fault", "13.0", "column 'fault', data row 1: '13.0' is not an integer in 0..19"),
    ("fault", "20", "'20' is not an integer in 0..19"),
    ("fault", "-1", "'-1' is not an integer in 0..19"),
    ("fault", "x", "'x' is not an integer"),
    ("fault", "١", "is not an integer"),
    ("seed", str(2**70), "column 'seed', data row 1"),
    ("seed", "1e3", "is not an integer in 0..2147483647"),
    ("seed", "7" * 5000, "is not an integer in 0..2147483647"),
])
def test_label_columns_refused_by_name(tmp_path, capsys, column, value, message):
    run = tmp_path / "r.csv"
    _labelled_run(run, **{column: value})
    t = np.arange(11) * 1.0
    write_csv(tmp_path / "dec.csv", {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t,
                                     "FFID": 0 * t, **{f"f{i}": 0 * t for i in range(1, 20)}})
    refused(capsys, ["score", "--data", run, "--decisions", tmp_path / "dec.csv"], message,
            folder=tmp_path)


@pytest.mark.parametrize("header", ["t,f", "t,CV,f,scenario_id,run_id,fault,mode,seed", "t"])
def test_header_only_run_refused(tmp_path, capsys, header):
    run = tmp_path / "r.csv"
    run.write_text(header + "\n")
    t = np.arange(3) * 1.0
    write_csv(tmp_path / "dec.csv", {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t,
                                     "FFID": 0 * t, **{f"f{i}": 0 * t for i in range(1, 20)}})
    refused(capsys, ["score", "--data", run, "--decisions", tmp_path / "dec.csv",
                     "--t-on", "0", "--t-hor", "2"], "has no data rows", folder=tmp_path)


def _parquet(path: Path, cols: dict, extra=None, dup: str | None = None) -> None:
    pa = pytest.importorskip("pyarrow")
    import pyarrow.parquet as pq

    arrays = [pa.array(np.asarray(v, dtype=float)) for v in cols.values()]
    names = list(cols)
    for name, arr in (extra or {}).items():
        arrays.append(arr)
        names.append(name)
    if dup:
        arrays.append(pa.array(np.asarray(cols[dup], dtype=float)))
        names.append(dup)
    pq.write_table(pa.Table.from_arrays(arrays, names=names), path)


def test_parquet_decisions_extra_columns_are_ignored(tmp_path):
    """Example IV (performance-indexes.md §6) scored from a Parquet decision file with extra
    list, struct and text columns gives the spec's indexes."""
    pa = pytest.importorskip("pyarrow")
    t, fs, dec = example_iv()
    write_csv(tmp_path / "run.csv", {"t": t, "f": fs})
    n = len(t)
    extra = {"notes": pa.array([[1.0, 2.0]] * n), "why": pa.array(["x"] * n),
             "s": pa.array([{"a": 1}] * n)}
    _parquet(tmp_path / "dec.parquet", dec, extra)
    s = score_run(tmp_path / "run.csv", tmp_path / "dec.parquet", fault=16,
                  mode="abrupt-medium")
    for k, v in EX_IV.items():
        assert s.indexes[k] == pytest.approx(v, abs=1e-6), k


@pytest.mark.parametrize("dup", ["DD", "t", "f7"])
def test_parquet_duplicate_column_is_one_line(tmp_path, capsys, dup):
    t, fs, dec = example_iv()
    write_csv(tmp_path / "run.csv", {"t": t, "f": fs})
    _parquet(tmp_path / "dec.parquet", dec, dup=dup)
    with pytest.raises(ValueError, match=f"duplicate column name\\(s\\) '{dup}'"):
        read_decisions(tmp_path / "dec.parquet")
    refused(capsys, ["score", "--data", tmp_path / "run.csv", "--decisions",
                     tmp_path / "dec.parquet", "--fault", "16", "--mode", "abrupt-medium"],
            "duplicate column name", folder=tmp_path)


def test_parquet_decision_column_of_lists_refused_by_name(tmp_path):
    pa = pytest.importorskip("pyarrow")
    t, fs, dec = example_iv()
    d = {k: v for k, v in dec.items() if k != "DD"}
    _parquet(tmp_path / "dec.parquet", d, {"DD": pa.array([[0.0]] * len(t))})
    with pytest.raises(ValueError, match="column 'DD' holds list"):
        read_decisions(tmp_path / "dec.parquet")


def _fail_on(monkeypatch, which: str, nth: int):
    """Make the ``nth`` write (``which`` = "write") or rename ("replace") of a score file
    fail with ENOSPC."""
    import errno

    from dablib_fmi.workbench import scoring

    calls = [0]
    real_replace, real_fdopen = os.replace, os.fdopen

    def boom():
        calls[0] += 1
        return calls[0] == nth

    def replace(a, b, *args, **kw):
        if which == "replace" and boom():
            raise OSError(errno.ENOSPC, "No space left on device", str(b))
        return real_replace(a, b, *args, **kw)

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def __enter__(self):
            return self

        def __exit__(self, *a):
            self.fh.close()

        def write(self, text):
            raise OSError(errno.ENOSPC, "No space left on device")

    def fdopen(fd, mode="r", *a, **kw):
        fh = real_fdopen(fd, mode, *a, **kw)
        return Full(fh) if which == "write" and "w" in mode and boom() else fh

    monkeypatch.setattr(scoring.os, "replace", replace)
    monkeypatch.setattr(scoring.os, "fdopen", fdopen)


@pytest.mark.parametrize("which, nth", [("write", 1), ("write", 2), ("replace", 1),
                                        ("replace", 2)])
def test_score_files_both_or_neither(tmp_path, capsys, monkeypatch, which, nth):
    t, fs, dec = example_iv()
    write_csv(tmp_path / "run.csv", {"t": t, "f": fs})
    write_csv(tmp_path / "dec.csv", dec)
    _fail_on(monkeypatch, which, nth)
    refused(capsys, ["score", "--data", tmp_path / "run.csv", "--decisions",
                     tmp_path / "dec.csv", "--fault", "16", "--mode", "abrupt-medium", "--out",
                     tmp_path / "p"], "No space left on device", folder=tmp_path)
    assert not (tmp_path / "p.json").exists() and not (tmp_path / "p.csv").exists()


@pytest.mark.parametrize("which, nth", [(w, n) for w in ("write", "replace")
                                        for n in (1, 2, 3, 4)])
def test_score_directory_files_all_or_none(copy, tmp_path, capsys, monkeypatch, which, nth):
    rid = json.loads((copy / "manifest.json").read_text())["runs"][0]["run_id"]
    dec = tmp_path / "dec"
    dec.mkdir()
    t = np.arange(6) * 1.0
    write_csv(dec / f"{rid}.csv", {"t": t, "DD": 0 * t, "PID": 0 * t, "CID": 0 * t,
                                   "FFID": 0 * t, **{f"f{i}": 0 * t for i in range(1, 20)}})
    _fail_on(monkeypatch, which, nth)
    refused(capsys, ["score", "--data", copy, "--decisions", dec], "No space left on device")
    assert [p.name for p in (dec / "scores").iterdir()] == []


# ============================================================================================
# Class 8: concurrency and interruption
# ============================================================================================

def test_hidden_key_is_locked(tmp_path, capsys):
    """Another process holds the --key's lock: a second `hidden` with that key exits 2."""
    scen = _scenario_json(tmp_path)
    key = tmp_path / "k.json"
    code = ("import sys, time; from pathlib import Path; from dablib_fmi.lifecycle import "
            "file_lock; k = Path(sys.argv[1]);\n"
            "with file_lock(k.with_name('.' + k.name + '.lock'), '--key', k):\n"
            "    print('held', flush=True); time.sleep(60)")
    holder = subprocess.Popen([sys.executable, "-c", code, str(key)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        err = refused(capsys, ["hidden", "--scenarios", scen, "--out", tmp_path / "h",
                               "--key", key, "--no-progress"], "--key", folder=tmp_path)
        assert f"is in use by process {holder.pid}" in err
    finally:
        holder.kill()
        holder.wait()


def test_two_hidden_runs_sharing_a_key(tmp_path):
    """Two `hidden` processes, one key, two directories: exactly one succeeds; the key holds
    that set's seeds (the other exits 2: the key is in use, or it belongs to the other set)."""
    scen = _scenario_json(tmp_path)
    key = tmp_path / "k.json"
    procs = [subprocess.Popen([sys.executable, "-m", "dablib_fmi", "hidden", "--scenarios",
                               str(scen), "--out", str(tmp_path / f"h{i}"), "--key", str(key),
                               "--no-progress", "--format", "csv", "--jobs", "1"],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
             for i in range(2)]
    res = [p.communicate(timeout=300) for p in procs]
    codes = [p.returncode for p in procs]
    assert sorted(codes) == [0, 2], res
    loser = codes.index(2)
    assert "Traceback" not in res[loser][1] and "--key" in res[loser][1] or \
        "answer key" in res[loser][1], res[loser][1]
    winner = tmp_path / f"h{codes.index(0)}"
    doc = json.loads(key.read_text())
    assert doc["data_dir"] == str(winner.resolve())
    assert not (tmp_path / f"h{loser}").exists()


@pytest.mark.slow
def test_ctrl_c_early_in_benchmark_exits_130(tmp_path):
    """SIGINT in the first 0.6 s (while the modules are imported): exit 130, no traceback.

    A signal that lands while the interpreter itself still starts (its ``site`` import or
    runpy, before any dablib-fmi file runs: a traceback without a dablib_fmi frame) is Python's
    own; such a delay is not counted (on a loaded machine the interpreter may need more than
    0.6 s to start: later delays are tried until four reached our code)."""
    hit = 0
    for delay in (0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.6, 2.0):
        if hit == 4:
            break
        out = tmp_path / f"b{delay}"
        p = subprocess.Popen([sys.executable, "-m", "dablib_fmi", "benchmark", "--out",
                              str(out), *SMALL], stderr=subprocess.PIPE, text=True)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
        before_us = "init_import_site" in err or ("Traceback" in err and "dablib_fmi" not in err)
        if before_us or p.returncode == 0:  # before our code ran (runpy, site) / already done
            continue
        assert p.returncode == 130, (delay, p.returncode, err)
        assert "Traceback" not in err, (delay, err)
        assert err.strip() == "dablib-fmi: interrupted; no partial output was kept", err
        assert not out.exists() or not list(out.rglob("*.part"))
        hit += 1
    assert hit >= 3


# ============================================================================================
# Unclear messages
# ============================================================================================

def test_hidden_out_empty_names_out(tmp_path, capsys):
    scen = _scenario_json(tmp_path)
    refused(capsys, ["hidden", "--scenarios", scen, "--out", ""], "--out is empty",
            folder=tmp_path)
    refused(capsys, ["hidden", "--scenarios", scen, "--out", tmp_path / "h", "--key", ""],
            "--key is empty", folder=tmp_path)
    refused(capsys, ["benchmark", "--out", "", *SMALL], "--out is empty", folder=tmp_path)


@pytest.mark.parametrize("start, message", [
    ("nan", "--start must be a finite number >= 0 s, got nan"),
    ("inf", "--start must be a finite number >= 0 s, got inf"),
    ("-inf", "--start must be a finite number >= 0 s, got -inf"),
    ("-1", "--start must be a finite number >= 0 s, got -1.0")])
def test_ssp_start_named(tmp_path, capsys, start, message):
    refused(capsys, ["ssp", "--fault", "2", "--mode", "abrupt-large", f"--start={start}",
                     "--out", tmp_path / "x.ssp"], message, folder=tmp_path)
