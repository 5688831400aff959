"""Feedback on long work (issue 12, class 7): dgen's progress bar and the compile notice,
shown on a terminal (a real pseudo-terminal here) and kept out of pipes."""

from __future__ import annotations

import fcntl
import os
import pty
import re
import select
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
from conftest import TextStream

from dablib_fmi import feedback

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="pty as on Linux")


def _run_on_pty(args: list[str], env: dict, until: str | None = None, timeout: float = 180
                ) -> tuple[int | None, str]:
    """Run ``python -m dablib_fmi ARGS`` with stderr on a pty; returns (exit code, text).

    With ``until``: stop (SIGKILL) as soon as that text has appeared."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 100, 0, 0))  # 100 columns
    proc = subprocess.Popen([sys.executable, "-m", "dablib_fmi", *args], env=env,
                            stdout=subprocess.DEVNULL, stderr=slave, start_new_session=True)
    os.close(slave)
    chunks = []
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            r, _, _ = select.select([master], [], [], 0.2)
            if r:
                try:
                    data = os.read(master, 65536)
                except OSError:  # EIO: the slave side is closed (process ended)
                    break
                if not data:
                    break
                chunks.append(data.decode("utf-8", "replace"))
                if until and until in "".join(chunks):
                    break
            elif proc.poll() is not None:
                break
    finally:
        if until or proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        rc = proc.wait(timeout=30)
        os.close(master)
    return (None if until else rc), "".join(chunks)


@pytest.mark.slow
def test_dgen_progress_bar_on_a_terminal_only(tmp_path):
    env = dict(os.environ)
    args = ["dgen", "--fault", "4", "--mode", "incipient", "--t-stop", "3000"]
    rc, text = _run_on_pty([*args, "--out", str(tmp_path / "a.csv")], env)
    assert rc == 0
    assert "f4-incipient: " in text and "s simulated" in text and "%|" in text
    shown = [int(n) for n in re.findall(r"\| (\d+)/3000 s simulated", text)]
    assert shown[0] == 0 and max(shown) >= 100 and shown == sorted(shown)  # it advanced
    assert feedback.NOTICE not in text  # the cache is warm (this suite compiled the kernel)
    piped = subprocess.run([sys.executable, "-m", "dablib_fmi", *args, "--out",
                            str(tmp_path / "b.csv")], capture_output=True, text=True,
                           timeout=180, env=env)
    assert piped.returncode == 0 and piped.stderr == ""  # nothing in a pipe
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


@pytest.mark.integration
def test_compile_notice_when_the_cache_is_cold_on_a_terminal(tmp_path):
    cold = tmp_path / "numba-cache"
    cold.mkdir()
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cold)}
    args = ["dgen", "--fault", "4", "--mode", "incipient", "--t-stop", "10", "--out",
            str(tmp_path / "a.csv")]
    # the same command into a pipe, started first and running beside the terminal one
    piped = subprocess.Popen([sys.executable, "-m", "dablib_fmi", *args[:-1],
                              str(tmp_path / "b.csv")], env=env, stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, start_new_session=True)
    try:
        t0 = time.monotonic()
        _, text = _run_on_pty(args, env, until=feedback.NOTICE, timeout=60)
        shown_after = time.monotonic() - t0
        assert feedback.NOTICE in text  # printed up front, before the compilation
        assert shown_after < 60
        # the piped process has had twice the time the terminal one needed to print it
        time.sleep(max(0.0, t0 + max(3.0, 2.0 * shown_after) - time.monotonic()))
        assert piped.poll() is None, "the piped run ended before the compilation was over"
    finally:
        os.killpg(piped.pid, signal.SIGKILL)
        _, err = piped.communicate(timeout=30)
    assert feedback.NOTICE.encode() not in err


def test_cache_cold_detection_is_the_index_file_of_this_digest(tmp_path, monkeypatch):
    from dablib_fmi.model._jit import JIT, cache_folder

    if not JIT:
        pytest.skip("numba disabled: nothing is compiled")
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    folder = Path(cache_folder())
    assert folder.parent == tmp_path and len(folder.name) == 20  # <base>/<cache key>
    folder.mkdir()
    assert feedback.kernel_cache_cold()
    tty, pipe = TextStream(True), TextStream(False)
    assert feedback.compile_notice(tty) and tty.text == feedback.NOTICE + "\n"
    assert not feedback.compile_notice(pipe) and pipe.text == ""
    tag = f"py{sys.version_info.major}{sys.version_info.minor}"
    index = folder / f"kernel.advance-402.{tag}.nbi"  # numba's index file name
    index.write_bytes(b"")
    assert not feedback.kernel_cache_cold()
    other = tmp_path / "0123456789abcdef0123"  # another cache key's files are no help
    other.mkdir()
    index.rename(other / index.name)
    assert feedback.kernel_cache_cold()


def test_run_bar_only_on_a_terminal():
    assert feedback.run_bar(100.0, "x", TextStream(False)) is None
    tty = TextStream(True)
    bar = feedback.run_bar(100.0, "f1-abrupt-small", tty)
    bar(50.0, 100.0)
    time.sleep(0.25)  # tqdm redraws at most every 0.2 s
    bar(100.0, 100.0)
    bar.close()
    assert "f1-abrupt-small:" in tty.text and "100/100 s simulated" in tty.text
