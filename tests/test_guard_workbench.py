"""The guard, round 2 (issue 21 item 6): the workbench's integrity.

* the answer key's zone is the scenario's own ``t_hor`` (docs/workbench.md, scenario files:
  ``t_hor`` defaults to t_stop, but a given one is kept), and scoring with the key uses it;
* a resume keeps a run only if its file has the manifest's SHA-256, not just its size;
* a manifest is ``complete`` only when every planned run is in it;
* the noise_seed range is 0 ... 2^31-1 inclusive (interface.md §2.1) for --first-seed/--runs,
  scenario files and answer keys.
Short runs (a few seconds of model time), CSV output (no pyarrow needed).
"""

from __future__ import annotations

import json

import pytest

from dablib_fmi.parsers import SEED_MAX
from dablib_fmi.workbench import manifest as M
from dablib_fmi.workbench.hidden import generate_hidden, parse_scenarios
from dablib_fmi.workbench.plans import GenConfig, seeds_for, step1_plan
from dablib_fmi.workbench.runs import execute
from dablib_fmi.workbench.schemas import ANSWER_KEY_SCHEMA, check

pytestmark = [pytest.mark.workbench, pytest.mark.requires("jsonschema")]  # workbench files

CFG = GenConfig(kind="benchmark", step="1", engine="core", formats=("csv",))


def _plan(t_stop: float = 3.0):
    return step1_plan(["f1"], ["abrupt-small"], runs=2, first_seed=5, t_stop=t_stop,
                      reference=False)


def test_answer_key_zone_keeps_the_scenarios_t_hor(tmp_path):
    sc = tmp_path / "s.json"
    sc.write_text(json.dumps({"scenario": [
        {"name": "A", "t_stop": 6, "t_on": 1, "t_hor": 4, "noise_seed": SEED_MAX,
         "faults": [{"fault": 16, "strength": 0.5, "start": 2, "development_time": 0}]}]}))
    out = tmp_path / "h"
    key = tmp_path / "h-key.json"
    generate_hidden(sc, out, key=key, formats=("csv",), jobs=1, progress=False)
    entry = json.loads(key.read_text())["scenarios"][0]
    assert entry["zone"] == {"benchmark": "Other", "t_on": 1.0, "t_hor": 4.0}
    assert entry["noise_seed"] == SEED_MAX  # 2^31-1 is a valid seed (interface.md §2.1)
    from dablib_fmi.workbench.scoring import score_run
    n = 7  # t = 0 ... 6
    dec = tmp_path / "d.csv"
    fcols = ",".join(f"f{i}" for i in range(1, 20))
    rows = [f"t,DD,PID,CID,FFID,{fcols}"] + [f"{t},{int(t >= 3)},0,0,1" + ",0" * 19
                                             for t in range(n)]
    dec.write_text("\n".join(rows) + "\n")
    res = score_run(out / "data" / "A.csv", dec, key=key)
    assert (res.zone["t_on"], res.zone["t_hor"]) == (1.0, 4.0)
    # t_from = 2 s... the fault is 0 at its start and non-zero from the next sample: 3 s
    # (performance-indexes.md §3.8); DD rises at 3 s inside the zone: t_dt = 0
    assert res.t_from == 3.0 and res.indexes["t_dt"] == 0.0


def test_parse_scenarios_defaults_t_hor_to_t_stop_and_keeps_a_given_one():
    doc = {"scenario": [{"name": "A", "t_stop": 20}, {"name": "B", "t_stop": 20, "t_hor": 12}]}
    a, b = parse_scenarios(doc)
    assert (a.t_on, a.t_hor) == (0.0, 20.0)
    assert (b.t_on, b.t_hor) == (0.0, 12.0)


def test_resume_regenerates_a_corrupt_file_of_the_right_size(tmp_path):
    out = tmp_path / "set"
    plan = _plan()
    rep = M.generate(plan, out, CFG, jobs=1, progress=False)
    assert sorted(rep.generated) == sorted(s.run_id for s in plan)
    m = M.load_manifest(out)
    rec = m["runs"][0]
    path = out / rec["files"]["csv"]["path"]
    good = path.read_bytes()
    bad = bytearray(good)
    i = good.rindex(b"0.")  # change one digit, same size
    bad[i + 2] = ord("1") if bad[i + 2] != ord("1") else ord("2")
    path.write_bytes(bytes(bad))
    assert path.stat().st_size == rec["files"]["csv"]["bytes"]
    rep2 = M.generate(plan, out, CFG, jobs=1, progress=False)
    assert rep2.generated == [rec["run_id"]]
    assert path.read_bytes() == good


def test_manifest_is_complete_only_with_every_planned_run(tmp_path, monkeypatch):
    """An executor that loses a run (here: a pool that commits only the first) must leave
    the manifest "incomplete"; the next call generates the missing run and completes it."""
    def lossy_pool(todo, cfg, n, commit, prog, lanes=1):
        commit(todo[0], execute(todo[0], cfg, None))

    out = tmp_path / "set"
    plan = _plan()
    monkeypatch.setattr(M, "run_pool", lossy_pool)
    M.generate(plan, out, CFG, jobs=2, progress=False)
    m = M.load_manifest(out)
    assert m["planned_runs"] == 2 and len(m["runs"]) == 1
    assert m["status"] == "incomplete"
    monkeypatch.undo()
    M.generate(plan, out, CFG, jobs=1, progress=False)
    m = M.load_manifest(out)
    assert len(m["runs"]) == 2 and m["status"] == "complete"


def test_seed_range_upper_bound_is_inclusive():
    assert seeds_for(1, SEED_MAX) == [2**31 - 1]
    assert seeds_for(2, SEED_MAX - 1) == [2**31 - 2, 2**31 - 1]
    with pytest.raises(ValueError, match="2147483647"):
        seeds_for(2, SEED_MAX)
    with pytest.raises(ValueError, match="first-seed"):
        seeds_for(1, SEED_MAX + 1)
    (sc,) = parse_scenarios({"scenario": [{"name": "A", "t_stop": 20, "noise_seed": SEED_MAX}]})
    assert sc.noise_seed == 2**31 - 1
    with pytest.raises(ValueError, match="noise_seed"):
        parse_scenarios({"scenario": [{"name": "A", "t_stop": 20, "noise_seed": SEED_MAX + 1}]})


def test_answer_key_schema_takes_the_largest_seed():
    """The schema's seed rule is 0 ... 2^31-1: a key entry with noise_seed 2^31-1 passes and
    one with 2^31 fails, naming the range."""
    entry = {"name": "A", "t_stop": 6.0, "faults": [], "t_on": 1.0, "t_hor": 4.0,
             "noise_seed": SEED_MAX, "as_wired": False, "file": "data/A.csv",
             "secret_sha256": "0" * 64, "zone": {"benchmark": "Other", "t_on": 1.0, "t_hor": 4.0}}
    doc = {"format": "dablib-fmi/hidden-answer-key", "format_version": 1,
           "package": {"name": "dablib-fmi", "version": "x", "model_digest": "y"},
           "data_dir": "/d", "solver": "ode4", "step_size": 0.0025, "scenarios": [entry]}
    check(doc, ANSWER_KEY_SCHEMA, "key")
    entry["noise_seed"] = SEED_MAX + 1
    with pytest.raises(ValueError, match="2147483647"):
        check(doc, ANSWER_KEY_SCHEMA, "key")

