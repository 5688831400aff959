"""Run the dablib-fmi FMUs through FMPy: the ``--engine fmu`` path of ``dablib-fmi dgen``.

:func:`run_dgen_fmu` drives DGen.fmu with FMPy's FMI 2.0 co-simulation API, one 1 s
communication step per output row, and returns the same structured array as
``dablib_fmi.sim.blocks.dgen(...).data`` (bit for bit).  :func:`default_fmu` builds an FMU
in a folder dablib-fmi owns (the user cache, :func:`fmu_cache_dir`: the one home of that
path; an FMU in the working directory is never used unless named); :func:`check_fmu` checks
that a file is an FMU this host can run, before anything is extracted (one line naming the
file otherwise); :class:`FmuSession` runs one instance.
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .. import lifecycle
from ..digest import model_digest
from ..io import sha256_file
from ..parsers import check_memory, parse_seed, parse_t_stop
from ..sim.blocks import DGEN_COLUMNS
from ..sim.engine import SOLVERS, check_step
from ..sim.scenarios import MODES, scenario
from .build import build_all

__all__ = ["FmuError", "FmuSession", "check_fmu", "default_fmu", "fmu_cache_dir", "fmu_info",
           "run_dgen_fmu"]


class FmuError(RuntimeError):
    """An FMI call failed; the message holds the FMU's log."""


def fmu_cache_dir() -> Path:
    """The folder of the FMUs dablib-fmi builds for itself: ``$DABLIB_FMI_FMU_DIR/<digest>``
    or ``~/.cache/dablib-fmi/fmu/<digest>`` (the model digest of the installed sources, so a
    changed package builds afresh).  The one home of that path (issue 19, class 6)."""
    base = os.environ.get("DABLIB_FMI_FMU_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "dablib-fmi", "fmu")
    return Path(base) / model_digest()


def default_fmu(name: str) -> Path:
    """The FMU ``name`` (e.g. ``"DGen"``) built from the installed dablib_fmi sources into
    :func:`fmu_cache_dir` on first use.  Never a file of the working directory: the FMU
    engine runs only an FMU the user named (``--fmu``) or this one."""
    folder = fmu_cache_dir()
    path = folder / f"{name}.fmu"
    if not path.is_file():
        build_all(folder, (name,))
    return path


def check_fmu(path: str | os.PathLike, model: str | None = None, what: str = "--fmu"):
    """The model description of the FMI 2.0 co-simulation FMU at ``path`` (``model``: its
    model identifier must be that), after checking, without extracting anything, that this
    host can run it: a regular file (a FIFO or device is refused without being opened), a
    zip archive with a readable ``modelDescription.xml`` and the shared library for this
    platform.  Raises ``ValueError`` with one line naming ``what`` and the file otherwise.
    """
    from fmpy import platform, read_model_description, sharedLibraryExtension

    where = f"{what} {str(path)!r}"
    try:
        st = os.stat(path)
    except OSError as exc:
        raise ValueError(f"{where}: {exc.strerror or exc}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ValueError(f"{where} is not a regular file (an FMU is a zip archive)")
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
    except (zipfile.BadZipFile, OSError, ValueError) as exc:
        raise ValueError(f"{where} is not an FMU: not a zip archive ({exc})") from None
    if "modelDescription.xml" not in names:
        raise ValueError(f"{where} is not an FMU: the archive has no modelDescription.xml")
    try:
        md = read_model_description(str(path))
    except Exception as exc:  # noqa: BLE001 - fmpy raises many kinds for a bad XML
        text = " ".join(str(exc).split())[:300]
        raise ValueError(f"{where} is not a valid FMU: its modelDescription.xml cannot be "
                         f"read ({type(exc).__name__}: {text})") from None
    if md.fmiVersion != "2.0" or md.coSimulation is None:
        kind = "co-simulation" if md.coSimulation is not None else "model-exchange only"
        raise ValueError(f"{where} is an FMI {md.fmiVersion} {kind} FMU; this host runs FMI "
                         "2.0 co-simulation FMUs (build them with `dablib-fmi build`)")
    ident = md.coSimulation.modelIdentifier
    if model is not None and ident != model:
        raise ValueError(f"{where} is {ident}.fmu, not {model}.fmu")
    binary = f"binaries/{platform}/{ident}{sharedLibraryExtension}"
    if binary not in names:
        raise ValueError(f"{where} is not runnable here: it carries no {binary} for this "
                         "platform; rebuild it with `dablib-fmi build`")
    return md


class FmuSession:
    """Extract and instantiate a co-simulation FMU with FMPy, collecting its log messages.

    ``with FmuSession(path) as s:`` gives ``s.fmu`` (an ``fmpy.fmi2.FMU2Slave``), ``s.vr``
    (name -> value reference) and ``s.log`` (the FMU's messages); :meth:`call` turns a
    failed FMI call into :class:`FmuError` with that log.  On exit the instance is
    terminated and freed and the extracted files are removed.  They are extracted into
    ``$TMPDIR/dablib_fmi_fmu_<pid>_*``; such folders of processes that are gone (killed with
    SIGKILL) are removed when the next session starts.
    """

    def __init__(self, path: str | os.PathLike, instance_name: str = "instance") -> None:
        self.path = Path(path)
        self.instance_name = instance_name
        self.log: list[str] = []

    def __enter__(self):
        md = check_fmu(self.path, what="FMU")  # ValueError naming the file; nothing extracted
        lifecycle.sweep_stale_fmu_dirs()  # folders left by killed processes (SIGKILL)
        self._dir = tempfile.mkdtemp(prefix=lifecycle.fmu_tmp_prefix())
        lifecycle.register_temp(self._dir)  # removed even if a pool worker is terminated
        self._instantiated = False
        try:
            self._open(md)
        except BaseException:
            self._cleanup()  # nothing of a failed session stays in $TMPDIR
            raise
        return self

    def _open(self, md) -> None:
        """Extract, load and instantiate the FMU (FmuError or ValueError if it fails)."""
        from fmpy import extract
        from fmpy.fmi2 import (
            FMU2Slave,
            calloc,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
            free,
        )

        try:
            extract(str(self.path), self._dir)
        except Exception as exc:  # noqa: BLE001 - a damaged archive member
            raise ValueError(f"FMU {str(self.path)!r} cannot be extracted: "
                             f"{type(exc).__name__}: {exc}") from None

        def logger(env, name, status, category, message) -> None:
            # the shim passes finished text with every '%' doubled for printf-style loggers
            text = message.decode("utf-8", "replace").replace("%%", "%")
            self.log.append(f"[{status}] {text}")

        # No fmpy.logging.addLoggerProxy here: its native proxy keeps ONE process-wide
        # pointer to the Python logger it wraps, which this session's logger would replace;
        # once the session is gone every later fmpy FMU with fmpy's default callbacks (whose
        # logger is that proxy) would log through a freed ctypes closure (a segfault).
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(logger)
        cb.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        cb.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        self._cb = cb
        cwd = os.getcwd()
        try:
            self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=self._dir,
                                 modelIdentifier=md.coSimulation.modelIdentifier,
                                 instanceName=self.instance_name)
        except Exception as exc:  # noqa: BLE001 - the shared library does not load here
            os.chdir(cwd)  # fmpy changed into the library's folder and stays there on failure
            text = " ".join(str(exc).replace(self._dir + os.sep, "").split())[:300]
            raise ValueError(f"FMU {str(self.path)!r}: its shared library does not load here "
                             f"({type(exc).__name__}: {text}); rebuild it with `dablib-fmi "
                             "build`") from None
        try:
            self.fmu.instantiate(callbacks=cb)
        except Exception as exc:
            raise FmuError(self._message("fmi2Instantiate", exc)) from None
        self._instantiated = True
        self.vr = {v.name: v.valueReference for v in md.modelVariables}

    def _message(self, what: str, exc: BaseException) -> str:
        return f"{self.path.name}: {what} failed ({exc})" + "".join(
            f"\n  {line}" for line in self.log)

    def call(self, what: str, fn, *args):
        """Call ``fn(*args)``; an FMI error becomes :class:`FmuError` with the FMU's log."""
        try:
            return fn(*args)
        except Exception as exc:
            if lifecycle.terminating():  # SIGTERM arrived inside the FMU, which swallowed it
                raise lifecycle.Terminated() from None
            raise FmuError(self._message(what, exc)) from None

    def _cleanup(self) -> None:
        shutil.rmtree(self._dir, ignore_errors=True)
        lifecycle.unregister_temp(self._dir)

    def __exit__(self, *exc) -> None:
        try:
            if self._instantiated:
                try:
                    self.fmu.terminate()
                except Exception:  # noqa: BLE001 - terminate after an error may be refused
                    pass
                self.fmu.freeInstance()
        finally:
            self._cleanup()


def run_dgen_fmu(fault: int | str | None, mode: int | str, t_stop: float | None = None,
                 solver: str = "ode4", step_size: float = 0.0025, noise_seed: int = 0,
                 fmu_path: str | os.PathLike | None = None, *, progress=None) -> np.ndarray:
    """Run one DGen scenario through DGen.fmu with FMPy; rows at t = 0, 1, ..., t_stop [s].

    Same arguments, validation and result as ``dablib_fmi.sim.blocks.dgen(...).data``: a
    structured array with fields t [s], CV, P1_meas, P2_meas, X_meas, F_meas, T1_meas [1]
    and f [1].  ``fmu_path`` defaults to an FMU built from the installed sources
    (:func:`default_fmu`).  ``progress(t_now, t_stop)`` is called every 100 s.
    Raises ``ValueError`` for invalid arguments, :class:`FmuError` if the FMU fails.
    """
    sc = scenario(fault, mode)  # ValueError naming the allowed modes, as the core
    # the same parsers as the core (dablib_fmi.parsers): the two engines accept and refuse
    # the same values; a seed outside 0..2^31-1 never reaches fmi2SetInteger (32-bit)
    t_stop = sc.horizon if t_stop is None else parse_t_stop(t_stop)
    noise_seed = parse_seed(noise_seed)
    if solver not in SOLVERS:
        raise ValueError(f"solver must be one of ode4, ode5, got {solver!r}")
    per = check_step(step_size, 1.0, "DGen's 1 s sample time")
    check_memory(round(t_stop) + 1, len(DGEN_COLUMNS))
    path = Path(fmu_path) if fmu_path is not None else default_fmu("DGen")
    check_fmu(path, "DGen", "fmu_path")  # one line naming the file, before any work
    n_rows = round(t_stop) + 1
    data = np.empty(n_rows, dtype=np.dtype([(c, np.float64) for c in DGEN_COLUMNS]))
    outs = DGEN_COLUMNS[1:]
    with FmuSession(path, "DGen") as s:
        fmu, vr = s.fmu, s.vr
        s.call("fmi2SetupExperiment", fmu.setupExperiment, None, 0.0, float(t_stop))
        s.call("fmi2EnterInitializationMode", fmu.enterInitializationMode)
        s.call("fmi2SetInteger", fmu.setInteger,
               [vr["fault"], vr["mode"], vr["noise_seed"], vr["solver"]],
               [sc.fault, MODES.index(sc.mode) + 1, noise_seed, SOLVERS[solver]])
        s.call("fmi2SetReal", fmu.setReal, [vr["step_size"]], [float(step_size)])
        s.call("fmi2ExitInitializationMode", fmu.exitInitializationMode)
        refs = [vr[c] for c in outs]
        h = float(step_size)
        for i in range(n_rows):
            if i:
                s.call(f"fmi2DoStep at t = {i - 1} s", fmu.doStep, float(i - 1), 1.0)
            row = s.call(f"fmi2GetReal at t = {i} s", fmu.getReal, refs)
            if lifecycle.terminating():
                raise lifecycle.Terminated()
            data["t"][i] = (i * per) * h  # t_k = k*h, as the core's step counter gives it
            for c, v in zip(outs, row):
                data[c][i] = v
            if progress is not None and i % 100 == 0:
                progress(float(i), float(t_stop))
    return data


def fmu_info(path: str | os.PathLike) -> dict:
    """Path, SHA-256, GUID, FMI version and generation tool of an FMU."""
    md = check_fmu(path)
    return {"path": str(Path(path).resolve()), "sha256": sha256_file(Path(path)),
            "guid": md.guid, "fmi_version": md.fmiVersion,
            "model_identifier": md.coSimulation.modelIdentifier,
            "generation_tool": md.generationTool}
