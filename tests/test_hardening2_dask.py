"""Issue 19, class 4: the distributed engine's failures end in bounded time with exit 2, one
line, and nothing written (or a set that resumes).

Everything listens on 127.0.0.1 only; the fake servers serve a bounded number of connections.
The CLI runs in-process (``main([...])``) except where a real worker process must die.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import pytest
from conftest import holding_worker_tasks

pytest.importorskip("distributed")

from dablib_fmi.cli import main  # noqa: E402
from dablib_fmi.version import __version__  # noqa: E402
from dablib_fmi.workbench import executors  # noqa: E402

pytestmark = pytest.mark.workbench

SMALL = ["--faults", "1", "--modes", "abrupt-large", "--t-stop", "5", "--engine", "core",
         "--jobs", "1", "--no-progress", "--no-reference", "--format", "csv"]


def _scenario_json(folder: Path) -> Path:
    path = folder / "scen.json"
    path.write_text(json.dumps({"scenario": [{"name": "S1", "t_stop": 5, "faults": [
        {"fault": 2, "strength": 0.5, "start": 2}]}]}))
    return path


def _commands(tmp_path: Path, address: str) -> list[list[str]]:
    return [["benchmark", "--out", str(tmp_path / "set"), *SMALL, "--scheduler", address],
            ["hidden", "--scenarios", str(_scenario_json(tmp_path)), "--out",
             str(tmp_path / "hset"), "--no-progress", "--format", "csv", "--scheduler",
             address]]


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def _refused(capsys, tmp_path: Path, args: list[str], message: str, limit: float) -> float:
    before = _files(tmp_path)
    t0 = time.monotonic()
    rc = main(args)
    took = time.monotonic() - t0
    err = capsys.readouterr().err
    assert rc == 2, err
    assert message in err, err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    assert _files(tmp_path) == before  # no manifest, no runs/, no key, no lock
    assert took < limit, took
    return took


# ---- things at --scheduler that are not a Dask scheduler ----

@contextlib.contextmanager
def tcp_server(on_accept, connections: int = 8):
    """A TCP server on 127.0.0.1 that runs ``on_accept(conn)`` for at most ``connections``
    connections (bounded), then stops."""
    srv = socket.socket()
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    srv.settimeout(0.2)
    stop = threading.Event()
    held = []

    def loop():
        n = 0
        while not stop.is_set() and n < connections:
            try:
                conn, _ = srv.accept()
            except OSError:
                continue
            n += 1
            held.append(conn)
            with contextlib.suppress(OSError):
                on_accept(conn)

    th = threading.Thread(target=loop, daemon=True)
    th.start()
    try:
        yield f"tcp://127.0.0.1:{srv.getsockname()[1]}"
    finally:
        stop.set()
        th.join(5)
        for c in held:
            c.close()
        srv.close()


def _silent(conn):  # accepts and says nothing (held open until the end)
    pass


def _random_bytes(conn):
    conn.sendall(os.urandom(4096))


def _close_at_once(conn):
    conn.close()


def _huge_length(conn):
    conn.sendall((2**62).to_bytes(8, "little"))


def _small_garbage(conn):
    conn.sendall((64).to_bytes(8, "little") + os.urandom(64))


@pytest.mark.parametrize("behaviour, message", [
    (_silent, "sent no Dask handshake within 1 s"),
    (_random_bytes, "is not a Dask scheduler"),
    (_close_at_once, "closed the connection without a Dask handshake"),
    (_huge_length, "announces 4611686018427387904 bytes"),
    (_small_garbage, "its first message is not a Dask handshake"),
], ids=["silent", "random-bytes", "close", "huge-length", "garbage-frame"])
def test_not_a_scheduler_refused_in_bounded_time(tmp_path, capsys, monkeypatch, behaviour,
                                                 message):
    monkeypatch.setattr(executors, "HANDSHAKE_TIMEOUT_S", 1.0)
    with tcp_server(behaviour) as address:
        for args in _commands(tmp_path, address):
            _refused(capsys, tmp_path, args, message, limit=10)


def test_http_server_refused_in_bounded_time(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(executors, "HANDSHAKE_TIMEOUT_S", 1.0)

    class Hello(BaseHTTPRequestHandler):
        def do_GET(self):  # noqa: N802 - http.server's name
            self.send_response(200)
            self.end_headers()
            self.wfile.write(b"hello")

        def log_message(self, *a):
            pass

    srv = ThreadingHTTPServer(("127.0.0.1", 0), Hello)
    th = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.1}, daemon=True)
    th.start()
    try:
        address = f"tcp://127.0.0.1:{srv.server_address[1]}"
        for args in _commands(tmp_path, address):
            _refused(capsys, tmp_path, args, "sent no Dask handshake within 1 s (an HTTP "
                     "server or another service?)", limit=10)
    finally:
        srv.shutdown()
        srv.server_close()


def test_generated_byte_streams_never_crash_the_probe(monkeypatch):
    """Generated: 200 random first messages (lengths 0..24 bytes and random frames) are each
    refused with a ValueError by the handshake probe, in bounded time."""
    import random

    monkeypatch.setattr(executors, "HANDSHAKE_TIMEOUT_S", 0.5)
    rng = random.Random(19)
    payloads = []
    for _ in range(200):
        kind = rng.randrange(3)
        if kind == 0:
            payloads.append(bytes(rng.randrange(256) for _ in range(rng.randrange(25))))
        elif kind == 1:
            n = rng.randrange(8, 300)
            payloads.append(n.to_bytes(8, "little") + os.urandom(n))
        else:
            payloads.append(rng.getrandbits(64).to_bytes(8, "little") + os.urandom(16))
    it = iter(payloads)

    def send(conn):
        conn.sendall(next(it))
        conn.shutdown(socket.SHUT_WR)

    with tcp_server(send, connections=len(payloads)) as address:
        t0 = time.monotonic()
        for _ in payloads:
            with pytest.raises(ValueError, match="--scheduler: .* is not a Dask scheduler"):
                executors.check_scheduler_address(address)
        assert time.monotonic() - t0 < 200 * 0.6 + 10


# ---- a real scheduler: no workers, a worker of another version ----

@pytest.fixture
def cluster_factory():
    from distributed import LocalCluster

    made = []

    def make(**kw):
        c = LocalCluster(host="127.0.0.1", scheduler_port=0, dashboard_address="127.0.0.1:0",
                         protocol="tcp://", **kw)
        made.append(c)
        return c

    yield make
    for c in made:
        c.close()


@pytest.mark.integration
def test_scheduler_without_workers_writes_nothing(tmp_path, capsys, cluster_factory):
    cluster = cluster_factory(n_workers=0, processes=False)
    for args in _commands(tmp_path, cluster.scheduler_address):
        _refused(capsys, tmp_path, args, "has no workers; start some with 'dask worker",
                 limit=30)


def other_version_info() -> dict:
    """worker_info of a worker with another dablib-fmi (runs in the in-process worker)."""
    return {"host": "elsewhere", "version": "0.0.0-other", "digest": "0" * 16,
            "python": "3"}


def other_digest_info() -> dict:
    return {"host": "elsewhere", "version": __version__, "digest": "f" * 16, "python": "3"}


@pytest.mark.integration
@pytest.mark.parametrize("info, message", [
    (other_version_info, "has dablib-fmi 0.0.0-other (model 0000000000000000)"),
    (other_digest_info, f"has dablib-fmi {__version__} (model ffffffffffffffff)"),
])
def test_worker_of_another_version_writes_nothing(tmp_path, capsys, monkeypatch,
                                                  cluster_factory, info, message):
    cluster = cluster_factory(n_workers=1, threads_per_worker=1, processes=False)
    monkeypatch.setattr(executors, "worker_info", info)
    for args in _commands(tmp_path, cluster.scheduler_address):
        _refused(capsys, tmp_path, args, message, limit=30)


# ---- a worker that dies mid-task (KilledWorker) ----

@pytest.mark.integration
@pytest.mark.slow
def test_killed_worker_exits_2_and_the_set_resumes(tmp_path, capsys, cluster_factory):
    """A real worker process is killed (SIGKILL) while it runs the only task; with
    allowed-failures 0 the scheduler gives up on it (KilledWorker): exit 2, one line, and the
    set resumes with the same command (here without the cluster)."""
    import dask
    from distributed import Client

    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = cluster_factory(n_workers=1, threads_per_worker=1, processes=True)
    address = cluster.scheduler_address
    started = tmp_path / "task-started"  # the task announces itself, then waits
    with Client(address, timeout="30s", set_as_default=False) as client:
        client.wait_for_workers(1, timeout=60)
        pids = list(client.run(os.getpid).values())
        client.run(holding_worker_tasks(started=started))
    out = tmp_path / "set"
    args = ["benchmark", "--out", str(out), "--faults", "1", "--modes", "abrupt-large",
            "--t-stop", "60", "--engine", "core", "--no-progress", "--no-reference",
            "--format", "csv"]

    def killer():
        deadline = time.monotonic() + 120
        while not started.exists() and time.monotonic() < deadline:
            time.sleep(0.05)
        for pid in pids:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)

    th = threading.Thread(target=killer, daemon=True)
    th.start()
    rc = main([*args, "--scheduler", address])
    th.join(10)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "a Dask worker died while running f1-abrupt-large_seed0 (KilledWorker" in err, err
    assert "run the same command to resume" in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    doc = json.loads((out / "manifest.json").read_text())
    assert doc["status"] == "incomplete" and doc["runs"] == []
    assert not list(out.rglob("*.part"))
    assert main([*args, "--jobs", "1"]) == 0  # resumed, locally
    assert "1 run(s) generated, 0 skipped" in capsys.readouterr().out
