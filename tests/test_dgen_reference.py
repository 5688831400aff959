"""DGen (blocks.md §13) against the exact DGen reference data, bit for bit (issue 9, item 1).

The reference files in ``DATA/dgen-reference/`` (README there) hold DGen's outputs for all 44
Step I scenarios plus NO FAULT (ode4) and four scenarios with ode5, h = 0.0025 s, noise on, DABLib's
own channel seeds (noise_seed 0), one row per second for t = 0 ... 1000 s; faults start at 900 s.
They come from an independent implementation written only from the spec, which reproduces the
recorded Example I (ode4) and Example III (ode5) runs of the original library bit for bit
(core-actuator.md §7.7).  They are exact values, so every value of every column is compared as raw
64-bit patterns (``view(np.uint64)``): one ulp, or -0.0 against 0.0, fails.

The SHA-256 sums of the files are verified once per session before any comparison.

``test_ode5_start_equals_reference`` compares only the first seconds of the ode5 files.  It is the
same comparison as the full one on a prefix (a run to 20 s gives the same rows 0 ... 20 as a run
to 1000 s), short enough to run without numba; tests/mutation_check.py uses it to show that every
Dormand-Prince coefficient is pinned by the ode5 files (tests/README.md).
"""

from __future__ import annotations

import csv
import gzip
import hashlib
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA

from dablib_fmi import all_scenarios, dgen

pytestmark = pytest.mark.reference

REF_DIR: Path = DATA / "dgen-reference"
#: Header of every file (README: as ``dablib-fmi dgen`` writes it; blocks.md §13.1 outputs 1-7).
HEADER = ["t", "CV", "P1_meas", "P2_meas", "X_meas", "F_meas", "T1_meas", "f"]
T_STOP = 1000.0
#: The four ode5 scenarios of the data set (issue 9 "New independent data").
ODE5 = [(7, "abrupt-large"), (16, "abrupt-medium"), (2, "abrupt-large"), (18, "incipient")]
#: Seconds of the ode5 files compared by the short test.
ODE5_PREFIX_S = 20.0


def _name(fault: int, mode: str, solver: str) -> str:
    tag = "none" if fault == 0 else f"f{fault:02d}"
    return f"{tag}-{mode}-{solver}-1000s.csv.gz"


#: (fault 0..19, mode, solver): the 44 Step I scenarios and NO FAULT with ode4, four with ode5.
CASES: list[tuple[int, str, str]] = (
    [(s.fault, s.mode, "ode4") for s in all_scenarios()]
    + [(0, "abrupt-small", "ode4")]
    + [(f, m, "ode5") for f, m in ODE5]
)
IDS = [_name(*c).removesuffix("-1000s.csv.gz") for c in CASES]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@pytest.fixture(scope="session")
def reference_dir() -> Path:
    """The reference directory after checking SHA256SUMS: 49 files, every hash equal."""
    sums = REF_DIR / "SHA256SUMS"
    if not sums.exists():
        pytest.fail(f"{sums} is missing (set DABLIB_SHARED_DATA to the shared data directory)")
    listed = {}
    for line in sums.read_text().splitlines():
        if line.strip():
            digest, name = line.split()
            listed[name.lstrip("*")] = digest
    expected = {_name(*c) for c in CASES}
    assert len(expected) == 49
    assert set(listed) == expected, (
        f"SHA256SUMS lists {sorted(set(listed) ^ expected)} unexpectedly / not at all"
    )
    bad = [n for n, d in sorted(listed.items()) if _sha256(REF_DIR / n) != d]
    assert not bad, f"SHA-256 mismatch (corrupted or changed reference files): {bad}"
    return REF_DIR


def read_reference(path: Path) -> dict[str, np.ndarray]:
    """Columns of one file; the ``repr`` values are parsed with ``float`` (exact round trip)."""
    with gzip.open(path, "rt", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == HEADER, f"{path.name}: header {rows[0]}"
    values = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64)
    return {c: values[:, j] for j, c in enumerate(HEADER)}


def assert_bits_equal(got, ref: dict[str, np.ndarray], n_rows: int, label: str) -> None:
    """Every value of every column equal as raw bits; else name the first differing row/column."""
    first = None
    for c in HEADER:
        g = np.ascontiguousarray(np.asarray(got[c], dtype=np.float64))
        r = np.ascontiguousarray(ref[c][:n_rows])
        assert g.shape == r.shape, f"{label}: column {c} has {g.shape[0]} rows, expected {n_rows}"
        idx = np.nonzero(g.view(np.uint64) != r.view(np.uint64))[0]
        if idx.size and (first is None or idx[0] < first[0]):
            first = (int(idx[0]), c, int(idx.size))
    if first is not None:
        i, c, n = first
        g = float(np.asarray(got[c])[i])
        r = float(ref[c][i])
        pytest.fail(
            f"{label}: first difference at row {i} (t = {float(ref['t'][i])!r} s), column {c}: "
            f"ours {g!r}, reference {r!r} (|d| = {abs(g - r):.3g}); {n} rows of {c} differ"
        )


def _param(case: tuple[int, str, str]):
    """The 48 fault scenarios are ``slow`` as a group (about 1 s each, 50 s together): the dev
    loop (-m "not slow and not integration") compares NO FAULT in full and the ode5 prefixes;
    README command 2 and CI compare all 49 files."""
    return pytest.param(*case, id=IDS[CASES.index(case)],
                        marks=() if case[0] == 0 else pytest.mark.slow)


@pytest.mark.parametrize("fault, mode, solver", [_param(c) for c in CASES])
def test_dgen_equals_reference(reference_dir, fault, mode, solver):
    """DGen (public ``dgen``) over 0 ... 1000 s equals the reference file in every bit."""
    ref = read_reference(reference_dir / _name(fault, mode, solver))
    assert ref["t"].shape[0] == 1001
    assert np.array_equal(ref["t"], np.arange(1001.0))
    res = dgen(fault or None, mode, T_STOP, solver=solver)
    assert_bits_equal(res, ref, 1001, _name(fault, mode, solver))


@pytest.mark.parametrize("fault, mode", ODE5, ids=[f"f{f:02d}-{m}" for f, m in ODE5])
def test_ode5_start_equals_reference(reference_dir, fault, mode):
    """The first 20 s of the ode5 files (a prefix of the comparison above; fast interpreted)."""
    ref = read_reference(reference_dir / _name(fault, mode, "ode5"))
    res = dgen(fault, mode, ODE5_PREFIX_S, solver="ode5")
    n = int(ODE5_PREFIX_S) + 1
    assert_bits_equal(res, ref, n, _name(fault, mode, "ode5") + f" (0 ... {ODE5_PREFIX_S} s)")
