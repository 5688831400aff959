"""Interruption and concurrency with real signals and real processes (issue 12, class 4).

Every test starts ``python -m dablib_fmi`` in its own session (process group), bounds its
waits, and kills what is left of that group at the end.  Temporary folders go to a private
``TMPDIR`` so that folders of other programs on the machine do not disturb the checks.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import require

from dablib_fmi import lifecycle
from dablib_fmi.workbench.manifest import load_manifest

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="signals, /proc and flock as on Linux")

#: How long an orphaned worker may take to notice its parent's death and end (PDEATHSIG or the
#: getppid() watcher; well under a second when the machine is idle): a bound for a hang, not a
#: speed figure.  Seen once in CI while the machine ran slowly: 15 s passed before the FMU pool's
#: two workers were gone (not reproduced in three runs beside two busy loops: 8-11 s in all).
ORPHAN_GONE_S = 60

# 4 runs of 30 000 s (~10 s of simulation each even on a fast idle machine; 3000-s runs took
# ~0.7 s there, which a test's own start-up of further CLI processes could outlast): every test
# that starts them kills them early, so their length costs nothing
LONG = ["--faults", "4", "--modes", "incipient", "--t-stop", "30000", "--runs", "4",
        "--no-reference", "--engine", "core", "--no-progress"]


def _ppid(pid: int) -> int | None:
    try:
        with open(f"/proc/{pid}/stat", "rb") as fh:
            return int(fh.read().rsplit(b")", 1)[1].split()[1])
    except (OSError, IndexError, ValueError):
        return None


def descendants(pid: int) -> set[int]:
    """PIDs of every live descendant of ``pid`` (from /proc)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            pp = _ppid(int(d))
            if pp is not None:
                parent[int(d)] = pp
    out: set[int] = set()
    frontier = {pid}
    while frontier:
        nxt = {c for c, p in parent.items() if p in frontier and c not in out}
        out |= nxt
        frontier = nxt
    return {p for p in out if lifecycle.pid_alive(p)}


def wait_for(cond, timeout: float, what: str, step: float = 0.05,
             proc: subprocess.Popen | None = None):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = cond()
        if v:
            return v
        if proc is not None and proc.poll() is not None:
            pytest.fail(f"{what}: the process ended first (exit {proc.returncode}): "
                        f"{proc.stderr.read()}")
        time.sleep(step)
    pytest.fail(f"{what}: not within {timeout:g} s")


class Cli:
    """``python -m dablib_fmi ARGS`` in a new session, killed (group) when the test ends."""

    def __init__(self, tmp: Path) -> None:
        self.env = {**os.environ, "TMPDIR": str(tmp)}
        self.procs: list[subprocess.Popen] = []

    def start(self, *args: str) -> subprocess.Popen:
        p = subprocess.Popen([sys.executable, "-m", "dablib_fmi", *args], env=self.env,
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                             start_new_session=True)
        self.procs.append(p)
        return p

    def run(self, *args: str, timeout: float = 240) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "dablib_fmi", *args], env=self.env,
                              capture_output=True, text=True, timeout=timeout)

    def close(self) -> None:
        for p in self.procs:
            for q in descendants(p.pid) | {p.pid}:
                try:
                    os.kill(q, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
            try:
                os.killpg(p.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                pass
            p.communicate(timeout=10)


@pytest.fixture
def cli(tmp_path):
    tmp = tmp_path / "tmpdir"
    tmp.mkdir()
    c = Cli(tmp)
    c.tmp = tmp
    yield c
    c.close()


def _running_workers(proc: subprocess.Popen, n: int):
    """Wait until ``proc`` has ``n`` spawned workers busy (the manifest exists)."""
    def ready():
        kids = descendants(proc.pid)
        return kids if len(kids) >= n + 1 else None  # n workers + the resource tracker
    return wait_for(ready, 120, f"{n} pool workers of pid {proc.pid}", proc=proc)


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM], ids=["KILL", "TERM"])
@pytest.mark.requires("pyarrow")
def test_benchmark_jobs2_killed_leaves_no_orphans(cli, tmp_path, sig):
    out = tmp_path / "set"
    proc = cli.start("benchmark", "--out", str(out), "--jobs", "2", *LONG)
    kids = _running_workers(proc, 2)
    wait_for(lambda: (out / "manifest.json").exists(), 60, "manifest.json")
    time.sleep(1.0)  # the workers are inside their first run now
    t_kill = time.monotonic()
    os.kill(proc.pid, sig)
    rc = proc.wait(timeout=30)
    wait_for(lambda: not any(lifecycle.pid_alive(k) for k in kids), 15,
             f"workers and resource tracker {sorted(kids)} exiting after {sig.name}")
    gone_s = time.monotonic() - t_kill
    if sig == signal.SIGTERM:
        assert rc == 143, proc.stderr.read()
        assert "terminated (SIGTERM)" in proc.stderr.read()
    else:
        assert rc == -signal.SIGKILL
    assert gone_s < 15
    leftovers = [p.name for p in out.rglob("*.part")] + [p.name for p in cli.tmp.iterdir()]
    if sig == signal.SIGTERM:
        assert leftovers == []
    m = load_manifest(out)
    assert m["status"] == "incomplete"  # resumable


def _dgen_caught_writing_csv(cli: Cli, tmp_path: Path) -> tuple[subprocess.Popen, Path, Path]:
    """Start a 20 000-s dgen into ``tmp_path/run.csv``; return (process, its .part file, target)
    as soon as the .part file of the CSV write exists.  The write (20 001 rows) is what is
    caught, so the solver runs with a 0.05 s step: the same file size, 1/20 of the steps."""
    out = tmp_path / "run.csv"
    proc = cli.start("dgen", "--fault", "4", "--mode", "incipient", "--t-stop", "20000",
                     "--step-size", "0.05", "--out", str(out))
    part = wait_for(lambda: next(tmp_path.glob(".run.csv.*.part"), None), 180,
                    "the .part file of dgen's CSV write", step=0.002, proc=proc)
    return proc, part, out


@pytest.mark.slow
def test_sigterm_during_dgen_csv_write_leaves_no_part(cli, tmp_path):
    proc, part, out = _dgen_caught_writing_csv(cli, tmp_path)
    os.kill(proc.pid, signal.SIGTERM)
    rc = proc.wait(timeout=30)
    assert rc == 143, proc.stderr.read()
    assert not part.exists() and not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["tmpdir"]


@pytest.mark.slow
def test_sigkill_during_dgen_csv_write_part_swept_by_next_write(cli, tmp_path):
    proc, part, out = _dgen_caught_writing_csv(cli, tmp_path)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert part.exists() and f".pid{proc.pid}-" in part.name  # names its (dead) writer
    # another process's part of the same target, still alive (this test): must be kept
    mine = tmp_path / f"{lifecycle.part_prefix('run.csv')}abcd1234.part"
    mine.write_text("in progress")
    r = cli.run("dgen", "--fault", "4", "--mode", "incipient", "--t-stop", "5", "--out",
                str(out))
    assert r.returncode == 0, r.stderr
    assert not part.exists() and mine.exists() and out.exists()


def _fmu_available() -> None:
    require("fmpy")
    require("pythonfmu")
    try:
        from dablib_fmi.fmi.host import default_fmu

        default_fmu("DGen")
    except Exception as exc:  # noqa: BLE001
        pytest.skip(f"DGen.fmu cannot be built here: {exc}")


def test_dgen_engine_fmu_sigterm_and_sigkill_leave_no_fmu_folder(cli, tmp_path):
    _fmu_available()
    args = ["dgen", "--fault", "4", "--mode", "incipient", "--t-stop", "20000",
            "--engine", "fmu"]
    fmu_dirs = lambda: sorted(cli.tmp.glob("dablib_fmi_fmu_*"))  # noqa: E731
    # SIGTERM: cleaned up at once, exit 143
    proc = cli.start(*args, "--out", str(tmp_path / "a.csv"))
    wait_for(fmu_dirs, 120, "the extracted FMU folder", proc=proc)
    time.sleep(1.0)  # inside the FMU's steps
    os.kill(proc.pid, signal.SIGTERM)
    assert proc.wait(timeout=30) == 143, proc.stderr.read()
    assert fmu_dirs() == [] and not (tmp_path / "a.csv").exists()
    # SIGKILL: the folder stays (named by the dead PID) and the next FMU run removes it
    proc = cli.start(*args, "--out", str(tmp_path / "b.csv"))
    left = wait_for(fmu_dirs, 120, "the extracted FMU folder", proc=proc)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait(timeout=30)
    assert fmu_dirs() == left and f"_fmu_{proc.pid}_" in left[0].name
    r = cli.run("dgen", "--fault", "1", "--mode", "abrupt-large", "--t-stop", "3",
                "--engine", "fmu", "--out", str(tmp_path / "c.csv"))
    assert r.returncode == 0, r.stderr
    assert fmu_dirs() == []


def test_fmu_pool_worker_killed_with_its_parent_removes_its_folder(cli, tmp_path):
    _fmu_available()
    out = tmp_path / "set"
    proc = cli.start("benchmark", "--out", str(out), "--jobs", "2", "--faults", "4",
                     "--modes", "incipient", "--t-stop", "3000", "--runs", "2",
                     "--no-reference", "--engine", "fmu", "--no-progress")
    # the parent's own 1 s check run removes its folder; then each worker extracts one
    wait_for(lambda: len(list(cli.tmp.glob("dablib_fmi_fmu_*"))) >= 2 and all(
        not p.name.startswith(f"dablib_fmi_fmu_{proc.pid}_")
        for p in cli.tmp.glob("dablib_fmi_fmu_*")), 180, "two worker FMU folders", proc=proc)
    kids = descendants(proc.pid)
    os.kill(proc.pid, signal.SIGKILL)  # the parent cannot clean up; the workers must
    proc.wait(timeout=30)
    wait_for(lambda: not any(lifecycle.pid_alive(k) for k in kids), ORPHAN_GONE_S,
             "workers exiting")
    assert list(cli.tmp.glob("dablib_fmi_fmu_*")) == []


def test_stale_fmu_folders_of_dead_pids_only_are_swept(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"],
                          capture_output=True, text=True).stdout.strip()
    (tmp_path / f"dablib_fmi_fmu_{dead}_x1").mkdir()
    (tmp_path / f"dablib_fmi_fmu_{os.getpid()}_x2").mkdir()  # alive: this process
    (tmp_path / "dablib_fmi_fmu_other").mkdir()  # no PID: not ours to judge
    removed = lifecycle.sweep_stale_fmu_dirs(tmp_path)
    assert [p.name for p in removed] == [f"dablib_fmi_fmu_{dead}_x1"]
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        f"dablib_fmi_fmu_{os.getpid()}_x2", "dablib_fmi_fmu_other"]


@pytest.mark.requires("pyarrow")
def test_second_writer_on_the_same_out_exits_2_naming_the_holder(cli, tmp_path):
    out = tmp_path / "set"
    a = cli.start("benchmark", "--out", str(out), "--jobs", "1", *LONG)
    wait_for(lambda: (out / "manifest.json").exists(), 120, "first writer's manifest")
    t0 = time.monotonic()
    b = cli.run("benchmark", "--out", str(out), "--jobs", "1", *LONG, timeout=120)
    assert b.returncode == 2
    assert f"in use by process {a.pid} on host " in b.stderr, b.stderr
    assert "Traceback" not in b.stderr and b.stdout == ""
    assert time.monotonic() - t0 < 60  # refused up front, no simulation
    assert a.poll() is None  # the first writer goes on undisturbed
    c = cli.run("benchmark", "--out", str(out), "--jobs", "1", *LONG, "--solver", "ode5",
                timeout=120)  # other settings: still told that the directory is busy
    assert c.returncode == 2 and f"in use by process {a.pid}" in c.stderr, c.stderr
    os.kill(a.pid, signal.SIGTERM)
    assert a.wait(timeout=30) == 143
    # the lock dies with its holder: a new writer may resume at once
    with lifecycle.dir_lock(out):
        assert (out / ".lock").read_text().startswith(f"pid={os.getpid()} ")
    assert not (out / ".lock").exists()  # released: removed


@contextlib.contextmanager
def _locked_by_another_process(folder: Path) -> Iterator[subprocess.Popen]:
    """Run the block while a child process holds ``dir_lock(folder)`` (for at most 60 s);
    the child is killed afterwards."""
    holder = subprocess.Popen(
        [sys.executable, "-c", "import time\nfrom dablib_fmi.lifecycle import dir_lock\n"
         f"with dir_lock({str(folder)!r}):\n print('held', flush=True)\n time.sleep(60)"],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        yield holder
    finally:
        holder.kill()
        holder.wait()


def test_lock_is_exclusive_between_processes_and_reentrant_within_one(tmp_path):
    with _locked_by_another_process(tmp_path) as holder:
        with pytest.raises(lifecycle.LockedError, match=f"process {holder.pid} on host"):
            with lifecycle.dir_lock(tmp_path):
                pass
    with lifecycle.dir_lock(tmp_path), lifecycle.dir_lock(tmp_path):  # re-entrant
        pass


WATCHED_CHILD = """
import os, sys, tempfile, time
from dablib_fmi import lifecycle
lifecycle._set_pdeathsig = lambda sig: False  # as where prctl is missing: the watcher alone
folder = tempfile.mkdtemp(prefix=lifecycle.fmu_tmp_prefix())
lifecycle.register_temp(folder)
lifecycle.init_worker(os.getppid(), poll_s=0.1)
print(os.getpid(), folder, flush=True)
time.sleep(60)
"""


def test_parent_watch_thread_alone_ends_the_worker_and_removes_its_folder(tmp_path):
    """Without PR_SET_PDEATHSIG the getppid() watcher ends an orphaned worker (and cleans up);
    the middle process is killed with SIGKILL, as a killed coordinator."""
    middle = subprocess.Popen(
        [sys.executable, "-c", "import subprocess, sys\n"
         f"c = subprocess.Popen([sys.executable, '-c', {WATCHED_CHILD!r}])\n"
         "c.wait()"], env={**os.environ, "TMPDIR": str(tmp_path)},
        stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        pid_s, folder = middle.stdout.readline().rstrip("\n").split(" ", 1)  # TMPDIR: spaces
        pid = int(pid_s)
        assert Path(folder).is_dir() and lifecycle.pid_alive(pid)
        os.kill(middle.pid, signal.SIGKILL)
        middle.wait(timeout=10)
        wait_for(lambda: not lifecycle.pid_alive(pid), ORPHAN_GONE_S,
                 "the orphaned worker exiting")
        assert not Path(folder).exists()
    finally:
        try:
            os.killpg(middle.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def test_init_worker_exits_at_once_if_the_parent_is_already_gone(tmp_path):
    r = subprocess.run([sys.executable, "-c", "from dablib_fmi import lifecycle\n"
                        "lifecycle.init_worker(1 << 22)\nprint('still here')"],
                       capture_output=True, text=True, timeout=60)
    assert r.returncode == 143 and "still here" not in r.stdout


def test_failed_fmu_session_removes_its_folder(tmp_path, monkeypatch):
    _fmu_available()
    import tempfile

    from dablib_fmi.fmi.host import FmuError, FmuSession, default_fmu

    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    with pytest.raises(FmuError, match="fmi2SetupExperiment"):
        with FmuSession(default_fmu("DGen"), "DGen") as s:
            assert list(tmp_path.glob("dablib_fmi_fmu_*"))
            s.call("fmi2SetupExperiment", s.fmu.setupExperiment, None, 5.0, 10.0)  # t0 != 0
    assert list(tmp_path.iterdir()) == []


def test_hidden_on_a_locked_out_writes_no_answer_key(tmp_path, capsys):
    from dablib_fmi.cli import main

    out = tmp_path / "h"
    out.mkdir()
    sc = tmp_path / "s.toml"
    sc.write_text('[[scenario]]\nname = "S1"\nt_stop = 20\n')
    with _locked_by_another_process(out) as holder:
        assert main(["hidden", "--scenarios", str(sc), "--out", str(out), "--jobs", "1"]) == 2
        assert f"is in use by process {holder.pid} on host" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["h", "s.toml"]  # no answer key
    assert list(out.iterdir()) == [(out / ".lock")]  # the holder was killed: its file stays
