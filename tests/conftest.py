"""Shared fixtures and helpers of the test suite.

* ``DATA``: the data directory ../shared/data beside the repository (never copied; env
  ``DABLIB_SHARED_DATA`` overrides).
* :func:`require`: import an optional package, skipping (with its name) only when it is not
  installed.  An installed package that fails to import fails the test.
* ``fmu_dist``: every FMU and Example4.ssp, built once per session by ``build_fmu.py`` (in a
  subprocess, as a user would) into a temporary folder.  A build failure fails every test that
  needs it (``fmi3_dist``: the FMI 3.0 FMUs, likewise).  ``DABLIB_FMI_FMU_DIR`` points at a
  session temporary folder for the whole session, so no test ever builds into the user's
  ``~/.cache``.
* Markers (declared in pyproject.toml, ``--strict-markers``): ``fmu`` is added here to every
  test that uses ``fmu_dist``; ``workbench`` and ``slow`` are set in the test files.
* A test run started with SIGINT ignored (a shell's background job, ``nohup``) still starts its
  processes with SIGINT as a terminal gives it (:func:`pytest_configure`): the Ctrl-C tests
  send them real SIGINTs.
* :func:`require_mount_namespace`: the tmpfs tests' private mount namespace (root or not).
* :func:`native_host`: the C test host tests/data/fmi2_host.c, compiled (skip without ``cc``).
* Spec helpers: :func:`spec` (a number as the spec prints it), :data:`STROKE`, the Example V
  grid :data:`EXV_K`, :data:`EXV_T`, :data:`EXV_FS` and :func:`pulse` (PI-spec §6.1).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import importlib
import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path
from types import ModuleType

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[1]
DATA = Path(os.environ.get("DABLIB_SHARED_DATA", REPO.parent / "shared" / "data"))

# ---- optional dependencies ------------------------------------------------------------------
#: system libraries that optional packages load on import (top-level module -> soname)
NATIVE = {"ecospy": "libtbb.so.12"}
#: Debian packages that provide them (for the skip message)
_APT = {"libtbb.so.12": "libtbb12"}
#: modules whose distribution has another name
_DIST = {"distributed": "dask", "xdist": "pytest-xdist", "yaml": "pyyaml"}
_SONAME = re.compile(r"(lib[\w+.-]*?\.so(?:\.\d+)*): cannot open shared object file")


def installed(module: str) -> bool:
    """True if ``module`` is installed (found on the path), whether or not it imports."""
    if module in sys.modules:
        return sys.modules[module] is not None
    try:
        return importlib.util.find_spec(module) is not None
    except (ImportError, ValueError):  # a parent package missing
        return False


@functools.cache
def loadable(soname: str) -> bool:
    """True if the system library ``soname`` (e.g. ``"libtbb.so.12"``) can be loaded."""
    try:
        ctypes.CDLL(soname)
    except OSError:
        return False
    return True


@functools.cache
def _extras_of(module: str) -> tuple[str, ...]:
    """The extras of pyproject.toml (as installed) that bring ``module``, e.g. ("test",)."""
    from importlib.metadata import PackageNotFoundError, metadata

    from packaging.requirements import Requirement  # a dependency of pytest

    try:
        reqs = metadata("dablib-fmi").get_all("Requires-Dist") or []
    except PackageNotFoundError:
        return ()
    top = module.split(".")[0]
    dist = _DIST.get(top, top).replace("_", "-").lower()
    found = []
    for text in reqs:
        req = Requirement(text)
        extra = re.search(r"extra == \"([\w-]+)\"", str(req.marker or ""))
        if extra and req.name.replace("_", "-").lower() == dist:
            found.append(extra.group(1))
    return tuple(found)


def missing(module: str, native: str | None = None) -> str | None:
    """Why the optional dependency ``module`` cannot be used here, naming what is missing (the
    package, or the system library ``native`` it loads; :data:`NATIVE` lists the known ones),
    or None when it is there.  Imports nothing."""
    if not installed(module):
        extras = _extras_of(module)
        hint = f" (extra {', '.join(extras)})" if extras else ""
        return f"optional package {module!r} is not installed{hint}"
    lib = native or NATIVE.get(module.split(".")[0])
    if lib is not None and not loadable(lib):
        apt = f" (Debian: apt-get install {_APT[lib]})" if lib in _APT else ""
        return f"{module!r} needs the system library {lib}, which is not installed{apt}"
    return None


def require(module: str, *, native: str | None = None) -> ModuleType:
    """Import the optional dependency ``module`` or skip, naming what is missing.

    Works at module level (the whole module skips), in fixtures and in tests.  Skips only when
    the package is not installed or a system library it loads is not on the system
    (``native``, :data:`NATIVE`, or an import that fails with "lib….so: cannot open shared
    object file").  Any other exception on import propagates: a broken install fails.
    """
    why = missing(module, native)
    if why is not None:
        pytest.skip(why, allow_module_level=True)
    try:
        return importlib.import_module(module)
    except (ImportError, OSError) as exc:
        lib = _SONAME.search(str(exc))
        if lib is None or loadable(lib.group(1)):
            raise
        pytest.skip(f"{module!r} needs the system library {lib.group(1)}, which is not "
                    "installed", allow_module_level=True)


def require_tool(name: str, what: str = "") -> str:
    """The path of the program ``name`` on PATH (``what`` it is for the message), or skip
    naming it."""
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{what + ': ' if what else ''}the program {name!r} is not on PATH",
                    allow_module_level=True)
    return path


@functools.cache
def _mount_namespace() -> tuple[list[str] | None, str]:
    """The unshare(1) command that gives a private mount namespace here, or None and why."""
    unshare = shutil.which("unshare")
    if unshare is None:
        return None, "the program 'unshare' is not on PATH"
    why = ""
    # root: a mount namespace; another user: one inside a user namespace (mapped to root there)
    for cmd in ([unshare, "-m"], [unshare, "-r", "-m"]):
        r = subprocess.run([*cmd, "true"], capture_output=True, text=True, timeout=60)
        if r.returncode == 0:
            return cmd, ""
        why = why or r.stderr.strip()
    return None, f"no private mount namespace here (unshare -m, unshare -r -m): {why}"


def require_mount_namespace() -> list[str]:
    """The command prefix of a private mount namespace (tmpfs tests), or skip naming why: as
    root ``unshare -m``, as another user ``unshare -r -m`` where user namespaces are allowed
    (there a tmpfs cannot be remounted read-only, but a bind mount of it can).  Seen: as a
    user, the five tmpfs tests failed with "unshare failed: Operation not permitted"."""
    cmd, why = _mount_namespace()
    if cmd is None:
        pytest.skip(why)
    return cmd


def require_cc() -> str:
    """The C compiler of the FMU build and the test hosts (``$CC``, default ``cc``), or skip."""
    return require_tool(os.environ.get("CC", "cc"), "no C compiler")


def pytest_configure(config) -> None:
    """A run started as a shell's background job (or under ``nohup``) inherits SIGINT ignored,
    and every process a test starts would inherit that too: Python then installs no
    KeyboardInterrupt handler and the Ctrl-C tests' SIGINTs are lost (they saw exit 0).  With a
    handler here, exec resets SIGINT to its default in those processes, as a terminal's
    foreground job has it (tests/test_cli.py runs the suite's check with SIGINT ignored)."""
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def pytest_runtest_setup(item) -> None:
    """``@pytest.mark.requires("pyarrow", ...)``: skip, naming what is missing, unless every
    optional dependency named is there (:func:`missing`)."""
    for mark in item.iter_markers("requires"):
        for module in mark.args:
            why = missing(module)
            if why is not None:
                pytest.skip(why)


@pytest.fixture()
def pyarrow() -> ModuleType:
    """pyarrow (workbench extra) for tests that write or read Parquet; skips if not installed."""
    return require("pyarrow")


# ---- spec helpers -----------------------------------------------------------------------------
#: rod stroke [m]: X' = 1 is 38.1 mm ('Scalling factor 1=0.0381m', core-actuator.md)
STROKE = 0.0381

#: Example V / PI-spec §6.1 grid: k = 0..1000, t = k * 0.1 s
EXV_K = np.arange(1001)
EXV_T = EXV_K * 0.1
#: PI-spec §6.1 fault strength (FGen From 25, To 75, max 1, development 25 s)
EXV_FS = np.select([EXV_K <= 250, EXV_K < 500, EXV_K < 750], [0.0, (EXV_K - 250) / 250, 1.0], 0.0)


def spec(text: str, units: float = 1.0):
    """pytest.approx for a number printed in the spec: +-``units`` in its last printed digit."""
    t = text.replace("\u2212", "-").replace(" ", "")
    mant, _, exp = t.lower().partition("e")
    decimals = len(mant.split(".")[1]) if "." in mant else 0
    return pytest.approx(float(t), abs=units * 10.0 ** ((int(exp) if exp else 0) - decimals))


def pulse(a: float, b: float) -> np.ndarray:
    """FGen abrupt pulse From a To b on the Example V grid: 1 iff 10a < k < 10b (PI-spec §6.1)."""
    return ((10 * a < EXV_K) & (EXV_K < 10 * b)).astype(float)


# ---- native FMI host ------------------------------------------------------------------------
def native_host(folder: Path, source: str = "fmi2_host.c") -> Path:
    """``folder/<stem>``: the C host tests/data/``source`` (fmi2_host.c or fmi3_host.c) compiled
    with ``$CC`` (default ``cc``), a host that runs an unpacked FMU without any Python of its own.
    Skips the calling test when there is no C compiler."""
    cc = require_cc()
    exe = folder / Path(source).stem
    subprocess.run([cc, "-O1", "-o", str(exe), str(REPO / "tests" / "data" / source), "-ldl"],
                   check=True)
    return exe


# ---- terminal stand-in ----------------------------------------------------------------------
class TextStream:
    """A text stream that keeps what is written and says whether it is a terminal (``tty``)."""

    def __init__(self, tty: bool) -> None:
        self.tty, self.text = tty, ""

    def isatty(self) -> bool:
        return self.tty

    def write(self, s: str) -> None:
        self.text += s

    def flush(self) -> None:
        pass


# ---- data -----------------------------------------------------------------------------------
def _read(name: str) -> np.ndarray:
    path = DATA / name
    if not path.exists():
        pytest.fail(f"shared data file {path} is missing (set DABLIB_SHARED_DATA)")
    return np.genfromtxt(path, delimiter=",", names=True)


@pytest.fixture(scope="session")
def example1_record() -> np.ndarray:
    """The recorded DABLib Example I run (MATLAB R2016b, ode4, noise on), 51 rows."""
    return _read("dablib-example1-recorded.csv")


@pytest.fixture(scope="session")
def lublin() -> np.ndarray:
    """One hour of Actuator 3 plant data, 2001-10-11 (3600 rows)."""
    return _read("lublin-actuator3-2001-10-11.csv")


# ---- FMUs -------------------------------------------------------------------------------------
@pytest.fixture(scope="session", autouse=True)
def fmu_cache_dir(tmp_path_factory):
    """``DABLIB_FMI_FMU_DIR`` for the session (subprocesses inherit it): FMUs that the code
    builds on first use (``--engine fmu`` without ``--fmu``) go to a temporary folder."""
    path = tmp_path_factory.mktemp("fmu-cache")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("DABLIB_FMI_FMU_DIR", str(path))
        yield path


# ---- made once per test run, shared by the pytest-xdist workers -----------------------------
def run_root(tmp_path_factory) -> Path:
    """The temporary folder of this test run: shared by every pytest-xdist worker (the parent
    of the worker's base folder), or the session's base folder without xdist."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@contextlib.contextmanager
def _file_lock(path: Path):
    """An exclusive lock on ``path`` between processes (``fcntl.flock``; the tests run on
    Linux, a stand-in without locking elsewhere, where xdist workers are not used)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - not POSIX
        yield
        return
    with open(path, "a") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def shared_folder(tmp_path_factory, name: str, make) -> Path:
    """``run_root/name``, filled by ``make(folder)`` once per test run, also across
    pytest-xdist workers (a file lock; the recipe of xdist's documentation): the first caller
    makes it, the others wait and get the same folder.  A failure of ``make`` fails every
    caller with the same message; a skip is not recorded."""
    root = run_root(tmp_path_factory)
    out, ok, failed = root / name, root / f"{name}.ok", root / f"{name}.failed"
    with _file_lock(root / f"{name}.lock"):
        if failed.exists():
            pytest.fail(failed.read_text(), pytrace=False)
        if not ok.exists():
            shutil.rmtree(out, ignore_errors=True)
            out.mkdir()
            try:
                make(out)
            except (Exception, pytest.fail.Exception) as exc:
                failed.write_text(f"{name}: {getattr(exc, 'msg', None) or repr(exc)}")
                raise
            ok.touch()
    return out


def _build(out: Path, *args: str) -> None:
    """``build_fmu.py *args --out out`` in a subprocess, as a user would; fails with its log."""
    proc = subprocess.run([sys.executable, str(REPO / "build_fmu.py"), *args, "--out",
                           str(out)], capture_output=True, text=True, cwd=REPO)
    if proc.returncode != 0:
        pytest.fail(f"build_fmu.py {' '.join(args)} failed (exit {proc.returncode}):\n"
                    f"{proc.stdout}\n{proc.stderr}", pytrace=False)


@pytest.fixture(scope="session")
def fmu_dist(tmp_path_factory, fmu_cache_dir) -> Path:
    """All FMUs (``build_fmu.py --out DIR``) and Example4.ssp, built once per test run
    (:func:`shared_folder`: one build for all xdist workers).  Tests only read it.

    The same files are placed where the code's first-use build would put them
    (``$DABLIB_FMI_FMU_DIR/<source digest>/``), so that path does not build again.
    """
    require("fmpy")
    require("pythonfmu")
    require_cc()

    def make(out: Path) -> None:
        _build(out)
        if not (out / "Example4.ssp").is_file():
            pytest.fail(f"build_fmu.py wrote no Example4.ssp in {out}", pytrace=False)

    out = shared_folder(tmp_path_factory, "dist", make)
    from dablib_fmi.digest import model_digest

    cached = fmu_cache_dir / model_digest()
    cached.mkdir(parents=True, exist_ok=True)  # a first-use build may have made it
    for p in out.glob("*.fmu"):
        shutil.copy(p, cached / p.name)
    return out


@pytest.fixture(scope="session")
def fmi3_dist(tmp_path_factory) -> Path:
    """The FMI 3.0 FMUs (``build_fmu.py --fmi 3 --out DIR``), built once per test run."""
    require("pythonfmu3")
    require("fmpy")
    require_cc()
    return shared_folder(tmp_path_factory, "fmi3", lambda out: _build(out, "--fmi", "3"))


# ---- Dask workers that hold their tasks (kills that land inside a run, however fast) ---------
def holding_worker_tasks(run_first: int = 0, started: Path | None = None):
    """A function for ``client.run`` that patches ``executors.execute_batch`` in a Dask worker
    process: its first ``run_first`` tasks run, every later one writes ``started`` (if given)
    and waits 120 s to be cut off (a kill of the worker or the scheduler).  A closure, so
    cloudpickle sends it by value (the worker cannot import the tests)."""
    marker = None if started is None else str(started)

    def install() -> None:
        import pathlib
        import time as _time

        from dablib_fmi.workbench import executors as _ex

        real, calls = _ex.execute_batch, []

        def held(specs, cfg, sink):
            calls.append(1)
            if len(calls) <= run_first:
                return real(specs, cfg, sink)
            if marker is not None:
                pathlib.Path(marker).write_text("running")
            _time.sleep(120)
            raise RuntimeError("not cut off")

        _ex.execute_batch = held

    return install


# ---- fresh virtual environments -------------------------------------------------------------
def installed_versions(*names: str) -> list[str]:
    """``name==version`` of each distribution as installed here."""
    from importlib.metadata import version

    return [f"{n}=={version(n)}" for n in names]


def uv_binary() -> str | None:
    """The ``uv`` program of the ``uv`` package (in the ``test`` extra), or None without it."""
    try:
        from uv import find_uv_bin
    except ImportError:
        return None
    try:
        return find_uv_bin()
    except FileNotFoundError:  # the package without its binary
        return None


def _run(cmd: list[str], timeout: float, cwd: Path) -> str | None:
    """None if ``cmd`` succeeds, else why not (its exit code and output)."""
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=cwd)
    if proc.returncode == 0:
        return None
    what = " ".join([Path(cmd[0]).name, *cmd[1:3]])
    return f"{what} ...: exit {proc.returncode}\n{proc.stdout}{proc.stderr}"


def make_venv(path: Path, *requirements: str, pip: bool = False, pyc: bool = False) -> Path:
    """A new venv at ``path`` of this Python, holding only ``requirements`` (from the registry
    or the installer's cache) and, if ``pip``, pip; returns its python.

    ``pyc``: write the packages' bytecode at install (uv ``--compile-bytecode``; pip always
    does), for a venv that many processes start from: where ``PYTHONDONTWRITEBYTECODE`` is
    set, each process would compile numpy, numba and fmpy again (about 1.6 s of CPU each,
    against about 7 s once).

    With uv (the ``test`` extra, :func:`uv_binary`): ``uv venv`` and ``uv pip install``, which
    link the packages from uv's cache instead of unpacking every wheel again (the colleague's
    numpy, numba and fmpy: about 1.5 s warm, 40 s with pip).  Without uv, or if uv fails
    (e.g. an index that only pip's configuration names; a warning says so): ``python -m venv``
    and pip, as before (the venv then always has pip)."""
    import warnings

    py = path / "bin" / "python"
    uv = uv_binary()
    if uv is not None:
        why = _run([uv, "venv", "-q", "--no-project", "--python", sys.executable,
                    *(["--seed"] if pip else []), str(path)], 300, path.parent)
        if why is None and requirements:
            why = _run([uv, "pip", "install", "-q", *(["--compile-bytecode"] if pyc else []),
                        "--python", str(py), *requirements], 1200, path)
        if why is None:
            return py
        warnings.warn(f"uv could not make the venv {path}, using pip: {why}", stacklevel=2)
        shutil.rmtree(path, ignore_errors=True)
    why = _run([sys.executable, "-m", "venv", str(path)], 300, path.parent)
    if why is None and requirements:
        why = _run([str(py), "-m", "pip", "install", "-q", *requirements], 1200, path)
    if why is not None:
        pytest.fail(f"making a venv with {' '.join(requirements) or 'nothing'} failed: {why}",
                    pytrace=False)
    return py


@pytest.fixture(scope="session")
def colleague_python(tmp_path_factory) -> Path:
    """A colleague's fresh venv with only numpy, numba and fmpy (the versions of this
    environment), made once per test run and shared by the FMI 2.0 and 3.0 tests (they only
    run it)."""
    require("fmpy")
    folder = shared_folder(tmp_path_factory, "colleague", lambda out: make_venv(
        out / "venv", *installed_versions("numpy", "numba", "fmpy"), pyc=True))
    return folder / "venv" / "bin" / "python"


def pytest_collection_modifyitems(config, items) -> None:
    """Mark every test that uses the built FMUs with ``fmu``."""
    for item in items:
        if "fmu_dist" in getattr(item, "fixturenames", ()):
            item.add_marker(pytest.mark.fmu)


@pytest.fixture(scope="session")
def fmus(fmu_dist) -> dict[str, Path]:
    """Every FMU of the session build (``fmu_dist``), by name."""
    return {p.stem: p for p in fmu_dist.glob("*.fmu")}


# ---- one cold start of the FMUs per test run (issue 21 "Speed": one cold compile, shared) --
#: The FMI 2.0 FMUs of the cold start, in the order they run: the first compiles the kernel.
COLD_START_FMUS = ("ACT", "ExtAct", "ProcAct", "DGen")
#: Steps of 1 s each FMU makes in the cold start.
COLD_START_STEPS = 2


def value_reference(folder: Path, name: str) -> int:
    """The value reference of the variable ``name`` in the modelDescription.xml of the
    unpacked FMU ``folder`` (0 if it has none), read as text (no importer needed)."""
    text = (folder / "modelDescription.xml").read_text(encoding="utf-8")
    m = re.search(rf'name="{re.escape(name)}" valueReference="(\d+)"', text)
    return int(m.group(1)) if m else 0


class ColdStart:
    """What :func:`cold_start` did and saw.  Tests only read it.

    ``home``: the HOME of the runs, empty before the first (its ``.cache/dablib-fmi`` is what
    the runs filled: the model copy and numba's kernel cache, :meth:`numba_cache`);
    ``python``: the colleague's python, first on PATH; ``env``: the whole environment of every
    run (``env -i``); ``fmus``: the unpacked folders (a space, a '%' and an 'ä' in their
    names), by FMU; ``runs``: per FMU in run order, ``returncode``, ``stdout``, ``stderr`` and
    ``wall``, the process's wall time [s] (for printing only)."""

    def __init__(self, home: Path, python: Path, env: dict, fmus: dict, runs: dict) -> None:
        self.home, self.python, self.env, self.fmus, self.runs = home, python, env, fmus, runs

    def numba_cache(self) -> Path:
        """The numba cache folder the runs filled (``$HOME/.cache/dablib-fmi/numba``)."""
        return self.home / ".cache" / "dablib-fmi" / "numba"


#: The cold start's HOME: non-ASCII, as a colleague's may be.  Under ``env -i`` (the C locale)
#: an interpreter that Py_Initialize starts decoded it to surrogates, and numba's compile of the
#: FMU's model copy there failed (UnicodeEncodeError) until the shim pre-initialised it in UTF-8
#: mode (fmu_src/dablib_fmi_shim_common.h ``preinit_utf8_mode``).
COLD_HOME = "home ä"


@pytest.fixture(scope="session")
def cold_start(tmp_path_factory, fmus, colleague_python) -> ColdStart:
    """A real cold start, once per test run (:func:`shared_folder`), for several tests to
    assert on: the strict native FMI 2.0 host (tests/data/fmi2_host.c, ``HOST_STRICT=1``: any
    status but OK stops it, as fmusim does) runs ACT, ExtAct, ProcAct and DGen of the session
    build, :data:`COLD_START_STEPS` steps each, in that order, each in its own process under
    ``env -i`` with only PATH (the colleague's fresh venv first: numpy, numba and fmpy, no
    dablib-fmi), an empty HOME (no numba cache, no model copy), the hosts' logging and
    ``NUMBA_DEBUG_CACHE=1``.  The first FMU compiles the model kernel (one cold compile, about
    10 s of CPU), the others load it.  Nothing is asserted here: the tests that use it do
    (test_native_layer.py, test_fmu_portable.py, test_compile_notice.py)."""
    import json
    import time
    import zipfile

    def make(out: Path) -> None:
        host = native_host(out)
        home = out / COLD_HOME
        home.mkdir()
        env = {"PATH": f"{colleague_python.parent}:/usr/bin:/bin", "HOME": str(home),
               "HOST_STRICT": "1", "FMI2_HOST_LOGGING": "1", "NUMBA_DEBUG_CACHE": "1"}
        runs = {}
        for name in COLD_START_FMUS:
            folder = out / f"{name} unpacked ä %"
            with zipfile.ZipFile(fmus[name]) as zf:
                zf.extractall(folder)
            t0 = time.perf_counter()
            proc = subprocess.run(["env", "-i", *[f"{k}={v}" for k, v in env.items()],
                                   str(host), str(folder), name, str(COLD_START_STEPS),
                                   str(value_reference(folder, "F"))],
                                  capture_output=True, text=True, timeout=900)
            runs[name] = {"returncode": proc.returncode, "stdout": proc.stdout,
                          "stderr": proc.stderr, "wall": time.perf_counter() - t0}
        (out / "cold_start.json").write_text(json.dumps(
            {"env": env, "python": str(colleague_python), "runs": runs}), encoding="utf-8")

    out = shared_folder(tmp_path_factory, "cold-start", make)
    saved = json.loads((out / "cold_start.json").read_text(encoding="utf-8"))
    return ColdStart(home=out / COLD_HOME, python=Path(saved["python"]), env=saved["env"],
                     fmus={n: out / f"{n} unpacked ä %" for n in COLD_START_FMUS},
                     runs=saved["runs"])
