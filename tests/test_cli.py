"""The command line (interface.md §1): output format, exit codes 0, 1, 2 and 130 (cli.main),
nothing written on error."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from conftest import require

from dablib_fmi import dgen
from dablib_fmi.cli import main
from dablib_fmi.io import read_csv


def test_dgen_csv_is_repr_exact(tmp_path):
    out = tmp_path / "f13.csv"
    assert main(["dgen", "--fault", "f13", "--mode", "incipient", "--t-stop", "30",
                 "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0]
    assert header == "t,CV,P1_meas,P2_meas,X_meas,F_meas,T1_meas,f"
    got = read_csv(out)
    ref = dgen(13, "incipient", t_stop=30.0).data
    assert got.tobytes() == ref.tobytes()
    assert len(got) == 31


@pytest.mark.parametrize("args, message", [
    (["--fault", "1", "--mode", "incipient"],
     "allowed modes for f1: abrupt-small, abrupt-medium, abrupt-large"),
    (["--fault", "3", "--mode", "abrupt-large"], "allowed modes for f3: incipient"),
    (["--fault", "20", "--mode", "incipient"], "fault must be 1..19"),
    (["--fault", "f2", "--mode", "sudden"], "mode must be one of"),
    (["--fault", "2", "--mode", "incipient", "--t-stop", "-5"], "t_stop must be"),
    (["--fault", "2", "--mode", "incipient", "--t-stop", "nan"], "t_stop must be"),
    (["--fault", "2", "--mode", "incipient", "--step-size", "0.003"], "not an integer multiple"),
    (["--fault", "2", "--mode", "incipient", "--step-size", "-1"], "step_size must be"),
])
def test_bad_input_exit_2_and_no_file(tmp_path, capsys, args, message):
    out = tmp_path / "x.csv"
    assert main(["dgen", *args, "--out", str(out)]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_bad_output_suffix(tmp_path, capsys):
    assert main(["dgen", "--fault", "1", "--mode", "abrupt-small", "--out",
                 str(tmp_path / "x.txt")]) == 2
    assert ".csv or .parquet" in capsys.readouterr().err


def test_console_script_argparse_errors_exit_2(tmp_path):
    r = subprocess.run([sys.executable, "-m", "dablib_fmi", "dgen", "--fault", "1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "--mode" in r.stderr


@pytest.mark.requires("matplotlib")
def test_plot_writes_png(tmp_path):
    csv = tmp_path / "run.csv"
    assert main(["dgen", "--fault", "none", "--mode", "abrupt-small", "--t-stop", "5",
                 "--out", str(csv)]) == 0
    assert main(["plot", str(csv)]) == 0
    png = tmp_path / "run.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert np.isfinite(read_csv(csv)["X_meas"]).all()


# ---- exit codes 1 and 130 (cli.main: RuntimeError -> 1, KeyboardInterrupt -> 130) ----------
#: the console script's body, with the parser built (its imports done) before READY, so that
#: once READY is printed the process is within a few ms of main's try block
_MAIN = ("import sys\nfrom dablib_fmi.cli import build_parser, main\nbuild_parser()\n"
         "print('READY', flush=True)\nsys.exit(main(sys.argv[1:]))")


_PROBE_SIGINT = ("import signal\n"
                 "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler)")


def test_a_process_a_test_starts_gets_sigint_as_from_a_terminal():
    """The Ctrl-C tests' processes install Python's KeyboardInterrupt handler (conftest
    ``pytest_configure``), whatever the disposition the test run itself was started with."""
    out = subprocess.run([sys.executable, "-c", _PROBE_SIGINT], capture_output=True, text=True,
                         check=True, timeout=60).stdout
    assert out.strip() == "True"


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def test_a_run_started_as_a_background_job_still_sends_real_sigints(tmp_path):
    """The test above in a pytest started with SIGINT ignored, as a shell's background job is
    (``cmd &``; seen: the Ctrl-C tests got exit 0, their SIGINTs ignored)."""
    probe = subprocess.run([sys.executable, "-c", _PROBE_SIGINT], capture_output=True,
                           text=True, check=True, timeout=60, preexec_fn=_ignore_sigint)
    assert probe.stdout.strip() == "False"  # the case: a child of such a run ignores SIGINT
    name = "test_a_process_a_test_starts_gets_sigint_as_from_a_terminal"
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                           "-p", "no:xdist", f"{__file__}::{name}"],
                          capture_output=True, text=True, timeout=300, cwd=tmp_path,
                          preexec_fn=_ignore_sigint)
    assert proc.returncode == 0 and "1 passed" in proc.stdout, proc.stdout + proc.stderr


def test_exit_1_when_a_step_fails_real_process(tmp_path):
    """`dablib-fmi build` without a C compiler: a failure (not a usage error) exits 1 with
    one message, no traceback, and builds nothing."""
    require("pythonfmu")  # the build's dependency (fmu extra)
    out = tmp_path / "dist"
    env = {**os.environ, "CC": str(tmp_path / "no-such-cc")}
    r = subprocess.run([sys.executable, "-m", "dablib_fmi", "build", "--out", str(out)],
                       capture_output=True, text=True, env=env, timeout=300)
    assert r.returncode == 1, r.stderr
    assert "dablib-fmi build: failed:" in r.stderr and "needs a C compiler" in r.stderr
    assert "Traceback" not in r.stderr
    assert not out.exists() or not list(out.glob("*.fmu"))


def test_exit_130_on_sigint_real_process(tmp_path):
    """SIGINT during a long dgen run (f2 incipient, 85 500 s): exit 130, a one-line message,
    and no output file or partial file left behind."""
    out = tmp_path / "f2.csv"
    p = subprocess.Popen([sys.executable, "-c", _MAIN, "dgen", "--fault", "f2", "--mode",
                          "incipient", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert p.stdout.readline().strip() == "READY"
        time.sleep(1.0)  # inside the run (which takes > 20 s)
        assert p.poll() is None, "the run ended before the interrupt"
        p.send_signal(signal.SIGINT)
        _, err = p.communicate(timeout=120)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert p.returncode == 130, err
    assert "interrupted; no partial output was kept" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []
