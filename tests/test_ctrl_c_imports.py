"""Ctrl-C while the command line's own modules are still being imported (dablib_fmi.console).

A SIGINT that lands during ``from .cli import main`` (argparse, pathlib, the package's
modules: tens of milliseconds at start-up) used to end ``python -m dablib_fmi`` with a
KeyboardInterrupt traceback and exit -2.  Here the interrupt is made to land, deterministically,
at the import of each module that loading the command line imports (found by asking a fresh
interpreter): every case must exit 130 with the one line and no traceback.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from dablib_fmi.lifecycle import INTERRUPTED

#: Raises KeyboardInterrupt when the module named in argv[1] is first imported, then runs the
#: command line as ``python -m dablib_fmi`` would.
_TRIP = """
import runpy, sys
target = sys.argv.pop(1)
class Trip:  # one Ctrl-C, at the first import of the target
    tripped = False
    def find_spec(self, name, path=None, spec_target=None):
        if name == target and not Trip.tripped:
            Trip.tripped = True
            raise KeyboardInterrupt
        return None
sys.meta_path.insert(0, Trip())
sys.argv[0] = "dablib-fmi"
runpy.run_module("dablib_fmi", run_name="__main__", alter_sys=True)
"""

_LOADED = """
import json, sys
import dablib_fmi.console
before = set(sys.modules)
import dablib_fmi.cli
print(json.dumps(sorted(set(sys.modules) - before)))
"""


def _modules_the_command_line_imports() -> list[str]:
    proc = subprocess.run([sys.executable, "-c", _LOADED], capture_output=True, text=True,
                          check=True, timeout=120)
    return json.loads(proc.stdout)


def test_the_command_line_imports_modules_of_its_own():
    mods = _modules_the_command_line_imports()
    assert "dablib_fmi.cli" in mods and "argparse" in mods, mods


@pytest.mark.parametrize("index", range(8))
def test_ctrl_c_at_each_import_exits_130_with_one_line(index):
    mods = _modules_the_command_line_imports()
    chosen = mods[index * len(mods) // 8]  # eight spread over the list, the first included
    proc = subprocess.run([sys.executable, "-c", _TRIP, chosen, "dgen", "--help"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 130, (chosen, proc.returncode, proc.stderr)
    assert proc.stderr.strip() == INTERRUPTED, (chosen, proc.stderr)
    assert proc.stdout == ""


#: A real SIGINT at the first import of ``datetime``, which numpy's C code makes while numpy is
#: being imported (argv[2] records whether numpy was): numpy turns the KeyboardInterrupt into
#: an ImportError ("PyCapsule_Import could not import module datetime").
_SIGNAL_IN_NUMPY = """
import os, runpy, signal, sys
record = sys.argv.pop(1)
class Trip:
    tripped = False
    def find_spec(self, name, path=None, spec_target=None):
        if name == "datetime" and not Trip.tripped:
            Trip.tripped = True
            with open(record, "w") as fh:
                fh.write(str("numpy" in sys.modules))
            os.kill(os.getpid(), signal.SIGINT)
        return None
sys.meta_path.insert(0, Trip())
sys.argv[0] = "dablib-fmi"
runpy.run_module("dablib_fmi", run_name="__main__", alter_sys=True)
"""


def test_ctrl_c_that_numpy_turns_into_an_import_error_exits_130(tmp_path):
    """Seen in CI: a Ctrl-C 0.05 s after start landed in numpy's import and ended the command
    with numpy's ImportError traceback and exit 1.  Any error after a SIGINT is the interrupt."""
    record = tmp_path / "numpy-was-importing"
    proc = subprocess.run([sys.executable, "-c", _SIGNAL_IN_NUMPY, str(record), "dgen",
                           "--help"], capture_output=True, text=True, timeout=120)
    assert record.read_text() == "True"  # the signal landed inside numpy's import
    assert proc.returncode == 130, (proc.returncode, proc.stderr)
    assert proc.stderr.strip() == INTERRUPTED, proc.stderr
    assert proc.stdout == ""
