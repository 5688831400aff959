"""Run the examples (examples/exampleN_*.py) as scripts and check what they print and write.

Each example's ``main([..., "--fast", "--out", tmp])`` is called in-process, in the manner of
FMPy's example tests.  The printed numbers are compared with values known independently of
the implementation: examples.md §1-§5, performance-indexes.md §6.2, the data README and the
shared data files themselves.
"""

from __future__ import annotations

import importlib.util
import os
import re
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

from dablib_fmi.io import read_csv

REPO = Path(__file__).resolve().parents[1]
EXAMPLES = REPO / "examples"
DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data"))
NAMES = ("example1_act", "example2_validation", "example3_dgen", "example4_plant",
         "example5_picalc")
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


def load(name: str) -> ModuleType:
    """Import examples/<name>.py (the examples are scripts, not a package)."""
    path = EXAMPLES / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"_dablib_example_{name}", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(name: str, tmp_path: Path, capsys, *args: str) -> tuple[int, str]:
    """Call the example's main with --fast --out tmp_path; return (exit code, stdout)."""
    rc = load(name).main([*args, "--fast", "--out", str(tmp_path)])
    return rc, capsys.readouterr().out


def value(out: str, label: str, column: int = 0) -> float:
    """The number in ``column`` after the printed row that starts with ``label``."""
    for line in out.splitlines():
        if line.startswith(label):
            return float(line[len(label):].split()[column])
    raise AssertionError(f"no printed row {label!r} in:\n{out}")


def is_png(path: Path) -> bool:
    return path.is_file() and path.read_bytes()[:8] == PNG_MAGIC


@pytest.mark.parametrize("name", NAMES)
def test_example_is_documented_script(name):
    module = load(name)
    assert module.__doc__ and "examples.md §" in module.__doc__
    assert callable(module.main)
    with pytest.raises(SystemExit) as exc:
        module.main(["--help"])
    assert exc.value.code == 0


# --------------------------------------------------------------------------------------------
# Example I (examples.md §1)
# --------------------------------------------------------------------------------------------


@pytest.mark.requires("matplotlib")
def test_example1(tmp_path, capsys):
    rc, out = run("example1_act", tmp_path, capsys, "--data", str(DATA))
    assert rc == 0
    assert "bit-identical: yes (max |difference| = 0)" in out
    assert is_png(tmp_path / "example1_act.png")
    # Figures that both the manual (Fig. 29) and the recording agree on (examples.md §1).
    assert value(out, "mean X' 8-14.9 s") == pytest.approx(0.50, abs=0.01)
    assert value(out, "mean X' 34-50 s") == pytest.approx(0.80, abs=0.01)
    assert value(out, "mean CV - X' 34-50 s") == pytest.approx(0.20, abs=0.01)
    assert value(out, "mean P1' - P2'") == pytest.approx(0.225, abs=0.001)
    assert 0.0015 <= value(out, "std P1' 8-14.9 s, 0.0025 s grid") <= 0.0030
    assert 0.0010 <= value(out, "std P1' 8-14.9 s, 0.01 s grid") <= 0.0020
    # Where the figure reading and the recording disagree, the recording rules:
    # mean F' over the 1-s samples 8..14 s of the recorded run of the original.
    rec = np.genfromtxt(DATA / "dablib-example1-recorded.csv", delimiter=",", names=True)
    plateau = rec["F_meas"][(rec["t_s"] >= 8) & (rec["t_s"] <= 14)].mean()
    assert value(out, "mean F' 8-14.9 s") == pytest.approx(plateau, abs=0.002)
    assert value(out, "mean F' 8-14.9 s") == pytest.approx(0.739, abs=0.001)
    assert value(out, "mean F' 8-14.9 s", 1) == 0.62  # the figure value, printed beside it


@pytest.mark.requires("matplotlib")
def test_example1_without_recorded_run(tmp_path, capsys):
    rc, out = run("example1_act", tmp_path, capsys, "--data", str(tmp_path / "missing"))
    assert rc == 0
    assert "comparison skipped" in out and "bit-identical" not in out
    assert is_png(tmp_path / "example1_act.png")


# --------------------------------------------------------------------------------------------
# Example II (examples.md §2)
# --------------------------------------------------------------------------------------------

EX2_THRESHOLDS = ("mean(e_X)", "RMS(e_X)", "corr(X'_model, X_meas)", "99th percentile of |e_X|",
                  "mean(e_F)", "RMS(e_F)", "corr(F'_model, F_meas)",
                  "window 1680-1800 s: e_X in", "window 1680-1800 s: e_F in")


def _ex2_rows(out: str) -> dict[str, str]:
    rows = {}
    for line in out.splitlines():
        for label in EX2_THRESHOLDS:
            if line.startswith(label):
                rows[label] = line.split()[-1]
    return rows


@pytest.mark.requires("matplotlib")
def test_example2_fast(tmp_path, capsys):
    rc, out = run("example2_validation", tmp_path, capsys, "--data", str(DATA))
    assert rc == 0
    rows = _ex2_rows(out)
    assert rows == dict.fromkeys(EX2_THRESHOLDS, "PASS")
    assert "overall: PASS" in out
    # The spec's thresholds, checked on the printed numbers themselves.
    assert -0.02 <= value(out, "mean(e_X)") <= 0.06
    assert value(out, "RMS(e_X)") <= 0.08
    assert value(out, "corr(X'_model, X_meas)") >= 0.6
    assert value(out, "RMS(e_F)") <= 0.12
    assert value(out, "corr(F'_model, F_meas)") >= 0.5
    report = (tmp_path / "example2_validation.md").read_text(encoding="utf-8")
    assert report.count("| PASS |") == 9 and "FAIL" not in report
    assert "99th percentile of \\|e_X\\|" in report  # pipes escaped in the table
    assert is_png(tmp_path / "example2_validation.png")


@pytest.mark.requires("matplotlib")
def test_example2_full_hour_baselines(tmp_path, capsys):
    """The full hour: the naive baselines of examples.md §2 / data README come out as stated."""
    rc = load("example2_validation").main(["--data", str(DATA), "--out", str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0 and "t in [30, 3599] s" in out
    assert value(out, "baseline X'=CV(t): mean(e_X)", 4) == pytest.approx(0.022, abs=5e-4)
    assert value(out, "baseline X'=CV(t): RMS(e_X)", 4) == pytest.approx(0.062, abs=5e-4)
    assert value(out, "baseline X'=CV(t-1 s): RMS(e_X)", 4) == pytest.approx(0.042, abs=5e-4)
    assert value(out, "baseline X'=CV(t-1 s): corr", 4) == pytest.approx(0.77, abs=5e-3)
    assert value(out, "mean(P1'-P2') model") == pytest.approx(0.2350, abs=0.001)
    # The model beats the CV(t - 1 s) baseline clearly: the bounds that the two-line fake model
    # fails, derived from the faithful figures (+25 % error) in test_example2_lublin.py.
    assert value(out, "RMS(e_X)") <= 0.025  # fake model 0.042
    assert value(out, "corr(X'_model, X_meas)") >= 0.88  # fake model 0.77
    assert value(out, "RMS(e_F)") <= 0.065  # fake model 0.081
    assert value(out, "corr(F'_model, F_meas)") >= 0.79  # fake model 0.71


def test_example2_missing_data(tmp_path):
    with pytest.raises(FileNotFoundError, match="--data"):
        load("example2_validation").main(["--data", str(tmp_path), "--out", str(tmp_path)])


# --------------------------------------------------------------------------------------------
# Example III (examples.md §3)
# --------------------------------------------------------------------------------------------


@pytest.mark.requires("matplotlib")
def test_example3_fast(tmp_path, capsys):
    rc, out = run("example3_dgen", tmp_path, capsys)
    assert rc == 0
    lines = [ln for ln in out.splitlines() if ln.endswith((" yes", " no"))]
    assert len(lines) >= 20 and all(ln.endswith(" yes") for ln in lines)
    data = read_csv(tmp_path / "example3_dgen_f13_incipient.csv")
    # Rows of actuator_data.mat: t, CV, P1', P2', X', F', T1', f13, one per second.
    assert data.dtype.names == ("t", "CV", "P1_meas", "P2_meas", "X_meas", "F_meas",
                                "T1_meas", "f")
    k = np.arange(1801.0)
    assert np.array_equal(data["t"], k)
    assert np.max(np.abs(data["CV"] - (0.5 + 0.25 * np.sin(2 * np.pi * 0.01 * k)))) <= 1e-12
    assert np.max(np.abs(data["f"] - np.clip((k - 900) / 900, 0, 1))) <= 1e-12
    assert abs(data["T1_meas"].mean() - 0.215) <= 5e-4
    # Figure 31: the cycle minima of F' rise with the fault (table of examples.md §3).
    for start, fig in ((900, 0.16), (1200, 0.45), (1500, 0.93)):
        got = data["F_meas"][start:start + 100].min()
        assert abs(got - fig) <= 0.06
        assert value(out, f"F' minimum, cycle {start}-{start + 100} s") == pytest.approx(
            got, abs=5e-4)
    assert is_png(tmp_path / "example3_dgen.png")


# --------------------------------------------------------------------------------------------
# Example V (examples.md §5, performance-indexes.md §6.2)
# --------------------------------------------------------------------------------------------

#: performance-indexes.md §6.2, column S (the sampled algorithm), final values
PI_S = {"t_dt": 25, "t_drt": 20, "r_fd": 0.198, "r_td": 0.697395, "fs_d": 1, "t_it": 20,
        "t_irt": -1, "r_fi": 0, "r_ti": 0.0981964, "r_mi": 0.198198, "fs_i": 0.804,
        "dacc": 0.25}
#: examples.md §5, the Figure 33 display
FIG33 = {"t_dt": 25, "t_drt": 20, "r_fd": 0.1989, "r_td": 0.6984, "fs_d": 1, "t_it": 20,
         "t_irt": -1, "r_fi": 0, "r_ti": 0.09786, "r_mi": 0.1993, "fs_i": 0.804, "dacc": 0.25}


@pytest.mark.requires("matplotlib")
def test_example5(tmp_path, capsys):
    rc, out = run("example5_picalc", tmp_path, capsys)
    assert rc == 0
    assert "t_from = 25.1 s, t_to = 75 s" in out
    printed = {}
    for line in out.splitlines():
        m = re.match(r"^(\w+)\s+(s|1)\s+(\S+)\s+(\S+)\s+(\S+)\s+(yes|no)$", line)
        if m:
            printed[m[1]] = (float(m[3]), float(m[4]), m[6])
    assert list(printed) == list(PI_S)
    for name, (computed, shown, within) in printed.items():
        assert computed == pytest.approx(PI_S[name], abs=1e-6), name
        assert shown == FIG33[name], name
        assert within == "yes", name
    assert out.count("(expected") == 7 and " no\n" not in out
    assert is_png(tmp_path / "example5_picalc.png")
