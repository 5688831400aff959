"""Issue 12 classes 1, 2, 3, 6 through the real entry points: the Python API, the command line
(exit code 2, the message, no traceback, no file left; in process, or in processes of their
own where a real file system or a killed scheduler is the point) and the workbench files.

The value parsers themselves are covered by generated cases in tests/test_parsers.py.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import holding_worker_tasks, require, require_mount_namespace

from dablib_fmi import Engine, FaultSchedule, Inputs, act, dgen
from dablib_fmi.sim.engine import channel_seeds

REPO = Path(__file__).resolve().parents[1]
SEED_RANGE = "must be an integer in 0..2147483647"


def cli_in_process(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    """``cli.main(args)`` in this process, in ``cwd``: its exit code (argparse's SystemExit
    included), stdout and stderr.  The same code path as the console script without the ~1 s
    start of a Python process; an exception that main lets through fails the test."""
    from dablib_fmi.cli import main

    out, err = io.StringIO(), io.StringIO()
    here = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                rc = main(list(args))
            except SystemExit as exc:  # argparse: usage errors exit 2
                rc = exc.code
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(list(args), rc, out.getvalue(), err.getvalue())


def refused(cwd: Path, args: list[str], message: str) -> str:
    """Run the CLI in ``cwd`` (in process): exit 2, ``message`` in one stderr line, no
    traceback, no file.  (The console script's own process: test_cli.py; the tmpfs cases
    below run each command in a process of its own, forked from one driver.)"""
    before = sorted(p.name for p in cwd.iterdir())
    r = cli_in_process(*args, cwd=cwd)
    assert r.returncode == 2, (r.returncode, r.stderr)
    assert message in r.stderr, r.stderr
    assert "Traceback" not in r.stderr
    lines = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(lines) == 1, r.stderr
    assert sorted(p.name for p in cwd.iterdir()) == before
    return r.stderr


def _scenario_file(folder: Path, **over) -> Path:
    doc = {"scenario": [{"name": "s1", "t_stop": 20, "faults": [
        {"fault": 2, "strength": 0.5, "start": 5}], **over}]}
    path = folder / "scen.json"
    path.write_text(json.dumps(doc))
    return path


# ============================================================================================
# Class 1: one noise_seed range 0 .. 2^31-1 everywhere (interface.md §2.1)
# ============================================================================================

@pytest.mark.parametrize("seed", [-1, 2**31, 2**32, 2**40, 2**64, True, 1.0, np.float64(3)])
def test_api_refuses_seeds_outside_the_range(seed):
    with pytest.raises(ValueError, match=f"noise_seed {SEED_RANGE}"):
        dgen(1, "abrupt-large", 1, noise_seed=seed)
    with pytest.raises(ValueError, match=f"noise_seed {SEED_RANGE}"):
        Engine("Act", noise_seed=seed)


def test_api_accepts_the_range_ends_and_numpy_integers():
    assert channel_seeds(np.int64(2**31 - 1)) == channel_seeds(2**31 - 1)
    assert channel_seeds(np.uint32(0)) == channel_seeds(0)
    # 2^31-1 derives the channel seeds from SeedSequence(2^31-1) (engine docstring)
    words = np.random.SeedSequence(2**31 - 1).generate_state(9, np.uint32)
    assert list(channel_seeds(2**31 - 1).values()) == [int(w) for w in words]


def test_channel_seeds_keep_their_modulo_2_32_rule():
    """blocks.md §3.2: per-channel seeds are reduced modulo 2^32 (not range-checked)."""
    a = Engine("Act", seeds={"CV": 5, "P1": -1})
    b = Engine("Act", seeds={"CV": 5 + 2**32, "P1": 2**32 - 1})
    assert np.array_equal(a.ist, b.ist)
    with pytest.raises(ValueError, match="seed_CV must be an integer"):
        Engine("Act", seeds={"CV": True})


@pytest.mark.parametrize("args, option", [
    (["--noise-seed", "4294967296"], "--noise-seed"),
    (["--noise-seed", "2147483648"], "--noise-seed"),
    (["--noise-seed", str(2**64)], "--noise-seed"),
    (["--noise-seed", "-1"], "--noise-seed"),
    (["--noise-seed", "1e3"], "--noise-seed"),
    (["--noise-seed", "4294967296", "--engine", "fmu"], "--noise-seed"),
])
def test_cli_dgen_refuses_seeds(tmp_path, args, option):
    err = refused(tmp_path, ["dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop", "5",
                             *args, "--out", "x.csv"], f"{option} {SEED_RANGE}")
    assert "2^31-1" in err


@pytest.mark.parametrize("args, message", [
    (["--first-seed", "4294967296"], f"--first-seed {SEED_RANGE}"),
    (["--first-seed", "2147483647", "--runs", "2"], "beyond the noise_seed range"),
    (["--first-seed", "-3"], f"--first-seed {SEED_RANGE}"),
])
def test_cli_benchmark_refuses_seeds(tmp_path, args, message):
    refused(tmp_path, ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "5",
                       *args, "--out", "set"], message)


@pytest.mark.parametrize("seed", [2**31, 2**63, -1, "7", 1.5, True])
@pytest.mark.requires("pyarrow", "jsonschema")
def test_scenario_file_refuses_seeds(tmp_path, seed):
    _scenario_file(tmp_path, noise_seed=seed)
    for cmd in (["hidden", "--scenarios", "scen.json", "--out", "h"],
                ["benchmark", "--scenarios", "scen.json", "--engine", "core", "--out", "b"]):
        refused(tmp_path, cmd, f"noise_seed: {SEED_RANGE}")


@pytest.mark.requires("pythonfmu")
def test_fmu_variable_table_declares_the_seed_range():
    from dablib_fmi.fmi.build import model_description
    from dablib_fmi.fmi.variables import FMUS

    for name in ("ACT", "ExtAct", "DGen"):
        v = FMUS[name].var("noise_seed")
        assert (v.min, v.max) == (0, 2**31 - 1)
        xml = model_description(FMUS[name], "{GUID}").decode()
        i = xml.index('name="noise_seed"')
        assert 'min="0" max="2147483647"' in xml[i:xml.index("</ScalarVariable>", i)]


# ---- the FMU engine: DGen.fmu of the session build (conftest fmu_dist) ----
@pytest.fixture(scope="module")
def dgen_fmu(fmus) -> Path:
    return fmus["DGen"]


@pytest.mark.parametrize("seed", [1, 12345, 2**31 - 2, 2**31 - 1])
def test_fmu_and_core_agree_on_accepted_seeds(dgen_fmu, seed):
    from dablib_fmi.fmi.host import run_dgen_fmu

    got = run_dgen_fmu(1, "abrupt-large", 3, noise_seed=seed, fmu_path=dgen_fmu)
    ref = dgen(1, "abrupt-large", 3, noise_seed=seed).data
    assert got.tobytes() == ref.tobytes()
    assert got.tobytes() != dgen(1, "abrupt-large", 3).data.tobytes()  # the seed acts


@pytest.mark.parametrize("seed", [2**31, 2**32, 2**40, -1])
def test_fmu_host_refuses_what_the_core_refuses(dgen_fmu, seed):
    from dablib_fmi.fmi.host import run_dgen_fmu

    with pytest.raises(ValueError, match=f"noise_seed {SEED_RANGE}"):
        run_dgen_fmu(1, "abrupt-large", 3, noise_seed=seed, fmu_path=dgen_fmu)


def test_fmu_slave_set_check_refuses_a_negative_seed(dgen_fmu):
    from dablib_fmi.fmi.host import FmuError, FmuSession

    with FmuSession(dgen_fmu) as s:
        s.call("setup", s.fmu.setupExperiment, None, 0.0)
        s.call("enter", s.fmu.enterInitializationMode)
        with pytest.raises(FmuError, match=r"noise_seed = -5 is outside its range "
                                           r"0\.\.2147483647"):
            s.call("fmi2SetInteger", s.fmu.setInteger, [s.vr["noise_seed"]], [-5])
        with pytest.raises(FmuError, match="noise_seed = -5"):  # and the instance stays failed
            s.call("exit", s.fmu.exitInitializationMode)


# ============================================================================================
# Class 2: sizes checked up front against stated limits (dablib_fmi.parsers: t_stop <= 1e6 s,
# step_size >= 1e-5 s dividing the output interval, one result <= 1 GiB)
# ============================================================================================

T_STOP_LIMIT = "t_stop must be a finite number >= 0 and <= 1e+06 s"
STEP_LIMIT = "step_size must be a number in [1e-05, 1] s"


@pytest.mark.parametrize("t_stop", [1e12, 1e300, 1e6 + 1, 2**70])
def test_api_t_stop_limit(t_stop):
    with pytest.raises(ValueError, match=T_STOP_LIMIT.replace("+", r"\+")):
        dgen(1, "abrupt-large", t_stop)
    with pytest.raises(ValueError, match=r"t_stop must be .* <= 1e\+06 s"):
        Engine("Act").run(t_stop)


@pytest.mark.parametrize("h", [1e-300, 1e-6, 9.99e-6, 2.0])
def test_api_step_size_limit(h):
    with pytest.raises(ValueError, match=re_escape(STEP_LIMIT)):
        dgen(1, "abrupt-large", 2, step_size=h)
    with pytest.raises(ValueError, match=re_escape(STEP_LIMIT)):
        Engine("Act", step_size=h)


def test_api_memory_limit_is_checked_before_simulating():
    """4e8 rows of 0.0025 s over 1e6 s: 4e8 x 40 x 8 B = 119 GiB > 1 GiB, refused at once."""
    with pytest.raises(ValueError, match=r"t_stop: the result would need 119 GiB .* limit of "
                                         r"1 GiB"):
        act(Inputs(CV=0.5), 1e6, output_interval=0.0025)
    eng = Engine("Act")
    with pytest.raises(ValueError, match="limit of 1 GiB"):
        eng.run(1e6, 0.0025)
    assert eng.steps == 0  # nothing was simulated


def re_escape(text: str) -> str:
    import re

    return re.escape(text)


@pytest.mark.parametrize("args, message", [
    (["--t-stop", "1e12"], T_STOP_LIMIT),
    (["--t-stop", "1e300"], T_STOP_LIMIT),
    (["--t-stop", "1000001"], T_STOP_LIMIT),
    (["--step-size", "1e-300"], STEP_LIMIT),
    (["--step-size", "1e-6"], STEP_LIMIT),
    (["--step-size", "0.003"], "not an integer multiple of step_size"),
])
def test_cli_dgen_sizes(tmp_path, args, message):
    refused(tmp_path, ["dgen", "--fault", "1", "--mode", "abrupt-large", *args, "--out",
                       "x.csv"], message)


@pytest.mark.parametrize("args, message", [
    (["--t-stop", "1e12"], "--t-stop must be a finite number > 0 and <= 1e+06 s"),
    (["--reference-t-stop", "1e300"], "--reference-t-stop must be a finite number > 0"),
    (["--step-size", "1e-300"], STEP_LIMIT),
])
@pytest.mark.parametrize("engine", ["core", "fmu"])
def test_cli_benchmark_sizes_leave_no_manifest(tmp_path, args, message, engine):
    refused(tmp_path, ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--engine",
                       engine, *args, "--out", "set"], message)


@pytest.mark.parametrize("t_stop, message", [
    (1e12, "scenario 's1': t_stop must be a finite number > 0 and <= 1e+06 s"),
    (2**64, "<= 1e+06 s"),
    (2.5, "scenario 's1': t_stop = 2.5 s is not a whole number of output intervals"),
])
@pytest.mark.requires("pyarrow", "jsonschema")
def test_cli_hidden_sizes_leave_no_manifest_and_no_key(tmp_path, t_stop, message):
    _scenario_file(tmp_path, t_stop=t_stop)
    refused(tmp_path, ["hidden", "--scenarios", "scen.json", "--out", "h"], message)
    refused(tmp_path, ["benchmark", "--scenarios", "scen.json", "--engine", "core", "--out",
                       "b"], message)


# ============================================================================================
# Class 3: operating-system errors: checked before simulating; any OSError -> exit 2, one line
# naming the path and the reason.  Real read-only and full file systems: a tmpfs mounted in a
# private mount namespace (conftest.require_mount_namespace; skipped where none is allowed).
# ============================================================================================

#: Runs each command as ``python -m dablib_fmi ARGS`` would, in a process of its own: a fork of
#: this driver, which has imported the command line once (one Python start and one kernel
#: load for all the commands instead of one each).  The child's fds 1 and 2 are files, its
#: exit status is the process's (SystemExit ends the child as it ends a ``python -m`` process).
_DRIVER = r"""
import json, os, runpy, sys, tempfile
mnt, cmds = sys.argv[1], json.loads(sys.argv[2])
import dablib_fmi.cli, dablib_fmi.model.kernel  # noqa: E401,F401 - loaded before the forks
out = []
for args in cmds:
    with tempfile.TemporaryFile() as so, tempfile.TemporaryFile() as se:
        sys.stdout.flush()
        sys.stderr.flush()
        pid = os.fork()
        if pid == 0:  # the command's own process
            os.dup2(so.fileno(), 1)
            os.dup2(se.fileno(), 2)
            os.chdir(mnt if os.access(mnt, os.W_OK) else "/")
            sys.argv = [sys.argv[0], *args]
            runpy.run_module("dablib_fmi", run_name="__main__", alter_sys=True)
            sys.exit(0)  # not reached: dablib_fmi/__main__.py exits
        rc = os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1])
        se.seek(0)
        err = se.read().decode("utf-8", "replace")
    files = sorted(os.path.relpath(os.path.join(d, f), mnt)
                   for d, _, fs in os.walk(mnt) for f in fs)
    out.append({"rc": rc, "err": err, "files": files})
print(json.dumps(out))
"""


def in_tmpfs(tmp_path: Path, options: str, cmds: list[list[str]]) -> list[dict]:
    """Run CLI commands with a fresh tmpfs (mount ``options``) at tmp_path/mnt (as $MNT)."""
    namespace = require_mount_namespace()
    mnt = tmp_path / "mnt"
    mnt.mkdir()
    driver = tmp_path / "driver.py"
    driver.write_text(_DRIVER)
    cmds = [[a.replace("$MNT", str(mnt)) for a in c] for c in cmds]
    r = subprocess.run([*namespace, "sh", "-c",
                        'mount -t tmpfs -o "$1" tmpfs "$2" && exec "$3" "$4" "$2" "$5"', "sh",
                        options, str(mnt), sys.executable, str(driver), json.dumps(cmds)],
                       capture_output=True, text=True, timeout=600)
    if r.returncode != 0 and "mount" in r.stderr:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    assert list(mnt.iterdir()) == []  # the tmpfs was private to the namespace
    return json.loads(r.stdout)


def one_error_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.requires("pyarrow", "jsonschema")
def test_out_is_a_directory(tmp_path):
    (tmp_path / "x.csv").mkdir()
    refused(tmp_path, ["dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop", "5",
                       "--out", "x.csv"], "--out 'x.csv' is a directory; give a file name")
    (tmp_path / "set").write_text("a file")
    refused(tmp_path, ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "5",
                       "--engine", "core", "--out", "set"],
            "--out 'set' exists and is not a directory")
    _scenario_file(tmp_path)
    (tmp_path / "k.json").mkdir()
    refused(tmp_path, ["hidden", "--scenarios", "scen.json", "--out", "h", "--key", "k.json"],
            "--key 'k.json' is a directory")


@pytest.mark.requires("pyarrow", "jsonschema")
def test_read_only_file_system(tmp_path):
    scen = _scenario_file(tmp_path)
    res = in_tmpfs(tmp_path, "ro,size=64k", [
        ["dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop", "5", "--out",
         "$MNT/x.csv"],
        ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "5", "--engine",
         "core", "--out", "$MNT/set"],
        ["hidden", "--scenarios", str(scen), "--out", "$MNT/h"],
        ["hidden", "--scenarios", str(scen), "--out", str(tmp_path / "h"), "--key",
         "$MNT/key.json"],
    ])
    mnt = str(tmp_path / "mnt")
    # hidden's default key lies beside --out, on the same file system: checked first
    for r, (opt, folder) in zip(res, [("--out", mnt), ("--out", mnt), ("--key", mnt),
                                      ("--key", mnt)]):
        assert r["rc"] == 2
        line = one_error_line(r["err"])
        assert f"{opt}: cannot create files in '{folder}': Read-only file system" in line
        assert r["files"] == []
    assert not (tmp_path / "h").exists()


def test_full_disk_dgen(tmp_path):
    """2001 CSV rows (~330 kB) on a 64 kB file system: ENOSPC while writing -> exit 2 naming
    the file, and no partial file is left."""
    (r,) = in_tmpfs(tmp_path, "size=64k", [
        ["dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop", "2000", "--out",
         "$MNT/x.csv"]])
    assert r["rc"] == 2
    line = one_error_line(r["err"])
    assert line == (f"dablib-fmi dgen: error: '{tmp_path / 'mnt' / 'x.csv'}': No space left on "
                    "device")
    assert r["files"] == []


def test_full_disk_benchmark_leaves_a_resumable_set(tmp_path):
    (r,) = in_tmpfs(tmp_path, "size=64k", [
        ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "1000", "--engine",
         "core", "--format", "csv", "--no-reference", "--jobs", "1", "--out", "$MNT/set"]])
    assert r["rc"] == 2
    line = one_error_line(r["err"])
    target = tmp_path / "mnt" / "set" / "runs" / "f1-abrupt-large_seed0.csv"
    assert line == f"dablib-fmi benchmark: error: '{target}': No space left on device"
    assert r["files"] == ["set/manifest.json"]  # the commit log, no .part file


@pytest.mark.requires("jsonschema")
def test_enospc_in_process_names_the_target(tmp_path, monkeypatch, capsys):
    """os.write-level ENOSPC (monkeypatched) while a run file is committed."""
    import errno
    import os

    from dablib_fmi.cli import main

    real = Path.write_bytes

    def full(self, data):
        if self.name.endswith(".part") and "runs" in str(self):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, data)

    monkeypatch.setattr(Path, "write_bytes", full)
    out = tmp_path / "set"
    assert main(["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "3",
                 "--engine", "core", "--format", "csv", "--no-reference", "--jobs", "1",
                 "--no-progress", "--out", str(out)]) == 2
    line = one_error_line(capsys.readouterr().err)
    assert line == (f"dablib-fmi benchmark: error: '{out / 'runs' / 'f1-abrupt-large_seed0.csv'}"
                    "': No space left on device")
    assert sorted(p.name for p in out.rglob("*")) == ["manifest.json", "runs"]
    monkeypatch.undo()  # the set resumes once there is space
    assert main(["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "3",
                 "--engine", "core", "--format", "csv", "--no-reference", "--jobs", "1",
                 "--no-progress", "--out", str(out)]) == 0
    assert (out / "runs" / "f1-abrupt-large_seed0.csv").is_file()


# ============================================================================================
# Class 6: parsing edges - one parser per kind of value, refusing by name
# ============================================================================================

@pytest.mark.parametrize("faults", ["", ",", " , ", "1,,13"])
def test_cli_empty_fault_or_mode_lists_never_select_everything(tmp_path, faults):
    msg = "--faults is empty" if not faults.replace(",", "").strip() else "--faults has an empty"
    refused(tmp_path, ["benchmark", "--faults", faults, "--t-stop", "5", "--engine", "core",
                       "--out", "set"], msg)
    refused(tmp_path, ["benchmark", "--modes", faults.replace("1", "incipient").replace(
        "13", "abrupt-large"), "--t-stop", "5", "--engine", "core", "--out", "set"],
        msg.replace("--faults", "--modes"))


@pytest.mark.parametrize("fault", ["f0", "", "0", "f²", "f٣", "f20", "3.0", "none,1"])
def test_cli_dgen_fault_edges(tmp_path, fault):
    refused(tmp_path, ["dgen", "--fault", fault, "--mode", "abrupt-large", "--t-stop", "5",
                       "--out", "x.csv"], "fault must be 1..19, f1..f19 or none")


def test_cli_dgen_none_is_no_fault(tmp_path):
    r = cli_in_process("dgen", "--fault", "NONE", "--mode", "abrupt-small", "--t-stop", "2",
                       "--out", "x.csv", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "none-abrupt-small: 3 rows, t = 0..2 s" in r.stdout


@pytest.mark.parametrize("t_stop, hint", [("2.5", "use 2 or 3"), ("0.999", "use 0 or 1"),
                                          ("1500.0001", "use 1500 or 1501")])
def test_cli_dgen_t_stop_between_rows(tmp_path, t_stop, hint):
    err = refused(tmp_path, ["dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop",
                             t_stop, "--out", "x.csv"],
                  f"t_stop = {float(t_stop)!r} s is not a whole number of output intervals")
    assert hint in err


def test_api_numpy_scalars_accepted_bool_refused():
    ref = dgen(1, "abrupt-large", 5).data
    for t in (np.int64(5), np.int32(5), np.float64(5.0), np.float32(5.0), 5.0):
        assert dgen(np.int64(1), "abrupt-large", t).data.tobytes() == ref.tobytes()
    assert dgen(1, np.int8(3), 5).data.tobytes() == ref.tobytes()  # FType 3 = abrupt-large
    for bad in (True, np.bool_(True), "five", []):
        with pytest.raises(ValueError, match="t_stop must be"):
            dgen(1, "abrupt-large", bad)
    with pytest.raises(ValueError, match="t_stop = '5.5' s is not a whole number"):
        dgen(1, "abrupt-large", "5.5")
    with pytest.raises(ValueError, match="fault must be"):
        dgen(True, "abrupt-large", 5)
    with pytest.raises(ValueError, match="mode must be"):
        dgen(1, True, 5)


def test_fault_schedule_fields_parsed():
    with pytest.raises(ValueError, match=r"fault_direction must be \+1 or -1, got True"):
        FaultSchedule(3, 0.5, 10.0, direction=True)
    with pytest.raises(ValueError, match="fault_strength must be in"):
        FaultSchedule(3, True, 10.0)
    with pytest.raises(ValueError, match="fault_start must be"):
        FaultSchedule(3, 0.5, False)
    s = FaultSchedule(np.int64(3), np.float32(0.5), np.int64(10), np.float64(20.0), 0,
                      np.int8(-1))
    assert (s.fault, s.strength, s.start, s.end, s.direction) == (3, 0.5, 10.0, 20.0, -1)
    assert [type(v) for v in (s.fault, s.strength, s.start, s.direction)] == [
        int, float, float, int]
    assert FaultSchedule("f13", 1.0, 0.0) == FaultSchedule(13, 1.0, 0.0)


def test_engine_do_step_counts():
    eng = Engine("Act")
    for bad in (-5, 2.7, -0.5, True, float("nan"), float("inf"), "3.5", None):
        with pytest.raises(ValueError, match="n_steps must be a whole number of solver steps"):
            eng.do_step(bad)
    assert eng.steps == 0
    eng.do_step(3.0)
    eng.do_step(np.int64(2))
    eng.do_step(0)
    assert eng.steps == 5 and eng.time == 5 * 0.0025


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("address, message", [
    ("inproc://abc", "--scheduler: 'inproc://abc' is an in-process Dask address"),
    ("tcp://127.0.0.1", "--scheduler must be a Dask scheduler address such as tcp://HOST:8786"),
    ("tcp://127.0.0.1:99999", "(port 1..65535)"),
    ("tcp://127.0.0.1:{port}", "--scheduler: cannot connect to the Dask scheduler at "
                               "tcp://127.0.0.1:{port}: Connection refused"),
])
@pytest.mark.requires("pyarrow", "jsonschema")
def test_cli_scheduler_refused_before_any_file(tmp_path, address, message):
    port = _free_port()
    _scenario_file(tmp_path)
    for cmd in (["benchmark", "--faults", "1", "--modes", "abrupt-large", "--t-stop", "5",
                 "--engine", "core"], ["hidden", "--scenarios", "scen.json"]):
        refused(tmp_path, [*cmd, "--scheduler", address.format(port=port), "--out", "set"],
                message.format(port=port))


@pytest.mark.slow
@pytest.mark.integration
def test_scheduler_lost_mid_run_exits_2_and_resumes(tmp_path):
    """A real scheduler and worker; the scheduler is killed once the first run is committed
    (the worker holds the later runs until then)."""
    require("distributed")
    import os
    import signal
    import time

    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    dask = [sys.executable, "-m", "dask"]
    sched_file = tmp_path / "scheduler.json"
    sched = subprocess.Popen(dask + ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                     "--no-dashboard", "--scheduler-file", str(sched_file)],
                             env=env, cwd=tmp_path, stdout=subprocess.DEVNULL,
                             stderr=subprocess.DEVNULL)
    procs = [sched]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        procs.append(subprocess.Popen(
            dask + ["worker", address, "--nthreads", "1", "--no-dashboard",
                    "--local-directory", str(tmp_path / "w")], env=env, cwd=tmp_path,
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        from distributed import Client

        with Client(address, timeout="30s") as client:
            client.wait_for_workers(1, timeout=90)
            client.run(holding_worker_tasks(run_first=1))  # later runs wait
        args = ["benchmark", "--faults", "1", "--modes", "abrupt-large", "--runs", "6",
                "--t-stop", "600", "--engine", "core", "--no-reference", "--no-progress",
                "--format", "csv", "--out", "set", "--no-batch"]  # committed run by run
        bench = subprocess.Popen([sys.executable, "-m", "dablib_fmi", *args,
                                  "--scheduler", address], cwd=tmp_path, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(bench)
        manifest = tmp_path / "set" / "manifest.json"
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and bench.poll() is None:
            if manifest.exists() and json.loads(manifest.read_text())["runs"]:
                break
            time.sleep(0.2)
        sched.send_signal(signal.SIGKILL)
        _, err = bench.communicate(timeout=120)
        assert bench.returncode == 2, err
        assert f"lost the Dask scheduler at {address} during the run" in err
        assert "Traceback" not in err, err
        done = json.loads(manifest.read_text())
        assert done["status"] == "incomplete" and 1 <= len(done["runs"]) < 6
        assert not list((tmp_path / "set").rglob("*.part"))
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.kill()
                p.wait()
    r = cli_in_process(*args, "--jobs", "1", cwd=tmp_path)  # resumed here, without the cluster
    assert r.returncode == 0, r.stderr
    assert f"{6 - len(done['runs'])} run(s) generated, {len(done['runs'])} skipped" in r.stdout
