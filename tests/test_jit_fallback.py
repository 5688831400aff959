"""The numba fallbacks of ``model/_jit.py`` (issue 21 item 4; issue 18 item 6, issue 19 class 6).

* Every numba internal that :class:`~dablib_fmi.model._jit.Kernel` and the package cache
  locator use is looked up at import; with any one of them missing (each tried in turn), the
  fallback is named, and a whole process with one missing runs stock ``numba.njit`` into a
  digest-named ``-stock`` cache folder and reproduces the DGen reference data bit for bit,
  warm from its cache in the next process.
* A kernel cache folder that cannot be written (a read-only file system holding a warm cache,
  a read-only empty one, a file in the way, a folder below a file): one warning naming the
  folder and NUMBA_CACHE_DIR, a private temporary cache seeded with the read-only one, and the
  same data; an FMU logs the warning too.  No writable folder at all: uncached.
"""

from __future__ import annotations

import csv
import gzip
import importlib
import json
import os
import shutil
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import DATA, require_mount_namespace

from dablib_fmi.model import _jit

if not _jit.JIT:  # pragma: no cover - numba absent or DABLIB_FMI_JIT=0
    pytest.skip("numba absent or DABLIB_FMI_JIT=0", allow_module_level=True)

#: The numba internals _jit relies on (module, attribute path); _jit._private_api checks each.
INTERNALS = [
    ("numba.core.caching", "_SourceFileBackedLocatorMixin"),
    ("numba.core.caching", "_CacheLocator"),
    ("numba.core.caching", "FunctionCache._impl_class._locator_classes"),
    ("numba.core.compiler", "CompilerBase"),
    ("numba.core.compiler", "DefaultPassBuilder.define_nopython_pipeline"),
    ("numba.core.compiler_machinery", "register_pass"),
    ("numba.core.compiler_machinery", "LoweringPass"),
    ("numba.core.codegen", "JITCodeLibrary._raise_if_finalized"),
    ("numba.core.codegen", "JITCodeLibrary._get_module_for_linking"),
    ("numba.core.codegen", "JITCodeLibrary._finalize_dynamic_globals"),
    ("numba.core.typed_passes", "AnnotateTypes"),
]


def _reference(t_stop: int) -> dict[str, np.ndarray]:
    """The first seconds of the f13 incipient DGen reference file (exact data)."""
    with gzip.open(DATA / "dgen-reference" / "f13-incipient-ode4-1000s.csv.gz", "rt") as fh:
        rows = list(csv.reader(fh))
    ref = np.array([[float(x) for x in r] for r in rows[1:t_stop + 2]])
    return {name: ref[:, i] for i, name in enumerate(rows[0])}


def _owner(module: str, dotted: str):
    """(object that defines the attribute, its name): a class attribute may be inherited."""
    owner = importlib.import_module(module)
    *parents, name = dotted.split(".")
    for p in parents:
        owner = getattr(owner, p)
    if isinstance(owner, type):
        owner = next(k for k in owner.__mro__ if name in vars(k))
    return owner, name


def test_the_tested_numba_has_every_internal():
    """The installed numba (the pinned, tested range) takes the fast path."""
    assert _jit._private_api() is None and _jit.FALLBACK is None
    assert isinstance(_jit.njit(lambda x: x), _jit.Kernel)


@pytest.mark.parametrize("module,dotted", INTERNALS, ids=[d for _, d in INTERNALS])
def test_each_missing_internal_is_detected(module, dotted, monkeypatch):
    owner, name = _owner(module, dotted)
    monkeypatch.delattr(owner, name)
    assert _jit._private_api() == f"{module}.{dotted}"


def test_overload_without_the_options_used_is_detected(monkeypatch):
    import numba.extending

    def overload(func, jit_options=None, strict=True):  # no prefer_literal
        raise AssertionError("not called")

    monkeypatch.setattr(numba.extending, "overload", overload)
    assert _jit._private_api() == "numba.extending.overload(prefer_literal=...)"


_STOCK = r"""
import importlib, json, sys
module, dotted = sys.argv[1], sys.argv[2]
owner = importlib.import_module(module)
*parents, name = dotted.split(".")
for p in parents:
    owner = getattr(owner, p)
if isinstance(owner, type):
    owner = next(k for k in owner.__mro__ if name in vars(k))
delattr(owner, name)  # a numba release without this internal
from dablib_fmi.model import _jit
cold = _jit.kernel_cache_cold()
from dablib_fmi import dgen
d = dgen(13, "incipient", float(sys.argv[3])).data
print(json.dumps({"fallback": _jit.FALLBACK, "folder": _jit.cache_folder(), "cold": cold,
                  "kernel": type(_jit.njit(cache=False)(lambda x: x)).__name__,
                  "data": {c: d[c].tolist() for c in d.dtype.names}}))
"""


@pytest.mark.slow
@pytest.mark.integration
def test_stock_numba_fallback_reproduces_the_reference(tmp_path):
    """A cold stock compile (~17 s of CPU, more than the fast path's ~13 s) in a fresh cache,
    then a second process warm from the same digest-named folder."""
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "nb"))
    ref = _reference(20)
    for run in (1, 2):
        proc = subprocess.run([sys.executable, "-c", _STOCK, "numba.core.caching",
                               "_CacheLocator", "20"], env=env, capture_output=True,
                              text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr
        got = json.loads(proc.stdout)
        assert "lacks numba.core.caching._CacheLocator: compiling with stock numba.njit" \
            in got["fallback"]
        assert got["kernel"] == "CPUDispatcher"  # stock numba.njit, not a Kernel
        assert Path(got["folder"]).parent == tmp_path / "nb"
        assert Path(got["folder"]).name.endswith("-stock")
        assert got["cold"] is (run == 1)  # the second process finds the cache warm
        for c, col in ref.items():
            assert np.array_equal(np.array(got["data"][c]), col), (run, c)


# ---- an unwritable kernel cache folder --------------------------------------------------------
_PROBE = r"""
import json, sys, warnings
warnings.simplefilter("always")
with warnings.catch_warnings(record=True) as w:
    from dablib_fmi.model import _jit
    cold = _jit.kernel_cache_cold()
    out = {"folder": _jit.cache_folder(), "configured": _jit.configured_cache_folder(),
           "cold": cold, "warning": _jit.cache_warning()}
    if len(sys.argv) > 1:
        from dablib_fmi import dgen
        d = dgen(13, "incipient", float(sys.argv[1])).data
        out["data"] = {c: d[c].tolist() for c in d.dtype.names}
out["warnings"] = [str(x.message) for x in w if x.category is RuntimeWarning]
print(json.dumps(out))
"""


def _probe(env: dict, *args: str) -> dict:
    proc = subprocess.run([sys.executable, "-c", _PROBE, *args], env={**os.environ, **env},
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    return json.loads(proc.stdout)


def _assert_fell_back(got: dict, configured_base: str) -> None:
    assert got["configured"].startswith(configured_base)
    assert got["folder"] != got["configured"]
    assert Path(got["folder"]).name.startswith("dablib-fmi-numba-")
    assert got["warnings"] == [got["warning"]]  # exactly one warning
    assert f"the kernel cache folder {got['configured']} cannot be written" in got["warning"]
    assert "set NUMBA_CACHE_DIR to a writable folder" in got["warning"]
    assert not os.path.exists(got["folder"])  # the temporary cache went with the process


@pytest.mark.parametrize("kind", ["a file", "below a file"])
def test_cache_folder_blocked_by_a_file_falls_back(tmp_path, kind):
    blocker = tmp_path / "blocker"
    blocker.write_text("not a folder")
    base = blocker if kind == "a file" else blocker / "sub"
    got = _probe({"NUMBA_CACHE_DIR": str(base)})
    _assert_fell_back(got, str(base))
    assert got["cold"] is True  # nothing to seed the temporary cache with


def test_no_writable_folder_at_all_compiles_uncached(tmp_path, monkeypatch):
    import tempfile

    def no_tmp(*a, **k):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(tempfile, "mkdtemp", no_tmp)
    want = str(tmp_path / "file" / "x")
    (tmp_path / "file").write_text("")
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert _jit._usable(want) == (want, False)
    assert len(w) == 1 and "no temporary folder either" in str(w[0].message)
    assert "kernels compile again in every process, uncached" in str(w[0].message)


_RO = r"""
set -e
mount -t tmpfs -o size=64m tmpfs "$1"
cp -r "$2"/. "$1"/ 2>/dev/null || true
mount --bind "$1" "$1"
mount -o remount,bind,ro "$1"
shift 2
exec "$@"
"""


def _in_read_only(tmp_path: Path, seed: Path | None, cmd: list[str], env: dict) -> str:
    """Run ``cmd`` with a read-only tmpfs at tmp_path/ro holding a copy of ``seed``."""
    namespace = require_mount_namespace()
    ro = tmp_path / "ro"
    ro.mkdir()
    empty = tmp_path / "empty"
    empty.mkdir()
    r = subprocess.run([*namespace, "sh", "-c", _RO, "sh", str(ro), str(seed or empty),
                        *cmd], capture_output=True, text=True, timeout=600,
                       env={**os.environ, **env})
    if r.returncode != 0 and "mount" in r.stderr:
        pytest.skip(f"cannot mount a tmpfs here: {r.stderr.strip()}")
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_read_only_warm_cache_runs_warm_with_one_warning(tmp_path):
    """Issue 18 item 6: a warm cache on a read-only file system (numba alone fails there with
    "no locator available").  The temporary cache is seeded from it, so nothing compiles."""
    _reference(0)  # the data are there
    from dablib_fmi import dgen

    dgen(13, "incipient", 1.0)  # the shared cache of this digest is warm
    warm = Path(_jit.cache_folder())
    seed = tmp_path / "seed" / warm.name
    shutil.copytree(warm, seed)
    ro = tmp_path / "ro"
    out = _in_read_only(tmp_path, seed.parent, [sys.executable, "-c", _PROBE, "10"],
                        {"NUMBA_CACHE_DIR": str(ro)})
    got = json.loads(out)
    _assert_fell_back(got, str(ro))
    assert got["cold"] is False  # seeded: warm
    for c, col in _reference(10).items():
        assert np.array_equal(np.array(got["data"][c]), col), c


def test_read_only_cache_logged_by_the_fmu(tmp_path, fmus):
    """An FMU in a process whose kernel cache folder is read-only logs the warning (a
    fmi2Warning naming the folder and NUMBA_CACHE_DIR) and runs."""
    script = tmp_path / "fmu.py"
    script.write_text(
        "import sys\n"
        "from dablib_fmi.fmi.host import FmuSession\n"
        "with FmuSession(sys.argv[1]) as s:\n"
        "    s.fmu.setupExperiment(startTime=0.0)\n"
        "    s.fmu.enterInitializationMode(); s.fmu.exitInitializationMode()\n"
        "    s.fmu.doStep(0.0, 0.01)\n"
        "print('\\n'.join(s.log))\n")
    warm = Path(_jit.cache_folder()).parent  # the FMU's own kernels are cached beside
    seed = tmp_path / "seed"
    seed.mkdir()
    for d in warm.glob(f"_dablib_fmi_*-{Path(_jit.cache_folder()).name}"):
        shutil.copytree(d, seed / d.name)
    ro = tmp_path / "ro"
    out = _in_read_only(tmp_path, seed, [sys.executable, str(script), str(fmus["ACT"])],
                        {"NUMBA_CACHE_DIR": str(ro)})
    assert "[1] ACT: dablib-fmi: the kernel cache folder " + str(ro) in out  # fmi2Warning
    assert "cannot be written" in out and "set NUMBA_CACHE_DIR to a writable folder" in out
