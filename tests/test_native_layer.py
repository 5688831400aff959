"""The native layer on Linux (issue 18, "First, on Linux", items 1-5 and 9; issue 19 class 5).

What a third-party check found, each a case here that failed before the shims were reworked
(fmu_src/dablib_fmi_shim_common.h and its POSIX part, dablib_fmi_shim.c, dablib_fmi_shim3.c):

1. A host that stops on any status worse than OK (Reference-FMUs' fmusim; the project's C
   hosts with HOST_STRICT=1) never ran an FMU from a cold numba cache: the compile notice
   came back as the *status* of fmi2SetupExperiment / fmi3EnterInitializationMode.  Nor
   without numba (the "runs interpreted" notice at initialisation).
2. A Python older than 3.10 segfaulted FMI 3.0 hosts and gave FMI 2.0 hosts a SyntaxError.
3. FMI 3.0 grew with every load (a wrapper copy mapped and a sys.path entry per unpack).
4. FMI 3.0's embedded Python found other packages than FMI 2.0's (DABLIB_FMI_LIBPYTHON, a
   venv first on PATH, no PYTHONPATH).
5. A python3 on PATH that never answers hung fmi2Instantiate forever.
9. DABLIB_FMI_LIBPYTHON=libc.so.6 gave "undefined symbol: _Py_NoneStruct", naming no variable;
   a python3 on PATH of another version than the libpython was named in the pip advice.
Issue 19 class 5: freeInstance twice aborted (FMI 2.0) or segfaulted (FMI 3.0) the host; a
GUID / instantiationToken that is not the FMU's was accepted.

References: the core's Act outputs computed in this process (test_fmu_portable's helper), the
FMI rule that a call's status is what it achieved (FMI 2.0 §2.1.3, FMI 3.0 §2.2.3), and the
texts the shims must print.  Hosts run under ``env -i`` with a fresh HOME where it matters.
"""

from __future__ import annotations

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

from conftest import COLD_HOME, COLD_START_STEPS, native_host, value_reference  # noqa: E402
from test_fmu_native import _libpython  # noqa: E402
from test_fmu_portable import _core_act_default_F  # noqa: E402

pytestmark = [pytest.mark.fmu, pytest.mark.integration]

VENV_BIN = str(Path(sys.executable).parent)
NAMES = ("ACT", "ExtAct", "ProcAct", "DGen")
HOSTS = {"2": "fmi2_host.c", "3": "fmi3_host.c"}
LOGGING = {"2": "FMI2_HOST_LOGGING", "3": "FMI3_HOST_LOGGING"}


@pytest.fixture(scope="module")
def hosts(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("hosts")
    return {v: native_host(folder, src) for v, src in HOSTS.items()}


@pytest.fixture(scope="module")
def fmu_files(fmus, fmi3_dist) -> dict[str, dict[str, Path]]:
    return {"2": {n: fmus[n] for n in NAMES}, "3": {n: fmi3_dist / f"{n}.fmu" for n in NAMES}}


@pytest.fixture(scope="module")
def unpacked(fmu_files, tmp_path_factory) -> dict[str, dict[str, Path]]:
    out: dict[str, dict[str, Path]] = {}
    for v, files in fmu_files.items():
        out[v] = {}
        for name, fmu in files.items():
            folder = tmp_path_factory.mktemp(f"u{v}{name}")
            with zipfile.ZipFile(fmu) as zf:
                zf.extractall(folder)
            out[v][name] = folder
    return out


def _host(hosts, v: str, folder: Path, model: str, n: int, env: dict,
          timeout: float = 600) -> subprocess.CompletedProcess:
    vr = value_reference(folder, "F")
    env = {LOGGING[v]: "1", **env}
    return subprocess.run(["env", "-i", *[f"{k}={val}" for k, val in env.items()],
                           str(hosts[v]), str(folder), model, str(n), str(vr)],
                          capture_output=True, text=True, timeout=timeout)


def _values(out: str) -> list[float]:
    return [float(line.split()[1]) for line in out.splitlines()
            if re.fullmatch(r"\d+ \S+", line)]


# ---- 1. a strict host from a cold cache, and without numba ----

@pytest.mark.slow
@pytest.mark.parametrize("v", ["2", "3"])
def test_strict_host_runs_every_fmu_from_a_cold_cache(hosts, unpacked, fmu_files, v,
                                                      tmp_path, request):
    """HOST_STRICT=1 (any status but OK stops the host, as fmusim does), a fresh HOME (cold
    numba cache, no FMU source copy), env -i: every FMU runs, the compile notice is logged
    with status Warning, and ACT's F equals the core's.  Before: rc 11 at the first FMU
    (fmi2SetupExperiment / fmi3EnterInitializationMode returned Warning).  The four FMUs
    carry one bundle and one kernel: only the first compiles, the others load its cache.

    FMI 2.0: the runs are the session's cold start (conftest ``cold_start``, the one cold
    compile of the FMI 2.0 FMUs per test run, whose evidence test_fmu_portable's colleague
    and test_compile_notice also assert on), with the colleague's fresh venv (numpy, numba,
    fmpy; no dablib-fmi) first on PATH.  FMI 3.0: run here, this venv first on PATH."""
    if v == "2":
        cold = request.getfixturevalue("cold_start")
        assert cold.env["HOST_STRICT"] == "1" and cold.env["HOME"] == str(cold.home)
        assert tuple(cold.runs) == NAMES
        procs = [(name, cold.runs[name]) for name in NAMES]
    else:
        home = tmp_path / COLD_HOME  # non-ASCII, as the FMI 2.0 cold start's
        home.mkdir()
        env = {"PATH": f"{VENV_BIN}:/usr/bin:/bin", "HOME": str(home), "HOST_STRICT": "1"}
        procs = []
        for name in NAMES:
            proc = _host(hosts, v, unpacked[v][name], name, COLD_START_STEPS, env)
            procs.append((name, {"returncode": proc.returncode, "stdout": proc.stdout,
                                 "stderr": proc.stderr}))
    noticed = []
    for name, run in procs:
        assert run["returncode"] == 0, f"{name}: {run['stdout']}{run['stderr']}"
        if re.search(r"status=1: \w+: compiling the model kernel", run["stdout"]):
            noticed.append(name)
        if name == "ACT":
            assert _values(run["stdout"]) == _core_act_default_F(fmu_files[v]["ACT"],
                                                                 COLD_START_STEPS)
    # the first FMU on a cold cache logs the compile notice (status Warning), no other
    assert noticed == [NAMES[0]], noticed


def _fmusim() -> str | None:
    return os.environ.get("FMUSIM") or shutil.which("fmusim")


@pytest.mark.slow
@pytest.mark.parametrize("v", ["2", "3"])
def test_fmusim_runs_act_from_a_cold_cache(fmu_files, v, tmp_path):
    """Reference-FMUs' fmusim ($FMUSIM or on PATH; its sources up to v0.0.39 build with
    libxml2, zlib and minizip), the third-party check's own reproduction: rc 0 and a CSV
    with rows, where it gave rc 1 and a header-only CSV."""
    exe = _fmusim()
    if exe is None:
        pytest.skip("no fmusim ($FMUSIM or on PATH): the strict C host covers this case")
    out = tmp_path / "o.csv"
    proc = subprocess.run(["env", "-i", f"PATH={VENV_BIN}:/usr/bin:/bin", f"HOME={tmp_path}",
                           exe, "--stop-time", "3", "--output-file", str(out),
                           str(fmu_files[v]["ACT"])],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = out.read_text().splitlines()
    assert len(rows) == 1 + 4, rows  # header and t = 0, 1, 2, 3
    f_col = rows[0].split(",").index('"F"')
    assert [float(r.split(",")[f_col]) for r in rows[2:4]] == _core_act_default_F(
        fmu_files[v]["ACT"], 2)


@pytest.fixture(scope="module")
def venv_without_numba(tmp_path_factory) -> Path:
    """A venv whose site-packages has this venv's numpy and no numba (bin/python3)."""
    import numpy

    root = tmp_path_factory.mktemp("nonumba") / "venv ä"  # its path in the FMU's messages
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(root)], check=True)
    site = next((root / "lib").glob("python3*/site-packages"))
    (site / "numpy").symlink_to(Path(numpy.__file__).parent)
    for libs in Path(numpy.__file__).parent.parent.glob("numpy.libs"):
        (site / libs.name).symlink_to(libs)
    check = subprocess.run([str(root / "bin" / "python3"), "-c",
                            "import numpy\ntry:\n import numba\nexcept ImportError:\n print('ok')"],
                           capture_output=True, text=True)
    assert check.stdout.strip() == "ok", check.stdout + check.stderr
    return root


@pytest.mark.parametrize("v", ["2", "3"])
def test_strict_host_runs_without_numba(hosts, unpacked, fmu_files, venv_without_numba, v,
                                        tmp_path):
    """No numba: the model runs interpreted, the FMU says so with status Warning, and the
    calls return OK (strict host rc 0), F equal to the core's.  Before: rc 13 (FMI 2.0:
    fmi2ExitInitializationMode returned the notice's Warning... as fmi2Error)."""
    env = {"PATH": f"{venv_without_numba / 'bin'}:/usr/bin:/bin", "HOME": str(tmp_path),
           "HOST_STRICT": "1"}
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 2, env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert re.search(r"status=1: ACT: numba is not available .*runs interpreted", proc.stdout)
    assert _values(proc.stdout) == _core_act_default_F(fmu_files[v]["ACT"], 2)


# ---- 2. a Python older than 3.10 ----

@pytest.fixture(scope="module")
def old_libpython(tmp_path_factory) -> Path:
    """A stand-in libpython that reports Python 3.9 (Debian 12 has no older libpython)."""
    cc = shutil.which(os.environ.get("CC", "cc"))
    if cc is None:
        pytest.skip("no C compiler")
    folder = tmp_path_factory.mktemp("oldpy")
    src = folder / "stub.c"
    src.write_text('const char *Py_GetVersion(void) { return "3.9.18 (stub, GCC 12)"; }\n'
                   "int Py_IsInitialized(void) { return 0; }\n")
    lib = folder / "libpython3.9.so.1.0"
    subprocess.run([cc, "-shared", "-fPIC", "-o", str(lib), str(src)], check=True)
    return lib


def _fake_python3(folder: Path, body: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    exe = folder / "python3"
    exe.write_text("#!/bin/sh\n" + body)
    exe.chmod(0o755)
    return folder


@pytest.mark.parametrize("v", ["2", "3"])
def test_python_older_than_3_10_named_by_the_variable(hosts, unpacked, old_libpython, v,
                                                     tmp_path):
    """Before: FMI 3.0 segfaulted (rc 139), FMI 2.0 failed with another message."""
    env = {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
           "DABLIB_FMI_LIBPYTHON": str(old_libpython)}
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1, env)
    assert proc.returncode == 14, proc.stdout + proc.stderr
    assert ("this FMU needs Python >= 3.10, but '" + str(old_libpython)
            + "' (named by DABLIB_FMI_LIBPYTHON) is Python 3.9.18") in proc.stdout
    assert len([line for line in proc.stdout.splitlines() if line.startswith("log")]) == 1


@pytest.mark.parametrize("v", ["2", "3"])
def test_python_older_than_3_10_first_on_path(hosts, unpacked, old_libpython, v, tmp_path):
    """A python3 on PATH that is 3.9 is refused before its libpython is loaded."""
    fake = _fake_python3(tmp_path / "bin", f"printf '3.9\\n{old_libpython}\\n/usr:/usr\\n\\n"
                                           f"{tmp_path}/bin/python3\\n'\n")
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1,
                 {"PATH": f"{fake}:/usr/bin:/bin", "HOME": str(tmp_path)})
    assert proc.returncode == 14, proc.stdout + proc.stderr
    assert (f"this FMU needs Python >= 3.10, but the python3 on PATH ({fake}/python3) is "
            "Python 3.9; set DABLIB_FMI_LIBPYTHON") in proc.stdout


# ---- 3. FMI 3.0 stays flat under repeated loads ----

def _wrapper_copies() -> int:
    with open("/proc/self/maps") as fh:
        return len({line.split()[-1] for line in fh if "libpythonfmu-export" in line})


def test_fmi3_repeated_loads_leave_no_sys_path_entry_and_no_wrapper_copy(fmi3_dist):
    """fmpy.simulate_fmu unpacks into a new folder each time.  Before: every run added one
    sys.path entry and one mapped libpythonfmu-export.so (20 runs: +20 and +20)."""
    path = str(fmi3_dist / "ACT.fmu")
    for _ in range(3):
        fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1.0)
    entries, copies = list(sys.path), _wrapper_copies()
    for _ in range(20):
        fmpy.simulate_fmu(path, stop_time=1.0, output_interval=1.0)
    assert sys.path == entries
    assert _wrapper_copies() <= copies


# ---- 4. one discovery for both versions ----

def _libpython_without_numpy() -> str:
    """The libpython of a base Python of this X.Y that has no numpy (Debian's /usr/bin/python3
    here), so that finding numpy proves the venv's packages were found."""
    for exe in ("/usr/bin/python3", "/usr/local/bin/python3"):
        if not Path(exe).exists():
            continue
        ask = subprocess.run([exe, "-E", "-c",
                              "import sys, sysconfig, os\n"
                              "v = sysconfig.get_config_var\n"
                              "print('%d.%d' % sys.version_info[:2])\n"
                              "print(os.path.join(v('LIBDIR') or '', v('INSTSONAME') or ''))\n"
                              "try:\n import numpy\n print('numpy')\n"
                              "except ImportError:\n print('-')"],
                             capture_output=True, text=True)
        lines = ask.stdout.split()
        if (len(lines) == 3 and lines[0] == "{}.{}".format(*sys.version_info[:2])
                and Path(lines[1]).is_file() and lines[2] == "-"):
            return lines[1]
    pytest.skip("no base Python of this version without numpy: the venv's packages cannot be "
                "told from the base's")


@pytest.mark.parametrize("v", ["2", "3"])
def test_variable_and_venv_on_path_give_both_versions_the_venv_packages(hosts, unpacked, v,
                                                                        tmp_path):
    """DABLIB_FMI_LIBPYTHON (a libpython whose own Python has no numpy), this venv first on
    PATH, no PYTHONPATH: both versions find the venv's numpy.  Before: FMI 2.0 ran, FMI 3.0
    said numpy is missing."""
    env = {"PATH": f"{VENV_BIN}:/usr/bin:/bin", "HOME": os.path.expanduser("~"),
           "DABLIB_FMI_LIBPYTHON": _libpython_without_numpy()}
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1, env)
    assert proc.returncode == 0, proc.stdout + proc.stderr


# ---- 5. a python3 that never answers ----

@pytest.mark.parametrize("v", ["2", "3"])
def test_a_python3_that_never_answers_is_given_up_in_time(hosts, unpacked, v, tmp_path):
    """Before: fmi2Instantiate waited forever (here: the 120 s timeout of the run)."""
    fake = _fake_python3(tmp_path / "bin", "exec sleep 1000\n")
    t0 = time.monotonic()
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1,
                 {"PATH": f"{fake}:/usr/bin:/bin", "HOME": str(tmp_path),
                  "DABLIB_FMI_PYTHON_TIMEOUT": "0.5"}, timeout=120)
    assert time.monotonic() - t0 < 60
    assert proc.returncode == 14, proc.stdout + proc.stderr
    assert "the python3 on PATH did not answer within 0.5 s (it was stopped); set " \
           "DABLIB_FMI_LIBPYTHON" in proc.stdout


# ---- 9. messages ----

@pytest.mark.parametrize("v", ["2", "3"])
def test_a_variable_that_names_no_libpython_is_named(hosts, unpacked, v, tmp_path):
    """Before: "undefined symbol: _Py_NoneStruct" and no word of the variable."""
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1,
                 {"PATH": "/usr/bin:/bin", "HOME": str(tmp_path),
                  "DABLIB_FMI_LIBPYTHON": "libc.so.6"})
    assert proc.returncode == 14, proc.stdout + proc.stderr
    assert ("'libc.so.6' (named by DABLIB_FMI_LIBPYTHON) is not a libpython (it has no "
            "Py_GetVersion)") in proc.stdout
    assert "undefined symbol" not in proc.stdout


@pytest.mark.parametrize("v", ["2", "3"])
def test_pip_advice_says_the_python3_on_path_is_another_version(hosts, unpacked, v, tmp_path):
    """libpython 3.X by the variable, a python3 of another version first on PATH (here a
    stand-in reporting 3.99 and a venv-like path): every pip advice says that python3's
    packages are not used.  Before: it told to install into that python3."""
    lib = _libpython()
    fake = _fake_python3(tmp_path / "venv" / "bin",
                         f"printf '3.99\\n\\n/x:/x\\n{tmp_path}/venv/lib\\n"
                         f"{tmp_path}/venv/bin/python3\\n'\n")
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1,
                 {"PATH": f"{fake}:/usr/bin:/bin", "HOME": str(tmp_path),
                  "DABLIB_FMI_LIBPYTHON": lib})
    advice = [line for line in proc.stdout.splitlines() if "-m pip install" in line]
    if not advice:
        pytest.skip("this libpython's Python has numpy and numba: no pip advice to check")
    ver = "{}.{}".format(*sys.version_info[:2])
    note = (f"the python3 on PATH ({fake}/python3) is Python 3.99, not the Python {ver} of "
            "DABLIB_FMI_LIBPYTHON: its packages are not used")
    assert all(note in line for line in advice), advice


# ---- issue 19, class 5: misuse never kills the host ----

@pytest.mark.parametrize("v", ["2", "3"])
def test_free_instance_twice_is_harmless(hosts, unpacked, v, tmp_path):
    """Before: FMI 2.0 aborted (double free), FMI 3.0 segfaulted."""
    env = {"PATH": f"{VENV_BIN}:/usr/bin:/bin", "HOME": os.path.expanduser("~"),
           "HOST_FREE_TWICE": "1"}
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1, env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "freed twice" in proc.stdout


@pytest.mark.parametrize("v", ["2", "3"])
@pytest.mark.parametrize("token", ["", "{00000000-0000-0000-0000-000000000000}"])
def test_a_token_that_is_not_the_fmus_is_refused(hosts, unpacked, v, token, tmp_path):
    """fmi2Instantiate's GUID / fmi3InstantiateCoSimulation's instantiationToken must be the
    modelDescription's: otherwise NULL and one log line.  Before: accepted."""
    var = {"2": "FMI2_HOST_GUID", "3": "FMI3_HOST_TOKEN"}[v]
    env = {"PATH": f"{VENV_BIN}:/usr/bin:/bin", "HOME": os.path.expanduser("~"), var: token}
    proc = _host(hosts, v, unpacked[v]["ACT"], "ACT", 1, env)
    assert proc.returncode == 14, proc.stdout + proc.stderr
    what = {"2": "GUID", "3": "instantiationToken"}[v]
    assert f"{what} '{token}' is not this FMU's" in proc.stdout


# ---- the Windows binaries of the build ----

def test_build_carries_windows_binaries_when_mingw_is_there(fmu_files):
    from dablib_fmi.fmi.build import windows_compiler

    if windows_compiler() is None:
        pytest.skip("no x86_64-w64-mingw32-gcc ($CC_WIN64)")
    for v, folder in (("2", "win64"), ("3", "x86_64-windows")):
        with zipfile.ZipFile(fmu_files[v]["ACT"]) as zf:
            shim = zf.read(f"binaries/{folder}/ACT.dll")
            wrapper = zf.read(f"binaries/{folder}/pythonfmu-export.dll")
        assert shim[:2] == wrapper[:2] == b"MZ"
        assert f"fmi{v}Instantiate".encode() in shim
        assert b"dablib" in shim or b"DABLIB_FMI_LIBPYTHON" in shim


def test_build_without_mingw_says_linux_only(tmp_path, monkeypatch, capsys):
    import json

    from dablib_fmi.fmi import build

    monkeypatch.setenv("CC_WIN64", str(tmp_path / "no-such-gcc"))
    monkeypatch.setattr(build, "_SAID_LINUX_ONLY", False)
    fmu = build.build_all(tmp_path / "out", ("ACT",), validate=False)[0]
    with zipfile.ZipFile(fmu) as zf:
        names = zf.namelist()
        info = json.loads(zf.read("resources/dablib_fmi_build.json"))
    assert not [n for n in names if n.startswith("binaries/win64")]
    assert info["platforms"] == ["linux"]
    assert "no mingw-w64 compiler" in info["windows"]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Linux-only FMUs" in err[0]
