"""Files read back (issue 12, class 5): manifest, scenario file, answer key, decision table.

Each reader checks its file against the declared schema (dablib_fmi.workbench.schemas) and
gives a correct read or a ValueError naming the entry; the CLI exits 2.  The property-based
tests mutate valid documents at random places (hypothesis) and require exactly that: never
another exception.  Expected scores are those of spec/performance-indexes.md §6 (Example IV).
"""

from __future__ import annotations

import json
import math
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import require

require("hypothesis")
require("jsonschema")
pa = require("pyarrow")

import pyarrow.parquet as pq  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402
from test_workbench import EX_IV, example_iv, write_csv  # noqa: E402

from dablib_fmi.cli import main  # noqa: E402
from dablib_fmi.workbench import schemas  # noqa: E402
from dablib_fmi.workbench.hidden import (  # noqa: E402
    key_schedules,
    load_answer_key,
    parse_scenarios,
)
from dablib_fmi.workbench.manifest import iter_run_files, load_manifest  # noqa: E402
from dablib_fmi.workbench.scoring import read_decisions  # noqa: E402

SMALL = ["--faults", "13", "--modes", "incipient", "--t-stop", "10", "--engine", "core",
         "--jobs", "1", "--no-progress"]


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    """A valid data set of 2 runs of 10 s (f13-incipient and the reference run)."""
    out = tmp_path_factory.mktemp("readers") / "d"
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


def _set_path(p):
    def fn(m):
        m["runs"][0]["files"]["parquet"]["path"] = p
    return fn


def _del_run_id(m):
    del m["runs"][0]["run_id"]


BAD_MANIFESTS = [
    ("runs-oops", lambda m: m.update(runs="oops"), "runs: must be an array (list), got 'oops'"),
    ("no-run_id", _del_run_id, "runs[0]: missing key 'run_id'"),
    ("config-null", lambda m: m.update(config=None), "config: must be a table/object, got None"),
    ("rows-text", lambda m: m["runs"][1].update(rows="11"), "runs[1].rows: must be an integer"),
    ("dotdot", _set_path("../d/runs/f13-incipient_seed0.parquet"),
     "path '../d/runs/f13-incipient_seed0.parquet' must be relative"),
    ("absolute", _set_path("/etc/passwd"), "path '/etc/passwd' must be relative"),
    ("backslash", _set_path("runs\\..\\x.parquet"), "must be relative"),
    ("sha-short", lambda m: m["runs"][0]["files"]["parquet"].update(sha256="abc"),
     "runs[0].files.parquet.sha256"),
    ("bad-format-key", lambda m: m["runs"][0]["files"].update(exe={}),
     "runs[0].files: must be one of 'parquet', 'csv', got 'exe'"),
    ("dup-run", lambda m: m["runs"].append(m["runs"][0]), "appears twice"),
]


@pytest.mark.parametrize("name, edit, message", BAD_MANIFESTS, ids=[b[0] for b in BAD_MANIFESTS])
def test_bad_manifest_refused_by_resume_and_score(copy, tmp_path, capsys, name, edit, message):
    _edit(copy, edit)
    with pytest.raises(ValueError, match="manifest") as exc:
        load_manifest(copy)
    assert message in str(exc.value)
    before = sorted(p.name for p in copy.rglob("*"))
    assert main(["benchmark", "--out", str(copy), *SMALL]) == 2  # resume
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert sorted(p.name for p in copy.rglob("*")) == before  # nothing written or deleted
    dec = tmp_path / "dec"
    dec.mkdir()
    assert main(["score", "--data", str(copy), "--decisions", str(dec)]) == 2
    assert message in capsys.readouterr().err


def test_symlink_out_of_the_data_directory_refused(copy, tmp_path, capsys):
    secret = tmp_path / "secret.parquet"
    secret.write_bytes(b"not yours")
    link = copy / "runs" / "evil.parquet"
    os.symlink(secret, link)
    _edit(copy, _set_path("runs/evil.parquet"))
    with pytest.raises(ValueError, match="leads outside the data directory"):
        load_manifest(copy)
    assert main(["score", "--data", str(copy), "--decisions", str(tmp_path)]) == 2
    assert "'runs/evil.parquet' leads outside the data directory" in capsys.readouterr().err


def test_valid_manifest_reads_and_resolves_inside(dataset):
    m = load_manifest(dataset)
    assert [r["run_id"] for r in m["runs"]] == ["f13-incipient_seed0", "none-abrupt-small_seed0"]
    files = [p for _, p in iter_run_files(dataset)]
    assert [p.name for p in files] == ["f13-incipient_seed0.parquet",
                                       "none-abrupt-small_seed0.parquet"]
    assert all(p.resolve().parent == (dataset / "runs").resolve() for p in files)


# ---- decision tables: BOM, boolean Parquet columns, column kinds ----

def _score(tmp_path: Path, dec_path: Path) -> dict:
    t, fs, _ = example_iv()
    run = tmp_path / "run.csv"
    write_csv(run, {"t": t, "f": fs})
    assert main(["score", "--data", str(run), "--decisions", str(dec_path), "--fault", "16",
                 "--mode", "abrupt-medium", "--out", str(tmp_path / "s")]) == 0
    return json.loads((tmp_path / "s.json").read_text())["indexes"]


def _check_ex_iv(got: dict) -> None:
    for k, v in EX_IV.items():
        assert got[k] == pytest.approx(v, abs=1e-6), k


def test_score_csv_with_utf8_bom_reads(tmp_path):
    _, _, dec = example_iv()
    plain = tmp_path / "plain.csv"
    write_csv(plain, dec)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert list(read_decisions(bom)) == list(read_decisions(plain))
    _check_ex_iv(_score(tmp_path, bom))


def test_boolean_parquet_decision_columns_accepted(tmp_path):
    _, _, dec = example_iv()
    cols = {k: (pa.array(v.astype(bool)) if k != "t" else pa.array(v)) for k, v in dec.items()}
    path = tmp_path / "dec.parquet"
    pq.write_table(pa.table(cols), path)
    assert pq.read_schema(path).field("DD").type == pa.bool_()
    got = read_decisions(path)
    assert got["DD"].dtype == np.float64 and set(np.unique(got["DD"])) == {0.0, 1.0}
    _check_ex_iv(_score(tmp_path, path))


def test_text_parquet_decision_column_refused_by_name(tmp_path):
    _, _, dec = example_iv()
    cols = {k: pa.array(v) for k, v in dec.items()}
    cols["CID"] = pa.array(["no"] * len(dec["t"]))
    path = tmp_path / "dec.parquet"
    pq.write_table(pa.table(cols), path)
    with pytest.raises(ValueError, match="CID: must be one of 'float', 'int', 'bool', got 'text'"):
        read_decisions(path)


# ---- property-based: random documents give a read or a named ValueError ----

JSON = st.recursive(
    st.none() | st.booleans() | st.integers(-2**70, 2**70)
    | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=6)
    | st.sampled_from(["../x", "/etc/passwd", "runs/../../x", "", "inf", "f13", "never"]),
    lambda ch: st.lists(ch, max_size=3) | st.dictionaries(st.text(max_size=5), ch, max_size=3),
    max_leaves=8)


def _paths(doc, prefix=()):
    yield prefix
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            yield from _paths(v, prefix + (i,))


@st.composite
def mutated(draw, base):
    doc = json.loads(json.dumps(base))
    for _ in range(draw(st.integers(1, 3))):
        paths = list(_paths(doc))
        path = draw(st.sampled_from(paths))
        value = draw(JSON)
        if not path:
            doc = value
            continue
        parent = doc
        for p in path[:-1]:
            parent = parent[p]
        if isinstance(parent, dict) and draw(st.booleans()) and draw(st.booleans()):
            del parent[path[-1]]
        elif isinstance(parent, dict) and draw(st.booleans()):
            parent[draw(st.text(max_size=5))] = value
        else:
            parent[path[-1]] = value
    return doc


SCENARIO_DOC = {
    "defaults": {"t_stop": 600, "t_on": 100},
    "scenario": [
        {"name": "A", "faults": [{"fault": "f16", "strength": 0.4, "start": 200,
                                  "development_time": 0, "end": 300},
                                 {"fault": 18, "strength": 1.0, "start": 400,
                                  "development_time": 60, "direction": -1}]},
        {"name": "B", "t_stop": 50, "t_on": 0, "noise_seed": 3, "as_wired": True},
    ],
}

FAST = settings(max_examples=300, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])


def test_scenario_document_is_valid():
    scs = parse_scenarios(SCENARIO_DOC)
    assert [s.name for s in scs] == ["A", "B"] and scs[0].faults[1].direction == -1


@FAST
@given(doc=mutated(SCENARIO_DOC))
def test_random_scenario_documents_read_or_refuse_by_name(doc):
    try:
        scs = parse_scenarios(doc, "scenario file")
    except ValueError as exc:
        assert str(exc).startswith("scenario file")
    else:
        for s in scs:
            assert s.t_stop > 0 and s.t_hor > s.t_on >= 0 and isinstance(s.name, str)
            for f in s.faults:
                assert 1 <= f.fault <= 19 and 0 <= f.strength <= 1 and f.direction in (1, -1)


TOML_TEXT = """[defaults]
t_stop = 600
[[scenario]]
name = "A"
faults = [{ fault = "f16", strength = 0.4, start = 200, end = 300 }]
"""


@FAST
@given(pos=st.integers(0, len(TOML_TEXT)), cut=st.integers(0, 4),
       ins=st.text(alphabet='[]{}="., \n#01aftinsv-', max_size=4),
       suffix=st.sampled_from([".toml", ".json"]))
def test_random_scenario_files_read_or_refuse_by_name(tmp_path, pos, cut, ins, suffix):
    from dablib_fmi.workbench.hidden import load_scenarios

    text = TOML_TEXT if suffix == ".toml" else json.dumps(SCENARIO_DOC)
    path = tmp_path / f"s{suffix}"
    path.write_text(text[:pos] + ins + text[pos + cut:])
    try:
        load_scenarios(path)
    except ValueError as exc:
        assert str(exc).startswith(path.name) or "scenario" in str(exc)


@FAST
@given(data=st.data())
def test_random_manifests_read_or_refuse_by_name(dataset, tmp_path_factory, data):
    base = json.loads((dataset / "manifest.json").read_text())
    doc = data.draw(mutated(base))
    d = tmp_path_factory.mktemp("m")
    (d / "runs").mkdir()
    (d / "manifest.json").write_text(json.dumps(doc))
    try:
        m = load_manifest(d)
    except ValueError as exc:
        assert "manifest" in str(exc)
        return
    for rec in m["runs"]:  # what the resume and the scoring then use
        for f in rec["files"].values():
            p = (d / f["path"]).resolve()
            assert p.is_relative_to(d.resolve())
            assert isinstance(f["bytes"], int) and len(f["sha256"]) == 64
        assert isinstance(rec["rows"], int) and isinstance(rec["t_end"] - rec["t_start"], float
                                                           | int)


KEY_DOC = {
    "format": "dablib-fmi/hidden-answer-key", "format_version": 1, "data_dir": "/x/h",
    "solver": "ode4", "step_size": 0.0025,
    "scenarios": [{"name": "S1", "t_stop": 20.0, "t_on": 5.0, "t_hor": 20.0, "noise_seed": 7,
                   "as_wired": False, "file": "data/S1.parquet", "secret_sha256": "0" * 64,
                   "faults": [{"fault": 16, "strength": 0.4, "start": 10.0, "end": 15.0,
                               "development_time": 0.0, "direction": 1}],
                   "zone": {"benchmark": "Other", "t_on": 5.0, "t_hor": 20.0}}],
}


@FAST
@given(doc=mutated(KEY_DOC))
def test_random_answer_keys_read_or_refuse_by_name(tmp_path, doc):
    path = tmp_path / "k.json"
    path.write_text(json.dumps(doc))
    try:
        key = load_answer_key(path)
        for e in key["scenarios"]:
            for s in key_schedules(e):
                assert math.isfinite(s.start)
    except ValueError as exc:
        assert "answer key" in str(exc) or "k.json" in str(exc) or "fault" in str(exc)


DEC_HEAD = "t,DD,PID,CID,FFID," + ",".join(f"f{i}" for i in range(1, 20))


@FAST
@given(rows=st.lists(st.lists(st.sampled_from(["0", "1", "0.5", "", "x", "nan", "1e400",
                                               "-0", "2"]), min_size=23, max_size=25),
                     max_size=4),
       bom=st.booleans(), head=st.sampled_from([DEC_HEAD, DEC_HEAD.replace(",f7", ""),
                                                DEC_HEAD + ",t", ""]))
def test_random_decision_csvs_read_or_refuse_by_name(tmp_path, rows, bom, head):
    path = tmp_path / "d.csv"
    text = "\n".join([head] + [",".join(r) for r in rows]) + "\n"
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode())
    try:
        out = read_decisions(path)
    except ValueError as exc:
        assert "decision file" in str(exc)
    else:
        assert list(out)[:5] == ["t", "DD", "PID", "CID", "FFID"]
        assert all(np.all(np.isfinite(v)) for v in out.values())


def test_schema_relative_path_rule():
    ok = ["runs/a.parquet", "data/S1.csv", "a"]
    bad = ["", "/etc/passwd", "../a", "runs/../../a", "runs/..", "C:/x", "runs\\a", "a\0b", 5,
           None]
    assert all(schemas.relative_path_ok(p) for p in ok)
    assert not any(schemas.relative_path_ok(p) for p in bad)
