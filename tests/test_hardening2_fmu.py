"""Issue 19, classes 5 and 6: FMU misuse never kills the host; code and data we run are checked.

Class 5 (the Python slave logic, dablib_fmi/fmi/logic.py, and the FMU host, fmi/host.py):

* every field of a serialised FMU state forged in several ways (a generated walk over the
  state document: each leaf given other types, NaN and infinities, each list shortened and
  lengthened, each dict given an unknown key; the kernel's integer ranges and the parameters'
  declared ranges crossed) is refused at fmi2DeSerializeFMUstate / fmi3DeserializeFMUState,
  and the instance then replays bit for bit from its own state;
* every non-finite value as the communication point and as the step size is refused by
  fmi2DoStep and fmi3DoStep, and the next valid step equals an untouched run;
* every non-finite value on every Real input of every FMU is refused at set, naming the input;
* FMI 2.0 and 3.0: every setter after terminate refused (the value kept), then Reset runs;
* FMI 3.0: doStep before initialisation, during initialisation and after terminate refused;
  the instance recovers (initialises and steps as a fresh one), as FMI 2.0's does;
* a ``--fmu`` file that is not an FMU (16 kinds) gives one line, exit 2, no output and no
  ``dablib_fmi_fmu_*`` folder left.

Class 6: the FMU engine never runs an FMU from the working directory that was not named; the
user-cache copy of an FMU's bundled sources is verified at the first use in each process (an
edited, added, removed, emptied or symlinked file there is made afresh from the FMU).
"""

from __future__ import annotations

import json
import math
import os
import random
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from conftest import REPO, require

fmpy = require("fmpy")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi1 import FMICallException  # noqa: E402

from dablib_fmi.cli import main  # noqa: E402
from dablib_fmi.fmi.host import FmuSession, check_fmu, default_fmu, fmu_cache_dir  # noqa: E402
from dablib_fmi.model.noise import GEN_STATE_MAX, GEN_STATE_MIN  # noqa: E402

NONFINITE = (math.nan, math.inf, -math.inf, -math.nan)


# ---- a state document, forged in every field ------------------------------------------------
def _set(doc, path, value):
    """A deep copy of ``doc`` with the item at ``path`` (keys/indices) set (or deleted when
    ``value`` is ``_DELETE``)."""
    doc = json.loads(json.dumps(doc))
    node = doc
    for key in path[:-1]:
        node = node[key]
    if value is _DELETE:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


_DELETE = object()


def _leaf_variants(value, param: bool):
    """Values of another type or meaning for one leaf of a state document."""
    if type(value) is bool:
        return [1, 0, "true", None, [value]]
    if type(value) is int:
        return [value + 0.5, str(value), None, True, 2**64, -(2**64), math.nan, [value]]
    if type(value) is float:
        out = ["x", None, True, [value], math.nan]
        return out if param else out + [math.inf, -math.inf]
    if type(value) is str:
        return [1, None, [value], value + "x"]
    if value is None:
        return [1, [], {}]
    return []


def forgeries(doc: dict, md) -> list[tuple[str, dict]]:
    """(label, forged document) for every field of ``doc``; none of them is a valid state."""
    params = {v.name: v for v in md.modelVariables if v.causality == "parameter"}
    out: list[tuple[str, dict]] = []

    def walk(node, path):
        in_values = len(path) == 3 and path[:2] == ("state", "values")
        if isinstance(node, dict):
            out.append((f"{path}+key", _set(doc, (*path, "zz_unknown"), 1) if path
                        else {**doc, "zz_unknown": 1}))
            for k in list(node):
                out.append((f"{path}-{k}", _set(doc, (*path, k), _DELETE)))
                walk(node[k], (*path, k))
            if path:
                out.append((f"{path}=[]", _set(doc, path, [])))
        elif isinstance(node, list):
            out.append((f"{path} shorter", _set(doc, path, node[:-1])))
            out.append((f"{path} longer", _set(doc, path, node + node[-1:])))
            out.append((f"{path}=str", _set(doc, path, "x")))
            for i, x in enumerate(node):
                walk(x, (*path, i))
        else:
            name = path[-1] if in_values else None
            for bad in _leaf_variants(node, name in params):
                out.append((f"{path}={bad!r}", _set(doc, path, bad)))
            if name in params:  # outside the declared min/max
                v = params[name]
                real = v.type in ("Real", "Float64")
                for lim, sign in ((v.min, -1), (v.max, 1)):
                    if lim is not None:
                        lim = float(lim) if real else int(float(lim))
                        step = max(1.0, abs(lim)) * 0.5 if real else 1
                        out.append((f"{path} outside", _set(doc, path, lim + sign * step)))

    walk(doc, ())
    st = doc["state"]
    if "engine" in st:  # the kernel's integer ranges (model/kernel.py: ist)
        for j, bad in ((0, -1), (0, 2**53 + 1), (10, 1), (10, -1)):
            out.append((f"ist[{j}]={bad}", _set(doc, ("state", "engine", 2, j), bad)))
        for c in range(1, 10):
            for bad in (GEN_STATE_MIN - 1, GEN_STATE_MAX + 1, -5):
                out.append((f"gen[{c}]={bad}", _set(doc, ("state", "engine", 2, c), bad)))
        out.append(("running=False with engine", _set(doc, ("state", "running"), False)))
    if "model" in st:  # a plant model: [k, attributes]
        for j, x in enumerate(st["model"]):
            if type(x) is int and j > 0:
                for bad in (0, GEN_STATE_MAX + 1):
                    out.append((f"model[{j}]={bad}", _set(doc, ("state", "model", j), bad)))
        out.append(("k=-1", _set(doc, ("state", "model", 0), -1)))
    # a forged document that is valid JSON at least: never one that round-trips unchanged
    return [(label, d) for label, d in out if d != doc]


def _outputs(md) -> list[int]:
    return [v.valueReference for v in md.modelVariables
            if v.causality == "output" and v.type == "Real"]


def _bits(rows) -> bytes:
    return np.asarray(rows, dtype=np.float64).tobytes()


# ---- FMI 2.0 -------------------------------------------------------------------------------
def _init2(s: FmuSession) -> None:
    s.call("setup", s.fmu.setupExperiment, None, 0.0)
    s.call("enter", s.fmu.enterInitializationMode)
    s.call("exit", s.fmu.exitInitializationMode)


def _run2(s: FmuSession, refs, t0: float, n: int) -> list:
    rows = []
    for i in range(n):
        s.call("step", s.fmu.doStep, t0 + i, 1.0)
        rows.append(s.fmu.getReal(refs))
    return rows


@pytest.mark.parametrize("name", ["ACT", "DGen", "ProcTran", "Tank", "Controller"])
def test_fmi2_forged_states_refused_at_deserialize(fmus, name):
    md = read_model_description(str(fmus[name]))
    refs = _outputs(md)
    with FmuSession(fmus[name]) as s:
        _init2(s)
        _run2(s, refs, 0.0, 2)
        state = s.fmu.getFMUstate()
        blob = bytes(s.fmu.serializeFMUstate(state))
        doc = json.loads(blob)
        s.fmu.freeFMUstate(s.fmu.deSerializeFMUstate(blob))  # the control: a real state passes
        cases = forgeries(doc, md)
        assert len(cases) > 50
        for label, forged in cases:
            n = len(s.log)
            with pytest.raises(FMICallException, match="status 3"):
                s.fmu.deSerializeFMUstate(json.dumps(forged).encode())
            assert any("fmi2DeSerializeFMUstate refused" in line for line in s.log[n:]), label
        a = _run2(s, refs, 2.0, 3)  # the instance is as it was ...
        s.fmu.setFMUstate(state)
        b = _run2(s, refs, 2.0, 3)  # ... and its own state replays bit for bit
        s.fmu.freeFMUstate(state)
    assert _bits(a) == _bits(b)


def test_fmi2_forged_state_refused_at_set_as_well(fmus):
    """A state deserialised by another instance of the same FMU is checked at set again."""
    md = read_model_description(str(fmus["ACT"]))
    with FmuSession(fmus["ACT"], "a") as s:
        _init2(s)
        _run2(s, _outputs(md), 0.0, 1)
        doc = json.loads(bytes(s.fmu.serializeFMUstate(s.fmu.getFMUstate())))
        forged = _set(doc, ("state", "engine", 0, 2), math.nan)
        with pytest.raises(FMICallException):
            s.fmu.deSerializeFMUstate(json.dumps(forged).encode())
        assert "engine state array 0 (xc): element 2 = nan is not a finite number" in s.log[-1]


@pytest.mark.parametrize("name", ["ACT", "DGen"])
def test_fmi2_nonfinite_communication_point_and_step_refused(fmus, name):
    md = read_model_description(str(fmus[name]))
    refs = _outputs(md)
    with FmuSession(fmus[name]) as ref:
        _init2(ref)
        want = _run2(ref, refs, 0.0, 2)
    with FmuSession(fmus[name]) as s:
        _init2(s)
        for args, arg in ([((v, 1.0), "currentCommunicationPoint") for v in NONFINITE]
                          + [((0.0, v), "communicationStepSize") for v in NONFINITE]):
            with pytest.raises(FMICallException, match="status 3"):
                s.fmu.doStep(*args)
            assert f"fmi2DoStep: {arg} = " in s.log[-1] and "must be a finite number" in s.log[-1]
        got = _run2(s, refs, 0.0, 2)  # refused steps changed nothing
    assert _bits(got) == _bits(want)


def test_fmi2_nonfinite_inputs_refused_naming_the_input(fmus):
    """Every Real input of every FMU, every non-finite value: refused at fmi2SetReal with the
    input's name, the previous value kept (the run equals one without the bad sets)."""
    tried = 0
    for name, path in sorted(fmus.items()):
        md = read_model_description(str(path))
        inputs = [v for v in md.modelVariables if v.causality == "input" and v.type == "Real"]
        if not inputs:
            continue
        refs = _outputs(md)
        with FmuSession(path) as ref:
            _init2(ref)
            want = _run2(ref, refs, 0.0, 1)
        with FmuSession(path) as s:
            _init2(s)
            for v in inputs:
                for bad in NONFINITE:
                    with pytest.raises(FMICallException, match="status 3"):
                        s.fmu.setReal([v.valueReference], [bad])
                    assert f"input {v.name} = {bad!r} refused: it must be a finite number" \
                        in s.log[-1], (name, v.name)
                    tried += 1
            got = _run2(s, refs, 0.0, 1)
        assert _bits(got) == _bits(want), name
    assert tried >= 4 * (19 + 4)  # at least ACT's CV, P1, P2, T1 and f[1..19]


# ---- FMI 3.0 -------------------------------------------------------------------------------
class Fmi3:
    """One FMI 3.0 instance through fmpy, with its log."""

    def __init__(self, fmu: Path, tmp: Path) -> None:
        from fmpy.fmi3 import FMU3Slave

        self.md = read_model_description(str(fmu))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.unzip = extract(str(fmu), str(tmp / f"u{random.random()}"))
        self.log: list[str] = []
        self.s = FMU3Slave(guid=self.md.guid, unzipDirectory=self.unzip,
                           modelIdentifier=self.md.coSimulation.modelIdentifier,
                           instanceName="i")
        self.s.instantiate(logMessage=lambda env, status, cat, msg:
                           self.log.append(msg.decode("utf-8", "replace")))
        self.refs = [v.valueReference for v in self.md.modelVariables
                     if v.causality == "output" and v.type == "Float64"]

    def init(self) -> None:
        self.s.enterInitializationMode()
        self.s.exitInitializationMode()

    def run(self, t0: float, n: int) -> list:
        rows = []
        for i in range(n):
            self.s.doStep(t0 + i, 1.0)
            rows.append(self.s.getFloat64(self.refs))
        return rows

    def close(self) -> None:
        self.s.freeInstance()
        shutil.rmtree(self.unzip, ignore_errors=True)


def _fresh3(fmi3_dist, name, tmp_path, n=2) -> list:
    r = Fmi3(fmi3_dist / f"{name}.fmu", tmp_path)
    try:
        r.init()
        return r.run(0.0, n)
    finally:
        r.close()


@pytest.mark.parametrize("name", ["ACT", "DGen"])
def test_fmi3_forged_states_refused_at_deserialize(fmi3_dist, tmp_path, name):
    r = Fmi3(fmi3_dist / f"{name}.fmu", tmp_path)
    try:
        r.init()
        r.run(0.0, 2)
        state = r.s.getFMUState()
        doc = json.loads(bytes(r.s.serializeFMUState(state)))
        cases = forgeries(doc, r.md)
        assert len(cases) > 50
        for label, forged in cases:
            n = len(r.log)
            with pytest.raises(FMICallException, match="status 3"):
                r.s.deserializeFMUState(json.dumps(forged).encode())
            assert any("fmi3DeserializeFMUState refused" in m for m in r.log[n:]), label
        a = r.run(2.0, 2)
        r.s.setFMUState(state)
        b = r.run(2.0, 2)
        r.s.freeFMUState(state)
    finally:
        r.close()
    assert _bits(a) == _bits(b)


def test_fmi3_nonfinite_step_arguments_refused(fmi3_dist, tmp_path):
    want = _fresh3(fmi3_dist, "ACT", tmp_path)
    r = Fmi3(fmi3_dist / "ACT.fmu", tmp_path)
    try:
        r.init()
        for args, arg in ([((v, 1.0), "currentCommunicationPoint") for v in NONFINITE]
                          + [((0.0, v), "communicationStepSize") for v in NONFINITE]):
            with pytest.raises(FMICallException, match="fmi3DoStep failed with status 3"):
                r.s.doStep(*args)
            assert f"fmi3DoStep: {arg} = " in r.log[-1]
        for v in NONFINITE:  # and an input
            with pytest.raises(FMICallException, match="fmi3SetFloat64 failed with status 3"):
                r.s.setFloat64([r.vr["f[3]"]], [v])
            assert f"input f[3] = {v!r} refused" in r.log[-1]
        got = r.run(0.0, 2)
    finally:
        r.close()
    assert _bits(got) == _bits(want)


@pytest.mark.parametrize("when", ["instantiated", "initialisation mode"])
def test_fmi3_step_before_initialisation_does_not_poison(fmi3_dist, tmp_path, when):
    """FMI 2.0's shim refuses such a step and the instance recovers; FMI 3.0 now equals it."""
    want = _fresh3(fmi3_dist, "ACT", tmp_path)
    r = Fmi3(fmi3_dist / "ACT.fmu", tmp_path)
    try:
        if when == "initialisation mode":
            r.s.enterInitializationMode()
        for _ in range(3):
            with pytest.raises(FMICallException, match="fmi3DoStep failed with status 3"):
                r.s.doStep(0.0, 1.0)
            assert "fmi3DoStep before a successful initialisation" in r.log[-1]
        if when == "instantiated":
            r.s.enterInitializationMode()
        r.s.exitInitializationMode()
        got = r.run(0.0, 2)
    finally:
        r.close()
    assert _bits(got) == _bits(want)


# ---- setters after terminate (FMI 2.0 §4.2.4, FMI 3.0 §4.2: none in state Terminated) ----
def _settable(md) -> list:
    """Every variable a host may set: not an output, not FMI 3.0's independent ``time``."""
    return [v for v in md.modelVariables if v.causality not in ("output", "independent")]


def _other(value):
    """A value other than ``value``, of its type (the refused set must not be a no-op)."""
    if isinstance(value, bool):
        return not value
    return value + 1


def _assert_setters_refused(fmu, md, log: list, prefix: str) -> None:
    """Each settable variable, set after terminate: status 3 (Error) with the one message
    naming the function and the variable, and its value unchanged."""
    for v in _settable(md):
        get, put = getattr(fmu, f"get{v.type}"), getattr(fmu, f"set{v.type}")
        before = list(get([v.valueReference]))
        with pytest.raises(FMICallException, match=f"{prefix}Set{v.type} failed with status 3"):
            put([v.valueReference], [_other(before[0])])
        assert (f"{prefix}Set{v.type} of {v.name} after {prefix}Terminate: the simulation has "
                f"ended (call {prefix}Reset to start again)") in log[-1], (v.name, log[-3:])
        assert list(get([v.valueReference])) == before, v.name


@pytest.mark.parametrize("name", ["ACT", "ExtAct", "ProcAct", "DGen", "ProcBV", "ProcTran",
                                  "ProcFaults", "Tank", "Pipes", "FGen", "Controller"])
def test_fmi2_setters_after_terminate_refused_then_reset_runs(fmus, name):
    md = read_model_description(str(fmus[name]))
    refs = _outputs(md)
    with FmuSession(fmus[name]) as s:
        _init2(s)
        want = _run2(s, refs, 0.0, 2)
        s.fmu.terminate()
        assert _settable(md)
        _assert_setters_refused(s.fmu, md, s.log, "fmi2")
        s.fmu.reset()
        _init2(s)
        got = _run2(s, refs, 0.0, 2)
    assert _bits(got) == _bits(want)


@pytest.mark.parametrize("name", ["ACT", "ExtAct", "ProcAct", "DGen"])
def test_fmi3_steps_and_setters_after_terminate_refused_then_reset_runs(fmi3_dist, tmp_path,
                                                                         name):
    r = Fmi3(fmi3_dist / f"{name}.fmu", tmp_path)
    try:
        r.init()
        want = r.run(0.0, 2)
        r.s.terminate()
        for t in (2.0, 0.0, 5.0):
            with pytest.raises(FMICallException, match="fmi3DoStep failed with status 3"):
                r.s.doStep(t, 1.0)
            assert "fmi3DoStep after fmi3Terminate: the simulation has ended" in r.log[-1]
        _assert_setters_refused(r.s, r.md, r.log, "fmi3")
        r.s.reset()
        r.init()
        got = r.run(0.0, 2)
    finally:
        r.close()
    assert _bits(got) == _bits(want)


# ---- --fmu files that are not FMUs --------------------------------------------------------
def _zip(path: Path, members: dict[str, bytes]) -> Path:
    with zipfile.ZipFile(path, "w") as z:
        for name, data in members.items():
            z.writestr(name, data)
    return path


def _edited(src: Path, dst: Path, drop: str | None = None,
            replace: dict[str, bytes] | None = None) -> Path:
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if item.filename == drop:
                continue
            data = (replace or {}).get(item.filename, zin.read(item))
            zout.writestr(item, data)
    return dst


def _not_fmus(folder: Path, fmus: dict, fmi3_dist: Path) -> dict[str, tuple[Path, str]]:
    """{kind: (path, text the message must hold)}: files given as --fmu that are no DGen.fmu
    this host can run."""
    folder.mkdir()
    dgen = fmus["DGen"]
    md = zipfile.ZipFile(dgen).read("modelDescription.xml")
    rnd = random.Random(19)
    cases = {
        "missing": (folder / "missing.fmu", "No such file"),
        "empty": (folder / "empty.fmu", "not a zip archive"),
        "text": (folder / "text.fmu", "not a zip archive"),
        "random bytes": (folder / "random.fmu", "not a zip archive"),
        "truncated FMU": (folder / "truncated.fmu", "not a zip archive"),
        "directory": (folder / "dir.fmu", "not a regular file"),
        "fifo": (folder / "fifo.fmu", "not a regular file"),
        "empty zip": (folder / "emptyzip.fmu", "no modelDescription.xml"),
        "zip of other files": (folder / "other.fmu", "no modelDescription.xml"),
        "bad XML": (folder / "badxml.fmu", "modelDescription.xml cannot be read"),
        "XML of no FMI": (folder / "nofmi.fmu", "modelDescription.xml cannot be read"),
        "no binary": (folder / "nobin.fmu", "carries no binaries/linux64/DGen.so"),
        "broken binary": (folder / "badbin.fmu", "shared library does not load"),
        "another FMU": (fmus["ACT"], "is ACT.fmu, not DGen.fmu"),
        "FMI 3.0 FMU": (fmi3_dist / "DGen.fmu", "is an FMI 3.0 co-simulation FMU"),
        "model exchange only": (folder / "me.fmu", "model-exchange only"),
    }
    (folder / "empty.fmu").write_bytes(b"")
    (folder / "text.fmu").write_text("this is not an FMU\n")
    (folder / "random.fmu").write_bytes(rnd.randbytes(4096))
    (folder / "truncated.fmu").write_bytes(dgen.read_bytes()[: dgen.stat().st_size // 2])
    (folder / "dir.fmu").mkdir()
    os.mkfifo(folder / "fifo.fmu")
    _zip(folder / "emptyzip.fmu", {})
    _zip(folder / "other.fmu", {"readme.txt": b"hello"})
    _zip(folder / "badxml.fmu", {"modelDescription.xml": b"<fmiModelDescription"})
    _zip(folder / "nofmi.fmu", {"modelDescription.xml": b"<?xml version='1.0'?><root/>"})
    _edited(dgen, folder / "nobin.fmu", drop="binaries/linux64/DGen.so")
    _edited(dgen, folder / "badbin.fmu",
            replace={"binaries/linux64/DGen.so": b"\x7fELF" + rnd.randbytes(200)})
    text = md.decode()
    start, end = text.index("<CoSimulation"), text.index("/>", text.index("<CoSimulation")) + 2
    me = text[:start] + '<ModelExchange modelIdentifier="DGen"/>' + text[end:]
    _edited(dgen, folder / "me.fmu", replace={"modelDescription.xml": me.encode()})
    return cases


@pytest.fixture()
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A temporary folder of this test as $TMPDIR (FMUs are extracted there)."""
    import tempfile

    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    return tmp


def test_cli_refuses_files_that_are_not_fmus(fmus, fmi3_dist, tmp_path, private_tmp, capsys):
    cases = _not_fmus(tmp_path / "bad", fmus, fmi3_dist)
    for kind, (path, text) in cases.items():
        out = tmp_path / "run.csv"
        rc = main(["dgen", "--fault", "none", "--mode", "abrupt-small", "--t-stop", "2",
                   "--engine", "fmu", "--fmu", str(path), "--out", str(out)])
        err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert rc == 2 and len(lines) == 1, (kind, err)
        # named as --fmu where the file is checked, as the FMU where it fails to load
        assert lines[0].startswith((f"dablib-fmi dgen: error: --fmu {str(path)!r}",
                                    f"dablib-fmi dgen: error: FMU {str(path)!r}")), (kind, err)
        assert text in lines[0], (kind, err)
        assert "Traceback" not in err and not out.exists(), kind
        assert not list(private_tmp.iterdir()), kind  # no dablib_fmi_fmu_* left behind


def test_benchmark_and_api_refuse_files_that_are_not_fmus(fmus, fmi3_dist, tmp_path,
                                                         private_tmp, capsys):
    from dablib_fmi.fmi.host import run_dgen_fmu

    cases = _not_fmus(tmp_path / "bad", fmus, fmi3_dist)
    for kind, (path, text) in cases.items():
        out = tmp_path / f"set-{len(text)}-{abs(hash(kind))}"
        rc = main(["benchmark", "--step", "1", "--out", str(out), "--faults", "13",
                   "--modes", "incipient", "--no-reference",
                   "--engine", "fmu", "--fmu", str(path), "--t-stop", "2", "--no-progress"])
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1 and text in err, (kind, err)
        assert not (out / "manifest.json").exists() and not (out / "runs").exists(), kind
        with pytest.raises(ValueError) as exc:
            run_dgen_fmu(0, "abrupt-small", 2.0, fmu_path=path)
        assert repr(str(path)) in str(exc.value) and text in str(exc.value), kind
        assert not list(private_tmp.iterdir()), kind


def test_a_failed_session_leaves_no_extracted_folder(fmus, private_tmp):
    """Loading fails after extraction (a broken shared library): the folder is removed."""
    bad = _edited(fmus["DGen"], private_tmp.parent / "b.fmu",
                  replace={"binaries/linux64/DGen.so": b"not a library"})
    cwd = os.getcwd()
    with pytest.raises(ValueError, match="shared library does not load"):
        with FmuSession(bad):
            pass
    assert not list(private_tmp.iterdir())
    assert os.getcwd() == cwd  # fmpy leaves the process in the library's (removed) folder


# ---- class 6: which FMU runs ----------------------------------------------------------------
def test_fmu_engine_never_runs_dist_dgen_fmu_of_the_working_directory(fmus, tmp_path,
                                                                       monkeypatch, capsys):
    """A ./dist/DGen.fmu that is not named is never run: here it is ACT.fmu under DGen's name,
    which the old lookup ran (and refused); the run uses the FMU of the user cache and
    equals the core."""
    from dablib_fmi import dgen

    (tmp_path / "dist").mkdir()
    shutil.copy(fmus["ACT"], tmp_path / "dist" / "DGen.fmu")
    monkeypatch.chdir(tmp_path)
    rc = main(["dgen", "--fault", "13", "--mode", "incipient", "--t-stop", "3", "--engine",
               "fmu", "--out", "run.csv"])
    assert rc == 0, capsys.readouterr().err
    got = np.genfromtxt(tmp_path / "run.csv", delimiter=",", names=True)
    want = dgen(13, "incipient", 3.0).data
    assert all(np.array_equal(got[c], want[c]) for c in want.dtype.names)
    # the workbench picks the same FMU: the one of the user cache, never ./dist
    from dablib_fmi.workbench import manifest
    from dablib_fmi.workbench.plans import GenConfig

    cfg, info = manifest._prepare_fmu(GenConfig(kind="benchmark", step="1", engine="fmu"),
                                      local=False)
    assert Path(cfg.fmu_path) == default_fmu("DGen") == fmu_cache_dir() / "DGen.fmu"
    assert info["model_identifier"] == "DGen"
    assert not Path(cfg.fmu_path).resolve().is_relative_to(tmp_path)


def test_fmu_cache_dir_is_the_one_home_of_the_built_fmu_path():
    """No module names dist/DGen.fmu any more; fmi.host.fmu_cache_dir is the FMU folder."""
    from dablib_fmi.digest import model_digest

    assert fmu_cache_dir() == Path(os.environ["DABLIB_FMI_FMU_DIR"]) / model_digest()
    for p in (REPO / "dablib_fmi").rglob("*.py"):
        assert "dist/DGen.fmu" not in p.read_text(), p


def test_check_fmu_accepts_the_built_fmus(fmus, fmi3_dist):
    """The control of the refusals above: every FMI 2.0 FMU of the build passes."""
    for name, path in fmus.items():
        assert check_fmu(path, name).coSimulation.modelIdentifier == name
    with pytest.raises(ValueError, match="FMI 3.0"):
        check_fmu(fmi3_dist / "ACT.fmu")


# ---- class 6: the user-cache copy of the bundled sources ------------------------------------
_RUN = """
import sys, numpy as np
from dablib_fmi.fmi.host import run_dgen_fmu
d = run_dgen_fmu(13, "incipient", 3.0, fmu_path=sys.argv[1])
sys.stdout.write(np.ascontiguousarray([d[c] for c in d.dtype.names]).tobytes().hex())
"""


def _tamper(pkg: Path, kind: str, tmp: Path) -> Path:
    """Change the cached copy ``pkg`` in one way; returns the file touched."""
    logic = pkg / "fmi" / "logic.py"
    if kind == "edited":
        text = logic.read_text()
        assert text.count("float((y if name == \"f\" else self._held)[i])") == 1
        logic.write_text(text.replace("float((y if name == \"f\" else self._held)[i])",
                                      "float((y if name == \"f\" else self._held)[i]) + 1.0"))
        return logic
    if kind == "emptied":
        (pkg / "sim" / "scenarios.py").write_text("")
        return pkg / "sim" / "scenarios.py"
    if kind == "removed":
        (pkg / "sim" / "engine.py").unlink()  # a file of the bundle (build.BUNDLE)
        return pkg / "sim" / "engine.py"
    if kind == "added":
        (pkg / "sim" / "extra.py").write_text("X = 1\n")
        return pkg / "sim" / "extra.py"
    if kind == "symlinked":
        other = tmp / "logic.py"
        other.write_text(logic.read_text().replace("self._held = eng.outputs()",
                                                   "self._held = eng.outputs() * 0.5"))
        logic.unlink()
        logic.symlink_to(other)
        return logic
    raise AssertionError(kind)


@pytest.mark.slow
def test_edited_cache_copy_is_made_afresh(fmus, tmp_path):
    """Edit the user-cache copy of DGen.fmu's sources in five ways: the next process runs the
    FMU's own sources again (bit-equal to the core) and the copy is restored."""
    sys.path.insert(0, str(REPO / "fmu_src"))
    try:
        import dablib_fmi_boot as boot
    finally:
        sys.path.pop(0)
    from dablib_fmi import dgen
    from dablib_fmi.model._jit import cache_folder

    want = dgen(13, "incipient", 3.0).data
    want_hex = np.ascontiguousarray([want[c] for c in want.dtype.names]).tobytes().hex()
    env = dict(os.environ, XDG_CACHE_HOME=str(tmp_path / "xdg"),
               # the numba cache stays the shared one: the kernels need not compile again
               NUMBA_CACHE_DIR=os.path.dirname(cache_folder() or str(tmp_path / "nb")))

    def run() -> str:
        proc = subprocess.run([sys.executable, "-c", _RUN, str(fmus["DGen"])], env=env,
                              capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        return proc.stdout

    assert run() == want_hex
    info = json.loads(zipfile.ZipFile(fmus["DGen"]).read("resources/dablib_fmi_build.json"))
    digest = info["digest"]
    pkg = tmp_path / "xdg" / "dablib-fmi" / "models" / digest / f"_dablib_fmi_{digest}"
    assert boot.bundle_digest(str(pkg)) == digest
    for kind in ("edited", "emptied", "removed", "added", "symlinked"):
        touched = _tamper(pkg, kind, tmp_path)
        assert boot.bundle_digest(str(pkg)) != digest, kind
        assert run() == want_hex, kind
        assert boot.bundle_digest(str(pkg)) == digest, kind  # made afresh from the FMU
        assert kind == "added" or (touched.is_file() and not touched.is_symlink()), kind
