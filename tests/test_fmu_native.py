"""The FMUs' native shim (fmu_src/dablib_fmi_shim.c) in real processes: issue 11, items 2, 3, 5.

* libpython is found with no path of the build machine: from DABLIB_FMI_LIBPYTHON, or from
  the ``python3`` on PATH with PYTHONHOME set to match; a clear error otherwise (a native C
  host, tests/data/fmi2_host.c, under ``env -i``);
* any unpack folder works ('%', spaces, UTF-8 letters, paths longer than 255 bytes), in FMPy
  and in the native host;
* FMI 2.0 error semantics: a refused fmi2DoStep changes nothing, an instance in error says so
  on every call until fmi2Reset, fmi2DoStep after fmi2Terminate is refused.

The reference for each run is the same FMU unpacked to a plain folder, or a fresh instance:
what is checked is that the path, the host or the refused call changes nothing, bit for bit.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

fmpy = pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")

from conftest import native_host  # noqa: E402
from fmpy import read_model_description  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SITE = Path(fmpy.__file__).resolve().parents[1]  # the site-packages with numpy, numba, fmpy
PYTHONPATH = f"{ROOT}:{SITE}"
# folder names that broke hosts before (issue 11): '%' and a UTF-8 letter segfaulted
UNPACK_DIRS = ["sp ace", "pct%20dir", "pct%dir", "Messungen_ä",
               "L" * 200 + "/" + "M" * 120]


@pytest.fixture(scope="module")
def act(tmp_path_factory) -> Path:
    """ACT.fmu built from this work tree."""
    from dablib_fmi.fmi.build import build_all

    return build_all(tmp_path_factory.mktemp("dist"), ("ACT",))[0]


@pytest.fixture(scope="module")
def host(tmp_path_factory) -> Path:
    return native_host(tmp_path_factory.mktemp("host"))


@pytest.fixture(scope="module")
def vr(act) -> dict[str, int]:
    return {v.name: v.valueReference for v in read_model_description(str(act)).modelVariables}


def _unpack(fmu: Path, folder: Path) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    return folder


@pytest.fixture(scope="module")
def plain(act, tmp_path_factory) -> Path:
    return _unpack(act, tmp_path_factory.mktemp("plain") / "act")


def _run(host: Path, folder: Path, vr_out: int, *, env: dict, steps: str | None = None,
         n: int = 2, extra: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    # the real HOME: the numba cache of the kernel is in ~/.cache (or NUMBA_CACHE_DIR)
    env = {"HOME": os.path.expanduser("~"), "FMI2_HOST_LOGGING": "1", **env}
    if os.environ.get("NUMBA_CACHE_DIR"):
        env["NUMBA_CACHE_DIR"] = os.environ["NUMBA_CACHE_DIR"]
    if steps is not None:
        env["FMI2_HOST_STEPS"] = steps
    return subprocess.run(["env", "-i", *[f"{k}={v}" for k, v in env.items()], str(host),
                           str(folder), "ACT", str(n), str(vr_out), *extra],
                          capture_output=True, text=True, timeout=300)


def _values(out: str) -> list[str]:
    return [line for line in out.splitlines() if not line.startswith("log ")]


def _libpython() -> str:
    lib = Path(sysconfig.get_config_var("LIBDIR") or "") / (
        sysconfig.get_config_var("INSTSONAME") or "")
    if not lib.is_file():
        pytest.skip("this Python has no shared libpython")
    return str(lib)


@pytest.fixture(scope="module")
def reference(host, plain, vr) -> list[str]:
    """F after 1 s and 2 s from the native host with this test's own Python."""
    proc = _run(host, plain, vr["F"], env={"PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin",
                                           "PYTHONPATH": PYTHONPATH})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    values = _values(proc.stdout)
    assert len(values) == 2
    return values


# ---- item 2: libpython ----
def test_shim_binary_holds_no_path_of_the_build_machine(act):
    with zipfile.ZipFile(act) as zf:
        data = zf.read("binaries/linux64/ACT.so")
    strings = {s.decode() for s in re.findall(rb"[\x20-\x7e]{4,}", data)}
    paths = sorted(s for s in strings if "/" in s and not s.startswith(("%", " ")))
    allowed = {"/dev/null", "/proc/self/fd/%d", "/libpythonfmu-export.so"}
    assert [p for p in paths if p.startswith("/") and p not in allowed] == []
    for needle in (str(ROOT), sys.base_prefix, sys.prefix, _libpython(), "/root", "/home"):
        assert needle.encode() not in data
    from dablib_fmi.fmi.build import windows_compiler

    windows = ["binaries/win64/ACT.dll", "binaries/win64/pythonfmu-export.dll"]
    with zipfile.ZipFile(act) as zf:  # Windows binaries only from the mingw-w64 build (issue 18)
        assert sorted(n for n in zf.namelist() if n.startswith("binaries/")) == [
            "binaries/linux64/ACT.so", "binaries/linux64/libpythonfmu-export.so",
            *(windows if windows_compiler() else [])]
        dll = zf.read(windows[0]) if windows_compiler() else b""
    for needle in (str(ROOT), sys.base_prefix, sys.prefix, _libpython(), "/root", "/home"):
        assert needle.encode() not in dll


def test_libpython_from_the_variable_with_another_python3_first_on_path(host, plain, vr,
                                                                         reference):
    """DABLIB_FMI_LIBPYTHON, /usr/bin first on PATH: PYTHONHOME follows the library."""
    proc = _run(host, plain, vr["F"], env={"PATH": "/usr/bin:/bin", "PYTHONPATH": PYTHONPATH,
                                           "DABLIB_FMI_LIBPYTHON": _libpython()})
    assert proc.returncode == 0, proc.stdout
    assert f"(DABLIB_FMI_LIBPYTHON), PYTHONHOME={sys.base_prefix}" in proc.stdout
    assert _values(proc.stdout) == reference


def test_libpython_from_the_python3_on_path_of_a_venv(host, plain, vr, reference):
    """No variable, no PYTHONPATH: the venv's python3 first on PATH supplies all."""
    if sys.prefix == sys.base_prefix:
        pytest.skip("the tests do not run in a venv")
    proc = _run(host, plain, vr["F"], env={"PATH": f"{Path(sys.executable).parent}:/usr/bin"})
    assert proc.returncode == 0, proc.stdout
    assert "the python3 on PATH), PYTHONHOME=" in proc.stdout
    assert _values(proc.stdout) == reference


def test_libpython_from_the_system_python3_on_path(host, plain, vr, reference):
    """env -i PATH=/usr/bin:/bin: Debian's python3 and its libpython, home /usr."""
    sys_py = Path("/usr/bin/python3")
    if not sys_py.exists():
        pytest.skip("no /usr/bin/python3")
    ver = subprocess.run([str(sys_py), "-c", "import sys; print(sys.version_info[:2])"],
                         capture_output=True, text=True).stdout.strip()
    if ver != str(sys.version_info[:2]):
        pytest.skip(f"/usr/bin/python3 is {ver}: this venv's numpy does not fit it")
    proc = _run(host, plain, vr["F"], env={"PATH": "/usr/bin:/bin", "PYTHONPATH": PYTHONPATH})
    if "has no shared libpython" in proc.stdout:
        pytest.skip("/usr/bin/python3 has no shared libpython (apt-get install libpython3-dev)")
    assert proc.returncode == 0, proc.stdout
    assert "(of /usr/bin/python3, the python3 on PATH), PYTHONHOME=/usr:/usr" in proc.stdout
    assert _values(proc.stdout) == reference
    # item 4: without the packages, one line naming the package and the pip command
    proc = _run(host, plain, vr["F"], env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(ROOT)})
    assert proc.returncode == 13, proc.stdout  # fmi2Error: the FMU's loader reports it
    logs = [line for line in proc.stdout.splitlines() if "status=3" in line]
    assert len(logs) == 1, proc.stdout
    assert "the Python package numpy is missing" in logs[0]
    assert "`/usr/bin/python3 -m pip install numpy`" in logs[0]
    assert "Traceback" not in proc.stdout + proc.stderr


@pytest.mark.parametrize("env,message", [
    ({"PATH": "/nonexistent"}, "no python3 on PATH"),
    ({"PATH": "/usr/bin:/bin", "DABLIB_FMI_LIBPYTHON": "/nonexistent/libpython3.so"},
     "cannot load libpython '/nonexistent/libpython3.so' named by DABLIB_FMI_LIBPYTHON"),
])
def test_no_python_is_a_logged_error_naming_the_variable(host, plain, vr, env, message):
    proc = _run(host, plain, vr["F"], env=env)
    assert proc.returncode == 14, proc.stdout + proc.stderr  # fmi2Instantiate gave NULL
    assert message in proc.stdout
    assert "DABLIB_FMI_LIBPYTHON" in proc.stdout


# ---- item 3: unpack folders ----
@pytest.mark.parametrize("name", UNPACK_DIRS, ids=["space", "pct20", "pct", "utf8", "long"])
def test_native_host_runs_from_any_folder(host, act, vr, reference, tmp_path, name):
    folder = _unpack(act, tmp_path / name)
    if name.startswith("L"):
        assert len(str(folder / "resources").encode()) > 330
    proc = _run(host, folder, vr["F"], env={"PATH": f"{Path(sys.executable).parent}:/usr/bin",
                                            "PYTHONPATH": PYTHONPATH})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert _values(proc.stdout) == reference


_FMPY_PATHS = """
import sys
from fmpy import extract, simulate_fmu
for d in sys.argv[2:]:
    r = simulate_fmu(extract(sys.argv[1], unzipdir=d), stop_time=2.0, output_interval=1.0)
    print(repr(float(r["F"][-1])))
"""


def test_fmpy_runs_from_any_folder(act, tmp_path):
    """FMPy builds the resource URI with pathlib (percent-encoded): each folder runs alike."""
    dirs = [str(tmp_path / "plain")] + [str(tmp_path / d) for d in UNPACK_DIRS]
    for d in dirs:
        Path(d).mkdir(parents=True)
    proc = subprocess.run([sys.executable, "-c", _FMPY_PATHS, str(act), *dirs],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr[-3000:]
    values = proc.stdout.split()
    assert len(values) == len(dirs) and len(set(values)) == 1, proc.stdout


# ---- item 5: error semantics ----
def _script(proc: subprocess.CompletedProcess) -> list[tuple[str, int, str]]:
    rows = []
    for line in _values(proc.stdout):
        action, _, rest = line.partition(" -> ")
        parts = rest.split()
        rows.append((action, int(parts[0]), parts[1] if len(parts) > 1 else ""))
    return rows


def test_refused_steps_change_nothing_and_terminate_ends_stepping(host, plain, vr, reference):
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin", "PYTHONPATH": PYTHONPATH}
    proc = _run(host, plain, vr["F"], env=env, steps="1,0.001,1e20,-1,nan,1,T,1,R,1")
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = _script(proc)
    assert [(a, st) for a, st, _ in rows] == [
        ("init", 0), ("1", 0), ("0.001", 3), ("1e20", 3), ("-1", 3), ("nan", 3), ("1", 0),
        ("T", 0), ("1", 3), ("R", 0), ("1", 0)]
    first, second = (line.split()[1] for line in reference)
    assert rows[1][2] == first and rows[6][2] == second  # the refused steps changed nothing
    assert rows[10][2] == first  # after fmi2Reset the run starts again
    out = proc.stdout
    assert "0.001 s is not an integer multiple of step_size = 0.0025 s" in out
    assert "communication step size = 1e+20 s is too long" in out
    assert "fmi2DoStep after fmi2Terminate" in out
    for dump in ("TypingError", "Traceback", "numba"):
        assert dump not in out + proc.stderr


def test_instance_in_error_says_so_until_reset(host, plain, vr, reference):
    env = {"PATH": f"{Path(sys.executable).parent}:/usr/bin", "PYTHONPATH": PYTHONPATH}
    proc = _run(host, plain, vr["F"], env=env, steps="1,1,R,1",
                extra=(str(vr["fault_direction"]), "0"))  # inside min/max, refused at init
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = _script(proc)
    assert [(a, st) for a, st, _ in rows] == [("init", 3), ("1", 3), ("1", 3), ("R", 0),
                                              ("1", 0)]
    first = "ACT: invalid parameters: fault_direction must be +1 or -1, got 0"
    since = f"in error since t = 0 s: {first}; call fmi2Reset"
    logs = [line for line in proc.stdout.splitlines() if line.startswith("log ")]
    assert sum(since in line for line in logs) == 4  # doStep and getReal, twice each
    assert rows[4][2] == reference[0].split()[1]


def test_plant_fmu_refused_step_changes_nothing(tmp_path):
    """The Example IV plant FMUs follow the same rule (FMPy as the host)."""
    from fmpy.fmi2 import FMU2Slave

    from dablib_fmi.fmi.build import build_all

    path = build_all(tmp_path, ("Tank",))[0]
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = fmpy.extract(str(path))
    levels = []
    for refuse in (False, True):
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="Tank",
                        instanceName=f"tank{refuse}")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.setReal([vr["Fv"]], [20.0])
        if refuse:
            with pytest.raises(fmpy.fmi1.FMICallException):
                fmu.doStep(0.0, 0.001)
        fmu.doStep(0.0, 1.0)
        levels.append(fmu.getReal([vr["h"]])[0])
        fmu.terminate()
        fmu.freeInstance()
        fmu.freeLibrary()
    assert levels[0] == levels[1] and levels[0] != 0.9  # it moved from h0, the same way


_SESSION_THEN_FMPY = r"""
import gc, sys
import fmpy
from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from dablib_fmi.fmi.host import FmuSession

act, tank = sys.argv[1:3]
with FmuSession(act) as s:
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    s.fmu.exitInitializationMode()
    s.fmu.doStep(0.0, 1.0)
del s
gc.collect()  # the session's callbacks (its ctypes logger) are gone
md = read_model_description(tank)
vr = {v.name: v.valueReference for v in md.modelVariables}
unzip = fmpy.extract(tank)
for k in range(2):
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier="Tank",
                    instanceName=f"tank{k}")
    fmu.instantiate()  # fmpy's default callbacks: its native logger proxy
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["Fv"]], [20.0])
    try:
        fmu.doStep(0.0, 0.001)  # refused: the FMU logs an error through the host's logger
    except FMICallException:
        pass
    else:
        sys.exit("the 0.001 s step was not refused")
    fmu.doStep(0.0, 1.0)
    fmu.terminate()
    fmu.freeInstance()
    fmu.freeLibrary()
print("survived")
"""


def test_fmpy_default_logger_survives_an_ended_fmu_session(act, tmp_path):
    """A host crash (segfault in fmi2DoStep): fmpy's native logger proxy keeps one pointer per
    process to the Python logger it wraps; FmuSession once registered its own there, so after
    the session any FMU run with fmpy's default callbacks logged through a freed ctypes
    closure.  Fresh process: an ended session, then Tank.fmu twice with freeLibrary between."""
    from dablib_fmi.fmi.build import build_all

    tank = build_all(tmp_path, ("Tank",))[0]
    proc = subprocess.run([sys.executable, "-c", _SESSION_THEN_FMPY, str(act), str(tank)],
                          capture_output=True, text=True, timeout=600,
                          env={**os.environ, "PYTHONPATH": PYTHONPATH})
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "survived" in proc.stdout
    # fmpy's default logger (printLogMessage) printed the refusal, once per instance
    assert proc.stdout.count("is not an integer multiple of step_size") == 2, proc.stdout
