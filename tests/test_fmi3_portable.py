"""FMI 3.0 FMUs that travel (issue 13 item 1 "just as self-contained and portable", issue 11).

The FMI 3.0 ACT.fmu and DGen.fmu carry the same bundled model sources, loader and host
requirements as the FMI 2.0 ones, find libpython in a native host (tests/data/fmi3_host.c)
with no path of the build machine, run from a folder with a space, '%' and 'ä', and never mix
with an installed dablib-fmi of another version.  References: the core's outputs computed in
this process (test_fmu_portable's helpers), compared bit for bit; the bundle digest written
out independently (interface.md §2.1).  The FMUs come from the session fixtures ``fmi3_dist``
(FMI 3.0) and ``fmus`` (FMI 2.0) of tests/conftest.py.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu3")

from conftest import native_host  # noqa: E402
from test_fmu import PARAMS, _bits, _outs, _reference  # noqa: E402
from test_fmu_native import _libpython, _unpack  # noqa: E402
from test_fmu_portable import (  # noqa: E402
    _ODD,
    HOST_SCRIPT,
    ROOT,
    _act_reference,
    _act_spec,
    _colleague_cases,
    _core_act_default_F,
    _damaged_first_then_good,
    _digest,
    _env,
    _floats,
    _host,
    _make_venv,
    _other_version_site,
    _versions,
)

from dablib_fmi.sim.engine import DEFAULT_SEEDS  # noqa: E402

SITE = Path(fmpy.__file__).resolve().parents[1]  # the site-packages with numpy, numba, fmpy
#: The user's cache (XDG): the FMUs' model copy and numba's kernel cache stay warm there.
CACHE = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")

#: (old, new) that make :data:`test_fmu_portable.HOST_SCRIPT` (fmpy's FMI 2.0 API) the FMI 3.0
#: host script: the same spec, procedure and result.
_TO_FMI3 = (
    ("""from fmpy.fmi2 import (FMU2Slave, calloc, fmi2CallbackAllocateMemoryTYPE,
                       fmi2CallbackFreeMemoryTYPE, fmi2CallbackFunctions,
                       fmi2CallbackLoggerTYPE, free)""", "from fmpy.fmi3 import FMU3Slave"),
    ("def logger(env, name, status, category, message):",
     "def logger(env, status, category, message):"),
    ("""cb = fmi2CallbackFunctions()
cb.logger = fmi2CallbackLoggerTYPE(logger)
cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
""", ""),
    ("FMU2Slave(", "FMU3Slave("),
    ('types[name] == "Real"', 'types[name] == "Float64"'),
    ('types[name] == "Integer"', 'types[name] == "Int32"'),
    ("setReal(", "setFloat64("), ("setInteger(", "setInt32("), ("getReal(", "getFloat64("),
    ("fmu.instantiate(callbacks=cb)", "fmu.instantiate(logMessage=logger)"),
    ("""fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()""", "fmu.enterInitializationMode(startTime=0.0)"),
)


def _fmi3_script() -> str:
    text = HOST_SCRIPT
    for old, new in _TO_FMI3:
        assert old in text, old  # HOST_SCRIPT changed: adapt _TO_FMI3
        text = text.replace(old, new)
    return text


def _host3(python: str, fmu: Path, spec: dict, work: Path, env: dict) -> dict:
    return _host(python, fmu, spec, work, env, host_script=_fmi3_script())


def _vr(fmu: Path) -> dict[str, int]:
    return {v.name: v.valueReference
            for v in fmpy.read_model_description(str(fmu)).modelVariables}


@pytest.fixture(scope="module")
def host3(tmp_path_factory) -> Path:
    """tests/data/fmi3_host.c, compiled."""
    return native_host(tmp_path_factory.mktemp("host3"), "fmi3_host.c")


def _native(host: Path, folder: Path, n: int, vr_out: int, env: dict,
            *extra: str) -> subprocess.CompletedProcess:
    """The native host under ``env -i`` with only ``env`` (HOME: the user's, for the caches)."""
    env = {"HOME": str(Path.home()), "XDG_CACHE_HOME": CACHE, "FMI3_HOST_LOGGING": "1", **env}
    return subprocess.run(["env", "-i", *[f"{k}={v}" for k, v in env.items()], str(host),
                           str(folder), "ACT", str(n), str(vr_out), *extra],
                          capture_output=True, text=True, timeout=600)


def _values(out: str) -> list[float]:
    return [float(x.split()[1]) for x in out.splitlines() if not x.startswith("log ")]


# ---- what the FMU carries ----
def test_fmi3_fmu_carries_the_bundle_of_the_fmi2_fmu(fmi3_dist, fmus, tmp_path):
    """The same bundled sources (one digest, one cache copy), loader, requirements, docs."""
    unzipped = _unpack(fmi3_dist / "ACT.fmu", tmp_path / "act3")
    res = unzipped / "resources"
    info = json.loads((res / "dablib_fmi_build.json").read_text())
    assert info["model"] == "ACT" and "pythonfmu3" in info
    bundle = res / f"_dablib_fmi_{info['digest']}"
    assert _digest(bundle) == info["digest"]
    rel = {p.relative_to(bundle).as_posix() for p in bundle.rglob("*.py")}
    assert {"model/kernel.py", "sim/engine.py", "fmi/logic.py", "fmi/slave3.py"} <= rel
    assert not any(r.startswith(("workbench/", "cli")) or r.startswith("fmi/build") for r in rel)
    for r in rel:  # the package's sources, byte for byte
        assert (bundle / r).read_bytes() == (ROOT / "dablib_fmi" / r).read_bytes()
    with zipfile.ZipFile(fmus["ACT"]) as zf:  # the FMI 2.0 FMU carries the same bundle
        assert json.loads(zf.read("resources/dablib_fmi_build.json"))["digest"] == info["digest"]
    assert (res / "dablib_fmi_boot.py").read_bytes() == (
        ROOT / "fmu_src" / "dablib_fmi_boot.py").read_bytes()
    reqs = (res / "requirements.txt").read_text().split()
    assert [r.split(">=")[0] for r in reqs] == ["numpy", "numba"]
    doc = (unzipped / "documentation" / "index.html").read_text()
    assert "python3 -m pip install numpy numba" in doc and "FMI 3.0" in doc
    assert "fmi3ExitInitializationMode" in doc


def test_fmi3_shim_holds_no_path_of_the_build_machine(fmi3_dist):
    with zipfile.ZipFile(fmi3_dist / "ACT.fmu") as zf:
        data = zf.read("binaries/x86_64-linux/ACT.so")
        binaries = sorted(n for n in zf.namelist() if n.startswith("binaries/"))
    from dablib_fmi.fmi.build import windows_compiler

    windows = ["binaries/x86_64-windows/ACT.dll", "binaries/x86_64-windows/pythonfmu-export.dll"]
    assert binaries == ["binaries/x86_64-linux/ACT.so",
                        "binaries/x86_64-linux/libpythonfmu-export.so",
                        *(windows if windows_compiler() else [])]
    strings = {s.decode() for s in re.findall(rb"[\x20-\x7e]{4,}", data)}
    paths = sorted(s for s in strings if s.startswith("/") and "/" in s[1:])
    assert paths == ["/dev/null", "/proc/self/fd/%d"], paths  # python3 -c stderr, 4. of shim3
    for needle in (str(ROOT), sys.base_prefix, sys.prefix, _libpython(), "/root", "/home"):
        assert needle.encode() not in data


# ---- an installed dablib-fmi of another version in the same process ----
def test_fmi3_installed_other_version_does_not_mix(fmi3_dist, tmp_path):
    site = _other_version_site(tmp_path)
    got = _host3(sys.executable, fmi3_dist / "ACT.fmu", _act_spec(6, preimport=True),
                 tmp_path / "run", _env(PYTHONPATH=str(site)))
    assert "error" not in got, got
    assert got["pre"]["version"] == "9.9.9" and got["pre"]["file"].startswith(str(site))
    assert got["pre"]["seeds"] != dict(DEFAULT_SEEDS)  # the other version was imported first
    assert _bits(_floats(got["rows"])) == _bits(_act_reference(6))  # the FMU's own model
    assert any(m.startswith("_dablib_fmi_") for m in got["modules"])
    # the changed seed would change the noise: a mixed run could not have matched
    alt = dict(PARAMS, seed_CV=got["pre"]["seeds"]["CV"])
    other = _reference("Act", alt, 1.0, 6.0, _outs("ACT"), True)
    assert _bits(other) != _bits(_act_reference(6))


def test_fmi3_builds_of_one_fmu_in_one_process_each_run_their_own(fmi3_dist, tmp_path):
    """pythonfmu3 imports a slave module once per process and never again: a second FMU file
    with the same model identifier must still get its own model (a damaged one first, refused
    with its reason; then the good one runs, equal to the core bit for bit)."""
    got = _damaged_first_then_good(fmi3_dist / "ACT.fmu", tmp_path, {})
    want = _core_act_default_F(fmi3_dist / "ACT.fmu", 3)
    assert list(got[1:]) == want  # F after 1, 2, 3 s of the core's Act at the start values


# ---- the native FMI 3.0 host: libpython with no path of the build machine ----
def test_fmi3_native_host_finds_libpython(fmi3_dist, host3, tmp_path):
    """``env -i``: the venv's python3 on PATH supplies libpython, home and site-packages;
    DABLIB_FMI_LIBPYTHON with /usr/bin first on PATH; both equal the core bit for bit, from
    a folder with a space, '%' and 'ä'."""
    fmu = fmi3_dist / "ACT.fmu"
    folder = _unpack(fmu, tmp_path / "ACT ä %20 unpacked")
    want = _core_act_default_F(fmu, 3)
    venv_bin = Path(sys.executable).parent
    if sys.prefix != sys.base_prefix:
        proc = _native(host3, folder, 3, _vr(fmu)["F"], {"PATH": f"{venv_bin}:/usr/bin:/bin"})
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert "the python3 on PATH), PYTHONHOME=" in proc.stdout
        assert _values(proc.stdout) == want
    proc = _native(host3, folder, 3, _vr(fmu)["F"], {
        "PATH": "/usr/bin:/bin", "PYTHONPATH": str(SITE), "DABLIB_FMI_LIBPYTHON": _libpython()})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert f"(DABLIB_FMI_LIBPYTHON), PYTHONHOME={sys.base_prefix}" in proc.stdout
    assert _values(proc.stdout) == want


@pytest.mark.parametrize("env,message", [
    ({"PATH": "/nonexistent"}, "no python3 on PATH"),
    ({"PATH": "/usr/bin:/bin", "DABLIB_FMI_LIBPYTHON": "/nonexistent/libpython3.so"},
     "cannot load libpython '/nonexistent/libpython3.so' named by DABLIB_FMI_LIBPYTHON"),
])
def test_fmi3_no_python_is_a_logged_error_naming_the_variable(fmi3_dist, host3, tmp_path, env,
                                                              message):
    folder = _unpack(fmi3_dist / "ACT.fmu", tmp_path / "act")
    proc = _native(host3, folder, 2, _vr(fmi3_dist / "ACT.fmu")["F"], env)
    assert proc.returncode == 14, proc.stdout + proc.stderr  # no instance
    logs = [x for x in proc.stdout.splitlines() if x.startswith("log ")]
    assert len(logs) == 1 and message in logs[0] and "DABLIB_FMI_LIBPYTHON" in logs[0], logs
    assert "status=4" in logs[0]  # fmi3Fatal: nothing of the FMU can run


# ---- what a colleague does ----
@pytest.fixture(scope="module")
def colleague3_python(tmp_path_factory) -> Path:
    """A fresh venv with only numpy, numba and fmpy (the versions of this environment)."""
    return _make_venv(tmp_path_factory.mktemp("colleague3") / "venv",
                      *_versions("numpy", "numba", "fmpy"))


@pytest.mark.slow
def test_a_colleague_runs_the_fmi3_fmus(fmi3_dist, tmp_path, colleague3_python, host3):
    """ACT.fmu and DGen.fmu (FMI 3.0) copied into a folder with a space, '%' and 'ä', run from
    a fresh venv with only numpy, numba and fmpy, with fmpy and the native host under
    ``env -i``: the core's numbers bit for bit; the second run loads every kernel from numba's
    cache.  (The user's cache: a cold first run is measured in docs/fmu.md.)"""
    venv_bin = colleague3_python.parent
    folder = tmp_path / _ODD
    folder.mkdir()
    for name in ("ACT", "DGen"):
        shutil.copy(fmi3_dist / f"{name}.fmu", folder / f"{name}.fmu")
    home = tmp_path / "home"
    home.mkdir()
    base = {"PATH": f"{venv_bin}:/usr/bin:/bin", "HOME": str(home), "XDG_CACHE_HOME": CACHE}
    probe = subprocess.run([str(colleague3_python), "-c", "import dablib_fmi"], cwd=folder,
                           env=base, capture_output=True, text=True)
    assert "No module named 'dablib_fmi'" in probe.stderr  # no install, no checkout
    refs, specs = _colleague_cases()
    for name in ("ACT", "DGen"):
        for k in range(2):
            spec = dict(specs[name], unzipdir=str(folder / f"{name} unpacked ä% {k}"))
            got = _host3(str(colleague3_python), folder / f"{name}.fmu", spec,
                         folder / f"run {name} {k}", dict(base, NUMBA_DEBUG_CACHE="1"))
            assert "error" not in got, got
            assert _bits(_floats(got["rows"])) == _bits(refs[name]), name
            assert got["modules"] and all(m.startswith(("_dablib_fmi_", "dablib_fmi_"))
                                          for m in got["modules"])
            if k == 1:  # the second run loads every kernel from the cache
                assert "data loaded from" in got["stdout"]
                assert "data saved to" not in got["stdout"]
            t = got["times"]
            print(f"fmpy FMI 3.0 {name} run {k + 1}: instantiate {t['instantiate']:.3f} s, "
                  f"initialise {t['initialise']:.3f} s, first step {t['first_step']:.3f} s")
    unpacked = _unpack(folder / "ACT.fmu", folder / "ACT native ä %")
    want = _core_act_default_F(folder / "ACT.fmu", 5)
    for k in range(2):
        t0 = time.perf_counter()
        proc = subprocess.run(["env", "-i", *[f"{a}={b}" for a, b in base.items()], str(host3),
                               str(unpacked), "ACT", "5", str(_vr(folder / "ACT.fmu")["F"])],
                              capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        assert _values(proc.stdout) == want
        print(f"native FMI 3.0 host run {k + 1}: {time.perf_counter() - t0:.3f} s for the "
              "whole process (5 steps of 1 s)")
