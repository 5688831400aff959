"""Processes that need the same kernel at the same time on a cold cache compile it once
(``model._jit``: a file lock per kernel and signature in the cache folder).

The kernel here is ``valve.vapour_pressure`` (about 1 s to compile): the second process starts
while the first is compiling, waits, and loads the first's machine code from the cache
(numba's compile events: none in the second).  Both give the spec value
pv(20 degC) = 2589.833 Pa (core-actuator.md §6.3, as tests/test_components.py).
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from dablib_fmi.model import _jit

if not _jit.JIT or _jit.FALLBACK or _jit.fcntl is None:  # pragma: no cover
    pytest.skip("the compile lock needs numba's fast compile and fcntl "
                f"(JIT={_jit.JIT}, fallback={_jit.FALLBACK})", allow_module_level=True)

_CHILD = """
import sys
from numba.core import event

compiles = []


class Marker(event.Listener):
    def on_start(self, ev):
        if not compiles:
            open(sys.argv[1], "w").close()  # the parent starts the second process now
        compiles.append(ev)

    def on_end(self, ev):
        pass


event.register("numba:compile", Marker())
from dablib_fmi.model.valve import vapour_pressure

value = vapour_pressure(20.0)
print(len(compiles), repr(value))
"""


def _start(marker: Path, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-c", _CHILD, str(marker)], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def test_a_second_process_waits_and_loads_the_first_ones_compile(tmp_path):
    env = {k: v for k, v in os.environ.items() if not k.startswith(("NUMBA", "DABLIB_FMI_JIT"))}
    env["NUMBA_CACHE_DIR"] = str(tmp_path / "cache")
    first = _start(tmp_path / "first", env)
    deadline = time.monotonic() + 120
    while not (tmp_path / "first").exists():  # the first is compiling now
        assert first.poll() is None and time.monotonic() < deadline, first.communicate()
        time.sleep(0.01)
    second = _start(tmp_path / "second", env)
    out = [p.communicate(timeout=300) for p in (first, second)]
    assert [p.returncode for p in (first, second)] == [0, 0], out
    (n1, v1), (n2, v2) = (o[0].split() for o in out)
    assert int(n1) >= 1 and int(n2) == 0  # compiled once, by the first
    assert round(float(v1), 3) == round(float(v2), 3) == 2589.833
    assert v1 == v2
    locks = list((tmp_path / "cache").rglob(".dablib_fmi.model.valve.vapour_pressure-*.lock"))
    assert len(locks) == 1


def test_a_lock_held_too_long_is_given_up(tmp_path, monkeypatch):
    """A holder that never finishes delays a compile by COMPILE_LOCK_WAIT_S, not forever."""
    path = tmp_path / "k.lock"
    holder = subprocess.Popen([sys.executable, "-c", (
        "import fcntl, os, sys, time\n"
        f"fd = os.open({str(path)!r}, os.O_RDWR | os.O_CREAT)\n"
        "fcntl.flock(fd, fcntl.LOCK_EX)\n"
        "print('held', flush=True)\n"
        "time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        monkeypatch.setattr(_jit, "COMPILE_LOCK_WAIT_S", 0.3)
        t = time.monotonic()
        with _jit._file_lock(str(path)) as lock:
            waited = time.monotonic() - t
            assert lock.fd == -1  # ran without the lock
        assert 0.3 <= waited < 5.0
    finally:
        holder.kill()
        holder.wait()
    with _jit._file_lock(str(path)) as lock:  # released when its holder died
        assert lock.fd >= 0
