r"""The FMUs on Windows, under Wine (issue 18): fmpy in a Windows CPython, a native Windows host.

The Windows CPython 3.11.9 with numpy, numba and fmpy comes from tests/wine.py (installed from
PyPI on first use and cached per machine).  Every FMU run here is compared with the Linux core
computed in this process, bit for bit (the IEEE patterns as int64; the native host prints
``%.17g``, which round-trips).  The folders have a space, a '%' and an 'ä'.

The FMUs are the session builds (tests/conftest.py ``fmu_dist``, ``fmi3_dist``) and must
carry their Windows binaries (``binaries/win64``, ``binaries/x86_64-windows``), which
``dablib-fmi build`` makes with mingw-w64.  ``DABLIB_FMI_TEST_STOCK_WIN64=1`` puts
pythonfmu's own Windows library in their place where they are missing: a development aid for
the fmpy tests only (that library has no libpython discovery; the native host tests skip).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import time
import warnings
import zipfile
from pathlib import Path

import pytest

pytest.importorskip("fmpy")
pytest.importorskip("pythonfmu")
pytest.importorskip("pythonfmu3")

import wine  # noqa: E402
from test_fmi3_portable import _fmi3_script  # noqa: E402
from test_fmu import PARAMS, _bits, _inputs, _outs, _reference  # noqa: E402
from test_fmu_portable import (  # noqa: E402
    _ODD,
    HOST_SCRIPT,
    ROOT,
    _act_reference,
    _core_act_default_F,
    _dgen_reference,
    _floats,
)

pytestmark = [pytest.mark.windows, pytest.mark.integration, pytest.mark.slow]

#: (FMI version, platform folder) of the Windows binaries.
PLATFORM = {2: "win64", 3: "x86_64-windows"}
#: Sets the process's environment from the spec before anything runs: Wine sets LOCALAPPDATA
#: itself, so a cold user cache is asked for from inside.
_PRELUDE = ('import json as _j, os as _o, sys as _s\n'
            '_o.environ.update(_j.load(open(_s.argv[2], encoding="utf-8")).get("env", {}))\n')
T_STOP = 20


@pytest.fixture(scope="module")
def winpy() -> wine.WindowsPython:
    return wine.windows_python()


@pytest.fixture(scope="module")
def fresh_venv(winpy, fmu_dist, tmp_path_factory) -> tuple[wine.WindowsPython, Path]:
    """A fresh Windows venv (virtualenv) in a folder with a space, '%' and 'ä', holding only
    ACT.fmu's requirements.txt and fmpy, offline from the wheel cache; (its python, folder).
    It is this session's own copy of the venv made once per machine by exactly that command
    (``wine.fresh_venv``, keyed by the requirements.txt and the wheels): the same packages,
    nothing run in it before, an empty user cache is still the tests' own."""
    folder = tmp_path_factory.mktemp("colleague") / _ODD / "venv"
    folder.parent.mkdir()
    with zipfile.ZipFile(fmu_dist / "ACT.fmu") as zf:
        req = zf.read("resources/requirements.txt")
    return wine.fresh_venv(folder, req, "fmpy"), folder


def _stock_dll(fmi: int) -> Path:
    """pythonfmu's (pythonfmu3's) own Windows library: the development aid of the module doc."""
    import pythonfmu
    import pythonfmu3

    lib = pythonfmu if fmi == 2 else pythonfmu3
    return Path(lib.__file__).parent / "resources" / "binaries" / PLATFORM[fmi] / \
        "pythonfmu-export.dll"


def windows_fmu(fmu: Path, fmi: int, out: Path) -> tuple[Path, bool]:
    """``fmu`` if it carries its Windows binary, else (development aid only) a copy in ``out``
    with the stock library; (path, whether it is the product's own binary).  Without either:
    a failure where mingw-w64 is installed (the build should have made it), else a skip."""
    ident = fmu.stem
    member = f"binaries/{PLATFORM[fmi]}/{ident}.dll"
    with zipfile.ZipFile(fmu) as zf:
        if member in zf.namelist():
            return fmu, True
    if os.environ.get("DABLIB_FMI_TEST_STOCK_WIN64") != "1":
        if shutil.which(os.environ.get("CC_WIN64", "x86_64-w64-mingw32-gcc")):
            pytest.fail(f"{fmu.name} (FMI {fmi}.0) carries no {member} although mingw-w64 is "
                        "installed", pytrace=False)
        pytest.skip(f"{fmu.name} carries no Windows binary: no x86_64-w64-mingw32-gcc at build "
                    "(Debian: apt-get install gcc-mingw-w64-x86-64)")
    out.mkdir(parents=True, exist_ok=True)
    dest = out / fmu.name
    with zipfile.ZipFile(fmu) as zin, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            zout.writestr(item, zin.read(item))
        zout.write(_stock_dll(fmi), member)
    return dest, False


# ---- the cases: the spec of the host script and the core's reference ----
def _case(name: str, t_stop: int = T_STOP) -> tuple[dict, object]:
    """(host script spec, core reference rows) of ``name`` over ``t_stop`` s of 1 s steps."""
    if name == "DGen":
        return ({"params": {"fault": 13, "mode": 4}, "dt": 1.0, "inputs": [], "steps": t_stop},
                _dgen_reference(t_stop))
    if name == "ACT":
        return ({"params": dict(PARAMS), "dt": 1.0,
                 "inputs": [_inputs(float(i), "Act") for i in range(t_stop)]},
                _act_reference(t_stop))
    params = dict(PARAMS)
    if name == "ExtAct":
        params.update(noise_enabled=True, seed_Pz=12345, seed_X=-7)
    spec = {"params": params, "dt": 1.0, "inputs": [_inputs(float(i), name) for i in range(t_stop)]}
    return spec, _reference(name, params, 1.0, float(t_stop), _outs(name), name != "ProcAct")


def run_host(py: wine.WindowsPython, fmu: Path, fmi: int, spec: dict, work: Path) -> dict:
    """fmpy's FMI 2.0 or 3.0 API on ``fmu`` in the Windows Python ``py`` (the host script of
    test_fmu_portable / test_fmi3_portable); returns its result."""
    work.mkdir(parents=True, exist_ok=True)
    script, spec_file, out = work / "host.py", work / "spec.json", work / "out.json"
    script.write_text(_PRELUDE + (HOST_SCRIPT if fmi == 2 else _fmi3_script()), encoding="utf-8")
    spec_file.write_text(json.dumps(spec), encoding="utf-8")
    proc = py.run([wine.winpath(script), wine.winpath(fmu), wine.winpath(spec_file),
                   wine.winpath(out)], cwd=work)
    res = json.loads(out.read_text(encoding="utf-8"))
    res["stdout"], res["stderr"] = proc.stdout, proc.stderr
    return res


#: The FMUs fmpy runs in the Windows Python, all in one process: FMI 2.0 in this order, then
#: FMI 3.0 in the reverse order.
NAMES = ("ACT", "ExtAct", "ProcAct", "DGen")
#: Runs the host script once per job of the list in argv[1] (script, fmu, spec, out), each in
#: fresh globals, as one Python would load several FMUs in turn; an exception that escapes the
#: script is written as that job's error.  Then prints what the Python is (the first test).
_DRIVER = '''
import json, sys, traceback
for job in json.load(open(sys.argv[1], encoding="utf-8")):
    sys.argv = [job["script"], job["fmu"], job["spec"], job["out"]]
    try:
        exec(compile(open(job["script"], encoding="utf-8").read(), job["script"], "exec"),
             {"__name__": "__main__"})
    except BaseException:
        json.dump({"error": traceback.format_exc()}, open(job["out"], "w", encoding="utf-8"))
import struct, numpy, numba, fmpy
print(sys.platform, struct.calcsize("P"), sys.version, numpy.__version__, numba.__version__,
      fmpy.__version__)
'''


@pytest.fixture(scope="module")
def fmpy_runs(winpy, fmu_dist, fmi3_dist, tmp_path_factory) -> dict:
    """fmpy's FMI 2.0 and 3.0 APIs in the Windows Python: one process runs the host script
    on each FMU of :data:`NAMES`, FMI 2.0 then 3.0, in turn, each its own instance, unpacked
    into a folder with a space, '%' and 'ä'.  {(name, fmi): result or windows_fmu's skip or
    failure}, and {"python": what the process printed last}."""
    work = tmp_path_factory.mktemp("fmpy") / _ODD
    work.mkdir()
    runs, jobs, outs = {}, [], {}
    for fmi in (2, 3):
        script = work / f"host{fmi}.py"
        script.write_text(HOST_SCRIPT if fmi == 2 else _fmi3_script(), encoding="utf-8")
        for name in NAMES if fmi == 2 else NAMES[::-1]:
            src = (fmu_dist if fmi == 2 else fmi3_dist) / f"{name}.fmu"
            try:
                fmu, _ = windows_fmu(src, fmi, work / f"fmi{fmi}")
            except (pytest.skip.Exception, pytest.fail.Exception) as exc:
                runs[name, fmi] = exc  # raised again by that case's test
                continue
            spec, _ = _case(name)
            spec["unzipdir"] = wine.winpath(work / f"{name}{fmi} unpacked ä%")
            spec_file = work / f"{name}{fmi}.json"
            spec_file.write_text(json.dumps(spec), encoding="utf-8")
            outs[name, fmi] = work / f"{name}{fmi}.out.json"
            jobs.append({"script": wine.winpath(script), "fmu": wine.winpath(fmu),
                         "spec": wine.winpath(spec_file), "out": wine.winpath(outs[name, fmi])})
    (work / "jobs.json").write_text(json.dumps(jobs), encoding="utf-8")
    (work / "driver.py").write_text(_DRIVER, encoding="utf-8")
    proc = winpy.run([wine.winpath(work / "driver.py"), wine.winpath(work / "jobs.json")],
                     cwd=work, check=False)
    lines = proc.stdout.strip().splitlines()
    runs["python"] = lines[-1] if lines else f"exit {proc.returncode}: {proc.stderr[-4000:]}"
    for case, out in outs.items():
        res = (json.loads(out.read_text(encoding="utf-8")) if out.is_file()
               else {"error": f"no {out.name}: the process exited {proc.returncode}"})
        res["exit"], res["stdout"], res["stderr"] = proc.returncode, proc.stdout, proc.stderr
        runs[case] = res
    return runs


# ---- the set-up itself ----
def test_windows_python_is_windows(fmpy_runs):
    """The Python under Wine is python.org's 64-bit MSC build with the pinned wheels (what
    the Python of the fmpy runs prints)."""
    plat, bits, version, *rest = fmpy_runs["python"].split(maxsplit=3)
    assert (plat, bits, version) == ("win32", "8", wine.PY_VERSION)
    assert "MSC" in rest[0] and "64 bit (AMD64)" in rest[0]
    assert rest[0].split()[-3:] == ["1.26.4", "0.68.1", "0.3.22"]


# ---- fmpy in a Windows Python ----
@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("name", NAMES)
def test_fmpy_on_windows_equals_the_core(fmpy_runs, name, fmi):
    """fmpy (FMI 2.0 / 3.0 API) in the Windows Python runs the FMU unpacked into a folder with
    a space, '%' and 'ä' (:func:`fmpy_runs`): every output of every step equals the Linux core
    bit for bit."""
    got = fmpy_runs[name, fmi]
    if isinstance(got, BaseException):
        raise got  # windows_fmu's skip or failure for this FMU
    _, ref = _case(name)
    assert "error" not in got, got
    assert got["exit"] == 0, got  # the process of the eight ended normally
    assert not [m for s, m in got["log"] if s > 1], got["log"]
    assert _bits(_floats(got["rows"])) == _bits(ref)
    assert any(m.startswith("_dablib_fmi_") for m in got["modules"])  # the FMU's own copy


# ---- the messages that name the Windows pip command ----
_BLOCK = '''
import sys
class _Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {BLOCKED!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
sys.meta_path.insert(0, _Block())
'''


def test_missing_package_messages_name_this_pythons_pip(winpy, fresh_venv):
    """dablib_fmi_boot's missing-numpy message and the pip command: the base Python's
    ``C:\\py311\\python.exe``; a venv's ``Scripts\\python.exe``, quoted (its path has a space)."""
    code = ("import sys; sys.path.insert(0, sys.argv[1]); import dablib_fmi_boot as b; "
            "print(b._missing_package(ModuleNotFoundError(\"No module named 'numpy'\", "
            "name='numpy'))); print(b.pip_command('numba'))")
    boot_dir = wine.winpath(ROOT / "fmu_src")
    base = winpy.run(["-c", code, boot_dir]).stdout.splitlines()
    assert "install it with `C:\\py311\\python.exe -m pip install numpy`" in base[0], base
    assert base[1] == "C:\\py311\\python.exe -m pip install numba"
    venv, folder = fresh_venv
    got = venv.run(["-c", code, boot_dir]).stdout.splitlines()
    exe = wine.winpath(folder / "Scripts" / "python.exe")
    assert f'install it with `"{exe}" -m pip install numpy`' in got[0], got
    assert got[1] == f'"{exe}" -m pip install numba'


def test_without_numba_on_windows_the_warning_names_python_exe(winpy, fmu_dist, tmp_path):
    """ACT.fmu in the Windows Python with numba blocked: one warning naming
    ``C:\\py311\\python.exe -m pip install numba``; the same bits, interpreted."""
    fmu, _ = windows_fmu(fmu_dist / "ACT.fmu", 2, tmp_path / "fmu")
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(_BLOCK.format(BLOCKED={"numba", "llvmlite"}))
    spec, ref = _case("ACT", 1)
    work = tmp_path / "run"
    work.mkdir()
    script, spec_file, out = work / "host.py", work / "spec.json", work / "out.json"
    script.write_text(HOST_SCRIPT, encoding="utf-8")
    spec_file.write_text(json.dumps(spec), encoding="utf-8")
    winpy.run([wine.winpath(script), wine.winpath(fmu), wine.winpath(spec_file),
               wine.winpath(out)], env={"PYTHONPATH": wine.winpath(block)})
    got = json.loads(out.read_text(encoding="utf-8"))
    assert "error" not in got, got
    assert _bits(_floats(got["rows"])) == _bits(ref)
    warnings = [m for s, m in got["log"] if s == 1]
    assert len(warnings) == 1, got["log"]
    assert "numba is not available (ModuleNotFoundError: No module named 'numba')" in warnings[0]
    assert "install it with `C:\\py311\\python.exe -m pip install numba`" in warnings[0]


# ---- the user cache on Windows ----
def test_concurrent_first_uses_on_windows_copy_once(winpy, fmu_dist, tmp_path):
    """Four Windows processes make the first use of one FMU at the same instant (a barrier:
    each waits until all four have started): the msvcrt.locking lock lets one copy the model
    into %LOCALAPPDATA%\\dablib-fmi\\models, the others find it complete; every one gets the
    same folder, whose digest is the FMU's."""
    with zipfile.ZipFile(fmu_dist / "DGen.fmu") as zf:
        zf.extractall(tmp_path / "fmu")
    res = tmp_path / "fmu" / "resources"
    digest = json.loads((res / "dablib_fmi_build.json").read_text())["digest"]
    local = tmp_path / "Local ä%"
    # a barrier: each process, once started, says so in `ready` and waits for all four
    ready = tmp_path / "ready"
    ready.mkdir()
    code = ("import os, sys, time\nos.environ['LOCALAPPDATA'] = sys.argv[4]\n"
            "sys.path.insert(0, sys.argv[1])\nimport dablib_fmi_boot as b\n"
            "open(os.path.join(sys.argv[3], str(os.getpid())), 'w').close()\n"
            "end = time.time() + 240\n"
            "while len(os.listdir(sys.argv[3])) < 4:\n"
            "    if time.time() > end:\n"
            "        sys.exit('the four processes did not all start within 240 s')\n"
            "    time.sleep(0.001)\n"
            f"print(b._materialize(sys.argv[2], {digest!r}))\n")
    wine.server()
    procs = [subprocess.Popen(["wine", wine.PYTHON, "-c", code, wine.winpath(res),
                               wine.winpath(res / f"_dablib_fmi_{digest}"), wine.winpath(ready),
                               wine.winpath(local)], env=wine.wine_env(),
                              stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, encoding="utf-8")
             for _ in range(4)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0] * 4, outs
    models = local / "dablib-fmi" / "models"
    target = models / digest / f"_dablib_fmi_{digest}"
    assert {o.strip() for o, _ in outs} == {wine.winpath(target)}, outs
    assert sorted(p.name for p in models.iterdir()) == [digest, f"{digest}.lock"]
    assert (models / digest / "COMPLETE").read_text().strip() == digest
    from test_fmu_portable import _digest

    assert _digest(target) == digest


# ---- what a colleague on Windows does ----
def test_a_windows_colleague_runs_the_fmus(fresh_venv, fmu_dist, fmi3_dist, tmp_path):
    """ACT.fmu (FMI 2.0 and 3.0) copied into a folder with a space, '%' and 'ä', run by fmpy
    from a fresh Windows venv holding only the FMU's requirements.txt and fmpy, with an empty
    user cache: the Linux core's bits, cold (the first run compiles the kernels) and warm.
    Prints the times under Wine (docs/fmu.md).  The FMI 2.0 and 3.0 FMUs carry one bundle:
    one model copy and one kernel cache."""
    venv, _ = fresh_venv
    folder = tmp_path / _ODD
    folder.mkdir()
    probe = venv.run(["-c", "import dablib_fmi"], cwd=folder, check=False)
    assert "No module named 'dablib_fmi'" in probe.stderr  # no install, no checkout
    local = folder / "home ä" / "AppData" / "Local"  # an empty user cache: the first run is cold
    spec, ref = _case("ACT")
    for fmi, dist, runs in ((2, fmu_dist, ("cold", "warm")), (3, fmi3_dist, ("warm",))):
        fmu, _ = windows_fmu(dist / "ACT.fmu", fmi, tmp_path / f"win{fmi}")
        shutil.copy(fmu, folder / f"ACT{fmi}.fmu")
        for k, cache in enumerate(runs):
            spec = dict(spec, env={"LOCALAPPDATA": wine.winpath(local)},
                        unzipdir=wine.winpath(folder / f"ACT{fmi} unpacked ä% {k}"))
            t0 = time.perf_counter()
            got = run_host(venv, folder / f"ACT{fmi}.fmu", fmi, spec, folder / f"run{fmi} {k}")
            wall = time.perf_counter() - t0
            assert "error" not in got, got
            assert _bits(_floats(got["rows"])) == _bits(ref), fmi
            t = got["times"]
            print(f"under Wine, FMI {fmi}.0 ACT, {cache} user cache: instantiate "
                  f"{t['instantiate']:.2f} s, initialise {t['initialise']:.2f} s, first step "
                  f"{t['first_step']:.2f} s, whole process {wall:.1f} s")
    copies = list((local / "dablib-fmi" / "models").glob("*/_dablib_fmi_*"))
    assert len(copies) == 1  # the model copy went to %LOCALAPPDATA%\\dablib-fmi\\models
    assert list((local / "dablib-fmi" / "numba").glob("*/kernel.*.py311.nbi"))


# ---- a native Windows host ----
@pytest.fixture(scope="module")
def win_hosts(tmp_path_factory) -> dict[int, Path]:
    """tests/data/fmi2_host.c and fmi3_host.c cross-compiled with mingw-w64."""
    cc = shutil.which(os.environ.get("CC_WIN64", "x86_64-w64-mingw32-gcc"))
    if cc is None:
        pytest.skip("no x86_64-w64-mingw32-gcc (Debian: apt-get install gcc-mingw-w64-x86-64)")
    out = tmp_path_factory.mktemp("winhost")
    hosts = {fmi: out / f"fmi{fmi}_host.exe" for fmi in (2, 3)}
    procs = [subprocess.Popen([cc, "-O1", "-static", "-o", str(exe),
                               str(ROOT / "tests" / "data" / f"fmi{fmi}_host.c"), "-lshell32"])
             for fmi, exe in hosts.items()]  # the two compiles at once
    for proc in procs:
        assert proc.wait(timeout=300) == 0, proc.args
    return hosts


def _native(host: Path, folder: Path, n: int, vr_out: int, **env: str):
    """The C host under Wine.  Once in a full CI run (1 of its 4 cases, 1548 tests on 2 busy
    cores; 44 of 44 passed alone and beside a busy core) wine exited 1 with no output at all
    (the host writes unbuffered since): such a silent start is run once more, with a warning
    in the test summary; a run that printed anything counts as it is."""
    var = "FMI2_HOST_LOGGING" if host.stem.startswith("fmi2") else "FMI3_HOST_LOGGING"

    def run() -> subprocess.CompletedProcess:
        wine.server()
        return subprocess.run(["wine", str(host), wine.winpath(folder), "ACT", str(n),
                               str(vr_out)], stdin=subprocess.DEVNULL, capture_output=True,
                              text=True, encoding="utf-8", errors="replace", timeout=900,
                              env=wine.wine_env(**{var: "1"}, **env))

    proc = run()
    if proc.returncode != 0 and not proc.stdout and not proc.stderr:
        warnings.warn(f"wine {host.name} exited {proc.returncode} with no output; run again",
                      stacklevel=2)
        proc = run()
    return proc


def _values(out: str) -> list[float]:
    return [float(x.split()[1]) for x in out.splitlines()
            if x[:1].isdigit() and len(x.split()) == 2]


def _native_case(fmu_dist, fmi3_dist, tmp_path, fmi):
    from fmpy import read_model_description

    fmu, own = windows_fmu((fmu_dist if fmi == 2 else fmi3_dist) / "ACT.fmu", fmi,
                           tmp_path / "fmu")
    if not own:
        pytest.skip("pythonfmu's stock Windows library finds no libpython by itself")
    folder = tmp_path / _ODD / "ACT native ä%"
    folder.mkdir(parents=True)
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    vr = {v.name: v.valueReference for v in read_model_description(str(fmu)).modelVariables}
    return fmu, folder, vr["F"]


@pytest.mark.parametrize("fmi", [2, 3])
@pytest.mark.parametrize("how", ["PATH", "DABLIB_FMI_LIBPYTHON"])
def test_native_windows_host_finds_python(winpy, win_hosts, fmu_dist, fmi3_dist, tmp_path,
                                          fmi, how):
    """The C host (no Python of its own) under Wine runs ACT.fmu from a folder with a space,
    '%' and 'ä', finding the Windows Python through PATH (python.exe) or through
    DABLIB_FMI_LIBPYTHON (python311.dll): F equals the Linux core's, to the last bit."""
    fmu, folder, vr_f = _native_case(fmu_dist, fmi3_dist, tmp_path, fmi)
    env = ({"WINEPATH": "C:\\py311"} if how == "PATH"
           else {"DABLIB_FMI_LIBPYTHON": "C:\\py311\\python311.dll"})
    proc = _native(win_hosts[fmi], folder, 3, vr_f, **env)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert [repr(v) for v in _values(proc.stdout)] == [
        repr(v) for v in _core_act_default_F(fmu, 3)]


@pytest.mark.parametrize("fmi", [2, 3])
def test_native_windows_host_without_python_is_one_clear_error(winpy, win_hosts, fmu_dist,
                                                               fmi3_dist, tmp_path, fmi):
    """No Python on PATH, no variable, none registered: no instance, one logged error that
    names DABLIB_FMI_LIBPYTHON; the host exits normally (14), no crash."""
    fmu, folder, vr_f = _native_case(fmu_dist, fmi3_dist, tmp_path, fmi)
    proc = _native(win_hosts[fmi], folder, 2, vr_f)
    assert proc.returncode == 14, proc.stdout + proc.stderr
    logs = [x for x in proc.stdout.splitlines() if x.startswith("log ")]
    assert len(logs) == 1 and "DABLIB_FMI_LIBPYTHON" in logs[0], proc.stdout


@pytest.mark.parametrize("fmi", [2, 3])
def test_native_windows_host_without_numpy_names_python_exe(winpy, win_hosts, fmu_dist,
                                                            fmi3_dist, tmp_path, fmi):
    """The Windows Python on PATH with numpy blocked: one error line naming
    ``C:\\py311\\python.exe -m pip install numpy``, no traceback."""
    fmu, folder, vr_f = _native_case(fmu_dist, fmi3_dist, tmp_path, fmi)
    block = tmp_path / "block"
    block.mkdir()
    (block / "sitecustomize.py").write_text(_BLOCK.format(BLOCKED={"numpy"}))
    proc = _native(win_hosts[fmi], folder, 2, vr_f, WINEPATH="C:\\py311",
                   PYTHONPATH=wine.winpath(block))
    text = proc.stdout + proc.stderr
    assert proc.returncode == 13, text  # 10 + Error, at the first call
    lines = [x for x in text.splitlines() if "numpy" in x]
    assert lines and all("C:\\py311\\python.exe -m pip install numpy" in x for x in lines), text
    assert "Traceback" not in text
